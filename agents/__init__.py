r"""Agents: controllers as policies, residual composition, SB3 training, paired evaluation and reports.

This is the only package that imports torch or Stable-Baselines3 (and only in the modules that train).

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
