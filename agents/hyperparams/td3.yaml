# TD3 hyperparameters by env id, in rl-zoo3's format: every key is one `python -m rl_zoo3.train` understands,
# and agents/algos.py reads the same file for `quav train` (yaml.safe_load, nothing evaluated).
# Sized for a 2-core CPU with one torch thread: one env, one gradient step per env step, delayed actor updates.
QuavWind-v0: &quavwind
  n_timesteps: 200000
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit   # initial mean action 0: exactly the prior (residual) or hover (scratch)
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
  noise_type: normal         # exploration noise N(0, noise_std^2) on each action entry (rl-zoo3's two keys)
  noise_std: 0.1
  # activation_fn: SB3's default for TD3 (relu); a plain mapping, which rl-zoo3 passes to TD3 as is.
  policy_kwargs: {net_arch: [128, 128]}
# Residual TD3 on a book controller (registered on `import agents`): the same hyperparameters, the prior as env kwargs.
QuavWindResidual-v0:
  <<: *quavwind
  env_kwargs: {prior: st-smc, level: wrench, scale: 0.2}
