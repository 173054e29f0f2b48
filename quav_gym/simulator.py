"""One episode of physics: the plant, its wind, disturbance and schedule, and the state, behind one call.

:class:`Simulator` is what the Gymnasium environments wrap (Brax's pipeline/env split): it knows nothing about
observations, rewards or actions. ``reset`` draws the episode from the generators it is handed; ``prepare``
turns a command into the kernel inputs of one control step; the compiled :func:`quav_gym.dynamics.step_1` (or
:func:`~quav_gym.dynamics.step_batch` in the vector env) integrates; ``finish`` updates time and diagnostics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from quav_gym.dynamics import QUAT, State, initial_state, step_1
from quav_gym.motors import allocate_1, mix_1
from quav_gym.params import Preset, QuadParams, hover_rotor_speed
from quav_gym.randomize import RandomizationSpec, sample_params
from quav_gym.reference import RefPoint
from quav_gym.scenarios.base import Scenario, WindSpec
from quav_gym.wind import Gust, WindField

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SimConfig:
    """Resolved configuration of a simulation (scenario values with the env's overrides applied)."""

    scenario: Scenario
    preset: Preset
    ctrl_dt: float  # s
    sim_dt: float  # s
    episode_s: float  # s
    randomization: RandomizationSpec | None
    wind: WindSpec | None
    obs_noise: float  # SI units of each observed state

    @property
    def n_sub(self) -> int:
        """Integration sub-steps per control step."""
        return round(self.ctrl_dt / self.sim_dt)


def _draw(value: float | tuple[float, float] | None, rng: np.random.Generator, default: tuple[float, float]) -> float:
    if value is None:
        return float(rng.uniform(*default))
    if isinstance(value, (tuple, list)):
        return float(rng.uniform(value[0], value[1]))
    return float(value)


class Simulator:
    """Physics of one vehicle over episodes of a :class:`SimConfig`.

    Attributes:
        x: Dynamics state (17,), see :mod:`quav_gym.dynamics`.
        t: Time since reset [s].
        plant: True plant parameters of the episode (randomised, possibly scheduled).
        nominal: Nominal parameters (what controllers and the action mapping use).
        wind: The episode's wind field.
        last_wind: Wind at the vehicle at the last sub-step [m/s] (E).
        last_dist: Disturbance accelerations of the last control step.
        last_wrench: Wrench acting on the body at the end of the last step [N, N m].
        last_sat: Saturation flags of the last allocation.
    """

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        sc = config.scenario
        self.nominal: QuadParams = sc.controller_params(config.preset)
        self._nominal_arr = self.nominal.to_array()
        self._plant_base = sc.plant_nominal(config.preset)
        if sc.plant_factors:
            self._plant_base = self._plant_base.scaled(**sc.plant_factors)
        self.plant = self._plant_base
        self._plant_arr = self.plant.to_array()
        self.x = np.zeros(17)
        self.t = 0.0
        self.k = 0
        self.wind = WindField()
        self.last_wind = np.zeros(3)
        self.last_dist = np.zeros(6)
        self.last_wrench = np.zeros(4)
        self.last_sat = 0
        self._u = np.zeros(4)
        self._u_real = np.zeros(4)

    def reset(self, params_rng: np.random.Generator, init_rng: np.random.Generator, wind_rng: np.random.Generator,
              dist_rng: np.random.Generator, options: Mapping[str, Any] | None = None) -> None:
        """Draw a new episode: plant, initial state, wind and disturbance, each from its own generator.

        Args:
            params_rng: Plant randomisation stream.
            init_rng: Initial-state stream.
            wind_rng: Wind stream (mean speed/direction draws and turbulence).
            dist_rng: Disturbance and parameter-schedule stream.
            options: Per-episode overrides: ``wind_mean`` [m/s], ``wind_dir`` [rad], ``turbulence``,
                ``plant_factors`` (dict of multiplicative factors), ``init_pos`` [m], ``init_euler`` [rad].
        """
        opts = dict(options or {})
        cfg, sc = self.config, self.config.scenario
        base = self._plant_base
        if "plant_factors" in opts:
            base = base.scaled(**dict(opts.pop("plant_factors")))
        self.plant = sample_params(base, cfg.randomization, params_rng) if cfg.randomization else base
        dist_stream, sched_stream = dist_rng.spawn(2)
        sc.disturbance.reset(dist_stream)
        if sc.param_schedule is not None:
            sc.param_schedule.reset(self.plant, sched_stream)
        self._plant_arr = self.plant.to_array()
        self._build_wind(opts, wind_rng)
        # Initial state: on the reference (at rest) or at the scenario's point, plus optional random offsets.
        init = sc.init
        ref0 = sc.reference(0.0)
        pos = np.array(ref0.pos if init.pos is None else init.pos, dtype=np.float64)
        euler = np.array(init.euler, dtype=np.float64)
        if init.pos_spread > 0:
            pos = pos + init_rng.uniform(-init.pos_spread, init.pos_spread, 3)
        if init.euler_spread > 0:
            euler = euler + init_rng.uniform(-init.euler_spread, init.euler_spread, 3)
        if "init_pos" in opts:
            pos = np.asarray(opts.pop("init_pos"), dtype=np.float64)
        if "init_euler" in opts:
            euler = np.asarray(opts.pop("init_euler"), dtype=np.float64)
        if opts:
            raise ValueError(f"reset(options=...): unknown keys {sorted(opts)}; known: wind_mean, wind_dir, "
                             "turbulence, plant_factors, init_pos, init_euler")
        if pos.shape != (3,) or euler.shape != (3,) or not (np.all(np.isfinite(pos)) and np.all(np.isfinite(euler))):
            raise ValueError("init_pos and init_euler must be three finite numbers each")
        self.x = initial_state(pos=pos, euler=euler, vel=init.vel,
                               rotor_speeds=[hover_rotor_speed(self.plant)] * 4)
        self.t, self.k = 0.0, 0
        self.last_wind = self.wind(0.0, pos)
        self.last_dist = np.zeros(6)
        self.last_wrench = np.array([self.plant.m * self.plant.g, 0.0, 0.0, 0.0])
        self.last_sat = 0

    def _build_wind(self, opts: dict[str, Any], rng: np.random.Generator) -> None:
        spec = self.config.wind
        mean = opts.pop("wind_mean", spec.mean if spec else 0.0)
        direction = opts.pop("wind_dir", spec.direction if spec else 0.0)
        turbulence = opts.pop("turbulence", spec.turbulence if spec else None)
        if turbulence in ("none", "off"):
            turbulence = None
        speed = _draw(mean, rng, (0.0, 0.0))
        if speed < 0 or not math.isfinite(speed):
            raise ValueError(f"wind_mean must be a finite speed >= 0 m/s, got {mean!r}")
        heading = _draw(direction, rng, (0.0, 2.0 * math.pi))
        gusts = tuple(Gust(**g) for g in spec.gusts) if spec else ()
        self.wind = WindField(mean_speed=speed, direction=heading, turbulence=turbulence,
                              altitude=spec.altitude if spec else 5.0, gusts=gusts,
                              shear_exponent=spec.shear_exponent if spec else 0.0,
                              shear_ref=spec.shear_ref if spec else 5.0)
        self.wind.reset(rng, self.config.sim_dt)

    def prepare(self, cmd: Array, cmd_is_wrench: bool) -> tuple[Array, Array, Array, Array]:
        """Kernel inputs of the next control step.

        Args:
            cmd: Wrench (u1 [N], u2, u3, u4 [N m]) or rotor speed commands [rad/s].
            cmd_is_wrench: Which of the two ``cmd`` is.

        Returns:
            (u, wind sequence (n_sub, 3), disturbance (6,), plant parameter vector) for
            :func:`~quav_gym.dynamics.step_1`.
        """
        cfg, sc = self.config, self.config.scenario
        if sc.param_schedule is not None:
            self.plant = sc.param_schedule(self.t)
            self._plant_arr = self.plant.to_array()
        ideal = self.plant.ideal_actuators
        if cmd_is_wrench:
            if ideal:
                self._u[:] = cmd
                self.last_sat = 0
            else:
                # The flight controller's mixer only knows the nominal coefficients.
                self.last_sat = allocate_1(cmd, self._nominal_arr, self._u, self._u_real)
        else:
            if ideal:
                mix_1(np.maximum(cmd, 0.0), self._plant_arr, self._u)
            else:
                self._u[:] = np.clip(cmd, 0.0, self.plant.omega_max)
            self.last_sat = 0
        winds = self.wind.sample(self.t, cfg.n_sub, self.x[0:3])
        dist = sc.disturbance(self.t)
        self.last_dist = dist
        self.last_wind = winds[-1]
        return self._u, winds, dist, self._plant_arr

    def finish(self) -> None:
        """Advance time after the kernel ran and record the wrench acting on the body."""
        self.k += 1
        self.t = self.k * self.config.ctrl_dt
        if self.plant.ideal_actuators:
            self.last_wrench = self._u.copy()
        else:
            w = np.empty(4)
            mix_1(self.x[13:17], self._plant_arr, w)
            self.last_wrench = w

    def step(self, cmd: Array, cmd_is_wrench: bool = True) -> None:
        """Advance one control step (``n_sub`` RK4 sub-steps) with the command held."""
        u, winds, dist, p = self.prepare(cmd, cmd_is_wrench)
        step_1(self.x, u, winds, dist, p, self.config.sim_dt)
        self.finish()

    def observed_state(self) -> State:
        """Noise-free observed state of the vehicle."""
        return State.from_vector(self.x)

    def reference(self, t: float | None = None) -> RefPoint:
        """The scenario's reference at time t [s] (default: now)."""
        return self.config.scenario.reference(self.t if t is None else t)

    @property
    def quaternion(self) -> Array:
        """Attitude quaternion (w, x, y, z)."""
        return self.x[QUAT]
