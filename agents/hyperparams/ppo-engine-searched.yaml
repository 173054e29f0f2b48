# PPO hyperparameters from an Optuna search (agents.search; docs/tasks.md#hyperparameter-search).
# study search-ppo-nlimc-acceleration: 8 complete + 12 pruned trials, best trial 19, validation J 0.02772 (RMSE 0.02292 m, crash rate 0)
# prior nlimc {'gains': 'tuned'}, level acceleration, residual scale 0.5989689247249431; 400000 steps per trial, training seed 0, validation seeds 9000..9031 (training range)
# base file agents/hyperparams/ppo-engine.yaml; date 2026-12-17T11:35:51Z; command: train.py search --algo ppo --prior nlimc --level acceleration --prior-json {"gains": "tuned"} --hyperparams-file agents/hyperparams/ppo-engine.yaml --trials 20 --timesteps 400000 --rungs 4 --out runs/search/ppo-nlimc --write agents/hyperparams/ppo-engine-searched.yaml
QuavWind-v0:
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
  learning_rate: 3.669166553779812e-05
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
    log_std_init: -1.9538934644862502
QuavWindResidual-v0:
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
  learning_rate: 3.669166553779812e-05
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
    log_std_init: -1.9538934644862502
  env_kwargs:
    prior: nlimc
    level: acceleration
    scale: 0.5989689247249431
    prior_config:
      gains: tuned
