"""Pieces every controller of the book shares, written once (ERRATA B.8-B.9, ``model_ch2_ch3.md`` sections 2, 4).

* :func:`sig`, :func:`switch`: the power-sign sig^a(x) = |x|^a sign(x) and the switching functions.
* :class:`BookModel`: the control-oriented model constants rho_1..rho_8, b_1..b_3, rho_X..rho_Z of the nominal
  parameters, its drift terms and the map from commanded angular accelerations to torques.
* :func:`book_vector`: the book's state X = (phi, phi', theta, theta', psi, psi', x, x', y, y', z, z'), whose
  rates are Euler rates.
* :func:`extract`: the one virtual-control -> (u1, phi_d, theta_d) inversion with its limits.
* :class:`CommandFilter`: the critically damped attitude command filter, discretised exactly.
* :func:`saturation_flags`: which channels the nominal priority mixer would limit (for anti-windup).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from quav_gym.dynamics import State
from quav_gym.motors import SAT_PITCH, SAT_ROLL, SAT_THRUST, SAT_YAW, allocate, omega_r
from quav_gym.params import QuadParams

Array = npt.NDArray[np.float64]

__all__ = [
    "SAT_PITCH",
    "SAT_ROLL",
    "SAT_THRUST",
    "SAT_YAW",
    "BookModel",
    "CommandFilter",
    "ExtractLimits",
    "book_vector",
    "extract",
    "extract_limits",
    "omega_r",
    "saturation_flags",
    "sig",
    "switch",
    "wrap",
]


def sig(x: float | Array, a: float) -> float | Array:
    """sig^a(x) = |x|^a sign(x), odd and continuous for a > 0."""
    return np.sign(x) * np.abs(x) ** a


def switch(s: float | Array, kind: str = "tanh", xi: float = 0.05) -> float | Array:
    """Switching function of a sliding variable.

    Args:
        s: Sliding variable(s).
        kind: ``"sign"`` (discontinuous, chatters), ``"tanh"`` (tanh(s / xi)) or ``"sat"`` (clip(s / xi, -1, 1)).
        xi: Boundary-layer width, in the units of s.

    Returns:
        A value in [-1, 1].
    """
    if kind == "sign":
        return np.sign(s)
    if kind == "tanh":
        return np.tanh(s / xi)
    if kind == "sat":
        return np.clip(s / xi, -1.0, 1.0)
    raise ValueError(f"switching function must be 'sign', 'tanh' or 'sat', got {kind!r}")


def wrap(a: float) -> float:
    """Wrap an angle error into (-pi, pi] [rad] (ERRATA A.4: e_psi is wrapped)."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


def book_vector(state: State) -> Array:
    """The book's state X = (phi, phi', theta, theta', psi, psi', x, x', y, y', z, z') (ERRATA A.4).

    The angle rates are Euler rates eta_dot = W(eta) omega, not body rates.
    """
    e, ed, p, v = state.euler, state.euler_rate, state.pos, state.vel
    return np.array([e[0], ed[0], e[1], ed[1], e[2], ed[2], p[0], v[0], p[1], v[1], p[2], v[2]])


