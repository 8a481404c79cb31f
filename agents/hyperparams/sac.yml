# SAC for RisUav-v0, in the rl-zoo3 format (keyed by env id). Read by `ris-uav train --algo sac`
# and by `python -m rl_zoo3.train --algo sac --env RisUav-v0 --gym-packages ris_uav_env -conf agents/hyperparams/sac.yml`.
# Gradient steps dominate SAC's cost on a CPU, so 4 envs share one gradient step per vector step.
# gamma: measured on seed 0 (20 evaluation seeds, results/agents/sac_gamma_tuning.json), mean
# R-bar / SCA at 220k steps was 0.90 with gamma = 0.99, 0.97 with 0.95 and 0.985 with 0.9
# (0.998 at 400k). The rate rises monotonically towards the best hover point, so a short
# horizon loses nothing, and the smaller Q values are learnt more precisely, which the hover needs.
RisUav-v0:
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
# Several users (TDMA, max-min return): the RisUav-v0 settings with gamma 0.99, since the
# max-min reward of a slot depends on the whole schedule, not on where the UAV is.
RisUavMultiUser-v0:
  n_envs: 4
  n_timesteps: !!float 4e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True, 'gamma': 0.99}"
  learning_rate: !!float 7.3e-4
  buffer_size: 400000
  batch_size: 256
  learning_starts: 10000
  train_freq: 1
  gradient_steps: 1
  gamma: 0.99
  tau: 0.02
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"
