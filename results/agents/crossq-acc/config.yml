args:
  algo: crossq
  prior: nlimc
  level: acceleration
  residual_scale: 1.0
  history: null
  asymmetric: false
  observe_prior: true
  prior_config:
    gains: tuned
  total_timesteps: 200000
  n_envs: 64
  seed: 0
  scenario: default
  env_kwargs: {}
  hyperparams:
    gradient_steps: 8
    learning_starts: 6400
  hyperparams_file: /work/main/agents/hyperparams/crossq.yaml
  eval_seeds: 0
  baselines:
  - st-smc
  - st-pid-ismc
  out: /work/main/runs/agents/crossq-acc/seed0
  eval_jobs: 1
  save_eval_logs: true
  verbose: 0
  progress: false
  tensorboard: false
  checkpoint_every: 0
  save_replay_buffer: false
  snapshot_every: 25000
  resume: null
env_id: QuavWind-v0
env_kwargs:
  scenario: default
level: acceleration
residual_scale: 1.0
history: null
asymmetric: false
n_envs: 64
total_timesteps: 200000
hyperparams:
  n_timesteps: 200000
  n_envs: 1
  normalize:
    norm_obs: true
    norm_reward: false
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit
  learning_rate: 0.001
  buffer_size: 200000
  learning_starts: 6400
  batch_size: 128
  gamma: 0.99
  train_freq: 1
  gradient_steps: 8
  policy_delay: 3
  ent_coef: auto
  policy_kwargs:
    net_arch:
      pi:
      - 128
      - 128
      qf:
      - 512
      - 512
hyperparams_file: /work/main/agents/hyperparams/crossq.yaml
versions:
  python: 3.11.7
  torch: 2.13.0+cpu
  stable_baselines3: 2.9.2
  numpy: 2.4.6
  gymnasium: 1.4.0
command: scripts/agents_experiment.py train --configs crossq-acc --seeds 0-0
