"""Residual policies on a book controller, at the ``wrench`` or the ``acceleration`` level.

* ``level="wrench"``: the env receives ``clip(prior(obs) + scale * a, -1, 1)`` in its normalised wrench action
  space; ``a`` has 4 entries, ``scale`` is in normalised action units (default 0.2).
* ``level="acceleration"``: ``scale * a`` (3 entries, ``scale`` in m/s^2, default :data:`DEFAULT_SCALES`) is
  added to the prior's virtual acceleration (V_x, V_y, V_z) before its extraction of (u1, phi_d, theta_d)
  (:meth:`baselines.base.ControllerBase.set_acceleration_residual`, applied in :func:`baselines.common.extract`), so
  the correction passes through the prior's limits, command filter and attitude loop. Only controllers with
  ``supports_acceleration_residual`` take it (all but ``gtvsmc`` and ``ragtvsmc``); the others raise ValueError.

Two objects share one computation (:class:`_Prior`), so training and evaluation see the same observations:

* :class:`ResidualWrapper`, a ``gym.Wrapper`` the agent trains in: its action is the residual ``a``, the env
  receives ``clip(prior + scale * clip(a, -1, 1), -1, 1)``.
* :class:`ResidualPolicy`, an object with SB3's ``predict`` that flies the *unwrapped* ``QuavWind-v0``
  (what :func:`agents.evaluate.evaluate` and :func:`agents.rollout.rollout` drive): it runs the prior itself,
  builds the same augmented observation, asks the saved model for the residual and returns the applied action.

The prior is a registry controller run with :class:`~agents.policies.ControllerPolicy` semantics: the
**nominal** parameters of the env's scenario and preset, the scenario's gain set for that id (``"realistic"``
gains on the realistic preset), and its own clock, reset with the controller at every env reset. A zero
residual therefore reproduces the ``ControllerPolicy`` rollout bit for bit.

Observation (``observe_prior=True``), float32, fixed size ``OBS_DIM + 4 + n_int + 1``:

==================  ===============================================  =============================
slice               quantity                                         scaling
==================  ===============================================  =============================
0:50                the env's observation (:mod:`quav_gym.interface`)  as the env
50:54               the prior's normalised action for this step      none (already in [-1, 1])
54:54+n_int         the prior's ``internal_state()`` after that call  symlog: sign(x) log(1 + |x|)
last                the prior's clock t [s] since reset               min(t, cap) / 10 s
==================  ===============================================  =============================

The clock stops at ``clock_cap_s`` (default None: it never stops). A run trained on episodes shorter than the
task's (``episode_s``) caps it at its training length, so that later in a full episode it keeps seeing the last
clock value it was trained on instead of one far outside what its observation statistics have seen.

``n_int`` is fixed per controller (e.g. 22 for ``st-smc``). The internal state has no common unit or scale
(integrals of errors, super-twisting states, adaptive gains that grow to 10-100), so it is squashed with the
symmetric log: invertible (unlike tanh, which saturates in float32 beyond |x| ~ 9, so large adaptive gains
would become indistinguishable), of order 1 for the typical values and only logarithmic in the tails. With
the prior's action, memory and clock in the observation, the pair (plant, prior) is Markov in what the agent
sees, up to what the env itself leaves out (the true wind and plant parameters).

At the acceleration level the observation is the same: its prior action and internal state are those of the
prior's call with a zero residual on that observation, computed on a copy of the prior; when the agent's
residual arrives, the prior itself runs on the same observation with the residual, so its integrators and filters
evolve with the correction it actually applied. A zero residual reproduces the prior bit for bit at both levels.
"""

from __future__ import annotations

import copy
import difflib
import math
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from agents.policies import ControllerPolicy, load_sb3
from baselines.base import Controller
from quav_gym import interface
from quav_gym.env import OBS_BOUND

#: Residual levels.
LEVELS = ("wrench", "acceleration")
#: Default residual scale per level: normalised action units for ``wrench``; m/s^2 for ``acceleration`` (about 0.2 g,
#: the order of the virtual accelerations the position loops command against the default task's wind; the prior's
#: extraction limits still bound the sum).
DEFAULT_SCALES = {"wrench": 0.2, "acceleration": 2.0}
#: Residual action dimension per level.
ACTION_DIMS = {"wrench": 4, "acceleration": 3}
#: Scale of the prior's clock in the observation [s].
CLOCK_SCALE = 10.0


