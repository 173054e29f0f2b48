# PPO hyperparameters by env id, in rl-zoo3's format: every key is one `python -m rl_zoo3.train` understands,
# and agents/algos.py reads the same file for `quav train` (yaml.safe_load, nothing evaluated).
# Sized for a 2-core CPU with one torch thread: 4 envs, small networks.
QuavWind-v0: &quavwind
  n_timesteps: 1000000       # on-policy: about 5x the SAC budget for the same wall time
  n_envs: 4
  normalize: {norm_obs: true, norm_reward: true}    # on-policy: rewards are used once, normalising them is safe
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit   # initial mean action 0: exactly the prior (residual) or hover (scratch)
  n_steps: 512               # 4 x 512 = 2048 samples (one 20 s episode per env) per update
  batch_size: 256
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  # activation_fn: SB3's default for PPO (tanh); a plain mapping, which rl-zoo3 passes to PPO as is.
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, log_std_init: -0.5, ortho_init: true}
# Residual PPO on a book controller (registered on `import agents`): the same hyperparameters, the prior as env kwargs.
QuavWindResidual-v0:
  <<: *quavwind
  env_kwargs: {prior: st-smc, level: wrench, scale: 0.2}
