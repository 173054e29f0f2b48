# TD3 hyperparameters from an Optuna search (agents.search; docs/tasks.md#hyperparameter-search).
# study search-td3-nlimc-acceleration: 9 complete + 7 pruned trials, best trial 4, validation J 0.02693 (RMSE 0.02213 m, crash rate 0)
# prior nlimc {}, level acceleration, residual scale 0.5921299859433408; 100000 steps per trial, training seed 0, validation seeds 9000..9031 (training range)
# base file agents/hyperparams/td3-engine.yaml; date 2026-12-24T22:01:40Z; command: train.py search --algo td3 --prior nlimc --level acceleration --hyperparams-file agents/hyperparams/td3-engine.yaml --trials 16 --timesteps 100000 --rungs 2 --out runs/search/td3-nlimc --write-yaml agents/hyperparams/td3-engine-searched.yaml
QuavWind-v0:
  n_timesteps: 200000
  n_envs: 64
  normalize:
    norm_obs: true
    norm_reward: false
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit
  learning_rate: 4.54191355323843e-05
  buffer_size: 200000
  learning_starts: 6400
  batch_size: 128
  tau: 0.010728589859999587
  gamma: 0.995
  train_freq: 1
  gradient_steps: 8
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  noise_type: normal
  noise_std: 0.1
  policy_kwargs:
    net_arch:
    - 128
    - 128
QuavWindResidual-v0:
  n_timesteps: 200000
  n_envs: 64
  normalize:
    norm_obs: true
    norm_reward: false
  policy: MlpPolicy
  callback: agents.callbacks.ZeroActionInit
  learning_rate: 4.54191355323843e-05
  buffer_size: 200000
  learning_starts: 6400
  batch_size: 128
  tau: 0.010728589859999587
  gamma: 0.995
  train_freq: 1
  gradient_steps: 8
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  noise_type: normal
  noise_std: 0.1
  policy_kwargs:
    net_arch:
    - 128
    - 128
  env_kwargs:
    prior: nlimc
    level: acceleration
    scale: 0.5921299859433408
    prior_config: {}
