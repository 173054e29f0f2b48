# SAC hyperparameters by env id, in rl-zoo3's format: every key is one `python -m rl_zoo3.train` understands,
# and agents/algos.py reads the same file for `quav train` (yaml.safe_load, nothing evaluated).
# Sized for a 2-core CPU with one torch thread: one env, one gradient step of a 128-sample batch per env step;
# 128x128 networks with 128-sample batches run ~2x faster than SB3's 256x256 / 256 default here
# (SAC: 164 vs 84 updates/s with one torch thread).
QuavWind-v0: &quavwind
  n_timesteps: 200000        # default budget of `quav train --algo sac` (100 episodes of the 20 s default task)
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}   # replay buffer: rewards are not renormalised (agents/envs.py)
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit   # initial mean action 0: exactly the prior (residual) or hover (scratch)
  learning_rate: 3.0e-4
  buffer_size: 200000        # the whole default budget fits: nothing is forgotten
  learning_starts: 2000      # one 20 s episode of uniform random actions (residuals) before updates
  batch_size: 128
  tau: 0.005
  gamma: 0.99                # 100 Hz control: a 1 s horizon
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  # activation_fn: SB3's default for SAC (relu); a plain mapping, which rl-zoo3 passes to SAC as is.
  policy_kwargs: {net_arch: [128, 128]}
# Residual SAC on a book controller (registered on `import agents`): the same hyperparameters, the prior as env kwargs.
QuavWindResidual-v0:
  <<: *quavwind
  env_kwargs: {prior: st-smc, level: wrench, scale: 0.2}
