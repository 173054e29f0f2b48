# PPO sized for the batched engine (what scripts/agents_experiment.py and `make run` train with): 256 sub-envs in
# one compiled call, 256 x 32 = 8,192 samples per update. Many sub-envs per call amortise the per-call cost of the
# prior, the policy network and the engine (results/bench.md); rl-zoo3 reads the same keys.
QuavWind-v0: &quavwind
  n_timesteps: 1000000
  n_envs: 256
  normalize: {norm_obs: true, norm_reward: true}
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit   # initial mean action 0: exactly the prior (residual) or hover (scratch)
  n_steps: 32
  batch_size: 1024
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  # log_std_init -1: exploration std 0.37 of the residual scale (0.37 m/s^2 at the acceleration level with scale 1)
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, log_std_init: -1.0}
QuavWindResidual-v0:
  <<: *quavwind
  env_kwargs: {prior: nlimc, level: acceleration, scale: 1.0, prior_config: {gains: tuned}}
