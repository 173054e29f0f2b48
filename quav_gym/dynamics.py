"""The full wind-disturbed quadrotor model: one implementation for the env, the vector env and the tests.

State vector x (17 entries, docs/model.md#state-vector), in the world frame E (East-North-Up) unless stated:

====== ============================================ =========
index  quantity                                     unit
====== ============================================ =========
0:3    position chi = (x, y, z)                     m
3:6    velocity chi_dot                             m/s
6:10   attitude quaternion (w, x, y, z), body->E    -
10:13  body rates omega = (p, q, r)                 rad/s
13:17  rotor speeds Omega_1..4 (front, left, rear,  rad/s
       right)
====== ============================================ =========

Equations (docs/model.md#equations-of-motion, docs/model.md#aerodynamics):

    m chi_ddot = R [0, 0, u1] - m g e_z - R K R^T (chi_dot - v_w) - 1/2 rho C_D A |v_rel| v_rel + m d_chi
    I omega_dot = -omega x I omega + M_gyro + M_drag + (u2, u3, u4) + I d_eta
    M_gyro = (-I_r q Omega_r, +I_r p Omega_r, 0),   Omega_r = Omega1 - Omega2 + Omega3 - Omega4
    M_drag = -diag(k4, k5, k6) eta_dot^2  (book)   or   -diag(k4, k5, k6) omega|omega|  (realistic)
    q_dot = 1/2 q * (0, omega)
    Omega_dot = (clip(Omega_cmd, 0, Omega_max) - Omega) / tau_m

The input ``u`` (4,) is the rotor speed command [rad/s] with real actuators, or the wrench
(u1 [N], u2, u3, u4 [N m]) applied directly with ideal actuators (``p[P_IDEAL] = 1``,
docs/model.md#actuators-ideal-and-real); in that case, and when tau_m = 0, the rotor speeds are set algebraically at the
start of each control step. The disturbance ``dist`` (6,) holds accelerations (d_x, d_y, d_z) [m/s^2] added to chi_ddot
in E and (d_phi, d_theta, d_psi) [rad/s^2] added to omega_dot (docs/model.md#additive-disturbances). The wind ``v_w``
[m/s] is in E.

Integration is fixed-step RK4 with the input, disturbance and wind held over each step (ZOH); the quaternion
is renormalised after every step. The kernels are compiled with numba (cached) and operate on flat float
arrays; :func:`step_batch` loops the same single-vehicle kernel over a leading batch axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numba import njit

from quav_gym.aero import drag_force_1, drag_moment_1
from quav_gym.motors import ideal_rotor_speeds_1, mix_scalars
from quav_gym.params import (
    P_G,
    P_IDEAL,
    P_IR,
    P_IXX,
    P_IYY,
    P_IZZ,
    P_M,
    P_OMEGA_MAX,
    P_TAU_M,
    QuadParams,
)
from quav_gym.rotation import body_to_euler_rates_1, quat_to_euler_1, quat_to_rotmat_scalars

Array = npt.NDArray[np.float64]
Vec3 = npt.NDArray[np.float64]

N_STATE = 17
POS, VEL, QUAT, OMEGA, ROTORS = slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), slice(13, 17)

#: Divergence thresholds (docs/model.md#divergence-and-termination): tilt of b_z from e_z [rad] and distance from the
#: origin [m].
MAX_TILT = 1.5
MAX_DISTANCE = 1e3


@dataclass(frozen=True)
class State:
    """What a controller is told about the vehicle (all SI, world frame ENU unless stated).

    Attributes:
        pos: Position (x, y, z) [m].
        vel: Velocity [m/s].
        euler: ZYX Euler angles (phi, theta, psi) [rad].
        euler_rate: Euler angle rates [rad/s] (the book's X2, X4, X6).
        body_rate: Body rates (p, q, r) [rad/s].
        rotor_speeds: Measured rotor speeds Omega_1..4 [rad/s].
    """

    pos: Vec3
    vel: Vec3
    euler: Vec3
    euler_rate: Vec3
    body_rate: Vec3
    rotor_speeds: Array

    @classmethod
    def from_vector(cls, x: npt.ArrayLike) -> State:
        """Build the observed state of a 17-entry dynamics state vector."""
        v = np.ascontiguousarray(x, dtype=np.float64)
        eta, eta_dot = np.empty(3), np.empty(3)
        quat_to_euler_1(v[QUAT], eta)
        body_to_euler_rates_1(eta, v[OMEGA], eta_dot)
        return cls(pos=v[POS].copy(), vel=v[VEL].copy(), euler=eta, euler_rate=eta_dot,
                   body_rate=v[OMEGA].copy(), rotor_speeds=v[ROTORS].copy())


#: Size of the scratch vector of :func:`substeps`: four RK4 stages and a trial state.
WORK = 5 * N_STATE


@njit(cache=True)
def _derivative(x: Array, xo: int, u: Array, w0: float, w1: float, w2: float, dist: Array, p: Array, out: Array,
                oo: int) -> None:
    """dx/dt of the state stored at ``x[xo:xo + 17]``, written to ``out[oo:oo + 17]``; wind (w0, w1, w2) [m/s].

    States are addressed by offset rather than sliced, so the integrator creates no array views (whose
    reference counting would cost more than the arithmetic).
    """
    qw, qx, qy, qz = x[xo + 6], x[xo + 7], x[xo + 8], x[xo + 9]
    rot = quat_to_rotmat_scalars(qw, qx, qy, qz)
    m = p[P_M]
    # Wrench actually acting on the body.
    if p[P_IDEAL] > 0.5:
        thrust, tq1, tq2, tq3 = u[0], u[1], u[2], u[3]
    else:
        thrust, tq1, tq2, tq3 = mix_scalars(x[xo + 13], x[xo + 14], x[xo + 15], x[xo + 16], p)
    # Translational: thrust along b_z, gravity, aerodynamic drag on the air-relative velocity (aero.py).
    vx, vy, vz = x[xo + 3], x[xo + 4], x[xo + 5]
    fa0, fa1, fa2 = drag_force_1(rot, vx - w0, vy - w1, vz - w2, p)
    out[oo] = vx
    out[oo + 1] = vy
    out[oo + 2] = vz
    out[oo + 3] = (rot[2] * thrust + fa0) / m + dist[0]
    out[oo + 4] = (rot[5] * thrust + fa1) / m + dist[1]
    out[oo + 5] = (rot[8] * thrust + fa2) / m - p[P_G] + dist[2]
    # Quaternion kinematics q_dot = 1/2 q (x) (0, omega).
    wp, wq, wr = x[xo + 10], x[xo + 11], x[xo + 12]
    out[oo + 6] = 0.5 * (-qx * wp - qy * wq - qz * wr)
    out[oo + 7] = 0.5 * (qw * wp + qy * wr - qz * wq)
    out[oo + 8] = 0.5 * (qw * wq - qx * wr + qz * wp)
    out[oo + 9] = 0.5 * (qw * wr + qx * wq - qy * wp)
    # Rotational: Euler's equation with gyroscopic and drag moments.
    ixx, iyy, izz, ir = p[P_IXX], p[P_IYY], p[P_IZZ], p[P_IR]
    om_r = x[xo + 13] - x[xo + 14] + x[xo + 15] - x[xo + 16]
    md0, md1, md2 = drag_moment_1(qw, qx, qy, qz, wp, wq, wr, p)
    out[oo + 10] = ((iyy - izz) * wq * wr - ir * wq * om_r + md0 + tq1) / ixx + dist[3]
    out[oo + 11] = ((izz - ixx) * wp * wr + ir * wp * om_r + md1 + tq2) / iyy + dist[4]
    out[oo + 12] = ((ixx - iyy) * wp * wq + md2 + tq3) / izz + dist[5]
    # First-order motors; rotor speeds are algebraic with ideal actuators or tau_m = 0.
    tau = p[P_TAU_M]
    if p[P_IDEAL] > 0.5 or tau <= 0.0:
        for i in range(4):
            out[oo + 13 + i] = 0.0
    else:
        om_max = p[P_OMEGA_MAX]
        for i in range(4):
            out[oo + 13 + i] = (min(max(u[i], 0.0), om_max) - x[xo + 13 + i]) / tau


@njit(cache=True)
def derivative_1(x: Array, u: Array, wind: Array, dist: Array, p: Array, dx: Array) -> None:
    """Write dx/dt of one vehicle into ``dx`` (see the module docstring for every argument)."""
    _derivative(x, 0, u, wind[0], wind[1], wind[2], dist, p, dx, 0)


@njit(cache=True)
def _rk4(x: Array, u: Array, w0: float, w1: float, w2: float, dist: Array, p: Array, dt: float, work: Array
         ) -> None:
    """One RK4 step of ``dt`` [s] in place, quaternion renormalised.

    The stages k1..k4 and the trial state live in ``work`` at offsets 0, n, 2n, 3n and 4n.
    """
    n = N_STATE
    t = 4 * n
    _derivative(x, 0, u, w0, w1, w2, dist, p, work, 0)
    for i in range(n):
        work[t + i] = x[i] + 0.5 * dt * work[i]
    _derivative(work, t, u, w0, w1, w2, dist, p, work, n)
    for i in range(n):
        work[t + i] = x[i] + 0.5 * dt * work[n + i]
    _derivative(work, t, u, w0, w1, w2, dist, p, work, 2 * n)
    for i in range(n):
        work[t + i] = x[i] + dt * work[2 * n + i]
    _derivative(work, t, u, w0, w1, w2, dist, p, work, 3 * n)
    for i in range(n):
        x[i] += dt / 6.0 * (work[i] + 2.0 * work[n + i] + 2.0 * work[2 * n + i] + work[3 * n + i])
    qn = math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
    if qn > 0.0:
        for i in range(6, 10):
            x[i] /= qn


@njit(cache=True)
def rk4_step_1(x: Array, u: Array, wind: Array, dist: Array, p: Array, dt: float) -> None:
    """Advance one vehicle's state ``x`` in place by one RK4 step of ``dt`` [s], quaternion renormalised."""
    _rk4(x, u, wind[0], wind[1], wind[2], dist, p, dt, np.empty(WORK))


@njit(cache=True)
def substeps(x: Array, u: Array, wind_seq: Array, dist: Array, p: Array, dt: float, work: Array) -> None:
    """One control step of one vehicle: ``wind_seq.shape[0]`` RK4 sub-steps of ``dt`` [s], in scratch ``work``.

    The one integrator of the project: :func:`step_1`, :func:`step_batch` and the batched engine
    (:mod:`quav_gym.engine`) all call it.

    Args:
        x: State (17,), advanced in place.
        u: Rotor speed command [rad/s] or, with ideal actuators, the wrench [N, N m]; held over the step.
        wind_seq: Wind velocity in E at each sub-step [m/s], shape (n_sub, 3).
        dist: Additive disturbance accelerations (6,), held over the step.
        p: Flat parameter vector.
        dt: Integration step [s].
        work: Scratch of :data:`WORK` floats.
    """
    if p[P_IDEAL] > 0.5:
        ideal_rotor_speeds_1(u, p, x[13:17])
    elif p[P_TAU_M] <= 0.0:
        for i in range(4):
            x[13 + i] = min(max(u[i], 0.0), p[P_OMEGA_MAX])
    for k in range(wind_seq.shape[0]):
        _rk4(x, u, wind_seq[k, 0], wind_seq[k, 1], wind_seq[k, 2], dist, p, dt, work)


@njit(cache=True)
def step_1(x: Array, u: Array, wind_seq: Array, dist: Array, p: Array, dt: float) -> None:
    """Advance one vehicle over one control step (see :func:`substeps` for the arguments)."""
    substeps(x, u, wind_seq, dist, p, dt, np.empty(WORK))


@njit(cache=True)
def step_batch(xs: Array, us: Array, winds: Array, dists: Array, ps: Array, dt: float) -> None:
    """Run :func:`step_1` over a leading batch axis.

    Shapes: xs (B, 17), us (B, 4), winds (B, n_sub, 3), dists (B, 6), ps (B, N_PARAMS).
    """
    work = np.empty(WORK)
    for b in range(xs.shape[0]):
        substeps(xs[b], us[b], winds[b], dists[b], ps[b], dt, work)


#: Termination codes of :func:`divergence_code_1` (0: none).
DIV_NON_FINITE, DIV_TILT, DIV_OUT_OF_BOUNDS = 1, 2, 3
DIVERGENCE_REASONS = ("", "non_finite", "tilt", "out_of_bounds")


@njit(cache=True)
def divergence_code_1(x: Array) -> int:
    """Why the state has diverged as a code: 0 (no), DIV_NON_FINITE, DIV_TILT or DIV_OUT_OF_BOUNDS."""
    total = 0.0
    for i in range(x.shape[0]):
        total += x[i]
    if not math.isfinite(total):  # a NaN or inf anywhere makes the sum non-finite
        return DIV_NON_FINITE
    # cos(tilt) = R[2, 2] = 1 - 2 (qx^2 + qy^2)
    if 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8]) < math.cos(MAX_TILT):
        return DIV_TILT
    if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] > MAX_DISTANCE * MAX_DISTANCE:
        return DIV_OUT_OF_BOUNDS
    return 0


