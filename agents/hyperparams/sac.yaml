# SAC hyperparameters by env id (rl-zoo3 layout; read with yaml.safe_load, nothing evaluated; see agents/algos.py).
# Sized for a 2-core CPU with one torch thread: one env, one gradient step of a 128-sample batch per env step;
# 128x128 networks with 128-sample batches run ~2x faster than SB3's 256x256 / 256 default here
# (SAC: 164 vs 84 updates/s with one torch thread).
QuavWind-v0:
  n_timesteps: 200000        # default budget of `quav train --algo sac` (100 episodes of the 20 s default task)
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}   # replay buffer: rewards are not renormalised (agents/envs.py)
  policy: MlpPolicy
  zero_action_init: true     # initial mean action 0: exactly the prior (residual) or hover (scratch); agents/algos.py
  learning_rate: 3.0e-4
  buffer_size: 200000        # the whole default budget fits: nothing is forgotten
  learning_starts: 2000      # one 20 s episode of uniform random actions (residuals) before updates
  batch_size: 128
  tau: 0.005
  gamma: 0.99                # 100 Hz control: a 1 s horizon
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: {net_arch: [128, 128], activation_fn: relu}
