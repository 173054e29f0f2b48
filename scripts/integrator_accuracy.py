"""Accuracy of the fixed-step RK4 integrator against a tight-tolerance reference, per sim_dt.

``python scripts/integrator_accuracy.py [--duration 20] [--plant-seed N] [--plant-seeds N ...]
[--stress-dither A ...] [--no-tau-check] [--no-closed-loop] [--out results/integrator_accuracy.md]``
(also writes the ``.json``; about 1 min on one core).

What is measured (issue 8, item 6): the position, attitude and rotor speed error of
:func:`quav_gym.dynamics.step_1` (RK4 with the quaternion renormalised after every sub-step) over one 20 s
default-task episode, for sim_dt = 0.5, 1, 2, 5 and 10 ms at the default ctrl_dt = 10 ms, against
``scipy.integrate.solve_ivp(method="DOP853", rtol=1e-10, atol=1e-12)`` on the same model
(:func:`quav_gym.dynamics.derivative_1`), and the wall time of ``step_1`` per simulated second.

Set-up (identical for every sim_dt and for the reference):

* Plant: the default task's realistic plant, ``get("default").plant_nominal("realistic")`` (tau_m = 10 ms,
  Omega_max = 400 rad/s, k_t = 0.25 N s/m), or with ``--plant-seed N`` one draw of the task's randomisation
  from ``numpy.random.default_rng(N)`` (N in 0..9999, training seeds only; this is not the plant the env
  draws for seed N, whose parameter stream is derived differently).
* Wind: the default task's wind at the top of its mean range, 6 m/s toward 45 deg, plus moderate Dryden
  turbulence at h = 5 m (:class:`quav_gym.wind.WindField`) realised from ``default_rng(0)`` on the 10 ms
  control grid and held over each control period. 10 ms is the only grid that every sim_dt divides *and*
  that ``step_1`` (which holds one wind sample over each RK4 sub-step) can reproduce exactly, so every run
  sees the very same piecewise-constant wind. No additive disturbance (the default task has none).
* Input: rotor speed commands [rad/s] (real actuators) held over each 10 ms control period. The sequence
  is recorded once from a closed-loop flight of the default helix (1 m radius, 1 rad/s, climbing 0.1 m/s
  from (1, 0, 5) m) under :class:`CascadeController` (PID position loop, geometric PD attitude loop, the
  nominal priority allocation :func:`quav_gym.motors.allocate_1`), integrated by RK4 at sim_dt = 0.5 ms,
  and then replayed **open loop** to every integrator. The open-loop plant is unstable (attitude and
  position are integrators), so errors are not corrected by feedback: this is the conservative measure,
  and the verdict uses it.
* Closed loop (second table): the same controller in the loop of each integrator and of the reference
  (the controller reads the state that integrator produced), i.e. the error a rollout under a smooth,
  stabilising policy would see.
* Robustness (``--plant-seeds``, default 0..4): the open-loop measurement repeated on randomised plants of
  training seeds, each with its own recorded sequence (same controller, same wind).
* Stress (``--stress-dither``): jerky, policy-like sequences: the recorded commands carry a uniform dither of
  +-A (default A = 10, 25, 50, 100 rad/s) per rotor and control step (``default_rng(DITHER_SEED)``), added
  inside the recording loop so the flight stays controlled, then replayed open loop like the main case.
* Motor-transient check (``--no-tau-check`` skips it): the open-loop error at the default sim_dt with the
  plant's tau_m set to 10, 20 and 40 ms, without and with the 50 rad/s dither.
* Initial state: on the reference at t = 0, at rest, level, rotors at the hover speed of the plant.
* Reference: DOP853 over each 10 ms interval of constant inputs separately, continuing from the previous
  interval's end (the inputs are discontinuous at the interval boundaries only). Its own accuracy is checked
  against a second reference at rtol = 1e-12, atol = 1e-14.

Errors are sampled at the 2000 control instants: position error |p - p_ref| [mm], attitude error = angle of
the relative rotation q_ref^* q [mrad] (both quaternions normalised), rotor speed error max_i |Omega_i -
Omega_i,ref| [rad/s]. RK4 stability of the motor mode: z = -sim_dt / tau_m must stay inside RK4's real
stability interval (-2.785, 0); the table lists z and the RK4 amplification factor R(z) against exp(z).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import itertools
import json
import math
import os
import pathlib
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

from quav_gym import scenarios
from quav_gym.dynamics import N_STATE, derivative_1, initial_state, step_1
from quav_gym.motors import allocate_1
from quav_gym.params import QuadParams, hover_rotor_speed
from quav_gym.randomize import sample_params
from quav_gym.reference import Trajectory
from quav_gym.rotation import quat_to_rotmat
from quav_gym.wind import WindField

Array = npt.NDArray[np.float64]

#: Control period of the default task [s].
CTRL_DT = 0.01
#: Integration steps compared [s]; each divides CTRL_DT.
SIM_DTS = (0.0005, 0.001, 0.002, 0.005, 0.01)
#: Integration step of the recorded closed-loop flight whose commands are replayed [s].
RECORD_DT = 0.0005
#: Position error bound of the verdict [m].
POS_TOL = 1e-3
#: Tolerances of the reference and of its self-check (rtol [-], atol [SI units of each state]).
REF_TOL = (1e-10, 1e-12)
CHECK_TOL = (1e-12, 1e-14)
#: Mean wind [m/s] and its direction (toward, from +x counter-clockwise) [rad]; turbulence seed.
WIND_MEAN = 6.0
WIND_DIR = 0.25 * math.pi
WIND_SEED = 0
#: Seed and half-widths [rad/s] of the command dither of the stress cases (jerky, policy-like sequences).
DITHER_SEED = 1
STRESS_DITHER = (10.0, 25.0, 50.0, 100.0)
#: Motor time constants [s] and dithers [rad/s] of the motor-transient check (at the default sim_dt only).
TAU_CHECK = (0.01, 0.02, 0.04)
TAU_CHECK_DITHER = (0.0, 50.0)
#: Training seeds of the randomised plants of the robustness table.
PLANT_SEEDS = (0, 1, 2, 3, 4)
#: Left end of RK4's real-axis stability interval (R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24, |R| <= 1).
RK4_STABILITY_LIMIT = -2.785


@dataclass(frozen=True)
class Setup:
    """Everything one episode needs, shared by all integrators.

    Attributes:
        plant: True plant parameters.
        nominal: What the controller is told (the task's controller parameters).
        reference: The trajectory the recording controller tracks.
        wind: Wind in E held over each control period [m/s], shape (n_ctrl, 3).
        x0: Initial state (17,).
        n_ctrl: Number of control periods.
        dither: Added to the recording controller's rotor speed commands (n_ctrl, 4) [rad/s] (zeros unless a
            jerky, policy-like command sequence is wanted).
    """

    plant: QuadParams
    nominal: QuadParams
    reference: Trajectory
    wind: Array
    x0: Array
    n_ctrl: int
    dither: Array

    @property
    def p(self) -> Array:
        """Flat parameter vector of the plant."""
        return self.plant.to_array()


def build_setup(duration: float = 20.0, plant_seed: int | None = None, dither: float = 0.0) -> Setup:
    """The default task's plant, wind and initial state (see the module docstring).

    Args:
        duration: Episode length [s], a multiple of CTRL_DT.
        plant_seed: None for the nominal realistic plant, else a training seed (0..9999) of one randomised draw.
        dither: Half-width of the uniform dither added to each recorded rotor speed command [rad/s]
            (from ``default_rng(DITHER_SEED)``).

    Returns:
        The set-up.
    """
    sc = scenarios.get("default")
    plant = sc.plant_nominal("realistic")
    if plant_seed is not None:
        if not 0 <= plant_seed <= 9999:
            raise ValueError(f"plant_seed must be a training seed in 0..9999, got {plant_seed}")
        assert sc.randomization is not None
        plant = sample_params(plant, sc.randomization, np.random.default_rng(plant_seed))
    n_ctrl = round(duration / CTRL_DT)
    wf = WindField(mean_speed=WIND_MEAN, direction=WIND_DIR, turbulence="moderate", altitude=5.0)
    wf.reset(np.random.default_rng(WIND_SEED), CTRL_DT)
    pos0 = sc.reference(0.0).pos
    wind = np.ascontiguousarray(wf.sample(0.0, n_ctrl, pos0))
    x0 = initial_state(pos=pos0, rotor_speeds=[hover_rotor_speed(plant)] * 4)
    dith = np.random.default_rng(DITHER_SEED).uniform(-dither, dither, (n_ctrl, 4))
    return Setup(plant=plant, nominal=sc.controller_params("realistic"), reference=sc.reference, wind=wind,
                 x0=x0, n_ctrl=n_ctrl, dither=dith)


class CascadeController:
    """PID position loop + geometric PD attitude loop + priority allocation, producing rotor speed commands.

    Only a means to a realistic, flying command sequence; deterministic in (t, x).

    Args:
        nominal: Parameters the controller is told (mass, inertia, rotor constants, Omega_max).
        reference: Trajectory to track.
        ctrl_dt: Control period [s] (integral action).
    """

    KP = 4.0  # 1/s^2, position
    KD = 3.6  # 1/s, velocity
    KI = 1.5  # 1/s^3, position integral (rejects the mean wind)
    W_ATT = 12.0  # rad/s, attitude natural frequency
    Z_ATT = 0.8  # attitude damping ratio

    def __init__(self, nominal: QuadParams, reference: Trajectory, ctrl_dt: float = CTRL_DT) -> None:
        self.p = nominal.to_array()
        self.m, self.g = nominal.m, nominal.g
        self.inertia = nominal.inertia
        self.reference = reference
        self.ctrl_dt = ctrl_dt
        self.integral = np.zeros(3)
        self._cmd = np.empty(4)
        self._real = np.empty(4)

    def __call__(self, t: float, x: Array) -> Array:
        """Rotor speed commands [rad/s] (4,) for state ``x`` at time ``t`` [s]."""
        r = self.reference(t)
        e, ev = r.pos - x[0:3], r.vel - x[3:6]
        self.integral = np.clip(self.integral + e * self.ctrl_dt, -2.0, 2.0)
        acc = r.acc + self.KP * e + self.KD * ev + self.KI * self.integral + np.array([0.0, 0.0, self.g])
        thrust_dir = acc / np.linalg.norm(acc)
        # Desired attitude: b_z along the thrust direction, heading r.yaw.
        xc = np.array([math.cos(r.yaw), math.sin(r.yaw), 0.0])
        yb = np.cross(thrust_dir, xc)
        yb /= np.linalg.norm(yb)
        rot_d = np.column_stack([np.cross(yb, thrust_dir), yb, thrust_dir])
        q = x[6:10] / np.linalg.norm(x[6:10])
        rot = quat_to_rotmat(q)
        err = rot_d.T @ rot - rot.T @ rot_d
        e_rot = 0.5 * np.array([err[2, 1], err[0, 2], err[1, 0]])
        omega = x[10:13]
        kr = self.inertia * self.W_ATT**2
        kw = self.inertia * 2.0 * self.Z_ATT * self.W_ATT
        torque = -kr * e_rot - kw * omega + np.cross(omega, self.inertia * omega)
        wrench = np.array([self.m * float(acc @ rot[:, 2]), *torque])
        allocate_1(wrench, self.p, self._cmd, self._real)
        return self._cmd.copy()


Advance = Callable[[Array, Array, Array], Array]


def rk4_advance(p: Array, sim_dt: float) -> Advance:
    """One control period of :func:`quav_gym.dynamics.step_1` at ``sim_dt`` [s] (the env's integrator)."""
    n_sub = round(CTRL_DT / sim_dt)
    if abs(n_sub * sim_dt - CTRL_DT) > 1e-12:
        raise ValueError(f"sim_dt {sim_dt} s does not divide ctrl_dt {CTRL_DT} s")
    dist = np.zeros(6)

    def advance(x: Array, u: Array, wind: Array) -> Array:
        xn = x.copy()
        step_1(xn, u, np.ascontiguousarray(np.broadcast_to(wind, (n_sub, 3))), dist, p, sim_dt)
        return xn

    return advance


def reference_advance(p: Array, rtol: float = REF_TOL[0], atol: float = REF_TOL[1]) -> Advance:
    """One control period of DOP853 with the inputs held, restarted at each period (no renormalisation)."""
    dist = np.zeros(6)

    def advance(x: Array, u: Array, wind: Array) -> Array:
        def rhs(_t: float, y: Array) -> Array:
            dy = np.empty(N_STATE)
            derivative_1(np.ascontiguousarray(y), u, wind, dist, p, dy)
            return dy

        sol = solve_ivp(rhs, (0.0, CTRL_DT), x, method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"reference integration failed: {sol.message}")
        return np.ascontiguousarray(sol.y[:, -1])

    return advance


def fly(setup: Setup, advance: Advance, commands: Array | None = None) -> tuple[Array, Array]:
    """Fly one episode: replay ``commands`` open loop, or close the loop with a fresh CascadeController.

    Args:
        setup: Episode set-up.
        advance: One control period of an integrator.
        commands: Rotor speed commands (n_ctrl, 4) [rad/s], or None for closed loop.

    Returns:
        (states at the control instants (n_ctrl + 1, 17), commands applied (n_ctrl, 4) [rad/s]).
    """
    ctrl = None if commands is not None else CascadeController(setup.nominal, setup.reference)
    xs = np.empty((setup.n_ctrl + 1, N_STATE))
    us = np.empty((setup.n_ctrl, 4))
    xs[0] = setup.x0
    for k in range(setup.n_ctrl):
        if ctrl is None:
            us[k] = commands[k]
        else:
            us[k] = np.clip(ctrl(k * CTRL_DT, xs[k]) + setup.dither[k], 0.0, setup.plant.omega_max)
        xs[k + 1] = advance(xs[k], np.ascontiguousarray(us[k]), np.ascontiguousarray(setup.wind[k]))
    return xs, us


def attitude_error(q: Array, q_ref: Array) -> Array:
    """Angle of the relative rotation q_ref^* q [rad] of quaternion arrays (..., 4) (normalised here)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q_ref = q_ref / np.linalg.norm(q_ref, axis=-1, keepdims=True)
    w = np.sum(q * q_ref, axis=-1)  # scalar part of q_ref^* q
    v = (q_ref[..., :1] * q[..., 1:] - q[..., :1] * q_ref[..., 1:]
         - np.cross(q_ref[..., 1:], q[..., 1:]))
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=-1), np.abs(w))


def errors(xs: Array, xs_ref: Array) -> dict[str, float]:
    """Error metrics of a trajectory against the reference (both (n, 17) at the control instants)."""
    pos = np.linalg.norm(xs[:, 0:3] - xs_ref[:, 0:3], axis=1)
    return {
        "pos_max_mm": float(pos.max() * 1e3),
        "pos_final_mm": float(pos[-1] * 1e3),
        "vel_max_mm_s": float(np.linalg.norm(xs[:, 3:6] - xs_ref[:, 3:6], axis=1).max() * 1e3),
        "att_max_mrad": float(attitude_error(xs[:, 6:10], xs_ref[:, 6:10]).max() * 1e3),
        "rotor_max_rad_s": float(np.abs(xs[:, 13:17] - xs_ref[:, 13:17]).max()),
    }


def flight_summary(setup: Setup, xs: Array) -> dict[str, float]:
    """How the reference flight went: lowest altitude [m], largest tilt [deg], largest helix error [m]."""
    rot = quat_to_rotmat(xs[:, 6:10] / np.linalg.norm(xs[:, 6:10], axis=1, keepdims=True))
    tilt = np.degrees(np.arccos(np.clip(rot[:, 2, 2], -1.0, 1.0)))
    ref = np.array([setup.reference(k * CTRL_DT).pos for k in range(xs.shape[0])])
    return {"min_z_m": float(xs[:, 2].min()), "max_tilt_deg": float(tilt.max()),
            "max_track_err_m": float(np.linalg.norm(xs[:, 0:3] - ref, axis=1).max()),
            "rotor_min_rad_s": float(xs[:, 13:17].min()), "rotor_max_rad_s": float(xs[:, 13:17].max())}


def step_1_wall_time(setup: Setup, commands: Array, sim_dts: Sequence[float], repeats: int = 7) -> list[float]:
    """Best-of-``repeats`` wall time of the open-loop ``step_1`` loop per simulated second [s/s], per sim_dt.

    The sim_dts are interleaved within each repeat so that load from other jobs hits them alike.
    """
    p = setup.p
    dist = np.zeros(6)
    us = [np.ascontiguousarray(u) for u in commands]
    winds = {dt: [np.ascontiguousarray(np.broadcast_to(w, (round(CTRL_DT / dt), 3))) for w in setup.wind]
             for dt in sim_dts}
    best = dict.fromkeys(sim_dts, math.inf)
    for _ in range(repeats):
        for dt in sim_dts:
            x = setup.x0.copy()
            t0 = time.perf_counter()
            for u, w in zip(us, winds[dt], strict=True):
                step_1(x, u, w, dist, p, dt)
            best[dt] = min(best[dt], time.perf_counter() - t0)
    return [best[dt] / (setup.n_ctrl * CTRL_DT) for dt in sim_dts]


def rk4_factor(z: float) -> float:
    """RK4 amplification factor R(z) of the test equation y' = lambda y, z = lambda h."""
    return 1.0 + z + z * z / 2.0 + z**3 / 6.0 + z**4 / 24.0


def run(duration: float = 20.0, sim_dts: Sequence[float] = SIM_DTS, plant_seed: int | None = None,
        closed_loop: bool = True, check_reference: bool = True, timing_repeats: int = 7,
        dither: float = 0.0, tau_m: float | None = None) -> dict[str, Any]:
    """Measure every sim_dt against the reference (the script's core).

    Args:
        duration: Episode length [s].
        sim_dts: Integration steps [s], each dividing CTRL_DT.
        plant_seed: None (nominal realistic plant) or a training seed of one randomised plant draw.
        closed_loop: Also run the closed-loop comparison.
        check_reference: Also integrate a tighter reference to bound the reference's own error.
        timing_repeats: Repeats of the step_1 wall-time measurement (best kept); 0 skips it.
        dither: Half-width of the uniform dither on the recorded rotor speed commands [rad/s].
        tau_m: Override of the plant's motor time constant [s] (the motor-transient check), or None.

    Returns:
        Plain-data results (see :func:`write_markdown` for the fields).
    """
    setup = build_setup(duration, plant_seed, dither)
    if tau_m is not None:
        setup = dataclasses.replace(setup, plant=setup.plant.replace(tau_m=tau_m))
    p = setup.p
    # Warm the compiled kernels so neither compilation nor cache loading is timed.
    rk4_advance(p, RECORD_DT)(setup.x0, setup.x0[13:17].copy(), setup.wind[0])
    t0 = time.perf_counter()
    _, commands = fly(setup, rk4_advance(p, RECORD_DT))
    xs_ref, _ = fly(setup, reference_advance(p), commands)
    ref_wall = time.perf_counter() - t0
    out: dict[str, Any] = {
        "duration_s": duration, "ctrl_dt_s": CTRL_DT, "record_dt_s": RECORD_DT, "plant_seed": plant_seed,
        "dither_rad_s": dither,
        "plant": setup.plant.to_dict(), "wind": {"mean_m_s": WIND_MEAN, "direction_rad": WIND_DIR,
                                                 "turbulence": "moderate", "altitude_m": 5.0, "seed": WIND_SEED,
                                                 "grid_s": CTRL_DT},
        "reference_tol": {"rtol": REF_TOL[0], "atol": REF_TOL[1]}, "reference_wall_s": ref_wall,
        "flight": flight_summary(setup, xs_ref), "open_loop": [], "closed_loop": [],
        "default_sim_dt_s": scenarios.get("default").sim_dt,
        "tau_m_half_range": float(scenarios.get("default").randomization.ranges.get("tau_m", 0.0))
        if scenarios.get("default").randomization is not None else 0.0,
    }
    xs_chk = None
    if check_reference:
        xs_chk, _ = fly(setup, reference_advance(p, *CHECK_TOL), commands)
        out["reference_check"] = {"rtol": CHECK_TOL[0], "atol": CHECK_TOL[1], **errors(xs_ref, xs_chk)}
    tau = setup.plant.tau_m
    for dt in sim_dts:
        xs, _ = fly(setup, rk4_advance(p, dt), commands)
        z = -dt / tau
        row = {"sim_dt_ms": dt * 1e3, "n_sub": round(CTRL_DT / dt), **errors(xs, xs_ref),
               "finite": bool(np.all(np.isfinite(xs))), "motor_z": z, "rk4_R": rk4_factor(z), "exp_z": math.exp(z),
               "wall_s_per_sim_s": None}
        if xs_chk is not None:
            row["pos_max_mm_vs_check"] = errors(xs, xs_chk)["pos_max_mm"]
        out["open_loop"].append(row)
    if timing_repeats:
        for row, wall in zip(out["open_loop"], step_1_wall_time(setup, commands, sim_dts, timing_repeats),
                             strict=True):
            row["wall_s_per_sim_s"] = wall
    verdict = [r["sim_dt_ms"] for r in out["open_loop"] if r["pos_max_mm"] < POS_TOL * 1e3]
    out["verdict_sim_dt_ms"] = max(verdict) if verdict else None
    if closed_loop:
        xs_cref, _ = fly(setup, reference_advance(p))
        for dt in sim_dts:
            xs, _ = fly(setup, rk4_advance(p, dt))
            out["closed_loop"].append({"sim_dt_ms": dt * 1e3, **errors(xs, xs_cref)})
    return out


def errors_only(res: dict[str, Any]) -> dict[str, float]:
    """Position and attitude error of the single open-loop row of a :func:`run` result."""
    (row,) = res["open_loop"]
    return {"pos_max_mm": row["pos_max_mm"], "att_max_mrad": row["att_max_mrad"]}


def _machine() -> dict[str, str]:
    cpu = platform.processor() or "unknown"
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "nproc": str(os.cpu_count()), "python": platform.python_version()}


