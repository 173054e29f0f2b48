"""Pieces every controller of the book shares, written once.

See docs/controllers.md#common-3, docs/controllers.md#common-4, docs/controllers.md#the-cascade.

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
from typing import Any

import numpy as np
import numpy.typing as npt

from quav_gym.dynamics import State
from quav_gym.motors import SAT_PITCH, SAT_ROLL, SAT_THRUST, SAT_YAW, allocate_many, omega_r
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
    "row_mask",
    "saturation_flags",
    "sig",
    "switch",
    "wrap",
]


def row_mask(rows: npt.ArrayLike, n: int) -> npt.NDArray[np.bool_]:
    """A boolean mask (n,) of batch rows, from a boolean mask (n,) or an array of row indices.

    Args:
        rows: Boolean mask of shape (n,), or integer row indices (a scalar index is accepted).
        n: Batch size.

    Returns:
        The mask; True marks a selected row.
    """
    r = np.asarray(rows)
    if r.dtype == np.bool_:
        if r.shape != (n,):
            raise ValueError(f"a boolean row mask must have shape ({n},), got {r.shape}")
        return r.copy()
    mask = np.zeros(n, dtype=bool)
    idx = r.astype(np.int64).reshape(-1)
    if idx.size and (idx.min() < -n or idx.max() >= n):
        raise IndexError(f"row index out of range for a batch of {n}: {idx.tolist()}")
    mask[idx] = True
    return mask


def sig(x: float | Array, a: float) -> float | Array:
    """sig^a(x) = |x|^a sign(x), odd and continuous for a > 0 (elementwise)."""
    return np.sign(x) * np.abs(x) ** a


def switch(s: float | Array, kind: str = "tanh", xi: float = 0.05) -> float | Array:
    """Switching function of a sliding variable, elementwise.

    Args:
        s: Sliding variable(s), any shape.
        kind: ``"sign"`` (discontinuous, chatters), ``"tanh"`` (tanh(s / xi)) or ``"sat"`` (clip(s / xi, -1, 1)).
        xi: Boundary-layer width, in the units of s.

    Returns:
        A value in [-1, 1] of the shape of ``s``.
    """
    if kind == "sign":
        return np.sign(s)
    if kind == "tanh":
        return np.tanh(s / xi)
    if kind == "sat":
        return np.minimum(np.maximum(s / xi, -1.0), 1.0)  # np.clip's rule, without its wrappers
    raise ValueError(f"switching function must be 'sign', 'tanh' or 'sat', got {kind!r}")


def wrap(a: float | Array) -> float | Array:
    """Wrap angle error(s) into (-pi, pi] [rad], elementwise (docs/controllers.md#common-11: e_psi is wrapped).

    A Python float in gives a Python float out; arrays keep their shape.
    """
    out = np.pi - np.remainder(np.pi - _f64(a), 2.0 * np.pi)
    return float(out) if out.ndim == 0 else out


def book_vector(state: State) -> Array:
    """The book's state X = (phi, phi', theta, theta', psi, psi', x, x', y, y', z, z') (docs/controllers.md#common-11).

    The angle rates are Euler rates eta_dot = W(eta) omega, not body rates.

    Args:
        state: A state whose fields have shape (3,) or a leading batch axis (n, 3).

    Returns:
        X of shape (12,) or (n, 12).
    """
    e, ed = _f64(state.euler), _f64(state.euler_rate)
    p, v = _f64(state.pos), _f64(state.vel)
    # Interleaved by strided assignment (a copy, bit-identical to stacking the twelve columns).
    out = np.empty((*e.shape[:-1], 12))
    out[..., 0:6:2], out[..., 1:6:2], out[..., 6::2], out[..., 7::2] = e[..., :3], ed[..., :3], p[..., :3], v[..., :3]
    return out


def _f64(a: Any) -> Array:
    """``np.asarray(a, dtype=np.float64)``, without the call when ``a`` already is a float64 ndarray."""
    return a if type(a) is np.ndarray and a.dtype == np.float64 else np.asarray(a, dtype=np.float64)


@dataclass(frozen=True)
class BookModel:
    """Control-oriented model of the nominal parameters (docs/controllers.md#control-oriented-model).

    X2' = rho1 X4 X6 + rho2 Omega_r X4 + rho3 X2^2 + b1 u2 + d_phi, and likewise for theta and psi;
    X8' = rho_X X8 + V_x + d_x with V = (u1/m) R e3 - g e3. rho2 = -I_r/Ixx and rho5 = +I_r/Iyy use the one
    Omega_r of :func:`quav_gym.motors.omega_r` (docs/controllers.md#common-1).

    Every method is shape-polymorphic: book states ``x`` of shape (..., 12) with Omega_r of shape (...).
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

    def attitude_drift(self, x: Array, om_r: float | Array) -> Array:
        """Drift (f_phi, f_theta, f_psi) [rad/s^2] (..., 3) of the attitude channels at book state ``x``.

        Args:
            x: Book state(s) (..., 12).
            om_r: Signed rotor speed sum Omega_r [rad/s] (...).
        """
        x = _f64(x)
        x1, x3, x5 = x[..., 1], x[..., 3], x[..., 5]
        out = np.empty((*x.shape[:-1], 3))
        out[..., 0] = self.rho1 * x3 * x5 + self.rho2 * om_r * x3 + self.rho3 * x1**2
        out[..., 1] = self.rho4 * x1 * x5 + self.rho5 * om_r * x1 + self.rho6 * x3**2
        out[..., 2] = self.rho7 * x1 * x3 + self.rho8 * x5**2
        return out

    def torques(self, a_att: Array, x: Array, om_r: float | Array) -> Array:
        """Torques (u2, u3, u4) [N m] (..., 3) that give the commanded angular accelerations ``a_att`` [rad/s^2].

        Args:
            a_att: Commanded (phi'', theta'', psi'') [rad/s^2] (..., 3).
            x: Book state(s) (..., 12).
            om_r: Signed rotor speed sum Omega_r [rad/s] (...).
        """
        a = _f64(a_att)
        f = self.attitude_drift(x, om_r)
        lead = f.shape[:-1] if a.shape == f.shape else np.broadcast_shapes(a.shape[:-1], f.shape[:-1])
        out = np.empty((*lead, 3))
        out[..., 0] = (a[..., 0] - f[..., 0]) / self.b1
        out[..., 1] = (a[..., 1] - f[..., 1]) / self.b2
        out[..., 2] = (a[..., 2] - f[..., 2]) / self.b3
        return out

    def position_drift(self, x: Array) -> Array:
        """Drift (rho_X x', rho_Y y', rho_Z z') [m/s^2] (..., 3) of the position channels (gravity is in V_z)."""
        x = _f64(x)
        out = np.empty((*x.shape[:-1], 3))
        out[..., 0], out[..., 1], out[..., 2] = self.rho_x * x[..., 7], self.rho_y * x[..., 9], self.rho_z * x[..., 11]
        return out


@dataclass(frozen=True)
class ExtractLimits:
    """Limits of the virtual-control inversion (docs/controllers.md#common-3).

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


#: Realistic-preset limits of docs/controllers.md#common-6: V_z in [-0.7 g, 15 m/s^2], tilt <= 0.6 rad.
REALISTIC_TILT_MAX = 0.6  # rad
REALISTIC_VZ_MAX = 15.0  # m/s^2


def extract_limits(params: QuadParams, scope: str) -> ExtractLimits:
    """The inversion limits of a chapter scope, or the realistic ones when the actuators are limited.

    Args:
        params: Nominal parameters; ``ideal_actuators=False`` selects the realistic limits for any controller.
        scope: ``"ch3"``, ``"ch4"`` (Ch. 4-5) or ``"ch6"`` (Ch. 6-10), per the table of docs/controllers.md#common-3.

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


def extract(v: Array, psi_d: float | Array, m: float, g: float, limits: ExtractLimits,
            residual: Array | None = None) -> tuple[Any, Any, Any, Any]:
    """Invert the virtual control V = (u1/m) R(phi_d, theta_d, psi_d) e3 - g e3, elementwise.

    See docs/controllers.md#common-3.

    This is also the hook of the ``acceleration`` residual level: ``residual`` is added to V before the limits and
    the inversion, so a learned correction passes through the same limits (and anti-windup flags) as the law.

    V_z excludes gravity: controllers whose law contains g (B-ITSMC, FOGSMC) pass V_z - g. With W =
    max(V_z + g, w_min) and the horizontal part scaled (never the angles clipped alone) so that its norm is at
    most W tan(tilt_max), the outputs are mutually consistent: u1 = m ||(V_x, V_y, W)||,
    theta_d = atan((V_x cos psi_d + V_y sin psi_d) / W), phi_d = asin(m (V_x sin psi_d - V_y cos psi_d) / u1).

    Args:
        v: Virtual control(s) (V_x, V_y, V_z) [m/s^2], shape (..., 3).
        psi_d: Desired yaw(s) [rad], shape (...) (or broadcastable to it).
        m: Nominal mass [kg].
        g: Gravitational acceleration [m/s^2].
        limits: See :func:`extract_limits`.
        residual: Virtual-acceleration offset (dV_x, dV_y, dV_z) [m/s^2] of the shape of ``v``, or None (nothing
            added; a zero offset gives the same result bit for bit).

    Returns:
        (u1 [N], phi_d [rad], theta_d [rad], limited), each of shape (...): Python floats and a bool for a
        single (3,) input, arrays (float64, float64, float64, bool) otherwise. ``limited`` is True where any
        limit was active; the position integrators and adaptive laws must then be frozen.
    """
    va = _f64(v)
    if residual is not None:
        va = va + _f64(residual)
    vx, vy, vz = va[..., 0], va[..., 1], va[..., 2]
    psi = _f64(psi_d)
    if psi.shape != vx.shape:
        psi = np.broadcast_to(psi, vx.shape)
    # ``limited`` is the OR of the active limits' masks (built from the first one, no zeros array).
    limited: Any = None
    if limits.vz_min is not None:
        low = vz < limits.vz_min
        vz, limited = np.where(low, limits.vz_min, vz), low
    if limits.vz_max is not None:
        high = vz > limits.vz_max
        vz, limited = np.where(high, limits.vz_max, vz), high if limited is None else limited | high
    w = vz + g
    low = w < limits.w_min
    w, limited = np.where(low, limits.w_min, w), low if limited is None else limited | low
    if limits.tilt_max is not None:
        h = np.hypot(vx, vy)
        hmax = w * math.tan(limits.tilt_max)
        over = h > hmax
        hs = np.where(over, h, 1.0)
        vx, vy, limited = np.where(over, vx * hmax / hs, vx), np.where(over, vy * hmax / hs, vy), limited | over
    u1 = m * np.sqrt(vx * vx + vy * vy + w * w)
    s, c = np.sin(psi), np.cos(psi)
    theta_d = np.arctan((vx * c + vy * s) / w)
    # minimum(maximum(.)) is np.clip's own elementwise rule (NaN kept), without its Python wrappers.
    phi_d = np.arcsin(np.minimum(np.maximum(m * (vx * s - vy * c) / u1, -1.0), 1.0))
    if vx.ndim == 0:
        return float(u1), float(phi_d), float(theta_d), bool(limited)
    return u1, phi_d, theta_d, limited


class CommandFilter:
    """Critically damped (by default) second-order command filter, x'' = w^2 (r - x) - 2 zeta w x'.

    Discretised exactly for a zero-order-held input (matrix exponential of the 2x2 system), so it is exact at
    any control period and needs no sub-steps (docs/controllers.md#common-4). Each call returns the filtered value, its
    rate and its acceleration at the current instant, then advances the filter over one period with the new input.

    The filter runs a batch of ``n`` independent rows, each with its own "started" flag: a row initialises
    at its first call after construction, :meth:`reset` or :meth:`reset_rows`. Called with a Python float
    (batch of 1, the transitional single-vehicle use) it returns floats and :attr:`state` is (2,); called
    with an (n,) array, or after ``reset(n)``, it returns (n,) arrays and :attr:`state` is (n, 2).

    Args:
        omega_n: Natural frequency [rad/s] (40 for Ch. 3-7, 50 for Ch. 8-10).
        dt: Control period [s].
        zeta: Damping ratio.
        init: ``"ref"`` initialises at (r(0), 0) on the first call; ``"zero"`` at (0, 0) (Ch. 6 option).
        n: Batch size; None is a batch of 1 that adopts the size of the first array it is fed.
    """

    def __init__(self, omega_n: float, dt: float, zeta: float = 1.0, init: str = "ref",
                 n: int | None = None) -> None:
        if omega_n <= 0 or dt <= 0:
            raise ValueError("CommandFilter needs omega_n > 0 and dt > 0")
        if init not in ("ref", "zero"):
            raise ValueError(f"init must be 'ref' or 'zero', got {init!r}")
        self.omega_n, self.zeta, self.dt, self.init = float(omega_n), float(zeta), float(dt), init
        a = np.array([[0.0, 1.0], [-omega_n**2, -2.0 * zeta * omega_n]])
        self._phi = _expm2(a * dt)
        # Input matrix of the ZOH: the equilibrium (r, 0) is a fixed point, so Gamma = (I - Phi)[:, 0].
        self._gamma = (np.eye(2) - self._phi)[:, 0]
        # The same coefficients as Python floats (float64 values), read once instead of indexed every call.
        self._coef = (float(self._phi[0, 0]), float(self._phi[0, 1]), float(self._gamma[0]),
                      float(self._phi[1, 0]), float(self._phi[1, 1]), float(self._gamma[1]))
        self._batched = False
        self.n = 1
        self.reset(n)

    def reset(self, n: int | None = None) -> None:
        """Forget the filter state of every row; the next call initialises it.

        Args:
            n: New batch size (switches to batched outputs); None keeps the current size and mode.
        """
        if n is not None:
            if int(n) < 1:
                raise ValueError(f"CommandFilter batch size must be >= 1, got {n!r}")
            self.n, self._batched = int(n), True
        # Column-major, so that x_f and x_f' of all rows are contiguous (n,) columns.
        self._x = np.zeros((self.n, 2), order="F")
        self._started = np.zeros(self.n, dtype=bool)
        self._all_started = False  # == self._started.all(), kept so a running filter skips the reduction

    def reset_rows(self, rows: npt.ArrayLike) -> None:
        """Forget the state of the selected rows (bool mask (n,) or indices); they re-initialise at their next call."""
        mask = row_mask(rows, self.n)
        self._x[mask] = 0.0
        self._started[mask] = False
        self._all_started = False

    def __call__(self, r: float | Array) -> tuple[Any, Any, Any]:
        """Feed the raw reference r (a float, or (n,)); return (x_f, x_f', x_f'') at this instant, each like r."""
        ra = _f64(r)
        scalar = ra.ndim == 0
        if not scalar and not self._batched and not self._started.any() and ra.shape != (self.n,):
            self.reset(ra.shape[0])
        rb = ra.reshape(1) if scalar else ra
        if rb.shape != (self.n,):
            raise ValueError(f"CommandFilter of batch {self.n} fed shape {ra.shape}")
        if not scalar:
            self._batched = True
        if not self._all_started:
            new = ~self._started
            self._x[new, 0] = rb[new] if self.init == "ref" else 0.0
            self._x[new, 1] = 0.0
            self._started[new] = True
            self._all_started = True
        # Views, not copies: self._x is replaced below and the array they view is never written again.
        x, xd = self._x[:, 0], self._x[:, 1]
        w, z = self.omega_n, self.zeta
        xdd = w**2 * (rb - x) - 2.0 * z * w * xd
        p00, p01, g0, p10, p11, g1 = self._coef
        # Written out (not a matmul) so every row sums in the same order whatever the batch size.
        nxt = np.empty((self.n, 2), order="F")
        nxt[:, 0] = p00 * x + p01 * xd + g0 * rb
        nxt[:, 1] = p10 * x + p11 * xd + g1 * rb
        self._x = nxt
        if scalar:
            return float(x[0]), float(xd[0]), float(xdd[0])
        return x, xd, xdd

    @property
    def state(self) -> Array:
        """(x_f, x_f') of the filter: (n, 2) in batched use, (2,) in single (float) use."""
        return self._x.copy() if self._batched else self._x[0].copy()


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


def saturation_flags(u: Array, params: QuadParams) -> Any:
    """Saturation bit flags of wrench(es) ``u`` (..., 4) allocated with the nominal parameters.

    The flags are ``SAT_THRUST | SAT_ROLL | SAT_PITCH | SAT_YAW`` (0 with ideal actuators). Controllers freeze
    an attitude channel's integrators while its torque is limited (docs/controllers.md#common-5).

    Returns:
        An int for a single (4,) wrench, else an int64 array of shape (...).
    """
    ua = _f64(u)
    lead = ua.shape[:-1]
    flags = np.zeros(lead, dtype=np.int64) if params.ideal_actuators else allocate_many(ua, params)[2]
    return int(flags) if flags.ndim == 0 else flags
