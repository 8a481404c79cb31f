# PPO for RisUav-v0 with objective="energy_efficiency" (issue 23): the settings of ppo.yml.
# Read by `ris-uav train --algo ppo --hyperparams agents/hyperparams/ppo-energy.yml
# --env-kwargs objective=energy_efficiency`. The reward is the change of EE[n]
# (bit/Hz/J), so the return telescopes to the flight's EE; norm_reward rescales its magnitude.
RisUav-v0: &ppo
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.99}"
  n_steps: 1024
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
