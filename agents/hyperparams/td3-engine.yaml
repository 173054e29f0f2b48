# TD3 on the batched engine, the footing of the `td3-acc` configuration (scripts/agents_experiment.py) and the base
# of the TD3 hyperparameter search: 64 sub-envs per call, 8 gradient steps per vector step (one update per 8
# samples) and 6,400 uniform-random steps first; the rest is td3.yaml. rl-zoo3 reads the same keys.
QuavWind-v0: &quavwind
  n_timesteps: 200000
  n_envs: 64
  normalize: {norm_obs: true, norm_reward: false}
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit   # initial mean action 0: exactly the prior (residual) or hover (scratch)
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 6400
  batch_size: 128
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 8
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  noise_type: normal         # exploration noise N(0, noise_std^2) on each action entry (rl-zoo3's two keys)
  noise_std: 0.1
  policy_kwargs: {net_arch: [128, 128]}
QuavWindResidual-v0:
  <<: *quavwind
  env_kwargs: {prior: nlimc, level: acceleration, scale: 1.0, prior_config: {gains: tuned}}
