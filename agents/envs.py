"""Training environments: one ``make_env`` thunk where every wrapper is visible (CleanRL style), and the vec env.

Wrapper stack of one training env, innermost first::

    gym.make("QuavWind-v0", **env_kwargs)   # QuavWindEnv inside TimeLimit (episode_s / ctrl_dt steps)
    ResidualWrapper(prior, scale)           # only with a prior: action = residual, observation augmented
    Monitor(<monitor_dir>/<rank>)           # episode return, length, time and termination reason -> CSV

and around the ``n_envs`` of them::

    DummyVecEnv                             # in-process; never SubprocVecEnv on this 2-core machine
    VecNormalize(norm_obs=True, ...)        # optional: running mean/std of the observation

VecNormalize: the observation is always normalised when ``normalize`` is on (the raw entries range over
orders of magnitude: scaled positions ~0.5, symlog internal states ~3). The **reward is not normalised by
default**: SAC and TD3 learn from a replay buffer whose old rewards would be rescaled by the drifting running
statistics, and the QuavWind reward is already of order 1 per step. PPO may turn ``norm_reward`` on in its YAML.

Seeds: ``make_vec_env(seed=s, n_envs=n)`` gives env ``i`` the reset seed ``s + i`` on its first reset (SB3's
``VecEnv.seed``) and seeds its action space with ``s + i``; later resets continue each env's own generator.
``s .. s + n - 1`` must lie in :data:`agents.evaluate.TRAIN_SEED_RANGE`
(:func:`agents.evaluate.check_train_seed`), so no training episode starts from an evaluation seed.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym

from agents.evaluate import check_train_seed

#: The environment every agent trains on.
ENV_ID = "QuavWind-v0"
#: Per-episode fields the Monitor CSV records besides return (r), length (l) and time (t).
MONITOR_KEYWORDS = ("termination",)


def make_env(env_id: str = ENV_ID, rank: int = 0, seed: int = 0, prior: str | None = None,
             residual_scale: float = 0.2, env_kwargs: Mapping[str, Any] | None = None,
             monitor_dir: str | pathlib.Path | None = None, observe_prior: bool = True,
             prior_config: Mapping[str, Any] | None = None) -> Callable[[], gym.Env]:
    """A thunk building training env number ``rank``, with every wrapper in this one function.

    Args:
        env_id: Gymnasium id (``"QuavWind-v0"``).
        rank: Index of the env in its vec env (action-space seed ``seed + rank``, Monitor file ``<rank>``).
        seed: Base training seed (from :data:`agents.evaluate.TRAIN_SEED_RANGE`).
        prior: Registry id of the controller a residual agent corrects; None trains from scratch.
        residual_scale: Largest change of each normalised action entry the residual can make.
        env_kwargs: ``gym.make`` keywords (``scenario``, ``episode_s``, ...).
        monitor_dir: Folder of the Monitor CSV files (``<rank>.monitor.csv``); None keeps them in memory only.
        observe_prior: Append the prior's action, internal state and clock to the observation.
        prior_config: Constructor options of the prior (e.g. ``{"gains": "book"}``).

    Returns:
        A function of no arguments returning the wrapped env (what ``DummyVecEnv`` takes).
    """
    kwargs = dict(env_kwargs or {})

    def thunk() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        import quav_gym  # noqa: F401  (registers QuavWind-v0; also needed in a fresh process)

        env = gym.make(env_id, **kwargs)
        if prior is not None:
            from agents.residual import ResidualWrapper

            env = ResidualWrapper(env, prior, scale=residual_scale, level="wrench", observe_prior=observe_prior,
                                  prior_config=prior_config)
        filename = None
        if monitor_dir is not None:
            pathlib.Path(monitor_dir).mkdir(parents=True, exist_ok=True)
            filename = str(pathlib.Path(monitor_dir) / str(rank))
        env = Monitor(env, filename=filename, info_keywords=MONITOR_KEYWORDS)
        env.action_space.seed(seed + rank)
        return env

    return thunk


def make_vec_env(env_id: str = ENV_ID, n_envs: int = 1, seed: int = 0, prior: str | None = None,
                 residual_scale: float = 0.2, env_kwargs: Mapping[str, Any] | None = None,
                 monitor_dir: str | pathlib.Path | None = None, normalize: bool | Mapping[str, Any] = False,
                 gamma: float = 0.99, observe_prior: bool = True,
                 prior_config: Mapping[str, Any] | None = None) -> Any:
    """``n_envs`` training envs in a ``DummyVecEnv``, optionally inside ``VecNormalize``, seeded from ``seed``.

    Args:
        env_id: Gymnasium id.
        n_envs: Number of envs (stepped in turn in this process).
        seed: Base training seed; ``seed .. seed + n_envs - 1`` must lie in TRAIN_SEED_RANGE (ValueError).
        prior: Registry id of the residual's prior; None trains from scratch.
        residual_scale: Residual scale (see :class:`agents.residual.ResidualWrapper`).
        env_kwargs: ``gym.make`` keywords.
        monitor_dir: Folder of the Monitor CSV files.
        normalize: False; True (observation only, ``clip_obs=10``); or VecNormalize keywords
            (``norm_obs``, ``norm_reward``, ``clip_obs``, ``clip_reward``, ``epsilon``).
        gamma: Discount of VecNormalize's return statistics (used only with ``norm_reward``).
        observe_prior: See :func:`make_env`.
        prior_config: See :func:`make_env`.

    Returns:
        A ``DummyVecEnv`` or a ``VecNormalize`` around it; the first reset uses the seeds.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    check_train_seed(seed, n_envs)
    venv = DummyVecEnv([make_env(env_id, rank, seed, prior, residual_scale, env_kwargs, monitor_dir, observe_prior,
                                 prior_config) for rank in range(n_envs)])
    venv.seed(seed)
    if normalize:
        opts = normalize_options(normalize)
        return VecNormalize(venv, gamma=gamma, **opts)
    return venv


#: VecNormalize keywords a config may set, with the defaults used here.
NORMALIZE_DEFAULTS: dict[str, Any] = {"norm_obs": True, "norm_reward": False, "clip_obs": 10.0}
_NORMALIZE_KEYS = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon"}


def normalize_options(normalize: bool | Mapping[str, Any]) -> dict[str, Any]:
    """VecNormalize keywords from a config's ``normalize`` entry (True or a mapping); unknown keys raise."""
    if normalize is True:
        return dict(NORMALIZE_DEFAULTS)
    if not isinstance(normalize, Mapping):
        raise TypeError(f"normalize must be a bool or a mapping of VecNormalize options, got {normalize!r}")
    unknown = set(normalize) - _NORMALIZE_KEYS
    if unknown:
        raise ValueError(f"unknown VecNormalize options {sorted(unknown)}; known: {sorted(_NORMALIZE_KEYS)}")
    return {**NORMALIZE_DEFAULTS, **dict(normalize)}
