"""SB3 on the batched vector env: a ``VecEnv`` adapter of a Gymnasium 1.x ``VectorEnv``, and a batched residual.

SB3 stays out of :mod:`quav_gym`; this module is the bridge. Stack built by :func:`agents.envs.make_vec_env`,
innermost first::

    batched_env(env_id, n_envs, env_kwargs)  # gymnasium VectorEnv, autoreset_mode SAME_STEP
    GymnasiumVecEnv                          # SB3 VecEnv API: dones, list of infos, terminal_observation
    VecResidual(prior, scale)                # only with a prior: all sub-envs' prior in one call
    VecMonitor(info_keywords=("termination",))
    VecNormalize                             # optional

What the adapter needs from the vector env (the contract of the batched engine):

* Gymnasium 1.x ``VectorEnv`` with ``metadata["autoreset_mode"] == AutoresetMode.SAME_STEP``: the ``step`` that
  ends an episode already returns the new episode's first observation, the terminal observation is in
  ``info["final_obs"]`` (object array, mask ``info["_final_obs"]``) and the terminal info in
  ``info["final_info"]``; the top-level ``info`` of those sub-envs is the new episode's reset info.
* ``reset(seed=s)`` seeds sub-env i with ``s + i`` (a list of seeds is passed only when SB3's seeds are not
  consecutive).
* ``info["termination"]`` is the termination reason of each sub-env (string, ``""`` while flying).

Infos are kept cheap: one small dict per sub-env per step with the keys of ``info_keys`` (the termination
reason, copied), ``"TimeLimit.truncated"``, and at an episode end ``"terminal_observation"``. Everything else the
engine reports (wind, wrench, reward terms, ...) is not copied; read it from the engine if needed.
"""

from __future__ import annotations

import copy
import functools
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
    VecEnvWrapper,
)

from agents.policies import ControllerPolicy
from agents.residual import (
    ACTION_DIMS,
    _check_level,
    _check_scale,
    apply_acceleration_residual,
    check_clock_cap,
    check_prior_level,
    compose,
    fit_batch,
    prior_features,
)
from baselines.base import Controller
from quav_gym.env import OBS_BOUND

#: Per-step info keys the adapter copies out of the vector env's info (besides SB3's own keys).
INFO_KEYS: tuple[str, ...] = ("termination",)
#: Vector backends of :func:`batched_env`.
BACKENDS = ("auto", "engine", "sync")


class AutoresetModeError(RuntimeError):
    """The vector env does not run (or cannot be asked for) Gymnasium's ``SAME_STEP`` autoreset mode."""


def is_same_step(mode: Any) -> bool:
    """Whether ``mode`` (an ``AutoresetMode`` or its name/value as a string) is ``SAME_STEP``."""
    value = getattr(mode, "value", mode)
    return isinstance(value, str) and value.replace("_", "").lower() == "samestep"


def batched_env(env_id: str, n_envs: int, env_kwargs: Mapping[str, Any] | None = None,
                backend: str = "auto") -> VectorEnv:
    """The Gymnasium vector env of ``n_envs`` copies of ``env_id`` in ``SAME_STEP`` autoreset mode.

    Args:
        env_id: Gymnasium id (``"QuavWind-v0"``).
        n_envs: Number of sub-envs.
        env_kwargs: ``gym.make`` keywords of every sub-env.
        backend: ``"engine"``: the registered batched engine, ``gym.make_vec(env_id, num_envs=n_envs,
            vectorization_mode="vector_entry_point", autoreset_mode="same_step", **env_kwargs)``;
            ``"sync"``: gymnasium's ``SyncVectorEnv`` of ``gym.make(env_id, **env_kwargs)`` envs with
            ``autoreset_mode=SAME_STEP``; ``"auto"``: the engine when it supports that mode, else ``"sync"`` (with
            a warning).

    Returns:
        The vector env (not reset).

    Raises:
        AutoresetModeError: ``backend="engine"`` and the installed engine does not accept
            ``autoreset_mode="same_step"`` or does not report it in ``metadata["autoreset_mode"]``.
        ValueError: Unknown backend or ``n_envs < 1``.
    """
    import quav_gym  # noqa: F401  (registers QuavWind-v0)

    if backend not in BACKENDS:
        raise ValueError(f"unknown vector backend {backend!r}; known: {BACKENDS}")
    if not (isinstance(n_envs, int) and n_envs >= 1):
        raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
    kwargs = dict(env_kwargs or {})
    if backend in ("auto", "engine"):
        try:
            return _engine(env_id, n_envs, kwargs)
        except AutoresetModeError as exc:
            if backend == "engine":
                raise
            warnings.warn(f"{exc}; falling back to gymnasium's SyncVectorEnv (SAME_STEP) of {n_envs} "
                          f"gym.make({env_id!r}) envs", RuntimeWarning, stacklevel=2)
    return SyncVectorEnv([functools.partial(gym.make, env_id, **kwargs) for _ in range(n_envs)],
                         autoreset_mode=AutoresetMode.SAME_STEP)


