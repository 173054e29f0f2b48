args:
  algo: ppo
  prior: nlimc
  level: acceleration
  residual_scale: 2.0
  history: null
  asymmetric: false
  observe_prior: true
  clock_cap_s: 5.0
  prior_config:
    gains: tuned
  total_timesteps: 5000000
  n_envs: null
  seed: 4
  scenario: default
  env_kwargs:
    episode_s: 5.0
  hyperparams:
    learning_rate: 0.00011007499661339437
    policy_kwargs:
      log_std_init: -3.1595862058480346
  hyperparams_file: /work/main/agents/hyperparams/ppo-engine-searched.yaml
  eval_seeds: 0
  baselines:
  - st-smc
  - st-pid-ismc
  out: /work/main/runs/agents/ppo-acc-s2-lr3-ep5-5m/seed4
  eval_jobs: 1
  save_eval_logs: true
  verbose: 0
  progress: false
  tensorboard: false
  checkpoint_every: 0
  save_replay_buffer: false
  snapshot_every: 625000
  resume: null
env_id: QuavWind-v0
env_kwargs:
  scenario: default
  episode_s: 5.0
level: acceleration
residual_scale: 2.0
history: null
asymmetric: false
n_envs: 256
total_timesteps: 5000000
hyperparams:
  n_timesteps: 1000000
  n_envs: 256
  normalize:
    norm_obs: true
    norm_reward: true
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit
  n_steps: 32
  batch_size: 1024
  n_epochs: 5
  learning_rate: 0.00011007499661339437
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.10119773881181851
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 64
      - 64
    log_std_init: -3.1595862058480346
hyperparams_file: /work/main/agents/hyperparams/ppo-engine-searched.yaml
versions:
  python: 3.11.7
  torch: 2.13.0+cpu
  stable_baselines3: 2.9.2
  numpy: 2.4.6
  gymnasium: 1.4.0
command: scripts/agents_experiment.py train --configs ppo-acc-s2-lr3-ep5-5m --seeds
  3-4
