# SAC for RisUav-v0 with objective="energy_efficiency" (issue 23): the settings of sac.yml
# (gamma 0.9 as tuned there for the rate). Read by `ris-uav train --algo sac --hyperparams
# agents/hyperparams/sac-energy.yml --env-kwargs objective=energy_efficiency`.
RisUav-v0: &sac
  n_envs: 4
  n_timesteps: !!float 4e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.9}"
  learning_rate: !!float 7.3e-4
  buffer_size: 400000
  batch_size: 256
  learning_starts: 10000
  train_freq: 1
  gradient_steps: 1
  gamma: 0.9
  tau: 0.02
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"