def _engine(env_id: str, n_envs: int, kwargs: dict[str, Any]) -> VectorEnv:
    try:
        venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                            autoreset_mode="same_step", **kwargs)
    except TypeError as exc:
        if "autoreset_mode" not in str(exc):
            raise
        raise AutoresetModeError(f"the installed vector env of {env_id!r} does not accept "
                                 f"autoreset_mode='same_step' ({exc})") from exc
    mode = venv.metadata.get("autoreset_mode")
    if not is_same_step(mode):
        venv.close()
        raise AutoresetModeError(f"the vector env of {env_id!r} runs autoreset mode {mode!r}, not SAME_STEP")
    return venv


def _value(x: Any) -> Any:
    """A copy of one sub-env's info entry that shares no memory with the vector env's arrays."""
    if isinstance(x, np.ndarray):
        return x.copy()
    if isinstance(x, np.generic):
        return x.item()
    return x


def _entry(info: Any, key: str, i: int) -> tuple[bool, Any]:
    """(present, value) of ``info[key]`` for sub-env ``i`` of a Gymnasium vector info dict.

    ``info`` is Gymnasium 1.x's dict of batched values with ``_key`` masks; a sequence of per-sub-env dicts (a
    layout some vector envs use for ``final_info``) is accepted too.
    """
    if not isinstance(info, Mapping):
        sub = info[i]
        return (False, None) if not isinstance(sub, Mapping) or key not in sub else (True, _value(sub[key]))
    if key not in info:
        return False, None
    mask = info.get(f"_{key}")
    if mask is not None and not bool(mask[i]):
        return False, None
    return True, _value(info[key][i])


