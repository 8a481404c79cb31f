# PPO for RisUav-v0, in the rl-zoo3 format (keyed by env id). Read by `ris-uav train --algo ppo`
# and by `python -m rl_zoo3.train --algo ppo --env RisUav-v0 --gym-packages ris_uav_env -conf agents/hyperparams/ppo.yml`.
# An episode is N = 740 steps; the best policy flies ~20 slots to a hover point and stays there,
# so gamma = 0.99 (a ~100-slot horizon) already sees the whole approach.
RisUav-v0:
  n_envs: 8
  n_timesteps: !!float 3e6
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
# Several users (TDMA, max-min return): the RisUav-v0 settings; the score entries of the
# action start with the same small log-std as the move.
RisUavMultiUser-v0:
  n_envs: 8
  n_timesteps: !!float 2e6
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