def _param_array(p: QuadParams | npt.ArrayLike) -> Array:
    return p.to_array() if isinstance(p, QuadParams) else np.ascontiguousarray(p, dtype=np.float64)


def derivative(x: npt.ArrayLike, u: npt.ArrayLike, wind: npt.ArrayLike, dist: npt.ArrayLike,
               p: QuadParams | npt.ArrayLike) -> Array:
    """State derivative dx/dt for one vehicle (x (17,)) or a batch (x (B, 17), other inputs broadcast).

    Args:
        x: State vector(s), see the module docstring.
        u: Rotor speed commands [rad/s], or the wrench with ideal actuators.
        wind: Wind velocity in E [m/s].
        dist: Disturbance accelerations (d_x, d_y, d_z [m/s^2], d_phi, d_theta, d_psi [rad/s^2]).
        p: Parameters (a QuadParams or its flat vector).

    Returns:
        dx/dt with the shape of ``x``.
    """
    xa = np.asarray(x, dtype=np.float64)
    batch = xa.shape[:-1]
    xb = np.ascontiguousarray(xa.reshape(-1, N_STATE))
    n = xb.shape[0]
    ub = np.ascontiguousarray(np.broadcast_to(np.asarray(u, dtype=np.float64), (*batch, 4)).reshape(n, 4))
    wb = np.ascontiguousarray(np.broadcast_to(np.asarray(wind, dtype=np.float64), (*batch, 3)).reshape(n, 3))
    db = np.ascontiguousarray(np.broadcast_to(np.asarray(dist, dtype=np.float64), (*batch, 6)).reshape(n, 6))
    pa = _param_array(p)
    out = np.empty_like(xb)
    for i in range(n):
        derivative_1(xb[i], ub[i], wb[i], db[i], pa, out[i])
    return out.reshape(xa.shape)


