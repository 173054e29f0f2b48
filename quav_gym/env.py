"""The ``QuavWind-v0`` Gymnasium environment."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from quav_gym import interface, scenarios
from quav_gym.dynamics import divergence, step_1
from quav_gym.params import Preset
from quav_gym.randomize import RandomizationSpec
from quav_gym.reward import RewardWeights, reward
from quav_gym.scenarios.base import Scenario, WindSpec
from quav_gym.simulator import SimConfig, Simulator

#: Position error beyond which the default task terminates [m].
MAX_POS_ERROR = 5.0
#: Bound of every (scaled) observation entry.
OBS_BOUND = 1e9


class QuavWindEnv(gym.Env[npt.NDArray[np.float32], npt.NDArray[np.float32]]):
    """Track a 3-D reference with a quadrotor in wind, on the full wind-disturbed model.

    ## Description
    A 0.486 kg '+' quadrotor (Table A.1 of Labbadi, Boukal & Cherkaoui, *Advanced Robust Nonlinear Control
    Approaches for Quadrotor UAV*, Springer 2022, with the spec's corrections) is simulated with the full
    6-DOF Newton-Euler model: rotor speeds as state with first-order motor lag and limits, thrust k_p Omega^2,
    drag torque c_d Omega^2, rotor gyroscopic torque, linear (rotor/H-force) drag on the **air-relative**
    velocity, rotational drag, and a wind made of a mean, optional shear, 1-cosine gusts and Dryden turbulence
    (MIL-F-8785C). The default task (``scenario="default"``) flies a 1 m-radius helix at 1 m/s climbing
    0.1 m/s around (0, 0, 5) m for 20 s in a 3-6 m/s mean wind with moderate turbulence, with mass, inertia
    and drag randomised +-30 % per episode. Every simulation of the book (Ch. 3-10) is a named scenario:
    ``gym.make("QuavWind-v0", scenario="ch6-s5")``; ``quav_gym.scenarios.names()`` lists them.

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
    alive - tracking error - velocity error - tilt - yaw error - effort - action change - crash penalty, each
    term in ``info["reward_terms"]`` (see :mod:`quav_gym.reward`; weights via ``reward_weights``).

    ## Starting State
    The scenario's initial state; the default task starts on the reference, at rest, rotors at hover speed.

    ## Episode End
    Terminated when the state diverges (non-finite, tilt > 1.5 rad, |position| > 1 km) and, in the default
    and wind tasks, on ground contact (z < 0) or a position error > 5 m; the reason is in
    ``info["termination"]`` ("" otherwise). Truncated by ``TimeLimit`` after ``episode_s``.

    ## Arguments
    All plain data; ``None`` means "the scenario's value" (ERRATA F.22). Unknown keywords raise TypeError.

    * ``scenario`` (str): scenario id, default ``"default"``.
    * ``preset`` (``"book"`` | ``"realistic"``): plant preset.
    * ``wind_mean`` (float | (lo, hi)) [m/s], ``wind_dir`` (float) [rad, direction the wind blows toward].
    * ``turbulence`` (``"light"`` | ``"moderate"`` | ``"severe"`` | W20 [m/s] | ``"none"``).
    * ``gusts`` (list of dicts with ``t_start`` [s], ``duration`` [s], ``amplitude`` (3,) [m/s]).
    * ``randomize`` (bool), ``randomize_ranges`` (dict field -> relative half-range, see
      :mod:`quav_gym.randomize`).
    * ``ctrl_dt``, ``sim_dt`` [s]: control and integration periods (ctrl_dt a multiple of sim_dt).
    * ``episode_s`` [s]: episode length.
    * ``action_mode`` (``"wrench"`` | ``"rotor_speeds"``), ``obs_noise`` [SI] sensor-noise standard deviation.
    * ``reward_weights`` (dict), ``render_mode`` (``"rgb_array"`` | ``"human"``).

    ``reset(options=...)`` accepts ``wind_mean``, ``wind_dir``, ``turbulence``, ``plant_factors``,
    ``init_pos`` and ``init_euler`` for per-episode sweeps.

    ## Version History
    * v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}  # noqa: RUF012

    def __init__(self, scenario: str = "default", preset: Preset | None = None,
                 wind_mean: float | tuple[float, float] | None = None, wind_dir: float | None = None,
                 turbulence: str | float | None = None, gusts: list[dict[str, Any]] | None = None,
                 randomize: bool | None = None, randomize_ranges: Mapping[str, float] | None = None,
                 ctrl_dt: float | None = None, sim_dt: float | None = None, episode_s: float | None = None,
                 action_mode: str = "wrench", obs_noise: float | None = None,
                 reward_weights: Mapping[str, float] | None = None, render_mode: str | None = None) -> None:
        sc = scenarios.get(scenario)
        self.scenario: Scenario = sc
        if preset is not None and preset not in ("book", "realistic"):
            raise ValueError(f"preset must be 'book' or 'realistic', got {preset!r}")
        if action_mode not in ("wrench", "rotor_speeds"):
            raise ValueError(f"action_mode must be 'wrench' or 'rotor_speeds', got {action_mode!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        ctrl = _positive("ctrl_dt", sc.ctrl_dt if ctrl_dt is None else ctrl_dt)
        sim = _positive("sim_dt", sc.sim_dt if sim_dt is None else sim_dt)
        n_sub = ctrl / sim
        if abs(n_sub - round(n_sub)) > 1e-9 * max(1.0, n_sub) or round(n_sub) < 1:
            raise ValueError(f"ctrl_dt ({ctrl} s) must be a positive integer multiple of sim_dt ({sim} s)")
        episode = _positive("episode_s", sc.duration if episode_s is None else episode_s)
        noise = sc.obs_noise if obs_noise is None else float(obs_noise)
        if not (math.isfinite(noise) and noise >= 0):
            raise ValueError(f"obs_noise must be a finite standard deviation >= 0, got {obs_noise!r}")
        wind = _wind_spec(sc.wind, wind_mean, wind_dir, turbulence, gusts)
        randomization = sc.randomization
        if randomize_ranges is not None and randomize is not False:
            randomization = RandomizationSpec.from_overrides(randomize_ranges)
        elif randomize is True and randomization is None:
            randomization = RandomizationSpec()
        elif randomize is False:
            randomization = None
        self.config = SimConfig(scenario=sc, preset=sc.preset if preset is None else preset, ctrl_dt=ctrl,
                                sim_dt=sim, episode_s=episode, randomization=randomization, wind=wind,
                                obs_noise=noise)
        self.sim = Simulator(self.config)
        self.action_mode = action_mode
        self.reward_weights = RewardWeights.from_dict(reward_weights)
        self.render_mode = render_mode
        self.max_episode_steps = max(1, round(episode / ctrl))
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        # Finite but unreachable bounds: divergence terminates long before any scaled entry nears 1e9.
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (interface.OBS_DIM,), np.float32)
        self._prev_action = np.zeros(4)
        self._noise_rng: np.random.Generator | None = None
        self._renderer: Any = None
        self._trail: list[np.ndarray] = []

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """Start an episode; ``options`` as in the class docstring."""
        super().reset(seed=seed)
        # One independent stream per consumer, in a fixed order (ERRATA F.23); new consumers go at the end.
        params_rng, init_rng, wind_rng, dist_rng, noise_rng = self.np_random.spawn(5)
        self.sim.reset(params_rng, init_rng, wind_rng, dist_rng, options)
        self._noise_rng = noise_rng
        self._prev_action = np.zeros(4)
        self._trail = [self.sim.x[0:3].copy()]
        obs = self._observe()
        info = self._info(terms=None, termination="")
        info["params"] = self.sim.plant.to_dict()
        info["nominal_params"] = self.sim.nominal.to_dict()
        info["wind_mean"] = self.sim.wind.mean_vector(self.sim.x[0:3])
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply a normalised action for one control period."""
        a = self._check_action(action)
        u, winds, dist, p = self._prepare(a)
        step_1(self.sim.x, u, winds, dist, p, self.config.sim_dt)
        return self._complete(a)

    def _check_action(self, action: npt.ArrayLike) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (4,):
            raise ValueError(f"action must have 4 entries, got shape {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def _prepare(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Kernel inputs of this step (split from :meth:`_complete` so the vector env can batch the kernel)."""
        sim = self.sim
        if self.action_mode == "wrench":
            return sim.prepare(interface.action_to_wrench(a, sim.nominal), cmd_is_wrench=True)
        return sim.prepare(interface.action_to_rotor_speeds(a, sim.nominal), cmd_is_wrench=False)

    def _complete(self, a: np.ndarray) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Everything after the kernel ran: time, termination, reward, observation, info."""
        sim = self.sim
        sim.finish()
        ref = sim.reference()
        termination = self._termination(ref)
        terminated = termination != ""
        if termination == "non_finite":
            # Nothing about a non-finite state is meaningful: zero observation, crash penalty only.
            state = None
            rew, terms = reward(np.zeros(3), np.zeros(3), math.pi, 0.0, a, self._prev_action, True,
                                self.reward_weights)
            obs = np.zeros(interface.OBS_DIM, np.float32)
        else:
            state = sim.observed_state()
            q = sim.x
            tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q[7] * q[7] + q[8] * q[8]))))
            yaw_err = math.remainder(state.euler[2] - ref.yaw, 2.0 * math.pi)
            rew, terms = reward(state.pos - ref.pos, state.vel - ref.vel, tilt, yaw_err, a, self._prev_action,
                                terminated, self.reward_weights)
            obs = self._observe(state, ref)
        self._prev_action = a
        info = self._info(terms, termination, state=state, ref=ref)
        info["action"] = a
        if self.render_mode is not None:
            self._trail.append(sim.x[0:3].copy())
        if self.render_mode == "human":
            self.render()
        return obs, rew, terminated, False, info

    def render(self) -> npt.NDArray[np.uint8] | None:
        """Draw the flown path, the reference, the vehicle and a wind arrow (matplotlib, imported lazily)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from quav_gym.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.render_mode)
        return self._renderer.draw(self)

    def close(self) -> None:
        """Close the render window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -------------------------------------------------------------- helpers
    def _observe(self, state: Any = None, ref: Any = None) -> npt.NDArray[np.float32]:
        sim = self.sim
        state = sim.observed_state() if state is None else state
        ref = sim.reference() if ref is None else ref
        sigma = self.config.obs_noise
        if sigma > 0 and self._noise_rng is not None:
            n = self._noise_rng.normal(0.0, sigma, 15)
            state = type(state)(pos=state.pos + n[0:3], vel=state.vel + n[3:6], euler=state.euler + n[6:9],
                                euler_rate=state.euler_rate + n[9:12], body_rate=state.body_rate + n[12:15],
                                rotor_speeds=state.rotor_speeds)
        traj = self.config.scenario.reference
        preview = np.array([traj.position(sim.t + (k + 1) * interface.PREVIEW_DT) for k in range(interface.PREVIEW_N)])
        return interface.encode_obs(state, ref, preview)

    def _termination(self, ref: Any) -> str:
        sim = self.sim
        reason = divergence(sim.x)
        if reason is not None:
            return reason
        if self.config.scenario.strict_termination:
            if sim.x[2] < 0.0:
                return "ground"
            e0, e1, e2 = sim.x[0] - ref.pos[0], sim.x[1] - ref.pos[1], sim.x[2] - ref.pos[2]
            if e0 * e0 + e1 * e1 + e2 * e2 > MAX_POS_ERROR**2:
                return "position_error"
        return ""

    def _info(self, terms: dict[str, float] | None, termination: str, state: Any = None, ref: Any = None
              ) -> dict[str, Any]:
        sim = self.sim
        ref = sim.reference() if ref is None else ref
        pos = sim.x[0:3].copy()
        info: dict[str, Any] = {
            "t": sim.t,
            "wind": sim.last_wind.copy(),
            "disturbance": sim.last_dist.copy(),
            "wrench": sim.last_wrench.copy(),
            "rotor_speeds": sim.x[13:17].copy(),
            "pos_error": pos - ref.pos,
            "ref_pos": ref.pos.copy(),
            "ref_yaw": ref.yaw,
            "euler": (state.euler.copy() if state is not None else sim.observed_state().euler),
            "sat_flags": sim.last_sat,
            "termination": termination,
        }
        if terms is not None:
            info["reward_terms"] = terms
        return info


def _positive(name: str, value: Any) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _wind_spec(base: WindSpec | None, wind_mean: Any, wind_dir: Any, turbulence: Any, gusts: Any) -> WindSpec | None:
    if wind_mean is None and wind_dir is None and turbulence is None and gusts is None:
        return base
    spec = base or WindSpec()
    changes: dict[str, Any] = {}
    if wind_mean is not None:
        values = tuple(wind_mean) if isinstance(wind_mean, (tuple, list)) else (wind_mean,)
        if len(values) not in (1, 2) or not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0
                                                for v in values):
            raise ValueError(f"wind_mean must be a speed >= 0 m/s or a (low, high) range, got {wind_mean!r}")
        changes["mean"] = float(values[0]) if len(values) == 1 else (float(values[0]), float(values[1]))
    if wind_dir is not None:
        if not (isinstance(wind_dir, (int, float)) and math.isfinite(wind_dir)):
            raise ValueError(f"wind_dir must be a finite angle in rad, got {wind_dir!r}")
        changes["direction"] = float(wind_dir)
    if turbulence is not None:
        from quav_gym.wind import w20_of

        if turbulence not in ("none", "off"):
            w20_of(turbulence)  # validates names (with a suggestion) and values
        changes["turbulence"] = None if turbulence in ("none", "off") else turbulence
    if gusts is not None:
        from quav_gym.wind import Gust

        try:
            for g in gusts:
                Gust(**g)
        except TypeError as exc:
            raise ValueError(f"gusts must be a list of dicts with t_start, duration, amplitude: {exc}") from exc
        changes["gusts"] = tuple(dict(g) for g in gusts)
    import dataclasses

    return dataclasses.replace(spec, **changes)


def make_env(**kwargs: Any) -> gym.Env:
    """Entry point of ``QuavWind-v0``: the env wrapped in a ``TimeLimit`` of its episode length."""
    env = QuavWindEnv(**kwargs)
    return gym.wrappers.TimeLimit(env, max_episode_steps=env.max_episode_steps)