@dataclass(frozen=True)
class BookModel:
    """Control-oriented model of the nominal parameters (``model_ch2_ch3.md`` section 2.2).

    X2' = rho1 X4 X6 + rho2 Omega_r X4 + rho3 X2^2 + b1 u2 + d_phi, and likewise for theta and psi;
    X8' = rho_X X8 + V_x + d_x with V = (u1/m) R e3 - g e3. rho2 = -I_r/Ixx and rho5 = +I_r/Iyy use the one
    Omega_r of :func:`quav_gym.motors.omega_r` (ERRATA A.1).
    """

    rho1: float
    rho2: float
    rho3: float
    rho4: float
    rho5: float
    rho6: float
    rho7: float
    rho8: float
    b1: float
    b2: float
    b3: float
    rho_x: float
    rho_y: float
    rho_z: float
    m: float
    g: float

    @classmethod
    def from_params(cls, p: QuadParams) -> BookModel:
        """Constants of the control-oriented model for parameters ``p``."""
        k1, k2, k3 = p.k_trans
        k4, k5, k6 = p.k_rot
        return cls(rho1=(p.iyy - p.izz) / p.ixx, rho2=-p.ir / p.ixx, rho3=-k4 / p.ixx,
                   rho4=(p.izz - p.ixx) / p.iyy, rho5=p.ir / p.iyy, rho6=-k5 / p.iyy,
                   rho7=(p.ixx - p.iyy) / p.izz, rho8=-k6 / p.izz,
                   b1=1.0 / p.ixx, b2=1.0 / p.iyy, b3=1.0 / p.izz,
                   rho_x=-k1 / p.m, rho_y=-k2 / p.m, rho_z=-k3 / p.m, m=p.m, g=p.g)

    def attitude_drift(self, x: Array, om_r: float) -> Array:
        """Drift (f_phi, f_theta, f_psi) [rad/s^2] of the attitude channels at book state ``x``."""
        return np.array([self.rho1 * x[3] * x[5] + self.rho2 * om_r * x[3] + self.rho3 * x[1] ** 2,
                         self.rho4 * x[1] * x[5] + self.rho5 * om_r * x[1] + self.rho6 * x[3] ** 2,
                         self.rho7 * x[1] * x[3] + self.rho8 * x[5] ** 2])

    def torques(self, a_att: Array, x: Array, om_r: float) -> Array:
        """Torques (u2, u3, u4) [N m] that give the commanded angular accelerations ``a_att`` [rad/s^2]."""
        f = self.attitude_drift(x, om_r)
        return np.array([(a_att[0] - f[0]) / self.b1, (a_att[1] - f[1]) / self.b2, (a_att[2] - f[2]) / self.b3])

    def position_drift(self, x: Array) -> Array:
        """Drift (rho_X x', rho_Y y', rho_Z z') [m/s^2] of the position channels (gravity is in V_z)."""
        return np.array([self.rho_x * x[7], self.rho_y * x[9], self.rho_z * x[11]])


@dataclass(frozen=True)
class ExtractLimits:
    """Limits of the virtual-control inversion (ERRATA B.8).

    Attributes:
        w_min: Floor of W = V_z + g [m/s^2]; keeps the collective thrust request positive.
        tilt_max: Largest tilt of the thrust vector [rad], or None.
        vz_min: Floor of V_z [m/s^2] (gravity excluded), or None.
        vz_max: Ceiling of V_z [m/s^2], or None.
    """

    w_min: float
    tilt_max: float | None = None
    vz_min: float | None = None
    vz_max: float | None = None


#: Realistic-preset limits of ``model_ch2_ch3.md`` section 2.3: V_z in [-0.7 g, 15 m/s^2], tilt <= 0.6 rad.
REALISTIC_TILT_MAX = 0.6  # rad
REALISTIC_VZ_MAX = 15.0  # m/s^2


def extract_limits(params: QuadParams, scope: str) -> ExtractLimits:
    """The inversion limits of a chapter scope, or the realistic ones when the actuators are limited.

    Args:
        params: Nominal parameters; ``ideal_actuators=False`` selects the realistic limits for any controller.
        scope: ``"ch3"``, ``"ch4"`` (Ch. 4-5) or ``"ch6"`` (Ch. 6-10), per the table of ERRATA B.8.

    Returns:
        The limits to pass to :func:`extract`.
    """
    g = params.g
    if not params.ideal_actuators:
        return ExtractLimits(w_min=0.3 * g, tilt_max=REALISTIC_TILT_MAX, vz_min=-0.7 * g, vz_max=REALISTIC_VZ_MAX)
    if scope == "ch3":
        return ExtractLimits(w_min=0.05 * g)
    if scope == "ch4":
        return ExtractLimits(w_min=1.0, tilt_max=0.6)
    if scope == "ch6":
        return ExtractLimits(w_min=0.1 * g)
    raise ValueError(f"scope must be 'ch3', 'ch4' or 'ch6', got {scope!r}")