def rk4_step(x: npt.ArrayLike, u: npt.ArrayLike, wind: npt.ArrayLike, dist: npt.ArrayLike,
             p: QuadParams | npt.ArrayLike, dt: float) -> Array:
    """One control step of one RK4 sub-step of ``dt`` [s]; returns the new state (input unchanged)."""
    xs = np.array(x, dtype=np.float64)
    step_1(xs, np.ascontiguousarray(u, dtype=np.float64), np.ascontiguousarray(wind, dtype=np.float64).reshape(1, 3),
           np.ascontiguousarray(dist, dtype=np.float64), _param_array(p), float(dt))
    return xs


def initial_state(pos: npt.ArrayLike = (0.0, 0.0, 0.0), euler: npt.ArrayLike = (0.0, 0.0, 0.0),
                  vel: npt.ArrayLike = (0.0, 0.0, 0.0), body_rate: npt.ArrayLike = (0.0, 0.0, 0.0),
                  rotor_speeds: npt.ArrayLike = (0.0, 0.0, 0.0, 0.0)) -> Array:
    """Assemble a 17-entry state vector.

    Inputs: position [m], ZYX Euler angles [rad], velocity [m/s], body rates [rad/s], rotor speeds [rad/s].
    """
    from quav_gym.rotation import euler_to_quat

    x = np.zeros(N_STATE)
    x[POS], x[VEL], x[OMEGA], x[ROTORS] = pos, vel, body_rate, rotor_speeds
    x[QUAT] = euler_to_quat(euler)
    return x


def divergence(x: Array) -> str | None:
    """Why the state has diverged, or None: ``"non_finite"``, ``"tilt"`` or ``"out_of_bounds"``.

    See docs/model.md#divergence-and-termination.
    """
    code = divergence_code_1(np.ascontiguousarray(x, dtype=np.float64))
    return DIVERGENCE_REASONS[code] or None