def write_markdown(res: dict[str, Any], command: str) -> str:
    """Render the results as the Markdown report (table, set-up, machine, date, verdict)."""
    m, fl = res["machine"], res["flight"]
    pl = res["plant"]
    plant = ("nominal realistic plant of the default task" if res["plant_seed"] is None
             else f"randomised draw of training seed {res['plant_seed']}")
    lines = [
        "# Integrator accuracy: fixed-step RK4 against DOP853 (rtol 1e-10)", "",
        f"Command: `{command}`  ", f"Date: {res['date']}  ",
        f"Machine: {m['cpu']}, nproc = {m['nproc']} (shared), Python {m['python']}", "",
        "## Set-up", "",
        f"* Plant: {plant}: m = {pl['m']:.4g} kg, tau_m = {pl['tau_m'] * 1e3:.3g} ms, "
        f"Omega_max = {pl['omega_max']:.0f} rad/s, k_t = {pl['k_trans'][0]:.3g} N s/m.",
        f"* Wind: {res['wind']['mean_m_s']:g} m/s toward {math.degrees(res['wind']['direction_rad']):.0f} deg + "
        f"moderate Dryden at 5 m (seed {res['wind']['seed']}), piecewise constant on the 10 ms control grid, "
        "identical for every integrator.",
        f"* Input: rotor speed commands held over each {res['ctrl_dt_s'] * 1e3:g} ms control period, recorded "
        f"from a closed-loop flight of the default helix (PID/geometric cascade, nominal allocation) at sim_dt = "
        f"{res['record_dt_s'] * 1e3:g} ms and replayed open loop for {res['duration_s']:g} s. Reference flight: "
        f"lowest altitude {fl['min_z_m']:.2f} m, largest tilt {fl['max_tilt_deg']:.1f} deg, largest distance to "
        f"the helix {fl['max_track_err_m']:.2f} m, rotor speeds {fl['rotor_min_rad_s']:.0f}-"
        f"{fl['rotor_max_rad_s']:.0f} rad/s.",
        "* Reference: `solve_ivp(method=\"DOP853\", rtol=1e-10, atol=1e-12)` restarted on each interval of "
        f"constant input ({res['reference_wall_s']:.0f} s wall for recording + reference).",
    ]
    if "reference_check" in res:
        c = res["reference_check"]
        lines.append(f"* Reference self-check against rtol = {c['rtol']:g}, atol = {c['atol']:g}: max position "
                     f"difference {c['pos_max_mm'] * 1e3:.2g} um, attitude {c['att_max_mrad'] * 1e3:.2g} urad.")
    lines += [
        "* Errors sampled at the 10 ms control instants; attitude error = angle of q_ref^* q.", "",
        "## Open loop (fixed command sequence): the verdict's basis", "",
        "| sim_dt [ms] | sub-steps | max pos err [mm] | final pos err [mm] | max pos err vs rtol 1e-12 ref [mm] | "
        "max vel err [mm/s] | max att err [mrad] | max rotor err [rad/s] | step_1 wall [ms per sim s] | "
        "motor z = -dt/tau_m | RK4 R(z) / exp(z) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in res["open_loop"]:
        chk = f"{r['pos_max_mm_vs_check']:.3g}" if "pos_max_mm_vs_check" in r else "-"
        wall = "-" if r["wall_s_per_sim_s"] is None else f"{r['wall_s_per_sim_s'] * 1e3:.2f}"
        lines.append(f"| {r['sim_dt_ms']:g} | {r['n_sub']} | {r['pos_max_mm']:.3g} | {r['pos_final_mm']:.3g} | "
                     f"{chk} | {r['vel_max_mm_s']:.3g} | {r['att_max_mrad']:.3g} | {r['rotor_max_rad_s']:.3g} | "
                     f"{wall} | {r['motor_z']:.2f} | {r['rk4_R']:.4f} / "
                     f"{r['exp_z']:.4f} |")
    if res["closed_loop"]:
        lines += ["", "## Closed loop (same controller in the loop of each integrator and of the reference)", "",
                  "| sim_dt [ms] | max pos err [mm] | final pos err [mm] | max att err [mrad] | "
                  "max rotor err [rad/s] |", "|---:|---:|---:|---:|---:|"]
        for r in res["closed_loop"]:
            lines.append(f"| {r['sim_dt_ms']:g} | {r['pos_max_mm']:.3g} | {r['pos_final_mm']:.3g} | "
                         f"{r['att_max_mrad']:.3g} | {r['rotor_max_rad_s']:.3g} |")
    if res.get("plant_sweep"):
        dts = [r["sim_dt_ms"] for r in res["plant_sweep"][0]["open_loop"]]
        lines += ["", "## Robustness: randomised plants of training seeds (open loop, max pos err [mm])", "",
                  "Same wind and the same kind of command sequence, each recorded anew on the drawn plant.", "",
                  "| plant seed | tau_m [ms] | m [kg] | lowest z [m] | largest tilt [deg] | "
                  + " | ".join(f"{d:g} ms" for d in dts) + " |", "|---:|---:|---:|---:|---:|" + "---:|" * len(dts)]
        for sw in res["plant_sweep"]:
            cells = " | ".join(f"{r['pos_max_mm']:.3g}" for r in sw["open_loop"])
            lines.append(f"| {sw['plant_seed']} | {sw['plant']['tau_m'] * 1e3:.2f} | {sw['plant']['m']:.3f} | "
                         f"{sw['flight']['min_z_m']:.2f} | {sw['flight']['max_tilt_deg']:.1f} | {cells} |")
    if res.get("stress"):
        dts = [r["sim_dt_ms"] for r in res["stress"][0]["open_loop"]]
        lines += ["", "## Stress: jerky, policy-like commands (open loop, max pos err [mm])", "",
                  "Uniform dither of +-A per rotor and control step added to the recording controller's commands "
                  "(inside the loop, so the flight stays controlled), then replayed open loop like the main case.", "",
                  "| dither A [rad/s] | largest tilt [deg] | rotor speeds [rad/s] | "
                  + " | ".join(f"{d:g} ms" for d in dts) + " |", "|---:|---:|---:|" + "---:|" * len(dts)]
        for st in res["stress"]:
            sf = st["flight"]
            cells = " | ".join(f"{r['pos_max_mm']:.3g}" for r in st["open_loop"])
            lines.append(f"| {st['dither_rad_s']:g} | {sf['max_tilt_deg']:.1f} | {sf['rotor_min_rad_s']:.0f}-"
                         f"{sf['rotor_max_rad_s']:.0f} | {cells} |")
    if res.get("tau_check"):
        tc = res["tau_check"]
        dith = sorted({r["dither_rad_s"] for r in tc})
        taus = sorted({r["tau_m_s"] for r in tc})
        cell = {(r["tau_m_s"], r["dither_rad_s"]): r["pos_max_mm"] for r in tc}
        lines += ["", f"## Motor-transient check (open loop, sim_dt = {tc[0]['sim_dt_ms']:g} ms, max pos err [mm])",
                  "", "The same measurement with the plant's tau_m overridden (sequence recorded anew).", "",
                  "| tau_m [ms] | " + " | ".join(f"dither {d:g} rad/s" for d in dith) + " |",
                  "|---:|" + "---:|" * len(dith)]
        for tau in taus:
            lines.append(f"| {tau * 1e3:g} | " + " | ".join(f"{cell[(tau, d)]:.3g}" for d in dith) + " |")
    lines += ["", "## Verdict", "", *verdict_lines(res), "", "## Caveats", "", *CAVEATS, ""]
    return "\n".join(lines)


#: Qualitative caveats of the measurement (the numbers are in the tables above them).
CAVEATS = (
    "* The verdict uses the open-loop replay of a smooth controller's commands. The open-loop plant is unstable, "
    "so this is conservative against closed-loop rollouts (second table), but not against jerkier commands.",
    "* The error grows with the size of the command steps (stress table), and falls steeply with a slower motor "
    "(motor-transient check): the first-order motor step response after each new command is a dominant error "
    "source, resolved by only tau_m / sim_dt sub-steps. A policy whose rotor commands jump by tens of rad/s from "
    "one control step to the next can exceed 1 mm of open-loop drift at sim_dt = 1 ms over 20 s.",
    "* Wind is held on the 10 ms control grid so that every integrator sees the same input; the env samples it "
    "on the sim_dt grid instead. Either way each RK4 sub-step integrates a constant-input ODE, so the truncation "
    "error is of the same kind; only one wind realisation (seed 0, 6 m/s, the top of the default range) is used.",
    "* The recording controller is this script's own PID/geometric cascade, not a registry baseline or an agent.",
    "* Wall times: best of 7 (sim_dts interleaved) on a 2-core machine shared with other jobs, one Python call "
    "of step_1 per control step (the env's pattern); read them as ratios, not absolute costs.",
)


def verdict_lines(res: dict[str, Any]) -> list[str]:
    """The verdict paragraph: cheapest sim_dt below POS_TOL, the default-keeping rule, stability, closed loop."""
    tol_mm = POS_TOL * 1e3
    rows = res["open_loop"]
    by_dt = {r["sim_dt_ms"]: r for r in rows}
    v = res["verdict_sim_dt_ms"]
    out: list[str] = [
        f"* Cheapest sim_dt with a max open-loop position error below {tol_mm:g} mm over {res['duration_s']:g} s "
        + (f"(nominal plant): **{v:g} ms** ({by_dt[v]['pos_max_mm']:.3g} mm)." if v is not None
              else "(nominal plant): none.")]
    passing = [r["sim_dt_ms"] for r in rows]
    for sw in res.get("plant_sweep", []):
        ok = {r["sim_dt_ms"] for r in sw["open_loop"] if r["pos_max_mm"] < tol_mm}
        passing = [d for d in passing if d in ok]
    if res.get("plant_sweep"):
        seeds = ", ".join(str(sw["plant_seed"]) for sw in res["plant_sweep"])
        worst = {d: max(r["pos_max_mm"] for sw in res["plant_sweep"] for r in sw["open_loop"]
                        if r["sim_dt_ms"] == d) for d in by_dt}
        both = max(passing) if passing else None
        best = {d: min(r["pos_max_mm"] for sw in res["plant_sweep"] for r in sw["open_loop"]
                       if r["sim_dt_ms"] == d) for d in by_dt}
        coarser = [d for d in sorted(by_dt) if both is not None and d > both]
        out.append(f"* Over the randomised plants (seeds {seeds}) as well: "
                   + (f"**{both:g} ms** (worst {max(worst[both], by_dt[both]['pos_max_mm']):.3g} mm)"
                      if both is not None else "none")
                   + ("; coarser steps: " + ", ".join(f"{d:g} ms: {best[d]:.3g}-{worst[d]:.3g} mm" for d in coarser)
                      if coarser else "") + ".")
    for stress in res.get("stress", []):
        st = stress["open_loop"]
        ok = [r for r in st if r["pos_max_mm"] < tol_mm]
        out.append(f"* Jerky commands (+-{stress['dither_rad_s']:g} rad/s dither): "
                   + (f"cheapest passing sim_dt {max(r['sim_dt_ms'] for r in ok):g} ms" if ok else "none passes")
                   + " (" + ", ".join(f"{r['sim_dt_ms']:g} ms: {r['pos_max_mm']:.3g} mm" for r in st) + ").")
    default_ms = res["default_sim_dt_s"] * 1e3
    if default_ms in by_dt:
        e = by_dt[default_ms]["pos_max_mm"]
        keep = e < tol_mm
        out.append(f"* Rule (keep the default only if below {tol_mm:g} mm, else the cheapest passing setting): the "
                   f"default sim_dt = {default_ms:g} ms has {e:.3g} mm, so it is "
                   + ("**kept**." if keep else f"**replaced by {v:g} ms**." if v is not None else "not justified."))
    def orders(key: str) -> str:
        return ", ".join(f"{a['sim_dt_ms']:g}->{b['sim_dt_ms']:g} ms: "
                         f"{math.log(b[key] / a[key]) / math.log(b['sim_dt_ms'] / a['sim_dt_ms']):.1f}"
                         for a, b in itertools.pairwise(rows))

    line = f"* Observed order of the max position error between consecutive sim_dt: {orders('pos_max_mm')}"
    if all("pos_max_mm_vs_check" in r for r in rows):
        line += f"; against the rtol 1e-12 reference: {orders('pos_max_mm_vs_check')}"
    out.append(line + " (RK4: 4; the 0.5 ms row is within a few um of the rtol 1e-10 reference's own error).")
    tau_ms = res["plant"]["tau_m"] * 1e3
    tau_min_ms = tau_ms * (1.0 - res["tau_m_half_range"])
    unstable = [r["sim_dt_ms"] for r in rows if not r["finite"] or abs(r["rk4_R"]) >= 1.0]
    probe = [r for r in rows if r["sim_dt_ms"] in (2.0, 5.0)]
    factors = ", ".join(f"{r['sim_dt_ms']:g} ms: {r['rk4_R']:.4f} vs {r['exp_z']:.4f}" for r in probe)
    rotor = ", ".join(f"{r['sim_dt_ms']:g} ms: {r['rotor_max_rad_s']:.2g} rad/s" for r in probe)
    z_worst = -max(by_dt) / tau_min_ms
    out.append(f"* Stability with tau_m = {tau_ms:g} ms: RK4's motor-mode factor R(z) against exp(z) is {factors}; "
               f"max rotor speed error {rotor}. z = -sim_dt / tau_m stays inside RK4's real stability interval "
               f"({RK4_STABILITY_LIMIT}, 0) even for the smallest randomised tau_m = {tau_min_ms:.1f} ms at "
               f"{max(by_dt):g} ms (z = {z_worst:.2f}). "
               + ("Every run stays finite: RK4 is stable at every sim_dt tested." if not unstable
                  else f"Unstable: {', '.join(f'{d:g} ms' for d in unstable)}."))
    if res["closed_loop"]:
        cl = {r["sim_dt_ms"]: r["pos_max_mm"] for r in res["closed_loop"]}
        out.append("* Closed loop, the feedback removes almost all of it: max position error "
                   + ", ".join(f"{d:g} ms: {e:.2g} mm" for d, e in cl.items())
                   + ". The open-loop replay (unstable plant, errors never corrected) is the conservative bound.")
    return out


def main(argv: Sequence[str] | None = None) -> None:
    """Run the measurement and write the Markdown and JSON results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="episode length [s]")
    ap.add_argument("--plant-seed", type=int, default=None, help="training seed (0..9999) of a randomised plant")
    ap.add_argument("--plant-seeds", type=int, nargs="*", default=list(PLANT_SEEDS),
                    help="training seeds (0..9999) of randomised plants for the robustness table")
    ap.add_argument("--stress-dither", type=float, nargs="*", default=list(STRESS_DITHER),
                    help="half-widths [rad/s] of the command dither of the stress cases (none: skip)")
    ap.add_argument("--no-tau-check", dest="tau_check", action="store_false",
                    help="skip the motor-transient check (tau_m = 10, 20, 40 ms at the default sim_dt)")
    ap.add_argument("--no-closed-loop", action="store_true", help="skip the closed-loop comparison")
    ap.add_argument("--out", default="results/integrator_accuracy.md")
    args = ap.parse_args(argv)
    res = run(args.duration, plant_seed=args.plant_seed, closed_loop=not args.no_closed_loop)
    res["plant_sweep"] = [
        {k: v for k, v in run(args.duration, plant_seed=seed, closed_loop=False, check_reference=False,
                              timing_repeats=0).items() if k in ("plant_seed", "plant", "flight", "open_loop")}
        for seed in args.plant_seeds]
    res["stress"] = [
        {k: v for k, v in run(args.duration, plant_seed=args.plant_seed, closed_loop=False, check_reference=False,
                              timing_repeats=0, dither=d).items() if k in ("dither_rad_s", "flight", "open_loop")}
        for d in args.stress_dither]
    dt0 = scenarios.get("default").sim_dt
    res["tau_check"] = [
        {"tau_m_s": tau, "dither_rad_s": d, "sim_dt_ms": dt0 * 1e3,
         **errors_only(run(args.duration, sim_dts=(dt0,), plant_seed=args.plant_seed, closed_loop=False,
                           check_reference=False, timing_repeats=0, dither=d, tau_m=tau))}
        for tau in TAU_CHECK for d in TAU_CHECK_DITHER] if args.tau_check else []
    res["machine"] = _machine()
    res["date"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    command = "python scripts/integrator_accuracy.py " + " ".join(sys.argv[1:] if argv is None else argv)
    text = write_markdown(res, command.strip())
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    out.with_suffix(".json").write_text(json.dumps(res, indent=2) + "\n")
    print(text)


if __name__ == "__main__":
    main()