def check_clock_cap(clock_cap_s: Any, observe_prior: bool = True) -> float | None:
    """``clock_cap_s`` as a float [s], or None; ValueError naming it unless None or a positive finite number.

    A cap needs the prior's clock in the observation (``observe_prior``): ValueError otherwise.
    """
    if clock_cap_s is None:
        return None
    if isinstance(clock_cap_s, bool) or not isinstance(clock_cap_s, (int, float, np.integer, np.floating)) or \
            not (math.isfinite(float(clock_cap_s)) and float(clock_cap_s) > 0):
        raise ValueError(f"clock_cap_s must be a positive number of seconds (or None: no cap), got {clock_cap_s!r}")
    if not observe_prior:
        raise ValueError("clock_cap_s caps the prior's clock in the observation: it needs observe_prior=True")
    return float(clock_cap_s)


def symlog(x: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Symmetric log ``sign(x) * log(1 + |x|)``: monotone, invertible, ~x near 0 (scaling of internal states)."""
    a = np.asarray(x, dtype=np.float64)
    return np.sign(a) * np.log1p(np.abs(a))


class _Prior:
    """The prior controller, its clock, and the augmented observation built from it (one env, index 0)."""

    def __init__(self, prior: str | Controller, env: Any, observe_prior: bool,
                 prior_config: Mapping[str, Any] | None, clock_cap_s: float | None = None) -> None:
        self.clock_cap_s = check_clock_cap(clock_cap_s, bool(observe_prior))
        self.policy = ControllerPolicy(prior, env, **dict(prior_config or {}))
        self.name = self.policy.name
        self.observe_prior = bool(observe_prior)
        self.n_internal = int(np.asarray(self.policy.controller.internal_state()).size)
        self.extra_dim = (4 + self.n_internal + 1) if self.observe_prior else 0
        self.steps = 0  # control steps since reset: the prior's clock is steps * ctrl_dt

    def reset(self) -> None:
        self.policy.reset(0)
        self.steps = 0

    def act(self, obs: npt.ArrayLike, acc_residual: npt.ArrayLike | None = None) -> npt.NDArray[np.float32]:
        """The prior's normalised action for ``obs``; advances its clock by one control period.

        Args:
            obs: The env's observation.
            acc_residual: (3,) offset [m/s^2] added to the prior's virtual acceleration in this call, or None.
        """
        if acc_residual is not None:
            apply_acceleration_residual(self.policy.batch_controller, np.reshape(acc_residual, (1, 3)))
        a = self.policy.act(obs, 0)
        self.steps += 1
        return a

    def preview(self, obs: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """(zero-residual action, augmented observation) for ``obs``, computed on a copy: the prior does not advance."""
        shadow = copy.copy(self)
        shadow.policy = self.policy.shadow()
        a = shadow.act(obs)
        return a, shadow.features(obs, a)

    def features(self, obs: npt.ArrayLike, prior_action: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """The augmented observation after :meth:`act` was called on ``obs`` (``obs`` alone without observe_prior)."""
        base = np.asarray(obs, dtype=np.float32).reshape(-1)
        if not self.observe_prior:
            return base
        internal = np.asarray(self.policy.controller.internal_state(), dtype=np.float64).reshape(-1)
        if internal.size != self.n_internal:
            raise RuntimeError(f"{self.name}: internal_state() changed size from {self.n_internal} to {internal.size}")
        return prior_features(base, prior_action, internal, self.steps * self.policy.ctrl_dt, self.clock_cap_s)


def prior_features(obs: npt.ArrayLike, prior_action: npt.ArrayLike, internal: npt.ArrayLike,
                   clock_s: npt.ArrayLike, clock_cap_s: float | None = None) -> npt.NDArray[np.float32]:
    """The augmented observation (module docstring) of one env or of a batch (leading axis = env).

    Shared by :class:`ResidualWrapper` (one env) and :class:`agents.vec.VecResidual` (all sub-envs at once),
    so both build the same float32 observation bit for bit.

    Args:
        obs: The env's observation(s), (obs_dim,) or (n, obs_dim).
        prior_action: The prior's normalised action(s) for this step, (4,) or (n, 4).
        internal: The prior's ``internal_state()`` after that call, (n_int,) or (n, n_int).
        clock_s: The prior's clock(s) [s]: control steps since reset times ``ctrl_dt``, scalar or (n,).
        clock_cap_s: Where the clock stops [s]; None: it does not.

    Returns:
        ``[obs, prior_action, symlog(internal), min(clock_s, clock_cap_s) / CLOCK_SCALE]`` along the last axis,
        float32.
    """
    base = np.asarray(obs, dtype=np.float32)
    clock = np.asarray(clock_s, dtype=np.float64)[..., None]
    if clock_cap_s is not None:
        clock = np.minimum(clock, clock_cap_s)
    clock = clock / CLOCK_SCALE
    extra = np.concatenate([np.asarray(prior_action, dtype=np.float64), symlog(internal), clock], axis=-1)
    # After a non-finite termination the env observes zeros and the prior may return garbage: keep the
    # observation finite (the applied action is not touched, so a zero residual still equals the prior).
    extra = np.nan_to_num(extra, nan=0.0, posinf=OBS_BOUND, neginf=-OBS_BOUND)
    return np.concatenate([base, extra.astype(np.float32)], axis=-1)


def _check_level(level: str, env: Any) -> None:
    if not isinstance(level, str) or level not in LEVELS:
        close = difflib.get_close_matches(str(level), LEVELS, n=1, cutoff=0.5)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown residual level {level!r}.{hint} Known: {', '.join(LEVELS)}")
    if env is None:
        return
    base = env.unwrapped
    if getattr(base, "action_mode", "wrench") != "wrench":
        raise ValueError(f"level={level!r} needs the env's action_mode='wrench', got {base.action_mode!r}")


def check_prior_level(controller: Any, level: str) -> None:
    """Raise ValueError when ``controller`` cannot take a residual at ``level`` (naming both).

    Only the ``acceleration`` level needs the controller's support (its ``supports_acceleration_residual``).
    """
    if level == "acceleration" and not getattr(controller, "supports_acceleration_residual", False):
        note = getattr(controller, "acceleration_residual_note", "it has no acceleration residual hook")
        name = getattr(controller, "name", type(controller).__name__)
        raise ValueError(f"residual level 'acceleration' is not supported by controller {name!r}: {note}; "
                         "use level='wrench'")


def apply_acceleration_residual(controller: Any, delta: npt.ArrayLike) -> None:
    """Hand ``delta`` (n, 3) [m/s^2] to ``controller`` for its next call (``set_acceleration_residual``).

    The :class:`~baselines.base.Controller` protocol does not require the hook (a user's controller need not have
    it), so the support is checked here, with the error of :func:`check_prior_level`.
    """
    check_prior_level(controller, "acceleration")
    controller.set_acceleration_residual(delta)


def _check_scale(scale: float | None, level: str = "wrench") -> float:
    if scale is None:
        return DEFAULT_SCALES[level]
    s = float(scale)
    if not (math.isfinite(s) and s > 0):
        raise ValueError(f"residual scale must be a positive finite number, got {scale!r}")
    return s


def fit_batch(policy: ControllerPolicy, obs: npt.NDArray[np.float32]) -> None:
    """Give ``policy``'s controller the batch size of ``obs`` (n, obs_dim), all rows fresh, before a residual is set.

    :class:`~agents.policies.ControllerPolicy` rebuilds its controller when the batch size changes, which would
    drop an acceleration residual set on the old instance; a rebuilt controller has fresh rows and zero clocks,
    which is what the call and :meth:`ControllerPolicy.reset` below leave (nothing else changes).
    """
    n = int(obs.shape[0])
    if policy.n != n:
        policy.predict(obs, episode_start=np.ones(n, dtype=bool))
        policy.reset()


def compose(prior_action: npt.ArrayLike, residual: npt.ArrayLike, scale: float) -> npt.NDArray[np.float32]:
    """The applied action ``clip(prior + scale * clip(residual, -1, 1), -1, 1)``, computed in float64.

    Returned as float32 (the action space's dtype), by the wrapper in training and by :class:`ResidualPolicy` in
    evaluation alike, so both fly the same trajectory.

    The residual is clipped to its box first (PPO's Gaussian samples can leave it), so ``|applied - prior| <=
    scale`` always holds. With ``residual = 0`` the result equals ``prior`` exactly (prior is already in the box).
    """
    r = np.clip(np.asarray(residual, dtype=np.float64), -1.0, 1.0)
    return np.clip(np.asarray(prior_action, dtype=np.float64) + scale * r, -1.0, 1.0).astype(np.float32)


class ResidualWrapper(gym.Wrapper):
    """Learn a correction on top of a book controller, at the wrench or the virtual-acceleration level.

    ``level="wrench"``: the env applies ``clip(prior(obs) + scale * a, -1, 1)``, ``a`` in [-1, 1]^4.
    ``level="acceleration"``: the env applies the prior's action computed with ``scale * a`` [m/s^2] added to its
    virtual acceleration, ``a`` in [-1, 1]^3 (module docstring).

    Example:
        >>> import gymnasium as gym, numpy as np, quav_gym
        >>> env = ResidualWrapper(gym.make("QuavWind-v0", episode_s=1.0), "st-smc", scale=0.2)
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, info["prior_action"].shape
        ((77,), (4,))
        >>> obs, r, term, trunc, info = env.step(np.zeros(4))  # the prior's own action
        >>> bool(np.array_equal(info["action"], info["prior_action"]))
        True

    Args:
        env: A ``QuavWind-v0`` env (any wrapper of a QuavWindEnv) in ``action_mode="wrench"``.
        prior: Registry id (e.g. ``"st-smc"``) or a Controller instance (deep-copied, reset at every env reset).
        scale: Largest change the agent can make per entry (its action is in [-1, 1]): normalised action units at
            the wrench level, m/s^2 at the acceleration level; None: :data:`DEFAULT_SCALES` (0.2, 2 m/s^2).
        level: ``"wrench"`` or ``"acceleration"`` (the prior must support it: ValueError otherwise).
        observe_prior: Append the prior's action, symlog of its ``internal_state()`` and its clock to the
            observation (module docstring); False leaves the env's observation unchanged.
        prior_config: Constructor options of a registry prior (e.g. ``{"gains": "book"}``).
        clock_cap_s: Where the prior's clock in the observation stops [s] (module docstring); None: it does not.

    ``info`` of ``reset`` and ``step`` carries ``"prior_action"`` (the prior's action for the step that follows
    the observation of reset, resp. the one used in this step; with a zero residual at the acceleration level),
    and ``step``'s ``"residual"`` (the agent's action, clipped to the box); the env's own ``info["action"]`` is the
    applied action.
    """

    def __init__(self, env: gym.Env, prior: str | Controller, scale: float | None = None, level: str = "wrench",
                 observe_prior: bool = True, prior_config: Mapping[str, Any] | None = None,
                 clock_cap_s: float | None = None) -> None:
        super().__init__(env)
        _check_level(level, env)
        self.scale = _check_scale(scale, level)
        self.level = level
        self._prior = _Prior(prior, env, observe_prior, prior_config, clock_cap_s)
        check_prior_level(self._prior.policy.batch_controller, level)
        base = env.observation_space
        assert isinstance(base, spaces.Box)
        dim = int(base.shape[0]) + self._prior.extra_dim
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (dim,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIMS[level],), np.float32)
        self._prior_action = np.zeros(4, np.float32)
        self._obs: npt.NDArray[np.float32] | None = None  # the observation the prior acts on next (acceleration)

    @property
    def prior(self) -> ControllerPolicy:
        """The prior as a :class:`~agents.policies.ControllerPolicy` (its controller: ``.prior.controller``)."""
        return self._prior.policy

    @property
    def prior_name(self) -> str:
        """Registry id (or class name) of the prior."""
        return self._prior.name

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """Reset the env, then the prior and its clock; the prior acts on the first observation."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._prior.reset()
        feats = self._prior_act(obs)
        info["prior_action"] = self._prior_action.copy()
        return feats, info

    def _prior_act(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Run the prior on ``obs`` (on a copy at the acceleration level); return the augmented observation."""
        if self.level == "acceleration":
            self._obs = obs
            self._prior_action, feats = self._prior.preview(obs)
            return feats
        self._prior_action = self._prior.act(obs)
        return self._prior.features(obs, self._prior_action)

    def step(self, action: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply the prior corrected by ``scale * action``; the prior then acts on the new observation."""
        dim = ACTION_DIMS[self.level]
        residual = np.asarray(action, dtype=np.float64).reshape(-1)
        if residual.shape != (dim,):
            raise ValueError(f"residual action must have {dim} entries at level {self.level!r}, got shape "
                             f"{np.shape(action)}")
        if not np.all(np.isfinite(residual)):
            raise ValueError(f"residual action must be finite, got {residual.tolist()}")
        used = self._prior_action
        clipped = np.clip(residual, -1.0, 1.0)
        if self.level == "acceleration":
            assert self._obs is not None
            applied = self._prior.act(self._obs, self.scale * clipped)
        else:
            applied = compose(used, residual, self.scale)
        obs, rew, terminated, truncated, info = self.env.step(applied)
        info["prior_action"] = used.copy()
        info["residual"] = clipped
        # The prior also acts on a final observation: off-policy algorithms bootstrap from it on truncation.
        # After a termination that action is never applied, so a prior failing on a diverged state is not fatal.
        try:
            feats = self._prior_act(obs)
        except Exception:
            if not terminated:
                raise
            self._prior_action = np.zeros(4, np.float32)
            feats = self._prior.features(obs, self._prior_action)
        return feats, float(rew), terminated, truncated, info


class ResidualPolicy:
    """A saved residual agent flying the plain ``QuavWind-v0``, behind SB3's ``predict`` (for evaluation).

    It recomputes what :class:`ResidualWrapper` did in training: prior action and augmented observation, the
    model's deterministic residual on it (through the run's VecNormalize statistics), and returns
    ``clip(prior + scale * residual, -1, 1)``. The prior restarts whenever ``episode_start`` is True (SB3's
    ``evaluate_policy`` and :func:`agents.rollout.rollout` pass it on the first step).

    The model is loaded lazily through :func:`agents.policies.load_sb3` (cached per process) and is not part
    of the pickled state, so :func:`agents.evaluate.evaluate`'s per-episode deep copies and worker processes
    are cheap.

    Args:
        model_path: The model's ``.zip``.
        prior: Registry id of the prior (or a Controller instance).
        scale: The residual scale used in training (None: the level's default, :data:`DEFAULT_SCALES`).
        env_kwargs: ``gym.make("QuavWind-v0", **env_kwargs)`` of the evaluation (scenario included); read only
            for the prior's nominal parameters, ``ctrl_dt`` and preset.
        algo: SB3 algorithm; None reads it from the file.
        observe_prior: As in training.
        prior_config: As in training.
        vecnormalize: VecNormalize statistics; None looks for ``vecnormalize.pkl`` beside the model.
        name: Label in evaluation tables.
        level: The residual level used in training, ``"wrench"`` or ``"acceleration"``.
        model_view: Picklable callable wrapping the loaded model (an object with ``predict`` on the normalised
            features) in what the model saw beyond the features in training, e.g. a history stack and the zero
            privileged pad (:class:`agents.evaluate.AgentView`); called once per load, so its state is this
            policy's own. None: the features go to the model as they are.
        clock_cap_s: As in training: where the prior's clock in the observation stops [s]; None: it does not.
    """

    def __init__(self, model_path: str | pathlib.Path, prior: str | Controller, scale: float | None,
                 env_kwargs: Mapping[str, Any] | None = None, algo: str | None = None, observe_prior: bool = True,
                 prior_config: Mapping[str, Any] | None = None, vecnormalize: str | None = None,
                 name: str = "", level: str = "wrench", model_view: Any = None,
                 clock_cap_s: float | None = None) -> None:
        import quav_gym  # noqa: F401  (registers QuavWind-v0)

        self.model_path = str(model_path)
        self.algo = algo
        self.vecnormalize = vecnormalize
        env = gym.make("QuavWind-v0", **dict(env_kwargs or {}))
        try:
            _check_level(level, env)
            self.scale = _check_scale(scale, level)
            self._prior = _Prior(prior, env, observe_prior, prior_config, clock_cap_s)
            check_prior_level(self._prior.policy.batch_controller, level)
        finally:
            env.close()
        self.level = level
        self.model_view = model_view
        self.prior_name = self._prior.name
        self.name = name or f"{algo or 'sb3'}+{self.prior_name}"
        self._model: Any = None
        self._clock: npt.NDArray[np.int64] | None = None  # control steps since each row's prior restarted
        #: The residual of the last :meth:`predict`, as applied, (n, 3) [m/s^2] at the acceleration level or (n, 4)
        #: in normalised action units at the wrench level (``scale * clip(model output, -1, 1)``); None before.
        self.last_residual: npt.NDArray[np.float64] | None = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_model"] = None  # reloaded (from load_sb3's cache) on first use
        return state

    @property
    def model(self) -> Any:
        """The loaded :class:`agents.policies.SB3Policy` (model and observation statistics), behind ``model_view``."""
        if self._model is None:
            loaded = load_sb3(self.model_path, self.algo, self.vecnormalize, self.name)
            view = getattr(self, "model_view", None)
            self._model = view(loaded) if view is not None else loaded
        return self._model

    @model.setter
    def model(self, value: Any) -> None:
        """Fly ``value`` (anything with SB3's ``predict`` on the augmented observation) instead of the saved model.

        ARS's trainer sets its bank of candidates this way. Like a loaded model it is not pickled (an unpickled
        policy loads ``model_path``), and :meth:`reset` drops it when there is a ``model_view``.
        """
        self._model = value

    @property
    def feature_dim(self) -> int:
        """Length of the augmented observation the model gets (before any ``model_view``)."""
        return interface.OBS_DIM + self._prior.extra_dim

    @property
    def action_dim(self) -> int:
        """Length of the model's residual action at this level."""
        return ACTION_DIMS[getattr(self, "level", "wrench")]

    @property
    def diagnostics(self) -> Sequence[dict[str, Any]]:
        """The prior controller's per-row diagnostics (its attitude reference is what the rollout logs)."""
        return self._prior.policy.diagnostics

    def reset(self) -> None:
        """Restart the prior of every row and their clocks (and a stateful ``model_view``, by reloading it)."""
        self._prior.policy.reset()
        self._clock = None
        if getattr(self, "model_view", None) is not None:
            self._model = None

    def _clocks(self, n: int) -> npt.NDArray[np.int64]:
        """Control steps since each of the n rows restarted (zeros for a new batch size)."""
        clock = getattr(self, "_clock", None)
        return clock if clock is not None and clock.shape == (n,) else np.zeros(n, dtype=np.int64)

    def predict(self, observation: npt.ArrayLike, state: Any = None, episode_start: npt.ArrayLike | None = None,
                deterministic: bool = True) -> tuple[npt.NDArray[np.float32], Any]:
        """SB3 ``predict`` for one observation (obs_dim,) or a batch (n, obs_dim) of plain envs.

        Row i is env i: the prior runs the batch in one :meth:`ControllerPolicy.predict` call, row i's prior and
        clock restart when ``episode_start[i]`` is True, the augmented observations are built by
        :func:`prior_features` and the model's residuals for the whole batch come from one ``predict`` call.

        Returns:
            (applied actions (4,) or (n, 4) float32, ``state`` unchanged).
        """
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if batch.ndim != 2 or batch.shape[1] != interface.OBS_DIM:
            raise ValueError(f"ResidualPolicy expects observations ({interface.OBS_DIM},) or (n, {interface.OBS_DIM}), "
                             f"got {obs.shape}")
        n = batch.shape[0]
        clock = self._clocks(n)
        if episode_start is None:
            start = np.zeros(n, dtype=bool)
        else:
            start = np.broadcast_to(np.atleast_1d(np.asarray(episode_start, dtype=bool)), (n,))
        prior = self._prior.policy
        acc = getattr(self, "level", "wrench") == "acceleration"
        if acc:
            fit_batch(prior, batch)
        seen = prior.shadow() if acc else prior  # at the acceleration level the features come from a copy
        prior_action, _ = seen.predict(batch, episode_start=start, deterministic=True)
        prior_action = np.asarray(prior_action, dtype=np.float32).reshape(n, 4)
        self._clock = clock = np.where(start, 1, clock + 1)
        feats = batch
        if self._prior.observe_prior:
            internal = np.asarray(seen.internal_state(), dtype=np.float64).reshape(n, -1)
            if internal.shape[1] != self._prior.n_internal:
                raise RuntimeError(f"{self.prior_name}: internal_state() changed size from {self._prior.n_internal} "
                                   f"to {internal.shape[1]}")
            feats = prior_features(batch, prior_action, internal, clock * prior.ctrl_dt, self._prior.clock_cap_s)
        if getattr(self, "model_view", None) is not None:  # a stateful view: a history restarts its rows
            residual, _ = self.model.predict(feats, episode_start=start, deterministic=deterministic)
        else:
            residual, _ = self.model.predict(feats, deterministic=deterministic)
        delta = self.scale * np.clip(np.asarray(residual, dtype=np.float64).reshape(n, -1), -1.0, 1.0)
        self.last_residual = delta
        if acc:
            apply_acceleration_residual(prior.batch_controller, delta)
            out, _ = prior.predict(batch, episode_start=start, deterministic=True)
            actions = np.asarray(out, dtype=np.float32).reshape(n, 4)
        else:
            actions = compose(prior_action, np.asarray(residual).reshape(n, 4), self.scale)
        return (actions[0] if single else actions), state


def make_residual_env(prior: str | Controller = "st-smc", level: str = "wrench", scale: float | None = None,
                      observe_prior: bool = True, prior_config: Mapping[str, Any] | None = None,
                      **env_kwargs: Any) -> gym.Env:
    """Entry point of ``QuavWindResidual-v0`` (registered on ``import agents``).

    ``gym.make("QuavWindResidual-v0", prior="st-smc", level="wrench", scale=0.2, **kwargs)`` is
    ``TimeLimit(ResidualWrapper(QuavWindEnv(**kwargs), prior, scale, level, observe_prior, prior_config))``,
    truncated after the env's ``episode_s`` like ``QuavWind-v0``. rl-zoo3 trains it with
    ``--env QuavWindResidual-v0 --gym-packages quav_gym agents`` and the ``env_kwargs`` of the YAML entry.

    Args:
        prior: Registry id of the book controller the agent corrects (or a Controller instance).
        level: ``"wrench"`` or ``"acceleration"`` (module docstring).
        scale: Largest change per residual entry (> 0): normalised action units (wrench), m/s^2 (acceleration);
            None: the level's default (:data:`DEFAULT_SCALES`).
        observe_prior: Append the prior's action, internal state and clock to the observation.
        prior_config: Constructor options of a registry prior (e.g. ``{"gains": "book"}``).
        **env_kwargs: Any keyword of ``QuavWind-v0`` (``scenario``, ``episode_s``, ``wind_mean``, ...).

    Raises:
        ValueError: Unknown prior (with suggestions), unknown level, a prior without the acceleration hook at that
            level, or a scale that is not a positive number.
        TypeError: A keyword ``QuavWind-v0`` does not take, or options that are not mappings.
    """
    import inspect

    import baselines
    from quav_gym.env import QuavWindEnv

    if isinstance(prior, str):
        if prior not in baselines.REGISTRY:
            baselines.make(prior)  # raises ValueError naming the known ids and the closest ones
    elif not isinstance(prior, Controller):
        raise TypeError(f"prior must be a controller id (e.g. 'st-smc') or a Controller, got {prior!r}")
    _check_level(level, None)  # before an env is built
    if scale is not None and (isinstance(scale, bool)
                              or not isinstance(scale, (int, float, np.integer, np.floating))):
        raise ValueError(f"residual scale must be a positive finite number, got {scale!r}")
    _check_scale(scale, level)
    if prior_config is not None and not isinstance(prior_config, Mapping):
        raise TypeError(f"prior_config must be a mapping of the prior's options, got {prior_config!r}")
    known = [p for p in inspect.signature(QuavWindEnv.__init__).parameters if p != "self"]
    for k in env_kwargs:
        if k not in known:
            close = difflib.get_close_matches(k, [*known, "prior", "level", "scale", "observe_prior", "prior_config"],
                                              n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise TypeError(f"QuavWindResidual-v0 got an unknown keyword {k!r}.{hint} It takes prior, level, scale, "
                            f"observe_prior, prior_config and the keywords of QuavWind-v0: {', '.join(known)}")
    env = QuavWindEnv(**env_kwargs)
    try:
        wrapped = ResidualWrapper(env, prior, scale=scale, level=level, observe_prior=observe_prior,
                                  prior_config=prior_config)
    except Exception:
        env.close()
        raise
    return gym.wrappers.TimeLimit(wrapped, max_episode_steps=env.max_episode_steps)
