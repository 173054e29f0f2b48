"""Rotations, written once for the whole project.

Conventions (book section 2.2, docs/model.md#frames-and-conventions):

* World frame E is East-North-Up (z up); body frame B has x forward, y left, z up.
* Euler angles eta = (phi, theta, psi) [rad] are ZYX Tait-Bryan: R = Rz(psi) Ry(theta) Rx(phi) maps body
  vectors to the world frame.
* Quaternions are **scalar first**, q = (w, x, y, z), unit norm, and represent the same body-to-world rotation.
* Body rates omega = (p, q, r) [rad/s]; Euler rates eta_dot = W(eta) omega (book eq. 2.4), W singular at
  theta = +-pi/2.

The ``*_1`` functions are compiled kernels on single vectors; the dynamics kernel calls them directly. The
public functions accept a single vector or a stack with a leading batch axis.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

Array = npt.NDArray[np.float64]


@njit(cache=True)
def quat_to_rotmat_scalars(w: float, x: float, y: float, z: float) -> tuple[float, float, float, float, float, float,
                                                                             float, float, float]:
    """Body-to-world rotation matrix of a unit quaternion (w, x, y, z), row by row as nine scalars.

    The one formula of the rotation matrix; the compiled integrator uses the scalars directly (no array).
    """
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


@njit(cache=True)
def quat_to_rotmat_1(q: Array, out: Array) -> None:
    """Write the body-to-world rotation matrix of a unit quaternion (w, x, y, z) into ``out`` (3x3)."""
    r = quat_to_rotmat_scalars(q[0], q[1], q[2], q[3])
    for i in range(3):
        for j in range(3):
            out[i, j] = r[3 * i + j]


@njit(cache=True)
def quat_to_euler_1(q: Array, out: Array) -> None:
    """Write the ZYX Euler angles (phi, theta, psi) [rad] of a unit quaternion into ``out``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    s = min(1.0, max(-1.0, s))  # rounding can push |s| just above 1 at theta = +-pi/2
    out[1] = math.asin(s)
    out[2] = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@njit(cache=True)
def euler_to_quat_1(eta: Array, out: Array) -> None:
    """Write the unit quaternion (w, x, y, z) of ZYX Euler angles (phi, theta, psi) [rad] into ``out``."""
    cr, sr = math.cos(0.5 * eta[0]), math.sin(0.5 * eta[0])
    cp, sp = math.cos(0.5 * eta[1]), math.sin(0.5 * eta[1])
    cy, sy = math.cos(0.5 * eta[2]), math.sin(0.5 * eta[2])
    out[0] = cr * cp * cy + sr * sp * sy
    out[1] = sr * cp * cy - cr * sp * sy
    out[2] = cr * sp * cy + sr * cp * sy
    out[3] = cr * cp * sy - sr * sp * cy


@njit(cache=True)
def body_to_euler_rates_1(eta: Array, omega: Array, out: Array) -> None:
    """Write eta_dot = W(eta) omega [rad/s] (book eq. 2.4) into ``out``."""
    sphi, cphi = math.sin(eta[0]), math.cos(eta[0])
    cth, tth = math.cos(eta[1]), math.tan(eta[1])
    p, q, r = omega[0], omega[1], omega[2]
    out[0] = p + sphi * tth * q + cphi * tth * r
    out[1] = cphi * q - sphi * r
    out[2] = (sphi * q + cphi * r) / cth


@njit(cache=True)
def euler_to_body_rates_1(eta: Array, eta_dot: Array, out: Array) -> None:
    """Write omega = W(eta)^-1 eta_dot [rad/s] into ``out``."""
    sphi, cphi = math.sin(eta[0]), math.cos(eta[0])
    sth, cth = math.sin(eta[1]), math.cos(eta[1])
    out[0] = eta_dot[0] - sth * eta_dot[2]
    out[1] = cphi * eta_dot[1] + sphi * cth * eta_dot[2]
    out[2] = -sphi * eta_dot[1] + cphi * cth * eta_dot[2]


def _batch(fn, x: npt.ArrayLike, n_in: int, out_shape: tuple[int, ...]) -> Array:  # type: ignore[no-untyped-def]
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.shape[-1] != n_in:
        raise ValueError(f"expected a last axis of length {n_in}, got shape {a.shape}")
    flat = a.reshape(-1, n_in)
    out = np.empty((flat.shape[0], *out_shape))
    for i in range(flat.shape[0]):
        fn(flat[i], out[i])
    return out.reshape(a.shape[:-1] + out_shape)


