"""The batched simulation engine: N vehicles of one scenario, the whole control step in one compiled call.

:class:`Engine` owns a batch of N vehicles as arrays with a leading batch axis (Brax's pipeline/env split):
dynamics state (N, 17), plant parameters (N, P), Dryden filter states and noise, disturbance and schedule
tables, step counters, the previous action, and the outputs of the last step (observation, reward and its
terms, termination code, wind, wrench, saturation flags). :meth:`Engine.step` runs, for every vehicle at once
in compiled code (numba, parallel over vehicles): the parameter schedule, the priority mixer or rotor command,
mean wind + shear + gusts + Dryden turbulence on every sub-step, the book disturbance, the RK4 sub-steps,
termination, every reward term and the observation encoding. Nothing on that path is per-vehicle Python.

What is tabulated at construction or reset, so the step only indexes it:

* the reference and its preview on the control grid (one table for the batch: every vehicle flies the same
  scenario), extended on demand if an episode runs past the horizon;
* time-dependent book disturbances and parameter schedules, per vehicle on the control grid (only for the
  scenarios that have them);
* the standard-normal driving noise of each vehicle's Dryden filters and sensor noise, drawn from that
  vehicle's own generators in blocks of :data:`NOISE_BLOCK` rows ahead of use (a stream's values do not depend
  on how it is split into blocks, so the rollout is the same bit for bit whatever N is).

Reset is per vehicle: each vehicle's episode is drawn from its own ``numpy.random.Generator`` (the env's
``np_random`` for the single env, one per sub-env for the vector env), split into five independent streams in
a fixed order: plant parameters, initial state, wind, disturbance, sensor noise.

:class:`quav_gym.env.QuavWindEnv` is this engine at N = 1 and :class:`quav_gym.vector.QuavWindVectorEnv` the
engine at N; neither adds physics or episode logic of its own.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit, prange

from quav_gym import checks, interface
from quav_gym.disturbances import NoDisturbance
from quav_gym.dynamics import DIVERGENCE_REASONS, WORK, divergence_code_1, initial_state, substeps
from quav_gym.motors import allocate_1, mix_1
from quav_gym.params import P_IDEAL, P_OMEGA_MAX, Preset, QuadParams, hover_rotor_speed
from quav_gym.randomize import ParamSchedule, RandomizationSpec, sample_params
from quav_gym.reward import TERMS, RewardWeights, reward_terms_1, weight_vector
from quav_gym.rotation import body_to_euler_rates_1, quat_to_euler_1
from quav_gym.scenarios.base import Scenario, WindSpec
from quav_gym.wind import (
    SHEAR_Z_MIN,
    Gust,
    WindField,
    dryden_filters,
    stationary_state,
    turbulence_setting,
)

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Position error beyond which strict tasks terminate [m].
MAX_POS_ERROR = 5.0
#: Termination codes -> reasons (``info["termination"]``); 0 is "not terminated".
TERM_GROUND, TERM_POSITION_ERROR = 4, 5
REASONS: tuple[str, ...] = (*DIVERGENCE_REASONS, "ground", "position_error")
#: Rows of standard-normal noise drawn ahead per vehicle and stream (memory: N x 2 blocks x width x 8 bytes).
NOISE_BLOCK = 1024
#: Plant fields a ``plant_factors`` option may scale.
SCALABLE = tuple(f.name for f in dataclasses.fields(QuadParams) if f.name not in ("ideal_actuators", "rot_drag_book"))
#: Per-vehicle reset options and what they hold.
RESET_OPTIONS = ("wind_mean", "wind_dir", "turbulence", "plant_factors", "init_pos", "init_euler", "init_vel")
#: Units of the initial-state reset options (three numbers each).
_INIT_UNITS = {"init_pos": "m", "init_euler": "rad", "init_vel": "m/s"}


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

    @property
    def max_episode_steps(self) -> int:
        """Control steps of one episode."""
        return max(1, round(self.episode_s / self.ctrl_dt))


class NormalStream:
    """Standard-normal rows of fixed width per vehicle, drawn from each vehicle's own generator ahead of use.

    Rows are kept in a ring of two blocks of :data:`NOISE_BLOCK` rows; ``ensure`` refills the consumed block
    of the vehicles that need more than they have. The compiled step reads row ``used % (2 * NOISE_BLOCK)``
    and increments ``used``.
    """

    def __init__(self, n: int, width: int) -> None:
        self.width = width
        self.buf = np.zeros((n, 2 * NOISE_BLOCK, width))
        self.used = np.zeros(n, dtype=np.int64)
        self.made = np.zeros(n, dtype=np.int64)
        self.rngs: list[np.random.Generator | None] = [None] * n

    def start(self, row: int, rng: np.random.Generator) -> None:
        """Begin a new stream for ``row`` from ``rng`` (nothing is drawn until needed)."""
        self.rngs[row] = rng
        self.used[row] = 0
        self.made[row] = 0

    def ensure(self, rows: IntArray, need: int) -> None:
        """Make at least ``need`` unread rows available for every vehicle in ``rows``."""
        short = rows[self.made[rows] - self.used[rows] < need]
        for b in short.tolist():
            rng = self.rngs[b]
            if rng is None:
                raise RuntimeError("NormalStream: row used before start()")
            while self.made[b] - self.used[b] < need:
                start = self.made[b] % (2 * NOISE_BLOCK)
                self.buf[b, start:start + NOISE_BLOCK] = rng.standard_normal((NOISE_BLOCK, self.width))
                self.made[b] += NOISE_BLOCK


# ---------------------------------------------------------------------------------------------------- kernels
@njit(cache=True)
def wind_at(mean: Array, shear: float, frame: Array, turb_on: bool, c: Array, xf: Array, gusts: Array,
            t: float, out: Array) -> None:
    """Write the wind (3,) in E [m/s] at time t [s] into ``out``.

    It is the Dryden output of filter state ``xf`` rotated by ``frame``, plus the 1-cosine gusts (rows t_start,
    duration, A_x, A_y, A_z), plus the mean wind times the shear factor.
    """
    for i in range(3):
        out[i] = 0.0
    if turb_on:
        o0 = c[0, 0] * xf[0, 0] + c[0, 1] * xf[0, 1]
        o1 = c[1, 0] * xf[1, 0] + c[1, 1] * xf[1, 1]
        o2 = c[2, 0] * xf[2, 0] + c[2, 1] * xf[2, 1]
        for i in range(3):
            out[i] = frame[i, 0] * o0 + frame[i, 1] * o1 + frame[i, 2] * o2
    for g in range(gusts.shape[0]):
        s = (t - gusts[g, 0]) / gusts[g, 1]
        if 0.0 <= s <= 1.0:
            shape = 0.5 * (1.0 - math.cos(2.0 * math.pi * s))
            for i in range(3):
                out[i] += shape * gusts[g, 2 + i]
    for i in range(3):
        out[i] = out[i] + mean[i] * shear


@njit(cache=True)
def _advance_filter(ad: Array, bd: Array, xf: Array, xi: Array) -> None:
    """x_{k+1} = Ad x_k + Bd xi_k for the three Dryden filters."""
    for i in range(3):
        x0 = xf[i, 0]
        x1 = xf[i, 1]
        e = xi[i]
        xf[i, 0] = ad[i, 0, 0] * x0 + ad[i, 0, 1] * x1 + bd[i, 0] * e
        xf[i, 1] = ad[i, 1, 0] * x0 + ad[i, 1, 1] * x1 + bd[i, 1] * e


@njit(cache=True)
def shear_factor(z: float, alpha: float, z_ref: float) -> float:
    """Power-law shear (max(z, SHEAR_Z_MIN) / z_ref)^alpha of the mean wind at height z [m] (1 without shear)."""
    if alpha == 0.0:
        return 1.0
    return (max(z, SHEAR_Z_MIN) / z_ref) ** alpha


@njit(cache=True)
def observe_1(x: Array, ref: Array, preview: Array, noise: Array, sigma: float, scales: Array,
              meas: Array, obs: npt.NDArray[np.float32]) -> None:
    """Measured state of ``x`` (plus ``sigma * noise`` when sigma > 0) encoded with the reference into ``obs``.

    ``meas`` (15,) receives the noise-free position, velocity, Euler angles, Euler rates and body rates.
    """
    for i in range(6):
        meas[i] = x[i]
    quat_to_euler_1(x[6:10], meas[6:9])
    body_to_euler_rates_1(meas[6:9], x[10:13], meas[9:12])
    for i in range(3):
        meas[12 + i] = x[10 + i]
    if sigma > 0.0:
        noisy = np.empty(15)
        for i in range(15):
            noisy[i] = meas[i] + sigma * noise[i]
        interface.encode_1(noisy, x[13:17], ref, preview, scales, obs)
    else:
        interface.encode_1(meas, x[13:17], ref, preview, scales, obs)


@njit(cache=True)
def _step_one(b: int, inputs: tuple, flags: tuple, state: tuple, tables: tuple, wind: tuple,  # type: ignore[type-arg]
              out: tuple) -> None:  # type: ignore[type-arg]
    """One control step of vehicle ``b`` (see the module docstring); writes its output rows.

    The arguments are tuples so that the serial and the parallel batch loops below pass them through
    unchanged: inputs (cmd, action), flags (cmd_is_wrench, has_dist, has_sched, strict, sigma, sim_dt, n_sub,
    alpha, z_ref, max_err2), state (x, p, k, prev_action), tables (p_nom, ref_tab, prev_tab, dist_tab, sched_tab,
    gusts, scales, weights), wind (mean, frame, turb_on, ad, bd, c, xf, tbuf, tused, obuf, oused) and out (work,
    obs, rew, code, terms, wind_last, dist_last, wrench, sat, euler).
    """
    cmd, action = inputs
    cmd_is_wrench, has_dist, has_sched, strict, sigma, sim_dt, n_sub, alpha, z_ref, max_err2 = flags
    x, p, k, prev_action = state
    p_nom, ref_tab, prev_tab, dist_tab, sched_tab, gusts, scales, weights = tables
    mean, frame, turb_on, ad, bd, c, xf, tbuf, tused, obuf, oused = wind
    work, obs, rew, code, terms, wind_last, dist_last, wrench, sat, euler = out
    ring_t = tbuf.shape[1]
    ring_o = obuf.shape[1]
    w = work[b]
    u = w[0:4]
    tmp = w[4:8]
    dvec = w[8:14]
    wseq = w[14:14 + 3 * n_sub].reshape((n_sub, 3))
    meas = w[14 + 3 * n_sub:29 + 3 * n_sub]
    rk = w[29 + 3 * n_sub:29 + 3 * n_sub + WORK]
    xb = x[b]
    pb = p[b]
    kk = k[b]
    if has_sched:
        for i in range(pb.shape[0]):
            pb[i] = sched_tab[b, kk, i]
    ideal = pb[P_IDEAL] > 0.5
    # Command -> rotor speed command (real actuators) or applied wrench (ideal actuators).
    sat[b] = 0
    if cmd_is_wrench:
        if ideal:
            for i in range(4):
                u[i] = cmd[b, i]
        else:
            # The flight controller's mixer only knows the nominal coefficients.
            sat[b] = allocate_1(cmd[b], p_nom, u, tmp)
    elif ideal:
        for i in range(4):
            tmp[i] = max(cmd[b, i], 0.0)
        mix_1(tmp, pb, u)
    else:
        for i in range(4):
            u[i] = min(max(cmd[b, i], 0.0), pb[P_OMEGA_MAX])
    # Wind on every sub-step (shear at the height at the start of the step), turbulence advanced.
    shear = shear_factor(xb[2], alpha, z_ref)
    for s in range(n_sub):
        idx = kk * n_sub + s
        wind_at(mean[b], shear, frame[b], turb_on[b], c[b], xf[b], gusts, idx * sim_dt, wseq[s])
        if turb_on[b]:
            _advance_filter(ad[b], bd[b], xf[b], tbuf[b, tused[b] % ring_t])
            tused[b] += 1
    if has_dist:
        for i in range(6):
            dvec[i] = dist_tab[b, kk, i]
    else:
        for i in range(6):
            dvec[i] = 0.0
    substeps(xb, u, wseq, dvec, pb, sim_dt, rk)
    kk += 1
    k[b] = kk
    if ideal:
        for i in range(4):
            wrench[b, i] = u[i]
    else:
        mix_1(xb[13:17], pb, wrench[b])
    for i in range(3):
        wind_last[b, i] = wseq[n_sub - 1, i]
    for i in range(6):
        dist_last[b, i] = dvec[i]
    # Termination.
    ref = ref_tab[kk]
    cd = divergence_code_1(xb)
    if cd == 0 and strict:
        if xb[2] < 0.0:
            cd = TERM_GROUND
        else:
            e0, e1, e2 = xb[0] - ref[0], xb[1] - ref[1], xb[2] - ref[2]
            if e0 * e0 + e1 * e1 + e2 * e2 > max_err2:
                cd = TERM_POSITION_ERROR
    code[b] = cd
    crashed = cd != 0
    pe = tmp[0:3]
    ve = w[8:11]
    if cd == 1:
        # Nothing about a non-finite state is meaningful: zero observation and errors, tilt pi, crash penalty.
        for i in range(3):
            pe[i] = 0.0
            ve[i] = 0.0
            euler[b, i] = math.nan
        rew[b] = reward_terms_1(pe, ve, math.pi, 0.0, action[b], prev_action[b], True, weights, terms[b])
        for i in range(obs.shape[1]):
            obs[b, i] = 0.0
    else:
        noise = obuf[b, oused[b] % ring_o] if sigma > 0.0 else obuf[0, 0]
        observe_1(xb, ref, prev_tab[kk], noise, sigma, scales, meas, obs[b])
        if sigma > 0.0:
            oused[b] += 1
        for i in range(3):
            pe[i] = xb[i] - ref[i]
            ve[i] = xb[3 + i] - ref[3 + i]
            euler[b, i] = meas[6 + i]
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (xb[7] * xb[7] + xb[8] * xb[8]))))
        two_pi = 2.0 * math.pi
        yaw_err = meas[8] - ref[9]
        yaw_err = yaw_err - two_pi * np.rint(yaw_err / two_pi)
        rew[b] = reward_terms_1(pe, ve, tilt, yaw_err, action[b], prev_action[b], crashed, weights, terms[b])
    for i in range(4):
        prev_action[b, i] = action[b, i]


@njit(cache=True)
def _step_serial(rows: IntArray, inputs: tuple, flags: tuple, state: tuple, tables: tuple, wind: tuple,  # type: ignore[type-arg]
                 out: tuple) -> None:  # type: ignore[type-arg]
    """:func:`_step_one` for every vehicle in ``rows``, in this thread (small batches, the single env)."""
    for j in range(rows.shape[0]):
        _step_one(rows[j], inputs, flags, state, tables, wind, out)


@njit(cache=True, parallel=True)
def _step_parallel(rows: IntArray, inputs: tuple, flags: tuple, state: tuple, tables: tuple, wind: tuple,  # type: ignore[type-arg]
                   out: tuple) -> None:  # type: ignore[type-arg]
    """:func:`_step_one` for every vehicle in ``rows``, spread over numba's threads.

    Vehicles are independent, so the result does not depend on the number of threads.
    """
    for j in prange(rows.shape[0]):
        _step_one(rows[j], inputs, flags, state, tables, wind, out)


#: Batches at least this large are stepped on all of numba's threads (below, thread start-up costs more).
PARALLEL_MIN = 64


# ------------------------------------------------------------------------------------------------------ engine
def _draw(value: float | tuple[float, float] | None, rng: np.random.Generator, default: tuple[float, float]) -> float:
    if value is None:
        return float(rng.uniform(*default))
    if isinstance(value, (tuple, list)):
        return float(rng.uniform(value[0], value[1]))
    return float(value)


class Engine:
    """N vehicles of one :class:`SimConfig`, stepped together.

    Args:
        config: The simulation.
        n: Number of vehicles, >= 1.
        reward_weights: Weights of the reward terms.

    Attributes (arrays with a leading axis of N; read them, do not resize them):
        x: Dynamics state (N, 17), see :mod:`quav_gym.dynamics`.
        k: Control steps since each vehicle's reset.
        obs: Observation of the last step or reset (N, OBS_DIM) float32.
        reward: Reward of the last step (N,); terms: its terms (N, len(TERMS)) in :data:`quav_gym.reward.TERMS` order.
        code: Termination code of the last step (N,), see :data:`REASONS`.
        wind: Wind at the last sub-step (N, 3) [m/s]; disturbance: (N, 6); wrench: wrench on the body at the
            end of the step (N, 4) [N, N m]; sat: mixer saturation flags (N,); euler: true Euler angles (N, 3).
        nominal: Nominal parameters (what controllers and the action mapping use).
        plants: True plant parameters of each vehicle's episode (at reset).
        winds: Each vehicle's :class:`~quav_gym.wind.WindField` of its episode.
    """

    def __init__(self, config: SimConfig, n: int = 1, reward_weights: RewardWeights | None = None) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n (number of vehicles) must be an integer >= 1, got {n!r}")
        n = int(n)
        self.config, self.n = config, n
        sc = config.scenario
        self.scenario = sc
        self.nominal: QuadParams = sc.controller_params(config.preset)
        self._p_nom = self.nominal.to_array()
        base = sc.plant_nominal(config.preset)
        self._plant_base = base.scaled(**sc.plant_factors) if sc.plant_factors else base
        self.weights = weight_vector(reward_weights or RewardWeights())
        self.n_sub = config.n_sub
        n_p = self._p_nom.size
        self.x = np.zeros((n, 17))
        self.p = np.tile(self._plant_base.to_array(), (n, 1))
        self.k = np.zeros(n, dtype=np.int64)
        self.prev_action = np.zeros((n, 4))
        self.plants: list[QuadParams] = [self._plant_base] * n
        self.winds: list[WindField] = [WindField() for _ in range(n)]
        # Wind state.
        spec = config.wind
        self._alpha = float(spec.shear_exponent) if spec else 0.0
        self._z_ref = float(spec.shear_ref) if spec else 5.0
        self._gust_objs = tuple(Gust(**g) for g in spec.gusts) if spec else ()
        self._gusts = np.array([[g.t_start, g.duration, *g.amplitude] for g in self._gust_objs],
                               dtype=np.float64).reshape(-1, 5)
        self._mean = np.zeros((n, 3))
        self._frame = np.tile(np.eye(3), (n, 1, 1))
        self._turb_on = np.zeros(n, dtype=bool)
        self._ad = np.zeros((n, 3, 2, 2))
        self._bd = np.zeros((n, 3, 2))
        self._c = np.zeros((n, 3, 2))
        self._xf = np.zeros((n, 3, 2))
        self._turb = NormalStream(n, 3)
        self._sigma = float(config.obs_noise)
        self._onoise = NormalStream(n if self._sigma > 0 else 1, 15)
        # Disturbance and parameter schedule, tabulated per vehicle on the control grid (only if present).
        self._has_dist = not isinstance(sc.disturbance, NoDisturbance)
        self._has_sched = sc.param_schedule is not None
        self._dist_objs = [copy.deepcopy(sc.disturbance) for _ in range(n)] if self._has_dist else []
        self._sched_objs: list[ParamSchedule] = (
            [copy.deepcopy(sc.param_schedule) for _ in range(n)] if sc.param_schedule is not None else [])
        self._horizon = config.max_episode_steps
        rows_t = self._horizon + 1
        self._dist_tab = np.zeros((n, rows_t, 6) if self._has_dist else (1, 1, 6))
        self._sched_tab = np.zeros((n, rows_t, n_p) if self._has_sched else (1, 1, n_p))
        self._ref_tab = np.zeros((0, interface.REF_DIM))
        self._prev_tab = np.zeros((0, 3 * interface.PREVIEW_N))
        self._extend_reference(rows_t)
        # Outputs and scratch.
        self.obs = np.zeros((n, interface.OBS_DIM), np.float32)
        self.reward = np.zeros(n)
        self.terms = np.zeros((n, len(TERMS)))
        self.code = np.zeros(n, dtype=np.int64)
        self.wind = np.zeros((n, 3))
        self.disturbance = np.zeros((n, 6))
        self.wrench = np.zeros((n, 4))
        self.sat = np.zeros(n, dtype=np.int64)
        self.euler = np.zeros((n, 3))
        self._work = np.zeros((n, 29 + 3 * self.n_sub + WORK))
        self._cmd = np.zeros((n, 4))
        self._all = np.arange(n, dtype=np.int64)

    # ------------------------------------------------------------------ tables
    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.config.ctrl_dt

    @property
    def plant_base(self) -> QuadParams:
        """The scenario's true plant before randomisation (the centre of the per-episode draws)."""
        return self._plant_base

    @property
    def t(self) -> Array:
        """Time since each vehicle's reset [s] (N,)."""
        return np.asarray(self.k * self.config.ctrl_dt, dtype=np.float64)

    def _extend_reference(self, rows: int) -> None:
        """Tabulate the reference and its preview on the control grid for steps 0..rows-1."""
        start = self._ref_tab.shape[0]
        if rows <= start:
            return
        traj = self.scenario.reference
        dt = self.config.ctrl_dt
        ref = np.zeros((rows, interface.REF_DIM))
        prev = np.zeros((rows, 3 * interface.PREVIEW_N))
        ref[:start], prev[:start] = self._ref_tab, self._prev_tab
        for i in range(start, rows):
            t = i * dt
            ref[i] = interface.ref_row(traj(t))
            prev[i] = np.ravel([traj.position(t + (j + 1) * interface.PREVIEW_DT) for j in range(interface.PREVIEW_N)])
        self._ref_tab, self._prev_tab = ref, prev

    def _extend_rows(self, rows: int) -> None:
        """Grow every control-grid table to ``rows`` steps (episodes run past the horizon without a TimeLimit)."""
        rows = max(rows, 2 * self._ref_tab.shape[0])
        self._extend_reference(rows)
        if self._has_dist:
            old = self._dist_tab
            self._dist_tab = np.zeros((self.n, rows, 6))
            self._dist_tab[:, :old.shape[1]] = old
            for b in range(self.n):
                self._fill_dist(b, old.shape[1])
        if self._has_sched:
            old = self._sched_tab
            self._sched_tab = np.zeros((self.n, rows, old.shape[2]))
            self._sched_tab[:, :old.shape[1]] = old
            for b in range(self.n):
                self._fill_sched(b, old.shape[1])

    def _fill_dist(self, b: int, start: int) -> None:
        d, dt = self._dist_objs[b], self.config.ctrl_dt
        for i in range(start, self._dist_tab.shape[1]):
            self._dist_tab[b, i] = d(i * dt)

    def _fill_sched(self, b: int, start: int) -> None:
        s, dt = self._sched_objs[b], self.config.ctrl_dt
        for i in range(start, self._sched_tab.shape[1]):
            self._sched_tab[b, i] = s(i * dt).to_array()

    def reference(self, step: int) -> interface.RefPoint:
        """The scenario's reference at control step ``step`` (time step * ctrl_dt)."""
        if step + 1 > self._ref_tab.shape[0]:
            self._extend_reference(step + 1)
        return self.scenario.reference(step * self.config.ctrl_dt)

    def ref_pos(self, rows: IntArray | None = None) -> Array:
        """Reference position (M, 3) [m] of each vehicle at its current step."""
        kk = self.k if rows is None else self.k[rows]
        return self._ref_tab[kk, 0:3]

    def ref_yaw(self, rows: IntArray | None = None) -> Array:
        """Reference yaw (M,) [rad] of each vehicle at its current step."""
        kk = self.k if rows is None else self.k[rows]
        return self._ref_tab[kk, 9]

    # ------------------------------------------------------------------ reset
    def reset(self, rows: Sequence[int] | IntArray, rngs: Sequence[np.random.Generator],
              options: Mapping[str, Any] | None = None) -> None:
        """Start new episodes for vehicles ``rows``, each drawn from its own generator in ``rngs``.

        Args:
            rows: Vehicle indices.
            rngs: One generator per row; five independent streams are spawned from it (plant, initial state,
                wind, disturbance, sensor noise), in that order.
            options: Per-episode overrides, applied to every row: ``wind_mean`` [m/s], ``wind_dir`` [rad],
                ``turbulence``, ``plant_factors`` (dict of multiplicative factors), ``init_pos`` [m],
                ``init_euler`` [rad], ``init_vel`` (world-frame velocity [m/s], e.g. the reference's at t = 0
                for a flying start).
        """
        idx = np.asarray(rows, dtype=np.int64).reshape(-1)
        if len(rngs) != idx.size:
            raise ValueError(f"reset needs one generator per row: {idx.size} rows, {len(rngs)} generators")
        opts = self._check_options(options)
        wind_rngs = [self._reset_one(b, rng, opts) for b, rng in zip(idx.tolist(), rngs, strict=True)]
        self._reset_turbulence(idx, wind_rngs)
        self._turb.ensure(idx[self._turb_on[idx]], self.n_sub)
        self.k[idx] = 0
        self.prev_action[idx] = 0.0
        self.code[idx] = 0
        self.reward[idx] = 0.0
        self.terms[idx] = 0.0
        self.sat[idx] = 0
        self.disturbance[idx] = 0.0
        self._observe_rows(idx)

    def _check_options(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        if options is None:
            return {}
        if not isinstance(options, Mapping):
            raise TypeError(f"reset(options=...) must be a dict or None, got {type(options).__name__}")
        opts = dict(options)
        unknown = sorted(set(opts) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"reset(options=...): unknown keys {unknown}; known: {', '.join(RESET_OPTIONS)}")
        for key, unit in _INIT_UNITS.items():
            if key in opts:
                v = opts[key]
                if not (isinstance(v, (list, tuple, np.ndarray)) and len(v) == 3 and all(checks.is_real(c) for c in v)
                        and all(math.isfinite(float(c)) for c in v)):
                    raise ValueError(f"reset option {key} must be three finite numbers [{unit}], got {v!r}")
                opts[key] = np.asarray(v, dtype=np.float64)
        if "wind_mean" in opts:
            opts["wind_mean"] = checks.speed_or_range("reset option wind_mean", opts["wind_mean"])
        if "wind_dir" in opts:
            opts["wind_dir"] = checks.real("reset option wind_dir", opts["wind_dir"])
        if "turbulence" in opts:
            opts["turbulence"] = turbulence_setting(opts["turbulence"])
        if "plant_factors" in opts:
            opts["plant_factors"] = checks.factors("reset option plant_factors", opts["plant_factors"], SCALABLE)
        return opts

    def _reset_one(self, b: int, rng: np.random.Generator, opts: Mapping[str, Any]) -> np.random.Generator:
        """Draw vehicle b's plant, disturbance, mean wind and initial state; return its wind stream."""
        cfg, sc = self.config, self.scenario
        params_rng, init_rng, wind_rng, dist_rng, noise_rng = rng.spawn(5)
        base = self._plant_base
        if "plant_factors" in opts:
            base = base.scaled(**dict(opts["plant_factors"]))
        plant = sample_params(base, cfg.randomization, params_rng) if cfg.randomization else base
        self.plants[b] = plant
        self.p[b] = plant.to_array()
        dist_stream, sched_stream = dist_rng.spawn(2)
        if self._has_dist:
            self._dist_objs[b].reset(dist_stream)
            self._fill_dist(b, 0)
        if self._has_sched:
            self._sched_objs[b].reset(plant, sched_stream)
            self._fill_sched(b, 0)
        self._reset_mean_wind(b, opts, wind_rng)
        # Initial state: on the reference (at rest) or at the scenario's point, plus optional random offsets.
        init = sc.init
        ref0 = self._ref_tab[0, 0:3]
        pos = np.array(ref0 if init.pos is None else init.pos, dtype=np.float64)
        euler = np.array(init.euler, dtype=np.float64)
        if init.pos_spread > 0:
            pos = pos + init_rng.uniform(-init.pos_spread, init.pos_spread, 3)
        if init.euler_spread > 0:
            euler = euler + init_rng.uniform(-init.euler_spread, init.euler_spread, 3)
        if "init_pos" in opts:
            pos = opts["init_pos"].copy()
        if "init_euler" in opts:
            euler = opts["init_euler"].copy()
        vel = opts["init_vel"].copy() if "init_vel" in opts else init.vel
        self.x[b] = initial_state(pos=pos, euler=euler, vel=vel, rotor_speeds=[hover_rotor_speed(plant)] * 4)
        self.wrench[b] = (plant.m * plant.g, 0.0, 0.0, 0.0)
        if self._sigma > 0:
            self._onoise.start(b, noise_rng)
        return wind_rng

    def _reset_mean_wind(self, b: int, opts: Mapping[str, Any], rng: np.random.Generator) -> None:
        spec = self.config.wind
        mean = opts.get("wind_mean", spec.mean if spec else 0.0)
        direction = opts.get("wind_dir", spec.direction if spec else 0.0)
        turbulence = opts.get("turbulence", spec.turbulence if spec else None)
        speed = _draw(mean, rng, (0.0, 0.0))
        if speed < 0 or not math.isfinite(speed):
            raise ValueError(f"wind_mean must be a finite speed >= 0 m/s, got {mean!r}")
        heading = _draw(direction, rng, (0.0, 2.0 * math.pi))
        field = WindField(mean_speed=speed, direction=heading, turbulence=turbulence,
                          altitude=spec.altitude if spec else 5.0, gusts=self._gust_objs,
                          shear_exponent=self._alpha, shear_ref=self._z_ref)
        self.winds[b] = field
        self._mean[b] = field.mean_vector()
        self._frame[b] = field.frame
        self._turb_on[b] = field.w20 > 0.0

    def _reset_turbulence(self, rows: IntArray, wind_rngs: Sequence[np.random.Generator]) -> None:
        """Dryden filters, stationary initial states and driving-noise streams of the reset vehicles.

        The filters are discretised for all of them in one batched call; each vehicle's draws come from its
        own wind stream.
        """
        turb = [(b, rng) for b, rng in zip(rows.tolist(), wind_rngs, strict=True) if self._turb_on[b]]
        if not turb:
            return
        # Per-vehicle intensities: with "mil" turbulence each episode's W20 follows its own drawn mean wind
        # (quav_gym.wind.episode_w20), so sigma differs row by row; one batched discretisation serves all.
        sigma = np.stack([self.winds[b].sigma for b, _ in turb])
        length = np.stack([self.winds[b].length for b, _ in turb])
        f = dryden_filters(sigma, length, [self.winds[b].airspeed for b, _ in turb], self.config.sim_dt)
        for j, (b, rng) in enumerate(turb):
            self._ad[b], self._bd[b], self._c[b] = f.ad[j], f.bd[j], f.c[j]
            self._xf[b] = stationary_state(f.p0_sqrt[j], rng)
            self._turb.start(b, rng)

    def _observe_rows(self, rows: IntArray) -> None:
        """Observation, wind and Euler angles of freshly reset vehicles (no reward, no step)."""
        if self._sigma > 0:
            self._onoise.ensure(rows, 1)
        meas = np.empty(15)
        for b in rows.tolist():
            noise = self._onoise.buf[b, self._onoise.used[b] % (2 * NOISE_BLOCK)] if self._sigma > 0 else meas
            observe_1(self.x[b], self._ref_tab[0], self._prev_tab[0], noise, self._sigma, interface.SCALES, meas,
                      self.obs[b])
            if self._sigma > 0:
                self._onoise.used[b] += 1
            self.euler[b] = meas[6:9]
            shear = shear_factor(self.x[b, 2], self._alpha, self._z_ref)
            wind_at(self._mean[b], shear, self._frame[b], bool(self._turb_on[b]), self._c[b], self._xf[b],
                    self._gusts, 0.0, self.wind[b])

    # ------------------------------------------------------------------ step
    def step(self, commands: Array, actions: Array, commands_are_wrench: bool = True,
             rows: IntArray | None = None) -> None:
        """Advance vehicles ``rows`` (default: all) by one control step; results land in the output arrays.

        Args:
            commands: (N, 4) wrenches (u1 [N], u2, u3, u4 [N m]) or rotor speed commands [rad/s], float64.
            actions: (N, 4) normalised actions (for the effort and smoothness reward terms), float64.
            commands_are_wrench: Which of the two ``commands`` holds.
            rows: Vehicle indices to step; others are left untouched.
        """
        idx = self._all if rows is None else np.asarray(rows, dtype=np.int64)
        if idx.size == 0:
            return
        kmax = int(self.k[idx].max())
        if kmax + 2 > self._ref_tab.shape[0]:
            self._extend_rows(kmax + 2)
        self._turb.ensure(idx[self._turb_on[idx]], self.n_sub)
        if self._sigma > 0:
            self._onoise.ensure(idx, 1)
        cfg = self.config
        inputs = (np.ascontiguousarray(commands, dtype=np.float64), np.ascontiguousarray(actions, dtype=np.float64))
        flags = (bool(commands_are_wrench), self._has_dist, self._has_sched, bool(cfg.scenario.strict_termination),
                 self._sigma, cfg.sim_dt, self.n_sub, self._alpha, self._z_ref, MAX_POS_ERROR**2)
        state = (self.x, self.p, self.k, self.prev_action)
        tables = (self._p_nom, self._ref_tab, self._prev_tab, self._dist_tab, self._sched_tab, self._gusts,
                  interface.SCALES, self.weights)
        wind = (self._mean, self._frame, self._turb_on, self._ad, self._bd, self._c, self._xf, self._turb.buf,
                self._turb.used, self._onoise.buf, self._onoise.used)
        out = (self._work, self.obs, self.reward, self.code, self.terms, self.wind, self.disturbance, self.wrench,
               self.sat, self.euler)
        kernel = _step_parallel if idx.size >= PARALLEL_MIN else _step_serial
        kernel(idx, inputs, flags, state, tables, wind, out)