class GymnasiumVecEnv(VecEnv):
    """SB3 ``VecEnv`` around one batched Gymnasium 1.x ``VectorEnv`` in ``SAME_STEP`` autoreset mode.

    It does what SB3's ``DummyVecEnv`` does for a list of envs, with the autoreset left to the vector env:
    ``dones = terminated | truncated``, rewards as float32, ``infos[i]["terminal_observation"]`` (from
    ``info["final_obs"]``) and ``infos[i]["TimeLimit.truncated"]`` (truncated and not terminated), the reset
    info of an autoreset sub-env in ``reset_infos[i]``. Seeds given to :meth:`seed` (``s + i`` for sub-env i) and
    options given to :meth:`set_options` are applied at the next :meth:`reset` only, as in SB3.

    The vector env is one object, not ``num_envs`` envs: :meth:`get_attr` returns its attribute once per
    requested index, :meth:`set_attr` and :meth:`env_method` act on it once and need every index.

    Example:
        >>> import numpy as np
        >>> venv = GymnasiumVecEnv(batched_env("QuavWind-v0", 2, {"episode_s": 0.02}, backend="sync"))
        >>> _ = venv.seed(5)
        >>> venv.reset().shape
        (2, 50)
        >>> obs, rew, done, infos = venv.step(np.zeros((2, 4), np.float32))
        >>> obs, rew, done, infos = venv.step(np.zeros((2, 4), np.float32))  # 2-step episodes
        >>> done.tolist(), infos[0]["terminal_observation"].shape, infos[0]["TimeLimit.truncated"]
        ([True, True], (50,), True)

    Args:
        venv: The vector env (e.g. :func:`batched_env`); it must report ``metadata["autoreset_mode"]`` SAME_STEP.
        info_keys: Keys of the vector env's info copied into each sub-env's info dict (at an episode end
            from ``final_info``, i.e. the terminal step's values). VecMonitor's ``info_keywords`` must be
            among them.

    Raises:
        AutoresetModeError: The vector env is not in SAME_STEP mode.
        TypeError: Its single observation or action space is not a ``Box``.
    """

    def __init__(self, venv: VectorEnv, info_keys: Sequence[str] = INFO_KEYS) -> None:
        mode = venv.metadata.get("autoreset_mode")
        if not is_same_step(mode):
            raise AutoresetModeError(f"GymnasiumVecEnv needs a vector env with autoreset_mode SAME_STEP, got "
                                     f"{mode!r} ({type(venv).__name__}); build it with batched_env(...)")
        obs_space, act_space = venv.single_observation_space, venv.single_action_space
        if not (isinstance(obs_space, spaces.Box) and isinstance(act_space, spaces.Box)):
            raise TypeError(f"GymnasiumVecEnv supports Box observation and action spaces, got {obs_space} "
                            f"and {act_space}")
        self.venv = venv
        self.info_keys = tuple(info_keys)
        super().__init__(int(venv.num_envs), obs_space, act_space)
        self._obs_dtype = obs_space.dtype
        self._act_shape = (self.num_envs, *act_space.shape)
        self._actions: npt.NDArray[Any] | None = None
        self.metadata = {**dict(venv.metadata), **self.metadata}

    # ----------------------------------------------------------------------------------------- stepping
    def reset(self) -> VecEnvObs:
        """Reset every sub-env, with the seeds (and options) set since the last reset, then forget them.

        Raises:
            ValueError: Different options for different sub-envs (a vector env takes one options dict).
        """
        seeds = list(self._seeds)
        seed: Any
        first = seeds[0]
        if all(s is None for s in seeds):
            seed = None
        elif first is not None and seeds == list(range(first, first + self.num_envs)):
            seed = int(first)
        else:
            seed = seeds
        options = [o for o in self._options if o]
        if options and (len(options) != self.num_envs or any(o != options[0] for o in options)):
            raise ValueError("the vector env takes one options dict for all sub-envs; set_options(dict) it")
        obs, info = self.venv.reset(seed=seed, options=dict(options[0]) if options else None)
        self.reset_infos = [self._slim(info, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return np.array(obs, dtype=self._obs_dtype)

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions (num_envs, *action_shape) of the next :meth:`step_wait`."""
        acts = np.asarray(actions)
        if acts.shape != self._act_shape:
            acts = acts.reshape(self._act_shape)
        self._actions = acts

    def step_wait(self) -> VecEnvStepReturn:
        """Step the vector env once: (obs, float32 rewards, bool dones, one small info dict per sub-env).

        Raises:
            RuntimeError: No pending :meth:`step_async`, or a sub-env ended without ``final_obs``.
        """
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        dones = terminated | truncated
        time_limit = truncated & ~terminated
        infos = [self._slim(info, i) for i in range(self.num_envs)]
        ended = np.flatnonzero(dones)
        if ended.size:
            final_obs = info.get("final_obs")
            final_mask = info.get("_final_obs")
            final_info = info.get("final_info", {})
            for i in ended.tolist():
                if final_obs is None or (final_mask is not None and not final_mask[i]):
                    raise RuntimeError(f"sub-env {i} ended without info['final_obs']: the vector env must run "
                                       "autoreset_mode SAME_STEP")
                self.reset_infos[i] = infos[i]  # the top-level info of an autoreset sub-env is its reset info
                terminal = dict(infos[i])
                for key in self.info_keys:  # the terminal step's values (e.g. its termination reason)
                    present, value = _entry(final_info, key, i)
                    if present:
                        terminal[key] = value
                terminal["terminal_observation"] = np.array(final_obs[i], dtype=self._obs_dtype)
                infos[i] = terminal
        for i, info_i in enumerate(infos):
            info_i["TimeLimit.truncated"] = bool(time_limit[i])
        return (np.array(obs, dtype=self._obs_dtype), np.asarray(rewards, dtype=np.float32),
                dones, infos)

    def _slim(self, info: Mapping[str, Any], i: int) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key in self.info_keys:
            present, value = _entry(info, key, i)
            if present:
                out[key] = value
        return out

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    # ------------------------------------------------------------------------------ attributes, render
    @property
    def spec(self) -> Any:
        """The vector env's ``EnvSpec``, else its first sub-env's (VecMonitor writes its id in the CSV header)."""
        spec = getattr(self.venv, "spec", None)
        subs = getattr(self.venv, "envs", None)
        if spec is None and isinstance(subs, (list, tuple)) and subs:
            spec = getattr(subs[0], "spec", None)
        return spec

    def _target(self, attr_name: str) -> Any:
        for obj in (self.venv, self.venv.unwrapped):
            if hasattr(obj, attr_name):
                return obj
        raise AttributeError(f"{type(self.venv).__name__} has no attribute {attr_name!r}")

    def _all_indices(self, indices: VecEnvIndices, what: str) -> list[int]:
        idx = list(self._get_indices(indices))
        if sorted(idx) != list(range(self.num_envs)):
            raise ValueError(f"{what} acts on the whole batched env; pass indices=None (got {indices!r})")
        return idx

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The vector env's attribute ``attr_name``, once per requested index (AttributeError if absent)."""
        value = getattr(self._target(attr_name), attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the vector env's attribute (it is shared by all sub-envs: ``indices`` must cover all)."""
        self._all_indices(indices, "set_attr")
        try:
            target = self._target(attr_name)
        except AttributeError:
            target = self.venv
        setattr(target, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call the vector env's method once; its result is returned once per index (``indices`` must cover all)."""
        idx = self._all_indices(indices, "env_method")
        result = getattr(self._target(method_name), method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Whether the vector env is wrapped with ``wrapper_class`` (per requested index).

        True when the vector env or one of its vector wrappers is an instance of ``wrapper_class``; for a
        list-of-envs vector env (``SyncVectorEnv``) sub-env i's own wrappers are checked as well.
        """
        from stable_baselines3.common.env_util import is_wrapped

        idx = list(self._get_indices(indices))
        env: Any = self.venv
        while True:
            if isinstance(env, wrapper_class):
                return [True for _ in idx]
            inner = getattr(env, "env", None)
            if not isinstance(inner, VectorEnv) or inner is env:
                break
            env = inner
        subs = getattr(env, "envs", None)
        if isinstance(subs, (list, tuple)) and len(subs) == self.num_envs and all(isinstance(e, gym.Env)
                                                                                  for e in subs):
            return [is_wrapped(subs[i], wrapper_class) for i in idx]
        return [False for _ in idx]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """The vector env's frames: one per sub-env, or the single frame a batched engine renders."""
        if self.render_mode != "rgb_array":
            warnings.warn(f"render mode is {self.render_mode!r}; get_images needs 'rgb_array'", stacklevel=2)
            return [None for _ in range(self.num_envs)]
        frames = self.venv.render()
        if frames is None:
            return [None for _ in range(self.num_envs)]
        if isinstance(frames, (tuple, list)):
            return [np.asarray(f) for f in frames]
        return [np.asarray(frames)]


class VecResidual(VecEnvWrapper):
    """Residual RL on a book controller for every sub-env at once: the env applies ``clip(prior + scale a, -1, 1)``.

    The batched counterpart of :class:`agents.residual.ResidualWrapper`, and bit for bit the same observations
    and applied actions: one ``ControllerPolicy.predict`` call per step runs the prior of all sub-envs (its
    ``episode_start`` restarts the controllers of the sub-envs whose episode just began),
    :func:`agents.residual.compose` builds the applied action and :func:`agents.residual.prior_features` the
    augmented observation (prior action, symlog internal state, clock). A zero residual flies the prior.

    As the single-env wrapper, the prior also acts on a terminal observation, so that
    ``infos[i]["terminal_observation"]`` (what off-policy algorithms bootstrap from on truncation) is the
    augmented observation the single env would give. That extra call runs on a copy of the prior (made only
    on steps where an episode ends), so the prior of every running sub-env still acts once per step. A prior
    failing on the terminal observation of a *terminated* (crashed) episode is not fatal: that terminal
    observation then carries a zero prior action and internal state.

    At ``level="acceleration"`` the residual (num_envs, 3) times ``scale`` [m/s^2] is added to the prior's virtual
    acceleration before its extraction (:mod:`agents.residual`): the observation's prior action and internal state
    come from a copy of the prior run with a zero residual, and the prior itself runs with the residual in
    :meth:`step_async`, on the same observations.

    Args:
        venv: A VecEnv of ``QuavWind-v0`` sub-envs in ``action_mode="wrench"`` (e.g. :class:`GymnasiumVecEnv`).
        prior: Registry id (e.g. ``"st-smc"``) or a Controller instance (copied per sub-env).
        env: One env built with the same keywords as the sub-envs (any wrapper of a QuavWindEnv): the prior reads
            only its nominal parameters, ``ctrl_dt``, preset, scenario and action mode.
        scale: Largest change per residual entry: normalised action units (wrench), m/s^2 (acceleration); None:
            the level's default (:data:`agents.residual.DEFAULT_SCALES`).
        level: ``"wrench"`` or ``"acceleration"`` (the prior must support it: ValueError otherwise).
        observe_prior: Append the prior's action, internal state and clock to the observation.
        prior_config: Constructor options of a registry prior.
        clock_cap_s: Where the prior's clock in the observation stops [s] (:mod:`agents.residual`); None: never.

    Attributes:
        prior: The :class:`~agents.policies.ControllerPolicy` running the prior of every sub-env.
        prior_actions: (num_envs, 4) the prior's actions for the next step (those in the last observation).
        applied_actions: (num_envs, 4) the actions the last step applied (float32, as the env received them).
    """

    def __init__(self, venv: VecEnv, prior: str | Controller, env: Any, scale: float | None = None,
                 level: str = "wrench", observe_prior: bool = True,
                 prior_config: Mapping[str, Any] | None = None, clock_cap_s: float | None = None) -> None:
        _check_level(level, env)
        self.clock_cap_s = check_clock_cap(clock_cap_s, bool(observe_prior))
        base = venv.observation_space
        if not (isinstance(base, spaces.Box) and len(base.shape) == 1):
            raise TypeError(f"VecResidual needs a flat Box observation space, got {base}")
        self.scale = _check_scale(scale, level)
        self.level = level
        self.observe_prior = bool(observe_prior)
        self.prior = ControllerPolicy(prior, env, **dict(prior_config or {}))
        check_prior_level(self.prior.batch_controller, level)
        self.prior_name = self.prior.name
        self.ctrl_dt = float(self.prior.ctrl_dt)
        n = int(venv.num_envs)
        first = np.asarray(self.prior.controller.internal_state(), dtype=np.float64).reshape(-1)
        self.n_internal = int(first.size)
        extra = (4 + self.n_internal + 1) if self.observe_prior else 0
        obs_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (int(base.shape[0]) + extra,), np.float32)
        super().__init__(venv, observation_space=obs_space,
                         action_space=spaces.Box(-1.0, 1.0, (ACTION_DIMS[level],), np.float32))
        self._steps = np.zeros(n, dtype=np.int64)  # prior calls since each sub-env's episode started
        self.prior_actions = np.zeros((n, 4), np.float32)
        self.applied_actions = np.zeros((n, 4), np.float32)
        # Acceleration level: the observations the prior acts on in the next step_async, and which rows restart.
        self._obs: np.ndarray | None = None
        self._start = np.ones(n, dtype=bool)

    def _internal(self, policy: ControllerPolicy) -> npt.NDArray[np.float64]:
        """(num_envs, n_internal) internal states of the sub-envs' priors."""
        internal = np.asarray(policy.internal_state(), dtype=np.float64).reshape(self.num_envs, -1)
        if internal.shape[1] != self.n_internal:
            raise RuntimeError(f"{self.prior_name}: internal_state() changed size from {self.n_internal} to "
                               f"{internal.shape[1]}")
        return internal

    def _features(self, obs: np.ndarray, prior_action: np.ndarray, internal: np.ndarray | None,
                  steps: np.ndarray) -> npt.NDArray[np.float32]:
        if not self.observe_prior:
            return np.asarray(obs, dtype=np.float32)
        assert internal is not None
        return prior_features(obs, prior_action, internal, steps * self.ctrl_dt, self.clock_cap_s)

    def _act(self, policy: ControllerPolicy, obs: np.ndarray, start: np.ndarray
             ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float64] | None]:
        actions, _ = policy.predict(obs, episode_start=start, deterministic=True)
        actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, 4)
        return actions, (self._internal(policy) if self.observe_prior else None)

    def reset(self) -> VecEnvObs:
        """Reset every sub-env and its prior; the priors act on the first observations."""
        obs = np.asarray(self.venv.reset())
        self.reset_infos = self.venv.reset_infos
        self.prior_actions, internal = self._prior_step(obs, np.ones(self.num_envs, dtype=bool))
        self._steps[:] = 1
        return self._features(obs, self.prior_actions, internal, self._steps)

    def _prior_step(self, obs: np.ndarray, start: np.ndarray
                    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float64] | None]:
        """The prior's actions and internal states on ``obs`` (on a copy of the prior at the acceleration level)."""
        if self.level != "acceleration":
            return self._act(self.prior, obs, start)
        fit_batch(self.prior, obs)
        self._obs, self._start = obs.copy(), start.copy()
        return self._act(copy.deepcopy(self.prior), obs, start)

    def step_async(self, actions: np.ndarray) -> None:
        """Apply the prior corrected by ``scale * clip(actions, -1, 1)`` in every sub-env (wrench or acceleration)."""
        dim = ACTION_DIMS[self.level]
        residual = np.asarray(actions, dtype=np.float64)
        if residual.size != self.num_envs * dim:
            raise ValueError(f"residual actions must have shape ({self.num_envs}, {dim}), got {residual.shape}")
        residual = residual.reshape(self.num_envs, dim)
        if not np.all(np.isfinite(residual)):
            raise ValueError("residual actions must be finite")
        if self.level == "acceleration":
            if self._obs is None:
                raise RuntimeError("step_async() before reset()")
            apply_acceleration_residual(self.prior.batch_controller, self.scale * np.clip(residual, -1.0, 1.0))
            self.applied_actions, _ = self._act(self.prior, self._obs, self._start)
        else:
            self.applied_actions = compose(self.prior_actions, residual, self.scale)
        self.venv.step_async(self.applied_actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step, then run the prior on the new observations (and on the terminal ones of ended episodes)."""
        obs, rewards, dones, infos = self.venv.step_wait()
        obs = np.asarray(obs)
        self.reset_infos = self.venv.reset_infos
        dones = np.asarray(dones, dtype=bool)
        ended = np.flatnonzero(dones)
        if ended.size:
            self._terminal_features(obs, ended, infos)
        self.prior_actions, internal = self._prior_step(obs, dones)
        self._steps = np.where(dones, 1, self._steps + 1)
        return self._features(obs, self.prior_actions, internal, self._steps), rewards, dones, infos

    def _terminal_features(self, obs: np.ndarray, ended: np.ndarray, infos: list[dict[str, Any]]) -> None:
        """Replace each ended sub-env's ``terminal_observation`` by its augmented observation."""
        final = obs.copy()
        for i in ended:
            final[i] = infos[i]["terminal_observation"]
        if not self.observe_prior:
            return
        shadow = copy.deepcopy(self.prior)
        try:
            actions, internal = self._act(shadow, final, np.zeros(self.num_envs, dtype=bool))
        except Exception:
            if any(infos[i].get("TimeLimit.truncated", False) for i in ended):
                raise
            # Every ended episode crashed: its terminal observation is never bootstrapped from.
            actions = np.zeros((self.num_envs, 4), np.float32)
            internal = np.zeros((self.num_envs, self.n_internal))
        feats = self._features(final, actions, internal, self._steps + 1)
        for i in ended:
            infos[i]["terminal_observation"] = feats[i]