def _batch2(fn, x: npt.ArrayLike, y: npt.ArrayLike) -> Array:  # type: ignore[no-untyped-def]
    a, b = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    fa, fb = np.ascontiguousarray(a).reshape(-1, 3), np.ascontiguousarray(b).reshape(-1, 3)
    out = np.empty_like(fa)
    for i in range(fa.shape[0]):
        fn(fa[i], fb[i], out[i])
    return out.reshape(a.shape)


def quat_to_rotmat(q: npt.ArrayLike) -> Array:
    """Body-to-world rotation matrices of unit quaternions (w, x, y, z), shape (..., 4) -> (..., 3, 3)."""
    return _batch(quat_to_rotmat_1, q, 4, (3, 3))


def quat_to_euler(q: npt.ArrayLike) -> Array:
    """ZYX Euler angles (phi, theta, psi) [rad] of unit quaternions, shape (..., 4) -> (..., 3)."""
    return _batch(quat_to_euler_1, q, 4, (3,))


def euler_to_quat(eta: npt.ArrayLike) -> Array:
    """Unit quaternions (w, x, y, z) of ZYX Euler angles [rad], shape (..., 3) -> (..., 4)."""
    return _batch(euler_to_quat_1, eta, 3, (4,))


def euler_to_rotmat(eta: npt.ArrayLike) -> Array:
    """R = Rz(psi) Ry(theta) Rx(phi) (book eq. 2.1), shape (..., 3) -> (..., 3, 3)."""
    return quat_to_rotmat(euler_to_quat(eta))


def rotmat_to_euler(rot: npt.ArrayLike) -> Array:
    """ZYX Euler angles [rad] of body-to-world rotation matrices, shape (..., 3, 3) -> (..., 3)."""
    r = np.asarray(rot, dtype=np.float64)
    phi = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    theta = np.arcsin(np.clip(-r[..., 2, 0], -1.0, 1.0))
    psi = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)


def body_to_euler_rates(eta: npt.ArrayLike, omega: npt.ArrayLike) -> Array:
    """Euler rates eta_dot = W(eta) omega [rad/s] from body rates (book eq. 2.4)."""
    return _batch2(body_to_euler_rates_1, eta, omega)


def euler_to_body_rates(eta: npt.ArrayLike, eta_dot: npt.ArrayLike) -> Array:
    """Body rates omega = W(eta)^-1 eta_dot [rad/s] from Euler rates."""
    return _batch2(euler_to_body_rates_1, eta, eta_dot)


def euler_rate_matrix(eta: npt.ArrayLike) -> Array:
    """The matrix W(eta) of book eq. 2.4 (eta_dot = W omega), shape (..., 3) -> (..., 3, 3)."""
    e = np.asarray(eta, dtype=np.float64)
    sphi, cphi, cth, tth = np.sin(e[..., 0]), np.cos(e[..., 0]), np.cos(e[..., 1]), np.tan(e[..., 1])
    one, zero = np.ones_like(sphi), np.zeros_like(sphi)
    rows = [[one, sphi * tth, cphi * tth], [zero, cphi, -sphi], [zero, sphi / cth, cphi / cth]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def quat_multiply(q1: npt.ArrayLike, q2: npt.ArrayLike) -> Array:
    """Hamilton product q1 * q2 of scalar-first quaternions (broadcasting over leading axes)."""
    a, b = np.asarray(q1, dtype=np.float64), np.asarray(q2, dtype=np.float64)
    w1, x1, y1, z1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def tilt_angle(q: npt.ArrayLike) -> Array:
    """Angle between the body z axis and the world z axis [rad] (the divergence test of).

    See docs/model.md#divergence-and-termination.
    """
    a = np.asarray(q, dtype=np.float64)
    c = 1.0 - 2.0 * (a[..., 1] ** 2 + a[..., 2] ** 2)
    return np.arccos(np.clip(c, -1.0, 1.0))


def wrap_angle(a: npt.ArrayLike) -> Array:
    """Wrap angles into (-pi, pi] [rad]."""
    x = np.asarray(a, dtype=np.float64)
    return np.pi - np.mod(np.pi - x, 2.0 * np.pi)
