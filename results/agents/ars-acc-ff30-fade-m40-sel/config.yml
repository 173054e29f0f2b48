args:
  algo: ars
  prior: nlimc
  level: acceleration
  residual_scale: 2.0
  history: null
  asymmetric: false
  observe_prior: true
  clock_cap_s: null
  prior_config:
    gains: tuned
  seed: 3
  scenario: default
  env_kwargs:
    randomize_ranges:
      m: 0.4
  taus:
  - 0.5
  knots: 11
  knot_dt: 0.1
  knot_scale: 30.0
  knot_inputs: []
  knot_input_scale: 1.0
  plain: false
  feedback_bound: 1.0
  iterations: 60
  directions: 8
  top: 4
  episodes: 16
  noise: 0.003
  step_size: 0.002
  stats_episodes: 32
  clip_obs: 3.0
  crash_penalty: 10.0
  chatter_weight: 0.01
  tail_weight: 0.0
  tail_fraction: 0.05
  snapshot_every: 10
  select_seeds: 200
env_id: QuavWind-v0
env_kwargs:
  scenario: default
  randomize_ranges:
    m: 0.4
level: acceleration
residual_scale: 2.0
history: null
asymmetric: false
hyperparams:
  normalize: true
  features_dim: 76
  taus:
  - 0.5
  knots: 11
  knot_dt: 0.1
  knot_scale: 30.0
  knot_inputs: []
  knot_input_scale: 1.0
  plain: false
  feedback_bound: 1.0
  iterations: 60
  directions: 8
  top: 4
  episodes: 16
  noise: 0.003
  step_size: 0.002
  stats_episodes: 32
  clip_obs: 3.0
  crash_penalty: 10.0
  chatter_weight: 0.01
  tail_weight: 0.0
  tail_fraction: 0.05
  snapshot_every: 10
  select_seeds: 200
versions:
  numpy: 2.4.6
  gymnasium: 1.4.0
  python: 3.11.7
command: scripts/agents_experiment.py train --configs ars-acc-ff30-fade-m40-sel --seeds
  3-3