def extract(v: Array, psi_d: float, m: float, g: float, limits: ExtractLimits) -> tuple[float, float, float, bool]:
    """Invert the virtual control V = (u1/m) R(phi_d, theta_d, psi_d) e3 - g e3 (ERRATA B.8).

    V_z excludes gravity: controllers whose law contains g (B-ITSMC, FOGSMC) pass V_z - g. With W =
    max(V_z + g, w_min) and the horizontal part scaled (never the angles clipped alone) so that its norm is at
    most W tan(tilt_max), the outputs are mutually consistent: u1 = m ||(V_x, V_y, W)||,
    theta_d = atan((V_x cos psi_d + V_y sin psi_d) / W), phi_d = asin(m (V_x sin psi_d - V_y cos psi_d) / u1).

    Args:
        v: Virtual control (V_x, V_y, V_z) [m/s^2].
        psi_d: Desired yaw [rad].
        m: Nominal mass [kg].
        g: Gravitational acceleration [m/s^2].
        limits: See :func:`extract_limits`.

    Returns:
        (u1 [N], phi_d [rad], theta_d [rad], limited): ``limited`` is True when any limit was active; the
        position integrators and adaptive laws must then be frozen.
    """
    vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    limited = False
    if limits.vz_min is not None and vz < limits.vz_min:
        vz, limited = limits.vz_min, True
    if limits.vz_max is not None and vz > limits.vz_max:
        vz, limited = limits.vz_max, True
    w = vz + g
    if w < limits.w_min:
        w, limited = limits.w_min, True
    if limits.tilt_max is not None:
        h = math.hypot(vx, vy)
        hmax = w * math.tan(limits.tilt_max)
        if h > hmax:
            vx, vy, limited = vx * hmax / h, vy * hmax / h, True
    u1 = m * math.sqrt(vx * vx + vy * vy + w * w)
    s, c = math.sin(psi_d), math.cos(psi_d)
    theta_d = math.atan((vx * c + vy * s) / w)
    phi_d = math.asin(max(-1.0, min(1.0, m * (vx * s - vy * c) / u1)))
    return u1, phi_d, theta_d, limited


class CommandFilter:
    """Critically damped (by default) second-order command filter, x'' = w^2 (r - x) - 2 zeta w x'.

    Discretised exactly for a zero-order-held input (matrix exponential of the 2x2 system), so it is exact at
    any control period and needs no sub-steps (ERRATA B.9). Each call returns the filtered value, its rate
    and its acceleration at the current instant, then advances the filter over one period with the new input.

    Args:
        omega_n: Natural frequency [rad/s] (40 for Ch. 3-7, 50 for Ch. 8-10).
        dt: Control period [s].
        zeta: Damping ratio.
        init: ``"ref"`` initialises at (r(0), 0) on the first call; ``"zero"`` at (0, 0) (Ch. 6 option).
    """

    def __init__(self, omega_n: float, dt: float, zeta: float = 1.0, init: str = "ref") -> None:
        if omega_n <= 0 or dt <= 0:
            raise ValueError("CommandFilter needs omega_n > 0 and dt > 0")
        if init not in ("ref", "zero"):
            raise ValueError(f"init must be 'ref' or 'zero', got {init!r}")
        self.omega_n, self.zeta, self.dt, self.init = float(omega_n), float(zeta), float(dt), init
        a = np.array([[0.0, 1.0], [-omega_n**2, -2.0 * zeta * omega_n]])
        self._phi = _expm2(a * dt)
        # Input matrix of the ZOH: the equilibrium (r, 0) is a fixed point, so Gamma = (I - Phi)[:, 0].
        self._gamma = (np.eye(2) - self._phi)[:, 0]
        self._x = np.zeros(2)
        self._started = False

    def reset(self) -> None:
        """Forget the filter state; the next call initialises it."""
        self._x = np.zeros(2)
        self._started = False

    def __call__(self, r: float) -> tuple[float, float, float]:
        """Feed the raw reference r; return (x_f, x_f', x_f'') at this instant."""
        if not self._started:
            self._x = np.array([r, 0.0]) if self.init == "ref" else np.zeros(2)
            self._started = True
        x, xd = float(self._x[0]), float(self._x[1])
        xdd = self.omega_n**2 * (r - x) - 2.0 * self.zeta * self.omega_n * xd
        self._x = self._phi @ self._x + self._gamma * r
        return x, xd, xdd

    @property
    def state(self) -> Array:
        """(x_f, x_f') of the filter."""
        return self._x.copy()


def _expm2(a: Array) -> Array:
    """Matrix exponential of a small matrix by scaling and squaring of a Taylor series (numpy only)."""
    norm = float(np.abs(a).sum(axis=1).max())
    k = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    b = a / 2.0**k
    out, term = np.eye(a.shape[0]), np.eye(a.shape[0])
    for i in range(1, 20):
        term = term @ b / i
        out = out + term
    for _ in range(k):
        out = out @ out
    return out


def saturation_flags(u: Array, params: QuadParams) -> int:
    """Saturation bit flags of wrench ``u`` allocated with the nominal parameters (0 with ideal actuators).

    The flags are ``SAT_THRUST | SAT_ROLL | SAT_PITCH | SAT_YAW``. Controllers freeze an attitude channel's
    integrators while its torque is limited (``model_ch2_ch3.md`` section 4.7).
    """
    if params.ideal_actuators:
        return 0
    return allocate(u, params)[2]
