"""Chapter 7: global time-varying sliding-mode control, non-adaptive (GTVSMC) and adaptive (RAGTVSMC).

Chapter 7 controls only altitude and attitude (channels phi, theta, psi, z; docs/controllers.md#chapter-7). Each
channel has the global time-varying surface (7.2)-(7.3), with the sign fix of docs/controllers.md#gtvsmc-1,

    s = e' + lambda(t) e - Upsilon(t),   lambda = n / (t_f - t),   Upsilon = A ((t_f - t) / t_f)^p  (t <= t_f),

whose A is latched on the first call so that s(0) = 0 (no reaching phase), and the law (7.5)-(7.9), (7.14)-(7.15)

    v = r'' - lambda e' - lambda' e + Upsilon' - K s - (a0 + a1 |e| + a2 |e'| + eta) sw(s),

with u_j = (v - f_j(X)) / b_j for the angles and u_m = m (g - rho_Z z' + v_z) / (cos phi cos theta) for the
thrust. The adaptive laws (7.16)-(7.18) of RAGTVSMC are a0' = mu0 |s|, a1' = mu1 |s| |e|, a2' = mu2 |s| |e'|.

The law runs on a leading batch axis of n vehicles: t is one time per row
(rows may be in different episodes), A_j is latched per row at its first call after reset / reset_rows,
and every per-channel array is (n, 4).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from baselines.base import ControllerBase
from baselines.common import (
    SAT_PITCH,
    SAT_ROLL,
    SAT_THRUST,
    SAT_YAW,
    BookModel,
    CommandFilter,
    book_vector,
    extract,
    extract_limits,
    omega_r,
    saturation_flags,
    switch,
    wrap,
)
from baselines.gains import GainRange, around, uniform
from quav_gym.dynamics import State
from quav_gym.reference import RefPoint

Array = npt.NDArray[np.float64]

#: Saturation bits of the channels (phi, theta, psi, z), for the per-channel freeze of the estimates.
_CHANNEL_BITS = np.array([SAT_ROLL, SAT_PITCH, SAT_YAW, SAT_THRUST], dtype=np.int64)

#: Channel order of every per-channel array of this module.
CHANNELS = ("phi", "theta", "psi", "z")
# The book's gains (docs/controllers.md#gtvsmc); t_f is not given (2 s [ours]).
K_BOOK = 120.0  # 1/s, "K j 120"
#: Reaching gain of the ``realistic`` set [1/s] (ours, docs/controllers.md#gtvsmc-6): with K = 120 the default task
#: fails at the default 10 ms control period (one seed in three hits the 5 m error bound; K dt = 1.2 is past the
#: discrete stability margin of the reaching term); K = 60 holds it at 10 ms.
K_REALISTIC = 60.0
ETA_BOOK = 0.5  # rad/s^2 (attitude) or m/s^2 (z)
N_BOOK = 5.0  # exponent of lambda = n / (t_f - t)
P_BOOK = 5.0  # exponent of Upsilon
MU_BOOK = (0.0118, 6.2942e-4, 0.01)  # adaptation rates (mu0, mu1, mu2), as Table A.7's attitude mu
TF_DEFAULT = 2.0  # s, predefined convergence time [ours]
#: The book's gains as one record.
BOOK_GAINS = {"K": K_BOOK, "eta": ETA_BOOK, "n": N_BOOK, "p": P_BOOK, "mu": MU_BOOK, "tf": TF_DEFAULT}


def _per_channel(value: float | Sequence[float], what: str) -> Array:
    arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (4,)).copy()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {value!r}")
    return arr


class GTVSMC(ControllerBase):
    """Global time-varying SMC with known bounds ("RTVGSMC"), Chapter 7 eqs. (7.2)-(7.9).

    In the Ch. 7 scenarios the reference carries phi_d, theta_d directly (``RefPoint.att``,
    docs/controllers.md#controller-interface) and x, y are left free, as printed. Without ``RefPoint.att`` (hover, the
    default task) an [ours] x/y outer loop V = r'' - rho x' - 4 e' - 4 e gives phi_d, theta_d through
    :func:`~baselines.common.extract` (W from the z law), filtered by the command filter (docs/controllers.md#gtvsmc-8);
    u1 is still the z law's u_m.

    Args:
        gains: ``"book"`` (default) or ``"realistic"`` (ours, docs/controllers.md#gtvsmc-6: K = 60 instead of 120 so the
            default task holds at the default 10 ms control period; everything else as ``book``).
        tf: Predefined convergence time t_f [s], one value or one per channel (phi, theta, psi, z).
        n: Exponent n of the gain lambda = n / (t_f - t) (one or per channel; n > 2).
        p: Exponent p of Upsilon (one or per channel; p > 1, p - n + 1 != 0).
        K: Linear reaching gain [1/s] (one or per channel); default 120 (``book``) or 60 (``realistic``).
        eta: Constant switching gain eta [rad/s^2 or m/s^2] (one or per channel).
        mu: Adaptation rates (mu0, mu1, mu2) of RAGTVSMC.
        a_known: Known bound coefficients (a0, a1, a2) when not adapting (default 0: switching gain = eta).
        adapt: Integrate the adaptive laws (default: False for ``gtvsmc``, True for ``ragtvsmc``).
        delta_frac: lambda is held at n / delta from t_f - delta on, delta = delta_frac t_f
            (docs/controllers.md#gtvsmc-3; 0.1 without noise, 0.5 recommended with measurement noise).
        sw: Switching function ``"tanh"`` (default, width ``xi``), ``"sign"`` (as printed) or ``"sat"``.
        xi: Boundary-layer width of ``tanh``/``sat`` [units of s].
        surface_sign: ``"fixed"`` (default, lambda = n / (t_f - t)) or ``"printed"`` (n / (t - t_f), diverges).
        xy_loop: ``"auto"`` (x/y loop only when the reference has no ``att``), ``"on"`` or ``"off"``.
        kp_xy: Proportional gain of the x/y loop [1/s^2].
        kd_xy: Derivative gain of the x/y loop [1/s].
        omega_n: Command filter natural frequency of the x/y loop's phi_d, theta_d [rad/s].
        filter_init: ``"ref"`` (default) or ``"zero"``.
        cos_min: Floor of cos(phi) cos(theta) in the thrust law.

    Deviations from the book:
        * lambda = n / (t_f - t) instead of the printed n / (t - t_f) (docs/controllers.md#gtvsmc-1): the book's own
          derivative (7.4) and analytic solution need it; the printed sign diverges (``surface_sign="printed"``).
        * A_j latched at the first call so that s_j(0) = 0 (docs/controllers.md#gtvsmc-1, docs/controllers.md#gtvsmc-2,
          docs/controllers.md#controller-interface); A_j may be negative.
        * lambda and its rate are clipped from t_f - delta on (docs/controllers.md#gtvsmc-3): lambda = n / delta,
          lambda' = 0. The book's Remark 7.2 form is garbled.
        * t_f = 2 s (not given, docs/controllers.md#gtvsmc-4). The typos of (7.14)-(7.18) are fixed
          (docs/controllers.md#gtvsmc-4): each channel uses its own rate error, the a2 laws use mu2, the thrust law's
          drag term is rho_Z z' (not "k6").
        * sign(s) -> tanh(s / 0.01) by default (docs/controllers.md#gtvsmc-5 [ours]); ``sw="sign"`` gives the printed
          law.
        * ``gains="realistic"``: K = 60 1/s (ours), for the 10 ms control period of the default task.
        * Non-adaptive bounds default to a = 0 (switching gain eta; not given in the book).
        * cos(phi) cos(theta) >= 0.2 in the thrust law [ours].
        * The x/y outer loop for hover and the default task is [ours] (docs/controllers.md#gtvsmc-8); Ch. 7 has none.
        * Adaptive estimates start at 0 and are frozen while the channel saturates (realistic preset only).
        * f_phi, f_theta use the measured Omega_r (docs/controllers.md#common-1).
    """

    name = "gtvsmc"
    _adaptive_default = False
    #: Tuning ranges (docs/controllers.md#tuning). K [1/s] is bounded by the discrete stability of the reaching
    #: term (K ctrl_dt past about 1.2 fails at 10 ms, docs/controllers.md#gtvsmc-6), so [6, 150] rather than a
    #: decade; n uniform in [2.5, 10] (n > 2), p in [1.5, 10] (p > 1); our x/y loop gains a decade around 4.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "K": GainRange(6.0, 150.0), "eta": around(0.5), "n": uniform(2.5, 10.0), "p": uniform(1.5, 10.0),
        "kp_xy": around(4.0), "kd_xy": around(4.0),
    }

    def __init__(self, gains: str = "book", tf: float | Sequence[float] = TF_DEFAULT,
                 n: float | Sequence[float] = N_BOOK, p: float | Sequence[float] = P_BOOK,
                 K: float | Sequence[float] | None = None, eta: float | Sequence[float] = ETA_BOOK,
                 mu: tuple[float, float, float] = MU_BOOK,
                 a_known: tuple[float, float, float] = (0.0, 0.0, 0.0), adapt: bool | None = None,
                 delta_frac: float = 0.1, sw: str = "tanh", xi: float = 0.01, surface_sign: str = "fixed",
                 xy_loop: str = "auto", kp_xy: float = 4.0, kd_xy: float = 4.0, omega_n: float = 40.0,
                 filter_init: str = "ref", cos_min: float = 0.2) -> None:
        if gains not in ("book", "realistic"):
            raise ValueError(f"{self.name}: gains must be 'book' or 'realistic', got {gains!r}")
        if surface_sign not in ("fixed", "printed"):
            raise ValueError(f"{self.name}: surface_sign must be 'fixed' or 'printed', got {surface_sign!r}")
        if xy_loop not in ("auto", "on", "off"):
            raise ValueError(f"{self.name}: xy_loop must be 'auto', 'on' or 'off', got {xy_loop!r}")
        if not 0.0 < delta_frac < 1.0:
            raise ValueError(f"{self.name}: delta_frac must be in (0, 1), got {delta_frac}")
        switch(0.0, sw, 1.0)  # validates the kind
        if K is None:
            K = K_REALISTIC if gains == "realistic" else K_BOOK
        super().__init__(gains=gains, tf=tf, n=n, p=p, K=K, eta=eta, mu=mu, a_known=a_known, adapt=adapt,
                         delta_frac=delta_frac, sw=sw, xi=xi, surface_sign=surface_sign, xy_loop=xy_loop,
                         kp_xy=kp_xy, kd_xy=kd_xy, omega_n=omega_n, filter_init=filter_init, cos_min=cos_min)
        # The exponent n is ``n_exp``: ``self.n`` is the batch size (ControllerBase).
        self.tf, self.n_exp, self.p = _per_channel(tf, "tf"), _per_channel(n, "n"), _per_channel(p, "p")
        self.K, self.eta = _per_channel(K, "K"), _per_channel(eta, "eta")
        if np.any(self.tf <= 0) or np.any(self.n_exp <= 0) or np.any(self.p <= 0):
            raise ValueError(f"{self.name}: tf, n and p must be > 0")
        if np.any(np.abs(self.p - self.n_exp + 1.0) < 1e-12):
            raise ValueError(f"{self.name}: p - n + 1 must not be 0 (the surface's analytic solution)")
        self.mu = np.asarray(mu, dtype=np.float64)
        self.a_known = np.asarray(a_known, dtype=np.float64)
        self.adapt = self._adaptive_default if adapt is None else bool(adapt)
        self.delta = float(delta_frac) * self.tf
        self.sw, self.xi = sw, float(xi)
        self.printed = surface_sign == "printed"
        self.xy_loop = xy_loop
        self.kp_xy, self.kd_xy = float(kp_xy), float(kd_xy)
        self.omega_n, self.filter_init, self.cos_min = float(omega_n), filter_init, float(cos_min)

    def _reset(self) -> None:
        assert self.params is not None
        n = self.n
        self.model = BookModel.from_params(self.params)
        self.limits = extract_limits(self.params, "ch6")
        self.ahat = np.tile(np.zeros(3) if self.adapt else self.a_known, (n, 4, 1))
        self.A = np.zeros((n, 4))
        self._latched = np.zeros(n, dtype=bool)
        self.filters = (CommandFilter(self.omega_n, self.dt, init=self.filter_init),
                        CommandFilter(self.omega_n, self.dt, init=self.filter_init))
        for f in self.filters:
            f.reset(n)

    def gain(self, t: float | Array) -> tuple[Array, Array]:
        """lambda(t) [1/s] and its rate [1/s^2] per channel, clipped from t_f - delta on (docs/controllers.md#gtvsmc-3).

        ``t`` is a float (result (4,)) or one time per row (n,) (result (n, 4)).
        """
        rem = self.tf - np.asarray(t, dtype=np.float64)[..., None]
        active = rem > self.delta
        safe = np.where(active, rem, self.delta)
        sgn = -1.0 if self.printed else 1.0
        lam = sgn * self.n_exp / safe
        # d/dt n/(t_f - t) = n/(t_f - t)^2; d/dt n/(t - t_f) = -n/(t - t_f)^2.
        dlam = np.where(active, sgn * self.n_exp / safe**2, 0.0)
        return lam, dlam

    def upsilon(self, t: float | Array) -> tuple[Array, Array]:
        """Upsilon(t) and its rate per channel (zero after t_f), with the latched A (eq. 7.3): (n, 4) each.

        ``t`` is a float (every row at the same time) or one time per row (n,).
        """
        # max(., 0) as a ufunc (np.clip's Python wrappers cost more than the operation); the ratio is never -0.0
        # (t_f > 0), the one input where np.maximum and np.clip differ (sign of zero).
        r = np.maximum((self.tf - np.asarray(t, dtype=np.float64)[..., None]) / self.tf, 0.0)
        ups = self.A * r**self.p
        dups = -self.A * self.p / self.tf * r ** (self.p - 1.0)
        return ups, dups

    def nominal_error(self, t: float | Array, e0: Array) -> Array:
        """The error on s = 0 at t <= t_f: C (t_f - t)^n - A (t_f - t)^(p+1) / (t_f^p (p - n + 1)).

        See docs/controllers.md#gtvsmc-1.

        ``e0`` is (4,) for a single vehicle (n = 1) or (n, 4); ``t`` a float or (n,); the result has the shape
        of ``e0``. Uses the unclipped gain, so it is the exact solution only for t < t_f - delta.
        """
        e0 = np.asarray(e0, dtype=np.float64)
        a = self.A.reshape(e0.shape)
        n, p, tf = self.n_exp, self.p, self.tf
        c = (e0 + a * tf / (p - n + 1.0)) / tf**n
        r = np.clip(tf - np.asarray(t, dtype=np.float64)[..., None], 0.0, None)
        return c * r**n - a * r ** (p + 1.0) / (tf**p * (p - n + 1.0))

    def _compute(self, t: Array, state: State, ref: RefPoint) -> Array:
        x = book_vector(state)  # (n, 12)
        m = self.model
        nb = x.shape[0]
        use_xy = self.xy_loop == "on" or (self.xy_loop == "auto" and ref.att is None)
        lam, dlam = self.gain(t)
        e, de, dd = np.zeros((nb, 4)), np.zeros((nb, 4)), np.zeros((nb, 4))
        e[:, 2], de[:, 2], dd[:, 2] = wrap(x[:, 4] - ref.yaw), x[:, 5] - ref.yaw_rate, ref.yaw_acc
        e[:, 3], de[:, 3], dd[:, 3] = x[:, 10] - ref.pos[:, 2], x[:, 11] - ref.vel[:, 2], ref.acc[:, 2]
        first = ~self._latched
        limited = np.zeros(nb, dtype=bool)
        if not use_xy:
            if ref.att is None:
                raise ValueError(f"{self.name}: xy_loop='off' needs a reference with direct attitude (RefPoint.att)")
            att = np.asarray(ref.att, dtype=np.float64)  # (n, 6): (phi, theta, phi', theta', phi'', theta'')
            phi_raw, theta_raw = att[:, 0], att[:, 1]
            phi_d, theta_d = phi_raw, theta_raw
            e[:, 0], e[:, 1] = x[:, 0] - att[:, 0], x[:, 2] - att[:, 1]
            de[:, 0], de[:, 1] = x[:, 1] - att[:, 2], x[:, 3] - att[:, 3]
            dd[:, :2] = att[:, 4:6]
        # A_j makes s_j(0) = 0 (docs/controllers.md#gtvsmc-1): A = e'(0) + lambda(0) e(0), latched on each row's first
        # call (docs/controllers.md#controller-interface). The x/y loop's phi/theta references exist only once the z law
        # has given W, so they latch below.
        latch = slice(0, 4) if not use_xy else slice(2, 4)
        any_first = bool(first.any())
        if any_first:
            self.A[:, latch] = np.where(first[:, None], de[:, latch] + lam[:, latch] * e[:, latch],
                                        self.A[:, latch])
        v = np.zeros((nb, 4))
        ups, dups = self.upsilon(t)
        v[:, 2:] = self._law(e[:, 2:], de[:, 2:], dd[:, 2:], lam[:, 2:], dlam[:, 2:], ups[:, 2:], dups[:, 2:],
                             slice(2, 4))
        # z law (7.15d): W = g - rho_Z z' + v_z is the vertical specific thrust the channel asks for.
        w = m.g - m.rho_z * x[:, 11] + v[:, 3]
        if use_xy:
            # [ours] x/y outer loop (docs/controllers.md#gtvsmc-8), inverted with W of the z law; u1 stays the z law's
            # u_m.
            drift_xy = np.empty((nb, 2))
            drift_xy[:, 0], drift_xy[:, 1] = m.rho_x * x[:, 7], m.rho_y * x[:, 9]
            vxy = (ref.acc[:, :2] - drift_xy
                   - self.kd_xy * (x[:, [7, 9]] - ref.vel[:, :2])
                   - self.kp_xy * (x[:, [6, 8]] - ref.pos[:, :2]))
            v_cmd = np.empty((nb, 3))
            v_cmd[:, :2], v_cmd[:, 2] = vxy, w - m.g
            _, phi_raw, theta_raw, limited = extract(v_cmd, ref.yaw, m.m, m.g, self.limits)
            phi_d, dphi_d, ddphi_d = self.filters[0](phi_raw)
            theta_d, dtheta_d, ddtheta_d = self.filters[1](theta_raw)
            e[:, 0], e[:, 1] = x[:, 0] - phi_d, x[:, 2] - theta_d
            de[:, 0], de[:, 1] = x[:, 1] - dphi_d, x[:, 3] - dtheta_d
            dd[:, 0], dd[:, 1] = ddphi_d, ddtheta_d
            if any_first:
                self.A[:, :2] = np.where(first[:, None], de[:, :2] + lam[:, :2] * e[:, :2], self.A[:, :2])
                ups, dups = self.upsilon(t)
        self._latched[:] = True
        v[:, :2] = self._law(e[:, :2], de[:, :2], dd[:, :2], lam[:, :2], dlam[:, :2], ups[:, :2], dups[:, :2],
                             slice(0, 2))
        cc = np.maximum(np.cos(x[:, 0]) * np.cos(x[:, 2]), self.cos_min)
        u1 = m.m * w / cc
        tau = m.torques(v[:, :3], x, omega_r(state.rotor_speeds))
        u = np.empty((nb, 4))
        u[:, 0], u[:, 1:] = u1, tau
        s = de + lam * e - ups
        sat = saturation_flags(u, self.params)  # type: ignore[arg-type]
        if self.adapt:
            abs_s = np.abs(s)
            adot = np.empty((nb, 4, 3))
            adot[..., 0], adot[..., 1], adot[..., 2] = (self.mu[0] * abs_s, self.mu[1] * abs_s * np.abs(e),
                                                        self.mu[2] * abs_s * np.abs(de))
            frozen = (sat[:, None] & _CHANNEL_BITS) != 0  # (n, 4)
            frozen[:, 3] |= limited
            self.ahat = np.where(frozen[:, :, None], self.ahat, self.ahat + self.dt * adot)
        raw, filt = np.empty((nb, 3)), np.empty((nb, 3))
        raw[:, 0], raw[:, 1], raw[:, 2] = phi_raw, theta_raw, ref.yaw
        filt[:, 0], filt[:, 1], filt[:, 2] = phi_d, theta_d, ref.yaw
        self.diagnostics = {"att_ref_raw": raw, "att_ref": filt,
                            "limited": np.asarray(limited, dtype=bool), "sat_flags": np.asarray(sat),
                            "s": s, "e": e, "lambda": lam, "upsilon": ups, "A": self.A.copy(),
                            "ahat": self.ahat.copy(), "xy_loop": np.full(nb, use_xy)}
        return u

    def _law(self, e: Array, de: Array, dd: Array, lam: Array, dlam: Array, ups: Array, dups: Array,
             ch: slice) -> Array:
        """The commanded accelerations v (n, len(ch)) of channels ``ch`` (eqs. 7.5-7.9 / 7.14-7.15, no drift)."""
        s = de + lam * e - ups
        a = self.ahat[:, ch]
        bound = a[..., 0] + a[..., 1] * np.abs(e) + a[..., 2] * np.abs(de) + self.eta[ch]
        return dd - lam * de - dlam * e + dups - self.K[ch] * s - bound * switch(s, self.sw, self.xi)

    def internal_state(self) -> Array:
        """The controller's memory: (n, 20) floats.

        Bound estimates (phi, theta, psi, z; (a0, a1, a2) each), the latched A_j, then the x/y loop's filter
        states (phi_c, phi_c', theta_c, theta_c').
        """
        if self.params is None:
            return np.zeros((self.n, 20))
        return np.concatenate([self.ahat.reshape(self.n, 12), self.A, self.filters[0].state,
                               self.filters[1].state], axis=-1)


class RAGTVSMC(GTVSMC):
    """Robust adaptive global time-varying SMC, Chapter 7 eqs. (7.14)-(7.18) (Theorem 7.2).

    :class:`GTVSMC` with the bound coefficients adapted: a0' = mu0 |s|, a1' = mu1 |s| |e|, a2' = mu2 |s| |e'|
    (mu = 0.0118, 6.2942e-4, 0.01), pure integrators from 0. Same arguments as :class:`GTVSMC`.

    Deviations from the book:
        * All those of :class:`GTVSMC`; the a2 laws use mu2 and each channel's own rate error
          (docs/controllers.md#gtvsmc-4).
        * With K = 120 the estimates stay below ~1e-3, so RAGTVSMC and GTVSMC are practically identical
          (docs/controllers.md#ragtvsmc-2): the book's claim that adaptation improves on RTVGSMC is not reproducible.
    """

    name = "ragtvsmc"
    _adaptive_default = True
    #: GTVSMC's ranges and a decade around each adaptation rate.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        **GTVSMC.SEARCH_SPACE, "mu[0]": around(0.0118), "mu[1]": around(6.2942e-4), "mu[2]": around(0.01)}


CONTROLLERS: dict[str, type] = {"gtvsmc": GTVSMC, "ragtvsmc": RAGTVSMC}

__all__ = ["BOOK_GAINS", "CHANNELS", "CONTROLLERS", "GTVSMC", "RAGTVSMC"]
