"""The ``QuavWind-v0`` Gymnasium environment."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from quav_gym import checks, interface, scenarios
from quav_gym.engine import MAX_POS_ERROR, REASONS, Engine, SimConfig
from quav_gym.params import Preset, QuadParams
from quav_gym.randomize import RandomizationSpec
from quav_gym.reward import TERMS, RewardWeights
from quav_gym.scenarios.base import Scenario, WindSpec
from quav_gym.wind import Gust, turbulence_setting

__all__ = ["MAX_POS_ERROR", "OBS_BOUND", "EngineSeams", "EnvSettings", "QuavWindEnv", "check_actions", "commands",
           "make_env", "settings_from_kwargs"]

#: Bound of every (scaled) observation entry.
OBS_BOUND = 1e9
#: Action modes.
ACTION_MODES = ("wrench", "rotor_speeds")


class EngineSeams:
    """The public seams of an env built on an :class:`~quav_gym.engine.Engine` (single and vector env alike)."""

    engine: Engine

    @property
    def dt(self) -> float:
        """Control period [s] (as Gymnasium's MuJoCo envs)."""
        return self.engine.config.ctrl_dt

    @property
    def nominal(self) -> QuadParams:
        """Nominal parameters of the scenario and preset: what controllers and the action mapping use."""
        return self.engine.nominal

    @property
    def controller_config(self) -> dict[str, dict[str, Any]]:
        """The scenario's per-controller options (the book's gain set for each compared id)."""
        return {k: dict(v) for k, v in self.engine.scenario.controller_config.items()}


class QuavWindEnv(EngineSeams, gym.Env[npt.NDArray[np.float32], npt.NDArray[np.float32]]):
    """Track a 3-D reference with a quadrotor in wind, on the full wind-disturbed model.

    ## Description
    A 0.486 kg '+' quadrotor (Table A.1 of Labbadi, Boukal & Cherkaoui, *Advanced Robust Nonlinear Control
    Approaches for Quadrotor UAV*, Springer 2022, with the corrections of docs/model.md#corrections-of-the-printed-book)
    is simulated with the full 6-DOF Newton-Euler model: rotor speeds as state with first-order motor lag and limits,
    thrust k_p Omega^2, drag torque c_d Omega^2, rotor gyroscopic torque, linear (rotor/H-force) drag on the
    **air-relative** velocity, rotational drag, and a wind made of a mean, optional shear, 1-cosine gusts and Dryden
    turbulence (MIL-F-8785C). The default task (``scenario="default"``) flies a 1 m-radius helix at 1 m/s climbing
    0.1 m/s around (0, 0, 5) m for 20 s in a 3-6 m/s mean wind with the MIL-F-8785C turbulence of that wind
    (``turbulence="mil"``, see "Default wind" below), with mass, inertia and drag randomised +-30 % per episode.
    Every simulation of the book (Ch. 3-10) is a named scenario: ``gym.make("QuavWind-v0", scenario="ch6-s5")``;
    ``quav_gym.scenarios.names()`` lists them.

    ## Default wind
    Mean speed W ~ U[3, 6] m/s toward a direction ~ U[0, 2 pi), no shear, no gusts. Turbulence ``"mil"``: W20 (the
    wind at 20 ft) is the episode's own W (docs/tasks.md#default-task-wind-statistics), and MIL-F-8785C's
    low-altitude model at h = 5 m (16.4 ft) gives sigma_w = 0.1 W20 and sigma_u = sigma_v = 1.941 sigma_w, with
    L_u = L_v = 36.57 m and L_w = 5.00 m for every episode; the Dryden airspeed is V = W:

    ======================  =====  =====  =====  =====
    W = W20 [m/s]            3.0    4.0    5.0    6.0
    sigma_u = sigma_v [m/s]  0.582  0.776  0.971  1.165
    sigma_w [m/s]            0.300  0.400  0.500  0.600
    tau_u = L_u / V [s]      12.2   9.14   7.31   6.09
    tau_w = L_w / V [s]      1.67   1.25   1.00   0.83
    ======================  =====  =====  =====  =====

    The episode's values are in the reset ``info["turbulence"]`` (setting, W20, sigma, L, V).

    ## Action Space
    ``Box(-1, 1, (4,), float32)``. ``action_mode="wrench"`` (default): normalised (thrust, roll, pitch, yaw
    torque) around hover, a = 0 is hover of the nominal vehicle (see :mod:`quav_gym.interface`); with real
    actuators the wrench is priority-mixed onto the rotors with the nominal coefficients.
    ``action_mode="rotor_speeds"``: one normalised speed command per rotor (front, left, rear, right),
    -1 -> 0, 0 -> hover, +1 -> Omega_max. Actions outside the box are clipped; non-finite actions raise.

    ## Observation Space
    ``Box(-1e9, 1e9, (50,), float32)`` with fixed scaling: position, velocity, Euler angles, Euler rates,
    body rates, measured rotor speeds, reference position/velocity/acceleration/yaw (+rate, acceleration),
    an optional direct attitude reference, the position error and a 0.25/0.5/0.75 s reference preview.
    ``quav_gym.interface.decode_obs`` inverts it. The true wind and parameters are never observed.

    ## Rewards
    Per step ``exp(-||p - p_ref|| / 0.5 m)`` (proximity, in [0, 1], 0 on the terminating step) minus small
    velocity-error, tilt, yaw-error, effort and action-change (chattering) penalties, minus 200 on the step that
    terminates; each term in ``info["reward_terms"]`` (:mod:`quav_gym.reward`, docs/tasks.md#reward). Weights
    via ``reward_weights`` (a dict of term -> weight >= 0; ``alive`` and the linear ``tracking`` term default to 0).
    The episode return ranks policies as the position RMSE does (docs/tasks.md#reward).

    ## Starting State
    The scenario's initial state; the default task starts on the reference, at rest, rotors at hover speed.

    ## Episode End
    Terminated when the state diverges (non-finite, tilt > 1.5 rad, |position| > 1 km) and, in the default
    and wind tasks, on ground contact (z < 0) or a position error > 5 m; the reason is in
    ``info["termination"]`` ("" otherwise). Truncated by ``TimeLimit`` after ``episode_s``. Stepping a
    terminated episode raises until ``reset``.

    ## Engine and vector env
    The env is the batched engine :class:`quav_gym.engine.Engine` with one vehicle: the whole control step
    (mixer, wind, disturbance, RK4 sub-steps, termination, reward, observation) is one compiled call.
    ``gym.make_vec("QuavWind-v0", num_envs=N, vectorization_mode="vector_entry_point")`` is the same engine
    with N vehicles (:class:`quav_gym.vector.QuavWindVectorEnv`); sub-env i reproduces this env reset with
    ``seed + i`` bit for bit. Public seams: ``env.unwrapped.dt`` (control period [s]), ``.nominal`` (nominal
    parameters) and ``.controller_config`` (the scenario's per-controller options).

    ## Arguments
    All plain data; ``None`` means "the scenario's value" (docs/tasks.md#environment-arguments). Unknown keywords raise
    TypeError.

    * ``scenario`` (str): scenario id, default ``"default"``.
    * ``preset`` (``"book"`` | ``"realistic"``): plant preset.
    * ``wind_mean`` (float | (lo, hi)) [m/s], ``wind_dir`` (float) [rad, direction the wind blows toward].
    * ``turbulence`` (``"mil"`` | ``"light"`` | ``"moderate"`` | ``"severe"`` | ``"none"`` | W20 [m/s], a finite
      number >= 0): ``"mil"`` takes W20 from the episode's mean wind (referred to 20 ft by the shear law when shear
      is on); the others fix W20 (15, 30, 45 kt; docs/model.md#dryden-turbulence). Anything else raises ValueError.
    * ``gusts`` (list of dicts with ``t_start`` [s], ``duration`` [s], ``amplitude`` (3,) [m/s]).
    * ``randomize`` (bool), ``randomize_ranges`` (dict field -> relative half-range, see
      :mod:`quav_gym.randomize`).
    * ``ctrl_dt``, ``sim_dt`` [s]: control and integration periods (ctrl_dt a multiple of sim_dt).
    * ``episode_s`` [s]: episode length.
    * ``action_mode`` (``"wrench"`` | ``"rotor_speeds"``), ``obs_noise`` [SI] sensor-noise standard deviation.
    * ``reward_weights`` (dict), ``render_mode`` (``"rgb_array"`` | ``"human"``).

    ``reset(options=...)`` accepts ``wind_mean``, ``wind_dir``, ``turbulence``, ``plant_factors``,
    ``init_pos`` [m], ``init_euler`` [rad] and ``init_vel`` [m/s, world frame] for per-episode sweeps.

    ## Version History
    * v0: initial release. The batched engine (same v0 task) reproduces the earlier per-env implementation to
      within 1e-13 in the wind (closed-form Dryden discretisation) and bit for bit elsewhere.
    * v0 (unreleased, before the first release): the default task's turbulence is ``"mil"`` (W20 = the
      episode's mean wind, sigma_u 0.58-1.17 m/s) instead of ``"moderate"`` (W20 = 15.43 m/s, sigma_u = 3.0 m/s,
      about 3x what a 3-6 m/s mean implies). Default-task rollouts changed (golden values re-measured); every
      random draw is unchanged and the named severities give the same episodes as before. The tasks sharing
      the default wind (``hover``, ``step``, ``circle``, ``lemniscate``, ``square``) changed with it;
      ``strong-wind`` and ``ch3-wind-hover`` keep their severities.
    * v0 (unreleased, reward change): the default reward is the bounded proximity term exp(-||e|| / 0.5 m) with a
      200 crash penalty and small shaping terms, instead of the alive bonus of 1 minus the linear error (which went
      negative beyond 1 m, so crashing paid). Trajectories are unchanged; returns differ. The old reward is
      ``reward_weights=quav_gym.reward.LEGACY_WEIGHTS``.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}  # noqa: RUF012

    def __init__(self, scenario: str = "default", preset: Preset | None = None,
                 wind_mean: float | tuple[float, float] | None = None, wind_dir: float | None = None,
                 turbulence: str | float | None = None, gusts: list[dict[str, Any]] | None = None,
                 randomize: bool | None = None, randomize_ranges: Mapping[str, float] | None = None,
                 ctrl_dt: float | None = None, sim_dt: float | None = None, episode_s: float | None = None,
                 action_mode: str = "wrench", obs_noise: float | None = None,
                 reward_weights: Mapping[str, float] | None = None, render_mode: str | None = None) -> None:
        st = settings_from_kwargs(scenario=scenario, preset=preset, wind_mean=wind_mean, wind_dir=wind_dir,
                                  turbulence=turbulence, gusts=gusts, randomize=randomize,
                                  randomize_ranges=randomize_ranges, ctrl_dt=ctrl_dt, sim_dt=sim_dt,
                                  episode_s=episode_s, action_mode=action_mode, obs_noise=obs_noise,
                                  reward_weights=reward_weights)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.settings = st
        self.config: SimConfig = st.config
        self.scenario: Scenario = st.config.scenario
        self.engine = Engine(st.config, 1, st.reward_weights)
        self.action_mode = st.action_mode
        self.reward_weights = st.reward_weights
        self.render_mode = render_mode
        self.max_episode_steps = st.config.max_episode_steps
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        # Finite but unreachable bounds: divergence terminates long before any scaled entry nears 1e9.
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (interface.OBS_DIM,), np.float32)
        self._ended = False
        self._renderer: Any = None
        self._trail: list[np.ndarray] = []

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """Start an episode; ``options`` as in the class docstring."""
        super().reset(seed=seed)
        # One independent stream per consumer, in a fixed order, spawned by the engine from np_random.
        self.engine.reset([0], [self.np_random], options)
        self._ended = False
        self._trail = [self.engine.x[0, 0:3].copy()]
        info = self._info(terms=False)
        info["params"] = self.engine.plants[0].to_dict()
        info["nominal_params"] = self.engine.nominal.to_dict()
        info["wind_mean"] = self.engine.winds[0].mean_vector(self.engine.x[0, 0:3])
        info["turbulence"] = self.engine.winds[0].turbulence_summary()
        if self.render_mode == "human":
            self.render()
        return self.engine.obs[0].copy(), info

    def step(self, action: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply a normalised action for one control period."""
        if self._ended:
            raise RuntimeError("step() called after the episode terminated; call reset() first")
        a = check_actions(action, (4,), "action")
        e = self.engine
        cmd = commands(a, e.nominal, self.action_mode)
        e.step(cmd[None], a[None], self.action_mode == "wrench")
        terminated = bool(e.code[0] != 0)
        self._ended = terminated
        info = self._info(terms=True)
        info["action"] = a
        if self.render_mode is not None:
            self._trail.append(e.x[0, 0:3].copy())
        if self.render_mode == "human":
            self.render()
        return e.obs[0].copy(), float(e.reward[0]), terminated, False, info

    def render(self) -> npt.NDArray[np.uint8] | None:
        """Draw the flown path, the reference, the vehicle and a wind arrow (matplotlib, imported lazily)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from quav_gym.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.render_mode)
        return self._renderer.draw(self.engine, 0, self._trail)

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -------------------------------------------------------------- helpers
    def _info(self, terms: bool) -> dict[str, Any]:
        e = self.engine
        ref_pos = e.ref_pos()[0]
        pos = e.x[0, 0:3].copy()
        info: dict[str, Any] = {
            "t": float(e.t[0]),
            "wind": e.wind[0].copy(),
            "disturbance": e.disturbance[0].copy(),
            "wrench": e.wrench[0].copy(),
            "rotor_speeds": e.x[0, 13:17].copy(),
            "pos_error": pos - ref_pos,
            "ref_pos": ref_pos.copy(),
            "ref_yaw": float(e.ref_yaw()[0]),
            "euler": e.euler[0].copy(),
            "sat_flags": int(e.sat[0]),
            "termination": REASONS[int(e.code[0])],
        }
        if terms:
            info["reward_terms"] = dict(zip(TERMS, e.terms[0].tolist(), strict=True))
        return info


def check_actions(action: npt.ArrayLike, shape: tuple[int, ...], name: str) -> npt.NDArray[np.float64]:
    """Validate normalised actions of exactly ``shape`` (finite), clipped to [-1, 1], as float64.

    Raises:
        ValueError: Wrong shape (naming the expected one) or a non-finite entry (naming its index).
    """
    a = np.asarray(action, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {np.shape(action)}")
    bad = ~np.isfinite(a)
    if bad.any():
        where = np.argwhere(bad)[0]
        if a.ndim == 2:
            raise ValueError(f"{name} must be finite: sub-env {int(where[0])} has {a[where[0]].tolist()}")
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return np.clip(a, -1.0, 1.0)


def commands(actions: npt.NDArray[np.float64], nominal: QuadParams, action_mode: str) -> npt.NDArray[np.float64]:
    """Physical commands of normalised actions (..., 4): wrenches [N, N m] or rotor speeds [rad/s]."""
    if action_mode == "wrench":
        return interface.action_to_wrench(actions, nominal)
    return interface.action_to_rotor_speeds(actions, nominal)


def _positive(name: str, value: Any) -> float:
    return checks.real(name, value, low=0.0, strict=True)


def _wind_spec(base: WindSpec | None, wind_mean: Any, wind_dir: Any, turbulence: Any, gusts: Any) -> WindSpec | None:
    if wind_mean is None and wind_dir is None and turbulence is None and gusts is None:
        return base
    spec = base or WindSpec()
    changes: dict[str, Any] = {}
    if wind_mean is not None:
        changes["mean"] = checks.speed_or_range("wind_mean", wind_mean)
    if wind_dir is not None:
        changes["direction"] = checks.real("wind_dir", wind_dir)
    if turbulence is not None:
        changes["turbulence"] = turbulence_setting(turbulence)
    if gusts is not None:
        if not isinstance(gusts, (list, tuple)):
            raise ValueError(f"gusts must be a list of dicts with t_start, duration, amplitude, got {gusts!r}")
        try:
            for g in gusts:
                Gust(**g)
        except TypeError as exc:
            raise ValueError(f"gusts must be a list of dicts with t_start, duration, amplitude: {exc}") from exc
        changes["gusts"] = tuple(dict(g) for g in gusts)
    return dataclasses.replace(spec, **changes)


@dataclass(frozen=True)
class EnvSettings:
    """Validated keyword arguments of ``QuavWind-v0`` (shared by the single and the vector env)."""

    config: SimConfig
    action_mode: str
    reward_weights: RewardWeights


def settings_from_kwargs(scenario: str = "default", preset: Preset | None = None,
                         wind_mean: float | tuple[float, float] | None = None, wind_dir: float | None = None,
                         turbulence: str | float | None = None, gusts: list[dict[str, Any]] | None = None,
                         randomize: bool | None = None, randomize_ranges: Mapping[str, float] | None = None,
                         ctrl_dt: float | None = None, sim_dt: float | None = None, episode_s: float | None = None,
                         action_mode: str = "wrench", obs_noise: float | None = None,
                         reward_weights: Mapping[str, float] | None = None) -> EnvSettings:
    """Validate the env's keyword arguments (see :class:`QuavWindEnv`) and resolve them against the scenario.

    Raises:
        ValueError: A value outside what is accepted (the message names the argument and the accepted values).
    """
    sc = scenarios.get(scenario)
    if preset is not None:
        checks.choice("preset", preset, ("book", "realistic"))
    checks.choice("action_mode", action_mode, ACTION_MODES)
    ctrl = _positive("ctrl_dt", sc.ctrl_dt if ctrl_dt is None else ctrl_dt)
    sim = _positive("sim_dt", sc.sim_dt if sim_dt is None else sim_dt)
    n_sub = ctrl / sim
    if abs(n_sub - round(n_sub)) > 1e-9 * max(1.0, n_sub) or round(n_sub) < 1:
        raise ValueError(f"ctrl_dt ({ctrl} s) must be a positive integer multiple of sim_dt ({sim} s)")
    episode = _positive("episode_s", sc.duration if episode_s is None else episode_s)
    noise = sc.obs_noise if obs_noise is None else checks.real("obs_noise", obs_noise, low=0.0)
    if randomize is not None:
        checks.flag("randomize", randomize)
    wind = _wind_spec(sc.wind, wind_mean, wind_dir, turbulence, gusts)
    randomization = sc.randomization
    if randomize_ranges is not None and randomize is not False:
        randomization = RandomizationSpec.from_overrides(randomize_ranges)
    elif randomize is True and randomization is None:
        randomization = RandomizationSpec()
    elif randomize is False:
        randomization = None
    config = SimConfig(scenario=sc, preset=sc.preset if preset is None else preset, ctrl_dt=ctrl, sim_dt=sim,
                       episode_s=episode, randomization=randomization, wind=wind, obs_noise=noise)
    return EnvSettings(config=config, action_mode=action_mode, reward_weights=RewardWeights.from_dict(reward_weights))


def make_env(**kwargs: Any) -> gym.Env:
    """Entry point of ``QuavWind-v0``: the env wrapped in a ``TimeLimit`` of its episode length."""
    env = QuavWindEnv(**kwargs)
    return gym.wrappers.TimeLimit(env, max_episode_steps=env.max_episode_steps)
