"""The book's fractional-order sliding-mode controllers, Chapters 8-10 (docs/controllers.md#chapters-8-to-10).

* :class:`FOSTPIDSMC` (``fo-st-pid-smc``), Ch. 8: a PI^lambda D^alpha sliding surface with an equivalent
  control, a fractional reaching law and a super-twisting term (eqs. 8.1-8.30).
* :class:`FOGSMC` (``fogsmc``), Ch. 9: global SMC on a "bended" error that starts at rest, with a fractional
  PID-type surface and a power-rate reaching law (eqs. 9.3-9.27).
* :class:`AFONFTSMC` (``afonftsmc``), Ch. 10: a fractional nonsingular fast terminal surface with adaptive
  disturbance-bound estimates (eqs. 10.1-10.30).

All three are cascades, written once in :class:`FOCascade` (docs/controllers.md#chapters-8-to-10): the position errors
feed the position loop's fractional operators and law, which gives the virtual acceleration V (gravity
excluded); :func:`~baselines.common.extract` (scope ``"ch6"``, W >= 0.1 g) turns V into u1 and the raw roll and
pitch demands; a :class:`~baselines.common.CommandFilter` (omega_n = 50 rad/s, docs/controllers.md#common-4) gives
phi_d, theta_d and their first two derivatives **at this step**; the attitude errors feed the attitude loop, whose
commanded angular accelerations become torques through the control-oriented model's drift and input gains
(:class:`~baselines.common.BookModel`). Integrators and adaptive laws advance by forward Euler at the end of the
step. psi_d and its derivatives come from the reference, unfiltered.

Fractional operators are the online Oustaloup filters of :mod:`baselines.fractional` (standard form, Tustin,
zero initial state). Following docs/controllers.md#frac-4, a derivative of a signal whose derivative is known
is computed as an integral of that derivative ("Caputo composition", e.g. D^alpha e = I^(1 - alpha) e'); direct
D^r filters are used only where the book's law has no analytic derivative.

Batching: every law runs on a leading batch axis of n vehicles, written once.
The loops' arrays are (n, 3) (AFONFTSMC's estimates (n, 3, 3)), each :class:`FOBank` is one operator with
(n, 3) state, per-row branches (holds, freezes, FOGSMC's latch of e(0), the bending polynomial's end) are masks,
and rows restart independently through :meth:`~baselines.base.ControllerBase.reset_rows`. Every row's numbers
are those of a single controller bit for bit (the arithmetic is elementwise, in the single-vehicle order). The
loop classes also accept ``n=None``: one vehicle with (3,) arrays, for tests of a loop on its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar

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
    sig,
    switch,
    wrap,
)
from baselines.fractional import FractionalDerivative, FractionalIntegral, OperatorGroup
from baselines.gains import GainRange, around, uniform
from quav_gym.dynamics import State
from quav_gym.reference import RefPoint

Array = npt.NDArray[np.float64]

_ATT_BITS = np.array([SAT_ROLL, SAT_PITCH, SAT_YAW], dtype=np.int64)

#: Command filter natural frequency of Ch. 8-10 [rad/s] (docs/controllers.md#common-4).
OMEGA_N = 50.0


@dataclass(frozen=True)
class OperatorSettings:
    """How the fractional operators of one controller are approximated (docs/controllers.md#frac-1).

    Attributes:
        method: ``"oustaloup"`` (online default) or ``"gl"`` (Grunwald-Letnikov, slow; for checks).
        band: Approximation band (w_low, w_high) [rad/s].
        order: N of the standard Oustaloup form (2N + 1 sections), or the CRONE cell count with
            ``form="crone"``.
        form: ``"standard"`` or ``"crone"``.
        memory: Grunwald-Letnikov memory length [s] (None: full memory).
    """

    method: str = "oustaloup"
    band: tuple[float, float] = (0.01, 100.0)
    order: int = 5
    form: str = "standard"
    memory: float | None = None

    def make(self, r: float, dt: float, shape: tuple[int, ...] = ()) -> Any:
        """An operator of real order ``r`` (r > 0 derivative D^r, r < 0 integral I^|r|) at period ``dt`` [s].

        ``shape`` is the per-row signal shape of the batched operator (:mod:`baselines.fractional`).
        """
        kw: dict[str, Any] = {"method": self.method, "band": tuple(self.band), "order": int(self.order),
                              "form": self.form, "memory": self.memory, "shape": shape}
        if r > 0:
            return FractionalDerivative(float(r), dt, **kw)
        if r < 0:
            return FractionalIntegral(float(-r), dt, **kw)
        raise ValueError("a fractional operator of order 0 is the identity; do not build one")


#: Ch. 8 and Ch. 10 settings (book: "order 10, 0.01-100 rad/s"; docs/controllers.md#frac-1 standard N = 5).
OPS_CH8_CH10 = OperatorSettings(band=(0.01, 100.0), order=5)
#: Ch. 9 settings (book: "2-order Oustaloup modified filter, 0.02-50 rad/s"; docs/controllers.md#frac-1 N = 2).
OPS_CH9 = OperatorSettings(band=(0.02, 50.0), order=2)


def _columns(*cols: npt.ArrayLike) -> Array:
    """Stack (n,) arrays as the columns of an (n, k) array (a cheaper np.stack(cols, axis=1) for small n)."""
    # TODO(common): a shared column-stacking helper for every batched cascade.
    out = np.empty((np.shape(cols[0])[0], len(cols)))
    for i, c in enumerate(cols):
        out[:, i] = c
    return out


def lead_shape(n: int | None) -> tuple[int, ...]:
    """Leading shape of a loop's arrays: (n,) for a batch of n vehicles, () for one unbatched vehicle."""
    return () if n is None else (int(n),)


class FOBank:
    """One fractional operator applied to the three axes of a loop, for a batch of vehicles, with an optional hold.

    Args:
        r: Order (> 0 derivative, < 0 integral).
        dt: Control period [s].
        settings: Approximation settings.
        n: Batch size (inputs (n, width)); None (default): one vehicle with inputs of shape (width,).
        width: Signals per vehicle.
    """

    def __init__(self, r: float, dt: float, settings: OperatorSettings, n: int | None = None, width: int = 3) -> None:
        self.r = float(r)
        self.op = settings.make(r, dt, (int(width),))
        self.op.reset(1 if n is None else int(n))
        self._lead = (*lead_shape(n), int(width))

    @property
    def y(self) -> Array:
        """The last outputs, (n, width) (or (width,) unbatched)."""
        # The operator's last outputs (restarted with its rows by reset_rows, zero after reset).
        return np.array(self.op._y_last, dtype=np.float64).reshape(self._lead)

    def reset(self) -> None:
        """Return every operator to its zero initial state."""
        self.op.reset(self.op.n)

    def __call__(self, x: Array, hold: Array | None = None) -> Array:
        """Feed one sample per signal and return the outputs.

        Where ``hold`` is True the operator is not advanced and keeps its last output (a frozen integrator).
        """
        return self.op(x, hold)


class FOBankGroup:
    """Independent :class:`FOBank` s of one loop advanced in one call (:class:`~baselines.fractional.OperatorGroup`).

    ``group(xs, holds)`` equals ``[bank(x, hold) for bank, x, hold in zip(banks, xs, holds)]`` bit for bit.

    Args:
        banks: The banks, in the order of the inputs.
    """

    def __init__(self, banks: list[FOBank] | tuple[FOBank, ...]) -> None:
        self.group = OperatorGroup([b.op for b in banks])

    def __call__(self, xs: list[Array] | tuple[Array, ...], holds: list[Any] | tuple[Any, ...] | None = None
                 ) -> list[Array]:
        """Advance every bank one sample and return their outputs."""
        return self.group(xs, holds)


class FOCascade(ControllerBase):
    """Cascade plumbing shared by the Ch. 8-10 controllers and their FO comparators.

    See docs/controllers.md#chapters-8-to-10.

    Subclasses implement :meth:`_make_loops` (build operators and states), :meth:`_position` and
    :meth:`_attitude`, which return the loop's feedback part w of the commanded acceleration (the cascade adds
    the reference acceleration and cancels the model drift), and :meth:`_commit`, which advances integrators
    and adaptive laws after the output is known. Freezing follows docs/controllers.md#common-3: the Euler updates use
    this step's limit flags; the integral-type fractional operators, which must run before the inversion, are held
    from the step after a limit is first seen.

    Args:
        omega_n: Attitude command filter natural frequency [rad/s].
        scope: Inversion limits of :func:`~baselines.common.extract_limits` (``"ch6"``: Ch. 6-10).
        tilt_max: Optional tilt limit of the inversion [rad] (None: the scope's, i.e. none in the book
            preset). The limit scales the horizontal demand (never the angles alone) and freezes the position
            integrators while active (docs/controllers.md#common-3); an [ours] option, off by default.
        **config: Recorded in :attr:`config`.
    """

    name = "fo-cascade"
    #: The laws run on a leading batch axis of n vehicles.

    def __init__(self, omega_n: float = OMEGA_N, scope: str = "ch6", tilt_max: float | None = None,
                 **config: Any) -> None:
        super().__init__(omega_n=omega_n, scope=scope, tilt_max=tilt_max, **config)
        if not omega_n > 0:
            raise ValueError(f"{self.name}: omega_n must be > 0 rad/s, got {omega_n!r}")
        if tilt_max is not None and not 0 < tilt_max < 0.5 * math.pi:
            raise ValueError(f"{self.name}: tilt_max must be in (0, pi/2) rad, got {tilt_max!r}")
        self.omega_n, self.scope, self.tilt_max = float(omega_n), scope, tilt_max

    # -- to implement -------------------------------------------------------------------------------------
    def _make_loops(self) -> None:
        raise NotImplementedError

    def _position(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        """Position-loop part w of V = r'' - rho x' + w, (n, 3) [m/s^2].

        Args:
            t: Time since each row's reset, (n,) [s].
            e: Position errors (actual - desired), (n, 3) [m].
            de: Their rates, (n, 3) [m/s].
            hold: (n, 3), True while the row's previous step was limited (hold integrator-like operators).
            racc: Reference accelerations, (n, 3) [m/s^2].
            rate: Measured velocity, (n, 3) [m/s].
        """
        raise NotImplementedError

    def _attitude(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        """Attitude-loop part w of the commanded angular acceleration r'' + w, (n, 3) [rad/s^2].

        Same arguments as :meth:`_position` for (phi, theta, psi), with the filtered references' accelerations
        and the measured Euler rates.
        """
        raise NotImplementedError

    def _commit(self, freeze_pos: Array, freeze_att: Array) -> None:
        """Advance the loops' integrators and adaptive laws over one period (forward Euler)."""

    # -- shared ---------------------------------------------------------------------------------------------
    def _reset(self) -> None:
        assert self.params is not None
        self.model = BookModel.from_params(self.params)
        self.limits = extract_limits(self.params, self.scope)
        if self.tilt_max is not None:
            own = self.limits.tilt_max
            self.limits = replace(self.limits, tilt_max=self.tilt_max if own is None else min(own, self.tilt_max))
        self.filters = (CommandFilter(self.omega_n, self.dt), CommandFilter(self.omega_n, self.dt))
        for f in self.filters:
            f.reset(self.n)
        # The position loop cannot know whether this step's inversion will be limited before it runs; it
        # uses the previous step's flag for the operators it holds and the current one for the Euler updates.
        self._limited_prev = np.zeros(self.n, dtype=bool)
        self._sat_prev = np.zeros(self.n, dtype=np.int64)
        self._make_loops()

    def _compute(self, t: Array, state: State, ref: RefPoint) -> Array:
        x = book_vector(state)
        m = self.model
        om_r = omega_r(state.rotor_speeds)
        hold_p = np.repeat((self._limited_prev | (self._sat_prev & SAT_THRUST).astype(bool))[:, None], 3, axis=1)
        hold_a = (self._sat_prev[:, None] & _ATT_BITS) != 0
        # 1. position loop -> V (gravity excluded).
        e_p, de_p = state.pos - ref.pos, state.vel - ref.vel
        v = ref.acc - m.position_drift(x) + self._position(t, e_p, de_p, hold_p, ref.acc, state.vel)
        # 2. inversion and command filter.
        u1, phi_raw, theta_raw, limited = extract(v, ref.yaw, m.m, m.g, self.limits)
        phi_d, dphi_d, ddphi_d = self.filters[0](phi_raw)
        theta_d, dtheta_d, ddtheta_d = self.filters[1](theta_raw)
        # 3. attitude loop with this step's phi_d, theta_d (docs/controllers.md#chapters-8-to-10).
        e_a = _columns(x[:, 0] - phi_d, x[:, 2] - theta_d, wrap(x[:, 4] - ref.yaw))
        de_a = _columns(x[:, 1] - dphi_d, x[:, 3] - dtheta_d, x[:, 5] - ref.yaw_rate)
        dd_a = _columns(ddphi_d, ddtheta_d, ref.yaw_acc)
        a_cmd = dd_a + self._attitude(t, e_a, de_a, hold_a, dd_a, state.euler_rate)
        tau = m.torques(a_cmd, x, om_r)
        u = _columns(u1, tau[:, 0], tau[:, 1], tau[:, 2])
        sat = np.asarray(saturation_flags(u, self.params), dtype=np.int64)  # type: ignore[arg-type]
        # 4. integrators and adaptive laws, frozen while limited (docs/controllers.md#common-3).
        freeze_p = np.repeat((limited | (sat & SAT_THRUST).astype(bool))[:, None], 3, axis=1)
        freeze_a = (sat[:, None] & _ATT_BITS) != 0
        self._limited_prev, self._sat_prev = limited.copy(), sat.copy()  # diagnostics keep their own arrays
        self.diagnostics = {"att_ref_raw": _columns(phi_raw, theta_raw, ref.yaw),
                            "att_ref": _columns(phi_d, theta_d, ref.yaw), "phi_d_raw": phi_raw,
                            "theta_d_raw": theta_raw, "phi_d": phi_d, "theta_d": theta_d, "v": v,
                            "limited": limited, "sat": sat}
        self._commit(freeze_p, freeze_a)
        return u

    def _filter_state(self) -> Array:
        return np.concatenate([self.filters[0].state, self.filters[1].state], axis=1)


# ================================================================================================ Chapter 8

@dataclass(frozen=True)
class FOSTPIDGains:
    """Gains of one loop (three axes) of FO-ST-PID-SMC (Table 8.1 = Table A.4; docs/controllers.md#fo-st-pid-smc).

    Attributes:
        k0: Proportional weight of the surface.
        k1: Weight of I^lambda e [1/s^lambda].
        k2: Weight of D^alpha e [s^alpha].
        eps1: Fractional reaching gain (on D^q sw(s)).
        eps2: Linear reaching gain (on s) [1/s].
        alpha: Order of the surface's derivative term.
        lam: Order of the surface's integral term.
        q: Order of the reaching law's derivative D^q sw(s).
        b1: Super-twisting gain on sig^(1/2)(s).
        b2: Super-twisting gain on the integral of sw(s).
        xi: Width of the tanh switching function, in the units of s.
    """

    k0: float
    k1: float
    k2: float
    eps1: float
    eps2: float
    alpha: float
    lam: float
    q: float
    b1: float
    b2: float
    xi: float

    def __post_init__(self) -> None:
        if not (0 < self.alpha < 1 and 0 < self.lam < 1 and 0 < self.q < 1):
            raise ValueError("FO-ST-PID-SMC orders alpha, lambda, q must lie in (0, 1)")
        if min(self.k2, self.xi) <= 0 or min(self.k0, self.k1, self.eps1, self.eps2, self.b1, self.b2) < 0:
            raise ValueError("FO-ST-PID-SMC needs k2, xi > 0 and the other gains >= 0")


#: Table 8.1, position loop i = x, y, z (tanh width 0.05 [ASSUMED], docs/controllers.md#fo-st-pid-smc-1).
FOSTPID_POS = FOSTPIDGains(k0=0.7474, k1=0.0144, k2=0.1374, eps1=0.6617, eps2=1.0, alpha=0.9, lam=0.9, q=0.1,
                           b1=0.6617, b2=1.0, xi=0.05)
#: Table 8.1, attitude loop j = phi, theta, psi (tanh width 0.5 [ASSUMED], docs/controllers.md#fo-st-pid-smc-1).
FOSTPID_ATT = FOSTPIDGains(k0=7.6041, k1=0.0375, k2=0.2133, eps1=71.2189, eps2=1.0, alpha=0.9, lam=0.9, q=0.1,
                           b1=0.11, b2=0.1, xi=0.5)
#: ``gains="realistic"`` for 10 ms control on the realistic plant (docs/controllers.md#common-8) [ours]: see the class
#: docstring.
FOSTPID_POS_REALISTIC = replace(FOSTPID_POS, xi=0.5)
FOSTPID_ATT_REALISTIC = replace(FOSTPID_ATT, xi=6.0)


class _FOSTPIDLoop:
    """Operators and integrators of one FO-ST-PID-SMC loop (docs/controllers.md#fo-st-pid-smc).

    Arrays are (n, 3) for a batch of ``n`` vehicles, or (3,) with ``n=None`` (one vehicle, unbatched).
    """

    def __init__(self, g: FOSTPIDGains, dt: float, ops: OperatorSettings, sw: str, n: int | None = None) -> None:
        self.g, self.dt, self.sw, self.lead = g, dt, sw, lead_shape(n)
        self.i_lam_e = FOBank(-g.lam, dt, ops, n)  # I^lambda e
        self.d_alpha_e = FOBank(-(1.0 - g.alpha), dt, ops, n)  # D^alpha e = I^(1 - alpha) e'
        self.d_1ml_e = FOBank(-g.lam, dt, ops, n)  # D^(1 - lambda) e = I^lambda e'
        self.d_1ma = FOBank(1.0 - g.alpha, dt, ops, n)  # D^(1 - alpha)[k0 e' + k1 D^(1 - lambda) e], direct
        self.d_q_sw = FOBank(g.q, dt, ops, n)  # D^q sw(s), direct
        # The independent operators of each stage advance in one call.
        self._surface_ops = FOBankGroup((self.i_lam_e, self.d_alpha_e, self.d_1ml_e))
        self._law_ops = FOBankGroup((self.d_1ma, self.d_q_sw))
        self.ist = np.zeros((*self.lead, 3))  # integral of sw(s)
        self.s = np.zeros((*self.lead, 3))
        self._sw = np.zeros((*self.lead, 3))

    def __call__(self, e: Array, de: Array, hold: Array) -> Array:
        g = self.g
        a, b, c = self._surface_ops((e, de, de), (hold, None, hold))  # I^lambda e, I^(1-alpha) e', I^lambda e'
        s = g.k0 * e + g.k1 * a + g.k2 * b
        sw = np.asarray(switch(s, self.sw, g.xi))
        eq, dq = self._law_ops((g.k0 * de + g.k1 * c, sw))  # D^(1-alpha)[...], D^q sw(s)
        self.s, self._sw = s, sw
        # (8.6), (8.8), (8.14): equivalent part, fractional reaching law, super-twisting.
        return -(eq + g.eps2 * s + g.eps1 * dq + g.b1 * np.asarray(sig(s, 0.5)) + g.b2 * self.ist) / g.k2

    def commit(self, freeze: Array) -> None:
        self.ist = np.where(freeze, self.ist, self.ist + self.dt * self._sw)

    def reset(self) -> None:
        for bank in (self.i_lam_e, self.d_alpha_e, self.d_1ml_e, self.d_1ma, self.d_q_sw):
            bank.reset()
        self.ist = np.zeros((*self.lead, 3))

    def state(self) -> Array:
        return np.concatenate([self.s, self.ist, self.i_lam_e.y], axis=-1)


class FOSTPIDSMC(FOCascade):
    """Fractional-order super-twisting PID sliding-mode control, Chapter 8 (eqs. 8.1-8.30, Theorem 8.3).

    Per axis (position i = x, y, z with e = e7, e9, e11; attitude j = phi, theta, psi with e = e1, e3, e5):

        s    = k0 e + k1 I^lambda e + k2 D^alpha e                                       (8.1)-(8.4), (8.19)-(8.21)
        w    = -(1/k2) [ D^(1-alpha)(k0 e' + k1 D^(1-lambda) e) + eps2 s + eps1 D^q sw(s)
                         + b1 sig^(1/2)(s) + b2 int sw(s) dt ]                          (8.6), (8.8), (8.14)
        V_i  = r_i'' - rho_i x_i' + w_i ;   u_j = I_j (-f_j(X) + r_j'' + w_j)          (8.16)-(8.18), (8.28)-(8.30)

    so that, on the control-oriented model, s' = k2 I^(1 - alpha)[w_st + d] (section 3.4): the equivalent
    part cancels k0 e' + k1 D^(1 - lambda) e exactly. Operators (section 3.6): I^lambda e, D^alpha e =
    I^(1-alpha) e', D^(1-lambda) e = I^lambda e', and the direct filters D^(1-alpha)[...] and D^q sw(s).

    Args:
        gains: ``"book"`` (default, Table 8.1 with our tanh widths) or ``"realistic"`` (10 ms control;
            see Deviations).
        sw: Switching function ``"tanh"`` (default), ``"sign"`` or ``"sat"``.
        pos_gains: Replacement position-loop gains.
        att_gains: Replacement attitude-loop gains.
        operators: Fractional operator settings (default: band (0.01, 100) rad/s, N = 5).
        omega_n: Command filter natural frequency [rad/s] (50, docs/controllers.md#common-4).
        tilt_max: Optional tilt limit of the inversion [rad] with anti-windup ([ours], off by default).

    Deviations from the book:
        * The book replaces sign by tanh without a width: tanh(s/0.05) position, tanh(s/0.5) attitude
          [ASSUMED, docs/controllers.md#fo-st-pid-smc-1].
        * "10-order Oustaloup filter on [0.01, 100] rad/s" is the standard form with N = 5 (11 sections),
          Tustin, zero initial state (docs/controllers.md#frac-1, docs/controllers.md#frac-2); derivatives of signals
          with a known derivative are Caputo compositions (D^alpha e = I^(1-alpha) e', D^(1-lambda) e = I^lambda e').
        * The book prints rho_X X12 in (8.18) (read rho_Z) and +rho_X X8 in (8.7) (read -rho_X X8); the
          position/attitude gain rows of Table 8.1 are assigned by magnitude (docs/controllers.md#fo-st-pid-smc-3).
        * Position -> attitude inversion with W >= 0.1 g and no tilt clip, command filter omega_n = 50 rad/s
          initialised at (phi_d(0), 0), psi_d analytic, this step's phi_d in the attitude errors
          (docs/controllers.md#chapters-8-to-10, docs/controllers.md#common-3, docs/controllers.md#common-4). f_phi,
          f_theta use the measured Omega_r (docs/controllers.md#common-1).
        * Anti-windup [ours, docs/controllers.md#common-3]: while the inversion is limited (or the nominal mixer
          saturates thrust), the position loop's I^lambda channels are held (not advanced) and the super-twisting
          integral is frozen; likewise per attitude channel when its torque saturates (realistic preset only).
        * ``gains="realistic"`` [ours, docs/controllers.md#common-8]: for ctrl_dt = 10 ms only the tanh widths change:
          attitude 6.0 (the discrete loop gain (eps1/k2) 1.6 dt / xi of docs/controllers.md#fo-st-pid-smc-1 drops from
          ~11 to 0.89 at 10 ms) and position 0.5 (with 0.05 the position loop's tanh gain (eps1/k2)/xi = 96 1/s^2
          chatters against the lagged attitude loop: torque TV 7.5 N m/s in hover and one of six default-task seeds at 1
          m RMSE). Table 8.1's gains are unchanged.
    """

    name = "fo-st-pid-smc"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table 8.1; the orders alpha, lambda, q
    #: uniform inside (0, 1), where the fractional operators are defined. The tanh widths stay the set's.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.k0": around(0.7474), "pos.k1": around(0.0144), "pos.k2": around(0.1374), "pos.eps1": around(0.6617),
        "pos.eps2": around(1.0), "pos.b1": around(0.6617), "pos.b2": around(1.0), "pos.alpha": uniform(0.05, 0.99),
        "pos.lam": uniform(0.05, 0.99), "pos.q": uniform(0.05, 0.95),
        "att.k0": around(7.6041), "att.k1": around(0.0375), "att.k2": around(0.2133), "att.eps1": around(71.2189),
        "att.eps2": around(1.0), "att.b1": around(0.11), "att.b2": around(0.1), "att.alpha": uniform(0.05, 0.99),
        "att.lam": uniform(0.05, 0.99), "att.q": uniform(0.05, 0.95),
    }

    def __init__(self, gains: str = "book", sw: str = "tanh", pos_gains: FOSTPIDGains | None = None,
                 att_gains: FOSTPIDGains | None = None, operators: OperatorSettings = OPS_CH8_CH10,
                 omega_n: float = OMEGA_N, tilt_max: float | None = None) -> None:
        if gains not in ("book", "realistic"):
            raise ValueError(f"{self.name}: gains must be 'book' or 'realistic', got {gains!r}")
        switch(0.0, sw, 1.0)
        super().__init__(omega_n=omega_n, tilt_max=tilt_max, gains=gains, sw=sw, pos_gains=pos_gains,
                         att_gains=att_gains, operators=operators)
        book = gains == "book"
        self.pos_gains = pos_gains or (FOSTPID_POS if book else FOSTPID_POS_REALISTIC)
        self.att_gains = att_gains or (FOSTPID_ATT if book else FOSTPID_ATT_REALISTIC)
        self.sw, self.operators = sw, operators

    def _make_loops(self) -> None:
        self.pos = _FOSTPIDLoop(self.pos_gains, self.dt, self.operators, self.sw, self.n)
        self.att = _FOSTPIDLoop(self.att_gains, self.dt, self.operators, self.sw, self.n)

    def _position(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        return self.pos(e, de, hold)

    def _attitude(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        return self.att(e, de, hold)

    def _commit(self, freeze_pos: Array, freeze_att: Array) -> None:
        self.pos.commit(freeze_pos)
        self.att.commit(freeze_att)
        self.diagnostics["s"] = np.concatenate([self.pos.s, self.att.s], axis=1)

    def internal_state(self) -> Array:
        """The loops' sliding variables, super-twisting integrals and I^lambda e, then the filter states.

        (n, 22).
        """
        if self.params is None:
            return np.zeros((self.n, 22))
        return np.concatenate([self.pos.state(), self.att.state(), self._filter_state()], axis=1)


# ================================================================================================ Chapter 9

@dataclass(frozen=True)
class FOGSMCGains:
    """Gains of one FOGSMC loop (Tables A.5 and A.10; docs/controllers.md#fogsmc).

    Attributes:
        gamma: Fractional order of the surface (A.5's "alpha").
        beta: Weight of I^gamma Z [1/s^2 in the D^gamma s equation].
        kappa: Weight of D^(1-gamma) Z (A.5/A.10's gain "gamma") [1/s].
        sigma: Linear reaching gain [1/s].
        eps: Power-rate reaching gain.
        q: Power of the reaching law, 0 < q < 1.
        mu: Width of tanh(s/mu) (Remark 9.2).
        delta: Disturbance-bound gain delta_d (not given: 0) [ASSUMED].
        ts: Duration of the bending polynomial [s] (not given: 2 s) [ASSUMED].
    """

    gamma: float
    beta: float
    kappa: float
    sigma: float
    eps: float
    q: float
    mu: float = 0.05
    delta: float = 0.0
    ts: float = 2.0

    def __post_init__(self) -> None:
        if not (0 < self.gamma < 1 and 0 < self.q < 1):
            raise ValueError("FOGSMC needs 0 < gamma < 1 and 0 < q < 1")
        if min(self.mu, self.ts) <= 0 or min(self.beta, self.kappa, self.sigma, self.eps, self.delta) < 0:
            raise ValueError("FOGSMC needs mu, ts > 0 and non-negative gains")


#: Default tilt limit of FOGSMC's inversion [rad] ([ours]; see the FOGSMC docstring).
FOGSMC_TILT_MAX = 1.2
#: Table A.10 / A.5, position loop x, y, z.
FOGSMC_POS = FOGSMCGains(gamma=0.99, beta=0.0171, kappa=16.3958, sigma=0.6, eps=3.3689, q=0.3640)
#: Table A.10 / A.5, attitude loop phi, theta, psi.
FOGSMC_ATT = FOGSMCGains(gamma=0.99, beta=0.1124, kappa=39.1590, sigma=0.8, eps=35.6089, q=0.7)


def bending(t: float | Array, e0: Array, de0: Array, ts: float) -> tuple[Array, Array, Array]:
    """The bending polynomial Upsilon(t) of eqs. 9.3-9.5 and its first two derivatives.

    Upsilon = b0 + b1 t + b2 t^2 + b3 t^3 on [0, ts] with b0 = e(0), b1 = e'(0), b2 = -3 e(0)/ts^2 - 2 e'(0)/ts,
    b3 = 2 e(0)/ts^3 + e'(0)/ts^2, and 0 after ts, so Z = e - Upsilon starts at rest and Upsilon(ts) =
    Upsilon'(ts) = 0.

    Args:
        t: Time since the controller started [s]: a float, or one per row (shape of ``e0`` without its last axis).
        e0: Errors at t = 0, (..., k).
        de0: Error rates at t = 0, (..., k).
        ts: Bending duration [s].

    Returns:
        (Upsilon, Upsilon', Upsilon''), each (..., k).
    """
    tt = np.asarray(t, dtype=np.float64)[..., None]
    # float_power: the libm pow of the scalar t**2, t**3 (numpy's ** 2 is t * t, which rounds differently).
    t2, t3 = np.float_power(tt, 2.0), np.float_power(tt, 3.0)
    b2 = -3.0 * e0 / ts**2 - 2.0 * de0 / ts
    b3 = 2.0 * e0 / ts**3 + de0 / ts**2
    after = tt > ts
    return (np.where(after, 0.0, e0 + de0 * tt + b2 * t2 + b3 * t3),
            np.where(after, 0.0, de0 + 2.0 * b2 * tt + 3.0 * b3 * t2),
            np.where(after, 0.0, 2.0 * b2 + 6.0 * b3 * tt))


class _FOGSMCLoop:
    """Operators of one FOGSMC loop (docs/controllers.md#fogsmc-5).

    Arrays are (n, 3) for a batch of ``n`` vehicles, or (3,) with ``n=None`` (one vehicle, unbatched).
    """

    def __init__(self, g: FOGSMCGains, dt: float, ops: OperatorSettings, sw: str, n: int | None = None) -> None:
        self.g, self.sw, self.lead = g, sw, lead_shape(n)
        self.i_z = FOBank(-g.gamma, dt, ops, n)  # I^gamma Z
        self.d_z = FOBank(-g.gamma, dt, ops, n)  # D^(1-gamma) Z = I^gamma Z' (Z(0) = 0)
        self.d_z2 = FOBank(1.0 - g.gamma, dt, ops, n)  # D^(1-gamma) Z_{i+1}, direct (Z_{i+1}(0) = 0)
        self.i_reach = FOBank(-(1.0 - g.gamma), dt, ops, n)  # I^(1-gamma)[eps sw |s|^q + delta sw + sigma s]
        self._surface_ops = FOBankGroup((self.i_z, self.d_z, self.d_z2))  # advanced in one call
        self.latched = np.zeros(self.lead, dtype=bool)  # per row: e0, de0 latched since its reset
        self.e0 = np.zeros((*self.lead, 3))
        self.de0 = np.zeros((*self.lead, 3))
        self.s = np.zeros((*self.lead, 3))

    def __call__(self, t: float | Array, e: Array, de: Array, hold: Array) -> Array:
        g = self.g
        first = ~self.latched[..., None]  # latch on each row's first call after its reset
        # (docs/controllers.md#controller-interface)
        self.e0, self.de0 = np.where(first, e, self.e0), np.where(first, de, self.de0)
        self.latched = np.ones_like(self.latched)
        y, dy, ddy = bending(t, self.e0, self.de0, g.ts)
        z, z2 = e - y, de - dy
        iz, dz, dz2 = self._surface_ops((z, z2, z2), (hold, None, None))
        s = g.beta * iz + g.kappa * dz + dz2
        sw = np.asarray(switch(s, self.sw, g.mu))
        reach = self.i_reach(g.eps * sw * np.abs(s) ** g.q + g.delta * sw + g.sigma * s)
        self.s = s
        # (9.27): D^gamma s = beta Z + kappa Z_{i+1} + Z_{i+1}' is set to -I^(1-gamma)[reaching law].
        return ddy - g.beta * z - g.kappa * z2 - reach

    def reset(self) -> None:
        for bank in (self.i_z, self.d_z, self.d_z2, self.i_reach):
            bank.reset()
        self.latched = np.zeros_like(self.latched)

    def state(self) -> Array:
        return np.concatenate([self.s, self.i_z.y], axis=-1)


class FOGSMC(FOCascade):
    """Fractional-order global sliding-mode control, Chapter 9 (eqs. 9.3-9.12, 9.27; Theorems 9.1-9.2).

    Per axis, with the bended error Z = e - Upsilon(t) and Z_{i+1} = e' - Upsilon'(t) (eqs. 9.3-9.5; Z and Z'
    start at 0, so there is no reaching phase):

        s           = beta I^gamma Z + kappa D^(1-gamma) Z + D^(1-gamma) Z_{i+1}                 (9.6)-(9.8)
        D^gamma s   = beta Z + kappa Z_{i+1} + Z_{i+1}'
        V_x         = -[beta Z7 + kappa Z8 + rho_X X8 - x_d'' - Upsilon7''] - I^(1-gamma)[eps tanh(s/mu)|s|^q
                      + delta tanh(s/mu)] - sigma I^(1-gamma) s                                  (9.27a)
        V_z         likewise with "- g" inside the bracket (9.27c): V_z includes gravity; the inversion gets
                    V_z - g (docs/controllers.md#common-3)
        u_phi       = -Ixx {beta Z1 + kappa Z2 + f_phi - phi_d'' - Upsilon1'' + I^(1-gamma)[...] }  (9.27d-f)

    so that s' = -eps tanh(s/mu)|s|^q - sigma s - delta tanh(s/mu) + D^(1-gamma) d.

    Args:
        gains: ``"book"`` (default, Table A.10) or ``"realistic"`` (no realistic set is given: same as book).
        sw: Switching function ``"tanh"`` (default, Remark 9.2), ``"sign"`` or ``"sat"``.
        pos_gains: Replacement position-loop gains.
        att_gains: Replacement attitude-loop gains.
        operators: Fractional operator settings (default: band (0.02, 50) rad/s, N = 2; docs/controllers.md#frac-1).
        omega_n: Command filter natural frequency [rad/s].
        tilt_max: Tilt limit of the inversion [rad] with anti-windup (default 1.2 rad, see Deviations; None
            removes it).

    Deviations from the book:
        * The book uses gamma both for the order and for a gain; the gain is called kappa here
          (docs/controllers.md#fogsmc-1).
        * ts = 2 s and delta = 0 are [ASSUMED] (not given; docs/controllers.md#fogsmc-2); the Upsilon'' feedforward
          omitted by the book (zero after ts) is included [RECON].
        * Typos fixed: (9.11d) gamma7 Z8 read kappa7 Z2; (9.11e)/(9.27e) beta10, Z9, sigma3 read beta9, Z3, sigma9.
        * Upsilon's initial values are latched on the first call after reset (docs/controllers.md#controller-interface):
          the attitude ones use the filtered phi_d(0) = raw phi_d(0).
        * The two I^(1-gamma) channels of the reaching law are linear, so one operator realises their sum.
        * Operators: standard Oustaloup N = 2 on [0.02, 50] rad/s, Tustin, zero state (the book's "2-order
          modified Oustaloup", docs/controllers.md#frac-1). D^(1-gamma) Z = I^gamma Z' (Caputo; Z(0) = 0).
        * Inversion, command filter (omega_n = 50), Omega_r and anti-windup as :class:`FOSTPIDSMC` (the held
          channel is I^gamma Z of the position loop, or of a saturated attitude channel).
        * [ours] The inversion limits the tilt to 1.2 rad by default, with the position integrators frozen while
          it is active. The Ch. 9 reference's
          y_d' step of 2.73 m/s at t = 7 s makes kappa Z_10 demand ~45 m/s^2, i.e. an 84 deg tilt; on the full
          model the attitude then passes the 1.5 rad divergence bound (docs/model.md#divergence-and-termination) and
          flips at t = 7.1 s. With the limit, ch9-s2 gives RMSE (x, y, z) = (0.003, 0.037, 0.118) m over 0-30 s
          (reference: 0.005, 0.02, 0.12). ``tilt_max=None`` restores the book's unlimited inversion.
    """

    name = "fogsmc"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table A.10; the surface order gamma and the
    #: power q uniform inside (0, 1). The tanh width mu, delta and the bending time ts stay the set's.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.gamma": uniform(0.05, 0.995), "pos.beta": around(0.0171), "pos.kappa": around(16.3958),
        "pos.sigma": around(0.6), "pos.eps": around(3.3689), "pos.q": uniform(0.05, 0.95),
        "att.gamma": uniform(0.05, 0.995), "att.beta": around(0.1124), "att.kappa": around(39.1590),
        "att.sigma": around(0.8), "att.eps": around(35.6089), "att.q": uniform(0.05, 0.95),
    }

    def __init__(self, gains: str = "book", sw: str = "tanh", pos_gains: FOGSMCGains | None = None,
                 att_gains: FOGSMCGains | None = None, operators: OperatorSettings = OPS_CH9,
                 omega_n: float = OMEGA_N, tilt_max: float | None = FOGSMC_TILT_MAX) -> None:
        if gains not in ("book", "realistic"):
            raise ValueError(f"{self.name}: gains must be 'book' or 'realistic', got {gains!r}")
        switch(0.0, sw, 1.0)
        super().__init__(omega_n=omega_n, tilt_max=tilt_max, gains=gains, sw=sw, pos_gains=pos_gains,
                         att_gains=att_gains, operators=operators)
        self.pos_gains = pos_gains or FOGSMC_POS
        self.att_gains = att_gains or FOGSMC_ATT
        self.sw, self.operators = sw, operators

    def _make_loops(self) -> None:
        self.pos = _FOGSMCLoop(self.pos_gains, self.dt, self.operators, self.sw, self.n)
        self.att = _FOGSMCLoop(self.att_gains, self.dt, self.operators, self.sw, self.n)

    def _position(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        # The book's V_z contains +g (9.27c); the cascade adds the remaining terms and passes V_z - g on, which
        # is the same as returning w unchanged here.
        return self.pos(t, e, de, hold)

    def _attitude(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        return self.att(t, e, de, hold)

    def _commit(self, freeze_pos: Array, freeze_att: Array) -> None:
        self.diagnostics["s"] = np.concatenate([self.pos.s, self.att.s], axis=1)

    def internal_state(self) -> Array:
        """Sliding variables and I^gamma Z of both loops, then the command filter states: (n, 16)."""
        if self.params is None:
            return np.zeros((self.n, 16))
        return np.concatenate([self.pos.state(), self.att.state(), self._filter_state()], axis=1)


# =============================================================================================== Chapter 10

@dataclass(frozen=True)
class AFONFTSMCGains:
    """Gains of one AFONFTSMC loop (Remark 10.3; docs/controllers.md#afonftsmc), one value per axis.

    Attributes:
        c1: Weight of D^(gamma1 - 1)[sig^(p/q)(e)] in the surface, per axis.
        c2: Weight of I^gamma2[sig^phi(e)], per axis.
        kappa1: Switching gain, per axis.
        kappa2: Linear reaching gain [1/s], per axis.
        phi: Power of the second surface term (> 1).
        pq: p/q of the first surface term (1 < p/q < 2: nonsingular, Remark 10.1).
        eta: Adaptation rates (eta0, eta1, eta2).
        gamma1: Order gamma1 (the surface uses D^(gamma1 - 1) = I^(1 - gamma1)).
        gamma2: Order gamma2 of the integral term.
        mu: Constant margin mu of the switching gain [ASSUMED 0.01].
        xi: Width of tanh(s/xi) [ASSUMED].
    """

    c1: tuple[float, float, float]
    c2: tuple[float, float, float]
    kappa1: tuple[float, float, float]
    kappa2: tuple[float, float, float]
    phi: float = 3.0
    pq: float = 11.0 / 10.0
    eta: tuple[float, float, float] = (0.01, 0.01, 0.01)
    gamma1: float = 0.99
    gamma2: float = 0.01
    mu: float = 0.01
    xi: float = 0.05

    def __post_init__(self) -> None:
        if not (1.0 < self.pq < 2.0 and self.phi > 1.0 and 0 < self.gamma1 < 1 and 0 < self.gamma2 < 1):
            raise ValueError("AFONFTSMC needs 1 < p/q < 2, phi > 1 and orders in (0, 1)")
        if self.xi <= 0 or min(*self.c1, *self.c2, *self.kappa1, *self.kappa2, *self.eta, self.mu) < 0:
            raise ValueError("AFONFTSMC needs xi > 0 and non-negative gains")


def _three(a: float, b: float | None = None) -> tuple[float, float, float]:
    return (a, a, a if b is None else b)


#: Remark 10.3, position loop (x, y share a row; z its own), tanh width 0.05 [ASSUMED, docs/controllers.md#afonftsmc-1].
AFONFTSMC_POS = AFONFTSMCGains(c1=_three(0.1797, 4.4265), c2=_three(0.1769, 3.7049),
                               kappa1=_three(2.6044, 16.1251), kappa2=_three(0.2204, 0.8876), xi=0.05)
#: Remark 10.3, attitude loop phi, theta, psi, tanh width 0.1 [ASSUMED, docs/controllers.md#afonftsmc-1].
AFONFTSMC_ATT = AFONFTSMCGains(c1=_three(35.5118), c2=_three(3.9926), kappa1=_three(156.4373),
                               kappa2=_three(5.8670), xi=0.1)
#: ``gains="realistic"`` for 10 ms control (docs/controllers.md#common-8) [ours]: see the class docstring.
AFONFTSMC_POS_REALISTIC = replace(AFONFTSMC_POS, xi=0.5)
AFONFTSMC_ATT_REALISTIC = replace(AFONFTSMC_ATT, xi=3.0)


class _AFONFTSMCLoop:
    """Operators and adaptive estimates of one AFONFTSMC loop (docs/controllers.md#afonftsmc-3).

    Arrays are (n, 3) (bhat (n, 3, 3)) for a batch of ``n`` vehicles, or without the leading n with ``n=None``
    (one vehicle, unbatched).
    """

    def __init__(self, g: AFONFTSMCGains, dt: float, ops: OperatorSettings, sw: str, n: int | None = None) -> None:
        self.g, self.dt, self.sw, self.lead = g, dt, sw, lead_shape(n)
        self.c1, self.c2 = np.asarray(g.c1), np.asarray(g.c2)
        self.k1, self.k2 = np.asarray(g.kappa1), np.asarray(g.kappa2)
        self.op_a = FOBank(-(1.0 - g.gamma1), dt, ops, n)  # I^(1-gamma1)[c1 sig^(p/q)(e)]
        self.op_b = FOBank(-g.gamma2, dt, ops, n)  # I^gamma2[c2 sig^phi(e)]
        # D^gamma1[c1 sig^(p/q)(e)] = I^(1-gamma1)[c1 p/q |e|^(p/q-1) e']
        self.op_c = FOBank(-(1.0 - g.gamma1), dt, ops, n)
        self.op_e = FOBank(-g.gamma2, dt, ops, n)  # I^gamma2[c2 phi |e|^(phi-1) e']
        self._ops = FOBankGroup((self.op_a, self.op_b, self.op_c, self.op_e))  # advanced in one call
        self.bhat = np.zeros((*self.lead, 3, 3))  # per row: axes x (b0, b1, b2)
        self.s = np.zeros((*self.lead, 3))
        self._rate = np.zeros((*self.lead, 3, 3))

    def __call__(self, e: Array, de: Array) -> Array:
        g = self.g
        ae, ade = np.abs(e), np.abs(de)
        # |e|^(p/q - 1) and |e|^(phi - 1) have positive exponents: no singularity at e = 0 (Remark 10.1).
        a, b, c, ee = self._ops((self.c1 * np.asarray(sig(e, g.pq)), self.c2 * np.asarray(sig(e, g.phi)),
                                 self.c1 * g.pq * ae ** (g.pq - 1.0) * de, self.c2 * g.phi * ae ** (g.phi - 1.0) * de))
        s = de + a + b
        sw = np.asarray(switch(s, self.sw, g.xi))
        k = self.bhat[..., 0] + self.bhat[..., 1] * ae + self.bhat[..., 2] * ade + g.mu
        self.s = s
        abs_s = np.abs(s)
        eta = np.asarray(g.eta)
        rate = np.empty((*abs_s.shape, 3))  # (..., axis, (b0, b1, b2)); cheaper than np.stack for small arrays
        rate[..., 0], rate[..., 1], rate[..., 2] = eta[0] * abs_s, eta[1] * ae * abs_s, eta[2] * ade * abs_s
        self._rate = rate
        # (10.8)-(10.9), (10.25)-(10.27).
        return -c - ee - self.k1 * sw - self.k2 * s - k * sw

    def commit(self, freeze: Array) -> None:
        self.bhat = np.where(freeze[..., None], self.bhat, self.bhat + self.dt * self._rate)

    def reset(self) -> None:
        for bank in (self.op_a, self.op_b, self.op_c, self.op_e):
            bank.reset()
        self.bhat = np.zeros((*self.lead, 3, 3))

    def state(self) -> Array:
        return np.concatenate([self.s, self.bhat.reshape(*self.lead, 9)], axis=-1)


class AFONFTSMC(FOCascade):
    """Adaptive fractional-order nonsingular fast terminal SMC, Chapter 10 (eqs. 10.1-10.30, Theorems 10.1-10.4).

    Per axis (position i = x, y, z; attitude j = phi, theta, psi), with sig^a(e) = |e|^a sign(e):

        s    = e' + D^(gamma1-1)[c1 sig^(p/q)(e)] + I^gamma2[c2 sig^phi(e)]                 (10.1)-(10.4)
        w    = -D^gamma1[c1 sig^(p/q)(e)] - I^gamma2[c2 phi |e|^(phi-1) e'] - kappa1 sw(s) - kappa2 s
               - (b0^ + b1^ |e| + b2^ |e'| + mu) sw(s)                                       (10.8)-(10.9)
        b0^' = eta0 |s|,  b1^' = eta1 |e| |s|,  b2^' = eta2 |e'| |s|                          (10.10)-(10.12)
        V_i  = r_i'' - rho_i x_i' + w_i ;   u_j = I_j (-f_j(X) + r_j'' + w_j)               (10.13), (10.25)-(10.30)

    With gamma1 = 0.99 and gamma2 = 0.01 every operator is an integral of order 0.01 (docs/controllers.md#afonftsmc,
    docs/controllers.md#afonftsmc-3).

    Args:
        gains: ``"book"`` (default, Remark 10.3 with our tanh widths) or ``"realistic"`` (10 ms).
        sw: Switching function ``"tanh"`` (default), ``"sign"`` or ``"sat"``.
        pos_gains: Replacement position-loop gains.
        att_gains: Replacement attitude-loop gains.
        operators: Fractional operator settings (default: band (0.01, 100) rad/s, N = 5).
        omega_n: Command filter natural frequency [rad/s].
        tilt_max: Optional tilt limit of the inversion [rad] with anti-windup ([ours], off by default).

    Deviations from the book:
        * The book prints sgn and no width; tanh(s/0.05) position and tanh(s/0.1) attitude [ASSUMED,
          docs/controllers.md#afonftsmc-1].
        * mu = 0.01 and b^(0) = 0 [ASSUMED]; the absolute values in the adaptive laws and in the bound are
          restored (docs/controllers.md#afonftsmc-2); (10.25)'s "+(b01 + ...) sgn", "cx1", "b21 e2^2" and (10.27)'s
          "1/rho2" are read as "-", c_phi1, |e2| and Izz. Signed powers of e use sig (p/q = 11/10 of a negative number).
        * D^gamma1[c1 sig^(p/q)(e)] = I^(1-gamma1)[c1 (p/q) |e|^(p/q-1) e'] and d/dt I^gamma2 sig^phi(e) =
          I^gamma2[phi |e|^(phi-1) e'] (Caputo composition, docs/controllers.md#frac-4); a direct D^0.99 filter on e(0)
          != 0 gives torque spikes of ~28 N m.
        * "CRONE, order 10, 0.01-100 rad/s" is the standard Oustaloup form with N = 5 (docs/controllers.md#frac-1).
        * Inversion, command filter (omega_n = 50), Omega_r as :class:`FOSTPIDSMC`; the adaptive laws are frozen
          while the inversion is limited or the channel saturates (docs/controllers.md#common-3).
        * ``gains="realistic"`` [ours, docs/controllers.md#common-8]: for ctrl_dt = 10 ms only the tanh widths change:
          attitude 3.0 (rule xi >= 0.6 kappa1 dt = 0.94; at 1.0 the torques still chatter, 5 N m/s of TV in hover) and
          position 0.5 (with 0.05 or 0.2 the x/y loop's kappa1/xi = 52 or 13 1/s on the velocity error beats
          against the lagged attitude loop and the hover test ends on the 5 m error bound). Remark 10.3's gains
          are unchanged.
    """

    name = "afonftsmc"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Remark 10.3, x and y together and z apart as
    #: the book's rows; phi uniform in [1.05, 5] (> 1), p/q uniform in [1.01, 1.99] (1 < p/q < 2, nonsingular),
    #: the orders uniform inside (0, 1). The tanh widths stay the set's.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.c1[0,1]": around(0.1797), "pos.c1[2]": around(4.4265), "pos.c2[0,1]": around(0.1769),
        "pos.c2[2]": around(3.7049), "pos.kappa1[0,1]": around(2.6044), "pos.kappa1[2]": around(16.1251),
        "pos.kappa2[0,1]": around(0.2204), "pos.kappa2[2]": around(0.8876), "pos.phi": uniform(1.05, 5.0),
        "pos.pq": uniform(1.01, 1.99), "pos.eta[0]": around(0.01), "pos.eta[1]": around(0.01),
        "pos.eta[2]": around(0.01), "pos.gamma1": uniform(0.05, 0.995), "pos.gamma2": uniform(0.005, 0.95),
        "pos.mu": around(0.01),
        "att.c1": around(35.5118), "att.c2": around(3.9926), "att.kappa1": around(156.4373),
        "att.kappa2": around(5.8670), "att.phi": uniform(1.05, 5.0), "att.pq": uniform(1.01, 1.99),
        "att.eta[0]": around(0.01), "att.eta[1]": around(0.01), "att.eta[2]": around(0.01),
        "att.gamma1": uniform(0.05, 0.995), "att.gamma2": uniform(0.005, 0.95), "att.mu": around(0.01),
    }

    def __init__(self, gains: str = "book", sw: str = "tanh", pos_gains: AFONFTSMCGains | None = None,
                 att_gains: AFONFTSMCGains | None = None, operators: OperatorSettings = OPS_CH8_CH10,
                 omega_n: float = OMEGA_N, tilt_max: float | None = None) -> None:
        if gains not in ("book", "realistic"):
            raise ValueError(f"{self.name}: gains must be 'book' or 'realistic', got {gains!r}")
        switch(0.0, sw, 1.0)
        super().__init__(omega_n=omega_n, tilt_max=tilt_max, gains=gains, sw=sw, pos_gains=pos_gains,
                         att_gains=att_gains, operators=operators)
        book = gains == "book"
        self.pos_gains = pos_gains or (AFONFTSMC_POS if book else AFONFTSMC_POS_REALISTIC)
        self.att_gains = att_gains or (AFONFTSMC_ATT if book else AFONFTSMC_ATT_REALISTIC)
        self.sw, self.operators = sw, operators

    def _make_loops(self) -> None:
        self.pos = _AFONFTSMCLoop(self.pos_gains, self.dt, self.operators, self.sw, self.n)
        self.att = _AFONFTSMCLoop(self.att_gains, self.dt, self.operators, self.sw, self.n)

    def _position(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        return self.pos(e, de)

    def _attitude(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        return self.att(e, de)

    def _commit(self, freeze_pos: Array, freeze_att: Array) -> None:
        self.pos.commit(freeze_pos)
        self.att.commit(freeze_att)
        self.diagnostics["s"] = np.concatenate([self.pos.s, self.att.s], axis=1)
        self.diagnostics["bhat_pos"] = self.pos.bhat.copy()
        self.diagnostics["bhat_att"] = self.att.bhat.copy()

    def internal_state(self) -> Array:
        """The loops' sliding variables and adaptive estimates (b0, b1, b2 per axis), then the filter states.

        (n, 28).
        """
        if self.params is None:
            return np.zeros((self.n, 28))
        return np.concatenate([self.pos.state(), self.att.state(), self._filter_state()], axis=1)


CONTROLLERS: dict[str, type] = {"fo-st-pid-smc": FOSTPIDSMC, "fogsmc": FOGSMC, "afonftsmc": AFONFTSMC}

__all__ = [
    "AFONFTSMC",
    "AFONFTSMC_ATT",
    "AFONFTSMC_POS",
    "CONTROLLERS",
    "FOGSMC",
    "FOGSMC_ATT",
    "FOGSMC_POS",
    "FOGSMC_TILT_MAX",
    "FOSTPIDSMC",
    "FOSTPID_ATT",
    "FOSTPID_POS",
    "OPS_CH8_CH10",
    "OPS_CH9",
    "FOBank",
    "FOCascade",
    "OperatorSettings",
    "bending",
]
