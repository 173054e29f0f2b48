"""Rotor mixer, priority allocation and the gyroscopic rotor speed (docs/model.md#rotors-and-mixer).

'+' layout: rotor 1 front (+x_B), 2 left (+y_B), 3 rear, 4 right; rotors 1 and 3 spin counter-clockwise
seen from above. The wrench u = (u1, u2, u3, u4) is total thrust [N] and body torques [N m]:

    u1 = kp (W1 + W2 + W3 + W4)         W_i = Omega_i^2 [rad^2/s^2]
    u2 = l kp (W2 - W4)                 roll  (b_x)
    u3 = l kp (W3 - W1)                 pitch (b_y)
    u4 = cd (-W1 + W2 - W3 + W4)        yaw   (b_z)

``omega_r`` is the one definition of the signed rotor speed sum Omega_r = Omega1 - Omega2 + Omega3 - Omega4
that the plant's gyroscopic torque and every controller's drift term use (docs/controllers.md#common-1).

The compiled ``*_1`` kernels take the flat parameter vector of :mod:`quav_gym.params`.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from quav_gym.params import P_CD, P_KP, P_L, P_OMEGA_MAX, QuadParams

Array = npt.NDArray[np.float64]

#: Bits of the saturation flags returned by :func:`allocate`.
SAT_THRUST, SAT_ROLL, SAT_PITCH, SAT_YAW = 1, 2, 4, 8


@njit(cache=True)
def mix_scalars(o1: float, o2: float, o3: float, o4: float, p: Array) -> tuple[float, float, float, float]:
    """Wrench (u1 [N], u2, u3, u4 [N m]) of rotor speeds o1..o4 [rad/s] (the one mixer formula)."""
    kp, cd, arm = p[P_KP], p[P_CD], p[P_L]
    w1, w2, w3, w4 = o1 * o1, o2 * o2, o3 * o3, o4 * o4
    return kp * (w1 + w2 + w3 + w4), arm * kp * (w2 - w4), arm * kp * (w3 - w1), cd * (-w1 + w2 - w3 + w4)


@njit(cache=True)
def mix_1(omega: Array, p: Array, out: Array) -> None:
    """Write the wrench (u1 [N], u2, u3, u4 [N m]) produced by rotor speeds ``omega`` [rad/s] into ``out``."""
    out[0], out[1], out[2], out[3] = mix_scalars(omega[0], omega[1], omega[2], omega[3], p)


@njit(cache=True)
def unmix_sq_1(u: Array, p: Array, out: Array) -> None:
    """Write the squared rotor speeds [rad^2/s^2] that realise wrench ``u`` exactly (may be negative)."""
    a = u[0] / (4.0 * p[P_KP])
    e = u[1] / (2.0 * p[P_L] * p[P_KP])
    b = u[2] / (2.0 * p[P_L] * p[P_KP])
    c = u[3] / (4.0 * p[P_CD])
    out[0] = a - b - c
    out[1] = a + e + c
    out[2] = a + b - c
    out[3] = a - e + c


@njit(cache=True)
def ideal_rotor_speeds_1(u: Array, p: Array, out: Array) -> None:
    """Rotor speeds reconstructed from a wrench with ideal actuators: sqrt(max(W_i, 0)).

    See docs/model.md#actuators-ideal-and-real.
    """
    unmix_sq_1(u, p, out)
    for i in range(4):
        out[i] = math.sqrt(max(out[i], 0.0))


@njit(cache=True)
def allocate_1(u: Array, p: Array, omega_cmd: Array, u_real: Array) -> int:
    """Priority allocation of a wrench onto rotors limited to [0, Omega_max] (docs/model.md#rotors-and-mixer).

    Roll and pitch are kept first, collective thrust is sacrificed before them, and yaw gets what is left,
    because losing attitude authority destabilises every cascade controller while a thrust or yaw error is
    only a tracking error.

    Args:
        u: Commanded wrench (u1 [N], u2, u3, u4 [N m]).
        p: Flat parameter vector.
        omega_cmd: Output, rotor speed commands [rad/s].
        u_real: Output, the wrench those rotor speeds produce (for the controllers' anti-windup).

    Returns:
        Bit flags (SAT_THRUST | SAT_ROLL | SAT_PITCH | SAT_YAW) of the channels that were limited.
    """
    kp, cd, arm = p[P_KP], p[P_CD], p[P_L]
    wmax = p[P_OMEGA_MAX] ** 2
    a = u[0] / (4.0 * kp)
    e = u[1] / (2.0 * arm * kp)
    b = u[2] / (2.0 * arm * kp)
    c = u[3] / (4.0 * cd)
    flags = 0
    half = 0.5 * wmax
    if abs(e) > half:
        e = math.copysign(half, e)
        flags |= SAT_ROLL
    if abs(b) > half:
        b = math.copysign(half, b)
        flags |= SAT_PITCH
    mstar = max(abs(e), abs(b))
    a_lo, a_hi = mstar, wmax - mstar
    if a < a_lo:
        a = a_lo
        flags |= SAT_THRUST
    elif a > a_hi:
        a = a_hi
        flags |= SAT_THRUST
    c_max = min(a - abs(b), wmax - a - abs(e))
    c_min = -min(a - abs(e), wmax - a - abs(b))
    if c > c_max:
        c = c_max
        flags |= SAT_YAW
    elif c < c_min:
        c = c_min
        flags |= SAT_YAW
    sq0, sq1, sq2, sq3 = a - b - c, a + e + c, a + b - c, a - e + c
    omega_cmd[0] = math.sqrt(min(max(sq0, 0.0), wmax))
    omega_cmd[1] = math.sqrt(min(max(sq1, 0.0), wmax))
    omega_cmd[2] = math.sqrt(min(max(sq2, 0.0), wmax))
    omega_cmd[3] = math.sqrt(min(max(sq3, 0.0), wmax))
    mix_1(omega_cmd, p, u_real)
    return flags


@njit(cache=True)
def omega_r_1(omega: Array) -> float:
    """Signed rotor speed sum Omega_r = Omega1 - Omega2 + Omega3 - Omega4 [rad/s] (docs/controllers.md#common-1)."""
    return omega[0] - omega[1] + omega[2] - omega[3]


def omega_r(rotor_speeds: npt.ArrayLike) -> Array | float:
    """Signed rotor speed sum Omega_r = Omega1 - Omega2 + Omega3 - Omega4 [rad/s], over the last axis."""
    w = np.asarray(rotor_speeds, dtype=np.float64)
    r = w[..., 0] - w[..., 1] + w[..., 2] - w[..., 3]
    return float(r) if r.ndim == 0 else r


def mix(rotor_speeds: npt.ArrayLike, p: QuadParams) -> Array:
    """Wrench (u1 [N], u2, u3, u4 [N m]) of rotor speeds [rad/s]."""
    out = np.empty(4)
    mix_1(np.ascontiguousarray(rotor_speeds, dtype=np.float64), p.to_array(), out)
    return out


def unmix(u: npt.ArrayLike, p: QuadParams) -> Array:
    """Rotor speeds [rad/s] that realise a feasible wrench exactly; raises if it needs Omega_i^2 < 0."""
    sq = np.empty(4)
    unmix_sq_1(np.ascontiguousarray(u, dtype=np.float64), p.to_array(), sq)
    if np.any(sq < -1e-9 * max(1.0, float(np.abs(sq).max()))):
        raise ValueError(f"wrench {np.asarray(u).tolist()} needs negative squared rotor speeds {sq.tolist()}")
    return np.sqrt(np.maximum(sq, 0.0))


def allocate(u: npt.ArrayLike, p: QuadParams) -> tuple[Array, Array, int]:
    """Priority allocation of a wrench onto limited rotors (see :func:`allocate_1`).

    Args:
        u: Commanded wrench (u1 [N], u2, u3, u4 [N m]).
        p: Parameters (``omega_max`` must be finite).

    Returns:
        (rotor speed commands [rad/s], realised wrench, saturation bit flags).
    """
    if not math.isfinite(p.omega_max):
        raise ValueError("allocate needs a finite omega_max (ideal actuators apply the wrench directly)")
    om, ur = np.empty(4), np.empty(4)
    flags = allocate_1(np.ascontiguousarray(u, dtype=np.float64), p.to_array(), om, ur)
    return om, ur, int(flags)


@njit(cache=True)
def allocate_batch(us: Array, p: Array, omega_cmd: Array, u_real: Array, flags: npt.NDArray[np.int64]) -> None:
    """:func:`allocate_1` over a leading batch axis: us (B, 4) with one parameter vector p (nominal)."""
    for b in range(us.shape[0]):
        flags[b] = allocate_1(us[b], p, omega_cmd[b], u_real[b])


@njit(cache=True)
def ideal_rotor_speeds_batch(us: Array, p: Array, out: Array) -> None:
    """:func:`ideal_rotor_speeds_1` over a leading batch axis: us (B, 4) -> out (B, 4) [rad/s]."""
    for b in range(us.shape[0]):
        ideal_rotor_speeds_1(us[b], p, out[b])


def allocate_many(u: npt.ArrayLike, p: QuadParams) -> tuple[Array, Array, npt.NDArray[np.int64]]:
    """Priority allocation of a batch of wrenches (..., 4) onto limited rotors, with one parameter set.

    Args:
        u: Commanded wrenches (u1 [N], u2, u3, u4 [N m]) with any leading shape.
        p: Parameters (``omega_max`` must be finite).

    Returns:
        (rotor speed commands [rad/s] (..., 4), realised wrenches (..., 4), saturation bit flags (...)).
    """
    if not math.isfinite(p.omega_max):
        raise ValueError("allocate needs a finite omega_max (ideal actuators apply the wrench directly)")
    ua = np.asarray(u, dtype=np.float64)
    lead = ua.shape[:-1]
    ub = np.ascontiguousarray(ua.reshape(-1, 4))
    om, ur = np.empty_like(ub), np.empty_like(ub)
    flags = np.empty(ub.shape[0], dtype=np.int64)
    allocate_batch(ub, p.as_array(), om, ur, flags)
    return om.reshape(ua.shape), ur.reshape(ua.shape), flags.reshape(lead)


def wrench_limits(p: QuadParams) -> tuple[float, float, float]:
    """Largest thrust [N], roll/pitch torque [N m] and yaw torque [N m] the rotors can produce, each alone."""
    wmax = p.omega_max**2
    return 4.0 * p.kp * wmax, p.arm * p.kp * wmax, 2.0 * p.cd * wmax
