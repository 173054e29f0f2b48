# PPO hyperparameters by env id (rl-zoo3 layout; read with yaml.safe_load, nothing evaluated; see agents/algos.py).
# Sized for a 2-core CPU with one torch thread: 4 envs stepped in one process (DummyVecEnv), small networks.
QuavWind-v0:
  n_timesteps: 1000000       # on-policy: about 5x the SAC budget for the same wall time
  n_envs: 4
  normalize: {norm_obs: true, norm_reward: true}    # on-policy: rewards are used once, normalising them is safe
  policy: MlpPolicy
  zero_action_init: true     # initial mean action 0: exactly the prior (residual) or hover (scratch); agents/algos.py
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
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [64, 64]}, activation_fn: tanh, log_std_init: -0.5, ortho_init: true}
