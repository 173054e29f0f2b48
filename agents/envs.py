"""Training environments: the batched vector env behind SB3's VecEnv API, and a one-env thunk (CleanRL style).

Training stack of :func:`make_vec_env`, innermost first (:mod:`agents.vec`)::

    agents.vec.batched_env(env_id, n_envs, env_kwargs)  # one gymnasium VectorEnv, autoreset SAME_STEP
    GymnasiumVecEnv                                     # SB3 VecEnv API (dones, infos, terminal_observation)
    VecResidual(prior, scale, level)                    # only with a prior: action = residual, obs augmented
    VecHistory(k)                                       # only with history=k: last k observations and actions
    VecPrivileged                                       # only with asymmetric: true wind and plant for the critic
    VecMonitor(<monitor_dir>/monitor.csv)               # episode return, length, time, termination -> CSV
    VecNormalize(norm_obs=True, ...)                    # optional: running mean/std of the observation

The vector env is the registered batched engine (``gym.make_vec(..., vectorization_mode="vector_entry_point",
autoreset_mode="same_step")``) when it supports Gymnasium's SAME_STEP autoreset, else gymnasium's
``SyncVectorEnv`` of ``gym.make`` envs in that mode (``vector="auto"``, with a warning; ``vector="engine"``
raises :class:`agents.vec.AutoresetModeError` instead, ``vector="sync"`` always takes the SyncVectorEnv).

:func:`make_env` is the single-env stack (``gym.make`` -> ``ResidualWrapper`` -> ``Monitor``) for one-env
debugging; :func:`make_vec_env` no longer uses it (no per-env ``DummyVecEnv`` path is left).

VecNormalize: the observation is always normalised when ``normalize`` is on (the raw entries range over
orders of magnitude: scaled positions ~0.5, symlog internal states ~3). The **reward is not normalised by
default**: SAC and TD3 learn from a replay buffer whose old rewards would be rescaled by the drifting running
statistics, and the QuavWind reward is already of order 1 per step. PPO may turn ``norm_reward`` on in its YAML.

Seeds: ``make_vec_env(seed=s, n_envs=n)`` gives sub-env ``i`` the reset seed ``s + i`` on its first reset (SB3's
``VecEnv.seed``, applied by the vector env's ``reset(seed=s)``) and seeds the action space with ``s``; later
resets continue each sub-env's own generator. ``s .. s + n - 1`` must lie in
:data:`agents.seeds.TRAIN_SEED_RANGE` (:func:`agents.seeds.check_train_seed`), so no training episode
starts from an evaluation seed.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym

from agents.residual import ResidualWrapper
from agents.seeds import check_train_seed

#: The environment every agent trains on.
ENV_ID = "QuavWind-v0"
#: Per-episode fields the Monitor CSV records besides return (r), length (l) and time (t).
MONITOR_KEYWORDS = ("termination",)


def make_env(env_id: str = ENV_ID, rank: int = 0, seed: int = 0, prior: str | None = None,
             residual_scale: float | None = None, env_kwargs: Mapping[str, Any] | None = None,
             monitor_dir: str | pathlib.Path | None = None, observe_prior: bool = True,
             prior_config: Mapping[str, Any] | None = None, level: str = "wrench",
             clock_cap_s: float | None = None) -> Callable[[], gym.Env]:
    """A thunk building training env number ``rank``, with every wrapper in this one function.

    Args:
        env_id: Gymnasium id (``"QuavWind-v0"``).
        rank: Index of the env in its vec env (action-space seed ``seed + rank``, Monitor file ``<rank>``).
        seed: Base training seed (from :data:`agents.seeds.TRAIN_SEED_RANGE`).
        prior: Registry id of the controller a residual agent corrects; None trains from scratch.
        residual_scale: Largest residual per entry (None: the level's default, agents.residual.DEFAULT_SCALES).
        env_kwargs: ``gym.make`` keywords (``scenario``, ``episode_s``, ...).
        monitor_dir: Folder of the Monitor CSV files (``<rank>.monitor.csv``); None keeps them in memory only.
        observe_prior: Append the prior's action, internal state and clock to the observation.
        prior_config: Constructor options of the prior (e.g. ``{"gains": "book"}``).
        level: Residual level, ``"wrench"`` or ``"acceleration"`` (docs/controllers.md#residual-levels).
        clock_cap_s: Where the prior's clock in the observation stops [s]; None: it does not.

    Returns:
        A function of no arguments returning the wrapped env (what SB3's ``DummyVecEnv`` takes).
    """
    kwargs = dict(env_kwargs or {})

    def thunk() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        import quav_gym  # noqa: F401  (registers QuavWind-v0; also needed in a fresh process)

        env = gym.make(env_id, **kwargs)
        if prior is not None:
            env = ResidualWrapper(env, prior, scale=residual_scale, level=level, observe_prior=observe_prior,
                                  prior_config=prior_config, clock_cap_s=clock_cap_s)
        filename = None
        if monitor_dir is not None:
            pathlib.Path(monitor_dir).mkdir(parents=True, exist_ok=True)
            filename = str(pathlib.Path(monitor_dir) / str(rank))
        env = Monitor(env, filename=filename, info_keywords=MONITOR_KEYWORDS)
        env.action_space.seed(seed + rank)
        return env

    return thunk


def make_vec_env(env_id: str = ENV_ID, n_envs: int = 1, seed: int = 0, prior: str | None = None,
                 residual_scale: float | None = None, env_kwargs: Mapping[str, Any] | None = None,
                 monitor_dir: str | pathlib.Path | None = None, normalize: bool | Mapping[str, Any] = False,
                 gamma: float = 0.99, observe_prior: bool = True,
                 prior_config: Mapping[str, Any] | None = None, vector: str = "auto", level: str = "wrench",
                 history: int | None = None, asymmetric: bool = False, clock_cap_s: float | None = None) -> Any:
    """``n_envs`` training envs as one batched vector env behind SB3's VecEnv API, seeded from ``seed``.

    Args:
        env_id: Gymnasium id.
        n_envs: Number of sub-envs of the vector env.
        seed: Base training seed; ``seed .. seed + n_envs - 1`` must lie in TRAIN_SEED_RANGE (ValueError).
        prior: Registry id of the residual's prior; None trains from scratch.
        residual_scale: Residual scale (see :class:`agents.vec.VecResidual`); None: the level's default
            (:data:`agents.residual.DEFAULT_SCALES`: 0.2 normalised units for wrench, 2 m/s^2 for acceleration).
        env_kwargs: ``gym.make`` keywords of every sub-env.
        monitor_dir: Folder of the VecMonitor CSV (``<monitor_dir>/monitor.csv``, all sub-envs); None keeps the
            episode statistics in memory only.
        normalize: False; True (observation only, ``clip_obs=10``); or VecNormalize keywords
            (``norm_obs``, ``norm_reward``, ``clip_obs``, ``clip_reward``, ``epsilon``).
        gamma: Discount of VecNormalize's return statistics (used only with ``norm_reward``).
        observe_prior: Append the prior's action, internal state and clock to the observation.
        prior_config: Constructor options of the prior (e.g. ``{"gains": "book"}``).
        vector: Vector backend of :func:`agents.vec.batched_env`: ``"auto"``, ``"engine"`` or ``"sync"``.
        level: Residual level, ``"wrench"`` or ``"acceleration"`` (docs/controllers.md#residual-levels); only
            with a prior.
        history: History length k of :class:`agents.history.VecHistory`; None: no history.
        asymmetric: Append :class:`agents.asymmetric.VecPrivileged`'s entries for an asymmetric critic (the
            stack must be the batched engine: ``vector="sync"`` raises TypeError).
        clock_cap_s: Where the prior's clock in the observation stops [s] (:mod:`agents.residual`); None: never.

    Returns:
        A ``VecMonitor`` (around ``VecPrivileged``, ``VecHistory``, ``VecResidual``, ``GymnasiumVecEnv``, each
        when asked), or a ``VecNormalize`` around it; the first reset uses the seeds.
    """
    # agents.vec subclasses SB3's VecEnv, so importing it imports SB3 and torch: only when envs are built.
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.vec import GymnasiumVecEnv, VecResidual, batched_env

    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    check_train_seed(seed, n_envs)
    if prior is None and level != "wrench":
        raise ValueError(f"level={level!r} needs a prior (a residual on a controller); from scratch the agent "
                         "acts on the wrench")
    kwargs = dict(env_kwargs or {})
    venv: Any = GymnasiumVecEnv(batched_env(env_id, n_envs, kwargs, backend=vector), info_keys=MONITOR_KEYWORDS)
    if prior is not None:
        single = gym.make(env_id, **kwargs)  # the prior reads the nominal parameters, ctrl_dt, scenario from it
        try:
            venv = VecResidual(venv, prior, single, scale=residual_scale, level=level,
                               observe_prior=observe_prior, prior_config=prior_config, clock_cap_s=clock_cap_s)
        finally:
            single.close()
    if history is not None:  # the history stacks what the agent sees, so it wraps the residual's observation
        from agents.history import VecHistory

        venv = VecHistory(venv, history)
    if asymmetric:  # last before the statistics, so the actor's mask hides the trailing entries only
        from agents.asymmetric import VecPrivileged

        venv = VecPrivileged(venv)
    filename = None
    if monitor_dir is not None:
        pathlib.Path(monitor_dir).mkdir(parents=True, exist_ok=True)
        filename = str(pathlib.Path(monitor_dir) / "monitor.csv")
    venv = VecMonitor(venv, filename=filename, info_keywords=MONITOR_KEYWORDS)
    venv.seed(seed)
    venv.action_space.seed(seed)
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
