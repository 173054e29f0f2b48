r"""Agents: controllers as policies, residual composition, SB3 training, paired evaluation and reports.

This is the only package that imports torch or Stable-Baselines3 (and only in the modules that train).

Modules, in layers from the bottom; each imports only modules listed before it (tests/test_architecture.py)::

    seeds        evaluation / training seed ranges and their checks (stdlib)
    stats        IQM, bootstrap CIs, paired differences (numpy)
    runio        run files: CSV, episode logs (.npz), JSON/YAML-safe values, formatting, versions, progress
    policies     ControllerPolicy (batched), saved SB3 models, PolicySpec and build_policy
    residual     residual composition, wrapper and policy
    vec          SB3 VecEnv adapter over the batched engine (imports SB3)
    history, asymmetric, ars_policy, checkpoint   observation/action history, asymmetric actor-critic, the
                 linear clock-modulated ARS policy (sb3-contrib), checkpoints (SB3)
    envs, algos, callbacks   training env stack, YAML hyperparameters and algorithm factory, rl-zoo3 callback
    rollout      episode logs of one or many episodes
    evaluate     what to fly (policy strings, run folders), episode batches, backends (serial, processes, Ray)
    tune         Optuna studies of controller gains (RDB storage)
    train        TrainArgs, training runs, multi-seed fan-out (serial or Ray)
    search, ars  Optuna search of agents' hyperparameters; random search (ARS) of a linear residual on the engine
    report, sweep, bench     tables, figures, robustness sweep, throughput
    cli          every command-line option (``train.py``, ``quav``, ``python -m agents``); nothing imports it

Importing it registers ``QuavWindResidual-v0`` (:func:`agents.residual.make_residual_env`: a residual on a book
controller, keywords ``prior``, ``level``, ``scale``, ``observe_prior``, ``prior_config`` and every keyword of
``QuavWind-v0``, which it also registers by importing :mod:`quav_gym`). With rl-zoo3::

    python -m rl_zoo3.train --algo ppo --env QuavWindResidual-v0 --gym-packages quav_gym agents \
        --conf-file agents/hyperparams/ppo.yaml
"""

from gymnasium.envs.registration import register, registry

import quav_gym  # noqa: F401  (registers QuavWind-v0; quav_gym itself never imports agents)

#: Id of the registered residual env.
RESIDUAL_ENV_ID = "QuavWindResidual-v0"

if RESIDUAL_ENV_ID not in registry:
    register(id=RESIDUAL_ENV_ID, entry_point="agents.residual:make_residual_env")

__all__ = ["RESIDUAL_ENV_ID"]
