# CrossQ (sb3-contrib) hyperparameters by env id, in rl-zoo3's format: every key is one `python -m rl_zoo3.train`
# understands, and agents/algos.py reads the same file for `quav train` (yaml.safe_load, nothing evaluated).
# CrossQ has no target networks (no tau): it evaluates Q(s, a) and Q(s', a') in one batch through BatchRenorm
# layers (sb3-contrib's defaults: momentum 0.01, renorm warm-up 100k steps), with a delayed actor. Sized for a
# 2-core CPU with one torch thread: 128x128 actor and 512x512 critics instead of the paper's 256 / 2048.
QuavWind-v0: &quavwind
  n_timesteps: 200000        # default budget of `quav train --algo crossq` (100 episodes of the 20 s default task)
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}   # replay buffer: rewards are not renormalised (agents/envs.py)
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit   # initial mean action 0: exactly the prior (residual) or hover (scratch)
  learning_rate: 1.0e-3      # sb3-contrib's CrossQ default (Adam with beta1 = 0.5 in its policy)
  buffer_size: 200000        # the whole default budget fits: nothing is forgotten
  learning_starts: 2000      # one 20 s episode of uniform random actions (residuals) before updates
  batch_size: 128
  gamma: 0.99                # 100 Hz control: a 1 s horizon
  train_freq: 1
  gradient_steps: 1
  policy_delay: 3            # actor (and entropy) updated every 3rd critic update, CrossQ's default
  ent_coef: auto
  policy_kwargs: {net_arch: {pi: [128, 128], qf: [512, 512]}}
# Residual CrossQ on a book controller (registered on `import agents`): the same hyperparameters, the prior as env
# kwargs.
QuavWindResidual-v0:
  <<: *quavwind
  env_kwargs: {prior: st-smc, level: wrench, scale: 0.2}
