"""Aerodynamic forces and moments of the full model (docs/model.md#aerodynamics).

* Translational drag on the **air-relative** velocity v_rel = chi_dot - v_w (E frame):
  linear rotor / H-force drag applied in body axes, F = -R K R^T v_rel with K = diag(k1, k2, k3) [N s/m]
  (identical to the book's E-frame form when k1 = k2 = k3), plus the quadratic parasitic drag
  -1/2 rho C_D A |v_rel| v_rel (off by default: C_D A = 0).
* Rotational drag: the book's -diag(k4, k5, k6) eta_dot^2 (unsigned square of the Euler rates, book preset, so
  the plant equals the controllers' model) or the physical -diag(k4, k5, k6) omega |omega| (realistic preset).
* Wind produces no moment in the simplified model (docs/model.md#aerodynamics).

The functions are compiled kernels on flat arrays, called by :func:`quav_gym.dynamics.derivative_1`.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from quav_gym.params import P_CDA, P_K1, P_K4, P_RHO, P_ROTDRAG_BOOK

Array = npt.NDArray[np.float64]


@njit(cache=True)
def drag_force_1(r: tuple[float, float, float, float, float, float, float, float, float], vr0: float, vr1: float,
                 vr2: float, p: Array) -> tuple[float, float, float]:
    """Aerodynamic force [N] in E on a body moving at (vr0, vr1, vr2) [m/s] through the air.

    ``r`` is the body-to-world rotation matrix row by row. Scalars in and a tuple out, so the compiled
    integrator allocates nothing per evaluation.
    """
    fb0 = -p[P_K1] * (r[0] * vr0 + r[3] * vr1 + r[6] * vr2)
    fb1 = -p[P_K1 + 1] * (r[1] * vr0 + r[4] * vr1 + r[7] * vr2)
    fb2 = -p[P_K1 + 2] * (r[2] * vr0 + r[5] * vr1 + r[8] * vr2)
    quad = 0.5 * p[P_RHO] * p[P_CDA] * math.sqrt(vr0 * vr0 + vr1 * vr1 + vr2 * vr2)
    return (r[0] * fb0 + r[1] * fb1 + r[2] * fb2 - quad * vr0,
            r[3] * fb0 + r[4] * fb1 + r[5] * fb2 - quad * vr1,
            r[6] * fb0 + r[7] * fb1 + r[8] * fb2 - quad * vr2)


@njit(cache=True)
def drag_moment_1(w: float, x: float, y: float, z: float, wp: float, wq: float, wr: float, p: Array
                  ) -> tuple[float, float, float]:
    """Rotational drag moment [N m] in body axes for a quaternion (w, x, y, z) and body rates [rad/s]."""
    if p[P_ROTDRAG_BOOK] > 0.5:
        # Euler angles and rates from the quaternion (same formulas as rotation.quat_to_euler_1 and W(eta)).
        phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        theta = math.asin(min(1.0, max(-1.0, 2.0 * (w * y - z * x))))
        sphi, cphi, cth, tth = math.sin(phi), math.cos(phi), math.cos(theta), math.tan(theta)
        e0 = wp + sphi * tth * wq + cphi * tth * wr
        e1 = cphi * wq - sphi * wr
        e2 = (sphi * wq + cphi * wr) / cth
        return -p[P_K4] * e0 * e0, -p[P_K4 + 1] * e1 * e1, -p[P_K4 + 2] * e2 * e2
    return -p[P_K4] * wp * abs(wp), -p[P_K4 + 1] * wq * abs(wq), -p[P_K4 + 2] * wr * abs(wr)
