# TQC (sb3-contrib) hyperparameters by env id, in rl-zoo3's format: every key is one `python -m rl_zoo3.train`
# understands, and agents/algos.py reads the same file for `quav train` (yaml.safe_load, nothing evaluated).
# TQC is SAC with distributional critics (quantiles), dropping the top quantiles of the pooled critics against
# overestimation; sized like sac.yaml for a 2-core CPU with one torch thread (one env, one gradient step of a
# 128-sample batch per env step, 128x128 networks), with smaller quantile critics than the paper's 5 x 25.
QuavWind-v0: &quavwind
  n_timesteps: 200000        # default budget of `quav train --algo tqc` (100 episodes of the 20 s default task)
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
  top_quantiles_to_drop_per_net: 2   # the paper's default (of 25 quantiles per critic)
  policy_kwargs: {net_arch: [128, 128], n_critics: 2, n_quantiles: 25}
# Residual TQC on a book controller (registered on `import agents`): the same hyperparameters, the prior as env kwargs.
QuavWindResidual-v0:
  <<: *quavwind
  env_kwargs: {prior: st-smc, level: wrench, scale: 0.2}
