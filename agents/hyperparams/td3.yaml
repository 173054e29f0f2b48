# TD3 hyperparameters by env id (rl-zoo3 layout; read with yaml.safe_load, nothing evaluated; see agents/algos.py).
# Sized for a 2-core CPU with one torch thread: one env, one gradient step per env step, delayed actor updates.
QuavWind-v0:
  n_timesteps: 200000
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  policy: MlpPolicy
  zero_action_init: true     # initial mean action 0: exactly the prior (residual) or hover (scratch); agents/algos.py
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 128
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  action_noise: {type: normal, sigma: 0.1}
  policy_kwargs: {net_arch: [128, 128], activation_fn: relu}
