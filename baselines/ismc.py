"""The sliding-mode controllers of Chapter 3: ISMC, ST-PID-ISMC, NSMC, MSTFTSMC and ST-SMC.

All five are one cascade (book section 3.2, Figs. 3.5 and 3.14; docs/controllers.md#the-cascade) around one
generic channel law (docs/controllers.md#chapter-3), configured per controller as in docs/controllers.md#chapter-3:

* sliding variable: PID s = Kp e + Ki int(e) + Kd e' (ISMC, ST-PID-ISMC), nonlinear
  s = Kp e + Kd e' + gamma sig^mu(e) (NSMC, MSTFTSMC) or PD s = Kp e + Kd e' (ST-SMC);
* commanded channel acceleration a = r'' - (alpha + R(s)) / Kd with alpha the part of s' that does not
  contain e'', so that on the nominal model s' = -R(s) + Kd d;
* reaching law R(s) = Ks sw(s) + K1 |s|^1/2 sign(s) + K2 int(sign s) + C1 |s|^1/2 sign(s) + C2 s
  + int(C3 sign s + C4 s), each controller switching on its own terms.

Outer loop: a_x, a_y, a_z -> V = a - rho_X x' (drift cancelled) -> :func:`baselines.common.extract` (scope
"ch3") -> (u1, phi_d, theta_d). phi_d, theta_d pass through the omega_n = 40 rad/s command filter, which gives
their first two derivatives; psi_d and its derivatives are the analytic reference. Inner loop: a_phi,
a_theta, a_psi -> torques through :class:`baselines.common.BookModel` with Omega_r from the measured rotor
speeds. With the realistic preset (``params.ideal_actuators == False``) the extraction applies the realistic
limits; anti-windup (docs/controllers.md#common-5, docs/controllers.md#common-3) holds the position integrators while
the extraction limits V and an attitude channel's integrators while the nominal priority mixer clips its torque.

Control-rate limits (measured, see the Ch. 3 report): with the book preset every law holds hover at
ctrl_dt = 10 ms. With real rotors (10 ms motor lag) ST-PID-ISMC and MSTFTSMC hold hover up to 6 ms and fall
into an attitude limit cycle (about 0.3 rad) from 8 ms on; ISMC_tanh and NSMC hold it to 12 ms, ST-SMC to
20 ms; sign-ISMC drifts at any rate. Without an integral of the error, ISMC and NSMC (Ks = 1.19 < Kd d) are
blown off the default task's path by its 3-6 m/s wind at any rate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from baselines.base import Array, ControllerBase
from baselines.common import (
    SAT_PITCH,
    SAT_ROLL,
    SAT_YAW,
    BookModel,
    CommandFilter,
    book_vector,
    extract,
    extract_limits,
    omega_r,
    row_mask,
    saturation_flags,
    switch,
    wrap,
)
from baselines.gains import GainRange, around, uniform
from quav_gym.dynamics import State
from quav_gym.params import QuadParams
from quav_gym.reference import RefPoint

__all__ = [
    "CONTROLLERS",
    "ISMC",
    "MSTFTSMC",
    "NSMC",
    "STPIDISMC",
    "STSMC",
    "Ch3Cascade",
    "ChannelGains",
    "SlidingChannel",
]

#: omega_n of the attitude command filter for Ch. 3 [rad/s] (docs/controllers.md#common-4).
FILTER_OMEGA_N = 40.0


@dataclass(frozen=True)
class ChannelGains:
    """Gains of one channel of the generic law (docs/controllers.md#chapter-3).

    Every gain of the reaching law is written at the level of s' (the book's K = kappa Kd, eq. 3.33, and
    C_i = c_i Kd). Units follow from s having the units of Kp e: e.g. Kd [s] and Ks [units of s per s]
    for a PID surface with Kp = 1.

    Attributes:
        surface: ``"pid"`` (ISMC, ST-PID-ISMC), ``"nsmv"`` (NSMC, MSTFTSMC) or ``"pd"`` (ST-SMC).
        kp: Proportional gain of the surface.
        kd: Derivative gain of the surface [s]; the law divides by it.
        ki: Integral gain of the PID surface [1/s].
        gam: Weight gamma of the nonlinear term gamma sig^mu(e).
        mu: Exponent of the nonlinear term (>= 1).
        e_nl: The nonlinear term is evaluated on clip(e, -e_nl, e_nl), and its derivative is dropped outside
            (docs/controllers.md#mstftsmc-1; ``inf`` = no clip). Units of e.
        odd_power: True reads the book's e^mu as sig^mu(e) (docs/controllers.md#nsmc-1); False is the literal e^mu.
        ks: Gain of the switching term Ks sw(s).
        sw: ``"sign"``, ``"tanh"`` (tanh(s / xi)) or ``"sat"``.
        xi: Boundary layer of ``"tanh"`` / ``"sat"``, units of s.
        k1: Super-twisting gain of |s|^1/2 sign(s).
        k2: Super-twisting gain of int(sign s).
        c1: Modified super-twisting gain of |s|^1/2 sign(s).
        c2: Modified super-twisting gain of s [1/s].
        c3: Gain of sign(s) in the modified super-twisting integral.
        c4: Gain of s in the modified super-twisting integral [1/s].
    """

    surface: str
    kp: float
    kd: float
    ki: float = 0.0
    gam: float = 0.0
    mu: float = 2.0
    e_nl: float = math.inf
    odd_power: bool = True
    ks: float = 0.0
    sw: str = "tanh"
    xi: float = 0.05
    k1: float = 0.0
    k2: float = 0.0
    c1: float = 0.0
    c2: float = 0.0
    c3: float = 0.0
    c4: float = 0.0

    def __post_init__(self) -> None:
        if self.surface not in ("pid", "nsmv", "pd"):
            raise ValueError(f"surface must be 'pid', 'nsmv' or 'pd', got {self.surface!r}")
        if self.sw not in ("sign", "tanh", "sat"):
            raise ValueError(f"sw must be 'sign', 'tanh' or 'sat', got {self.sw!r}")
        if not self.kd > 0:
            raise ValueError(f"kd must be > 0 (the law divides by it), got {self.kd!r}")
        if self.sw != "sign" and not self.xi > 0:
            raise ValueError(f"xi must be > 0 for sw={self.sw!r}, got {self.xi!r}")
        if self.surface == "nsmv" and self.mu < 1.0:
            raise ValueError(f"mu must be >= 1 (its derivative |e|^(mu-1) must stay finite), got {self.mu!r}")


class SlidingChannel:
    """Channels of the generic law sharing one set of gains, with their three integrators each.

    The law (docs/controllers.md#chapter-3) is written once, elementwise over arrays of any shape
    ``(n, c)``: n vehicles times c channels of one loop (the cascade uses c = 3). :meth:`output` returns the
    commanded channel accelerations; :meth:`integrate` then advances the integrators by forward Euler (after
    the output, so the caller can freeze them under anti-windup).

    Args:
        gains: The channels' gains.
        shape: Shape of the integrator arrays, e.g. (n, 3).

    Attributes:
        gains: The channels' gains.
        ie: int(e) of the PID surface [units of e times s].
        ist: int(sign s) of the super-twisting term [s].
        imst: int(C3 sign s + C4 s) of the modified super-twisting term (already a term of R).
    """

    ie: Array

    def __init__(self, gains: ChannelGains, shape: tuple[int, ...] = (1, 3)) -> None:
        self.gains = gains
        self.reset(shape)

    def reset(self, shape: tuple[int, ...] | None = None) -> None:
        """Zero the integrators (of a new ``shape`` if given)."""
        shape = self.ie.shape if shape is None else tuple(shape)
        self.ie, self.ist, self.imst = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        self._e, self._s = np.zeros(shape), np.zeros(shape)

    def reset_rows(self, rows: npt.ArrayLike) -> None:
        """Zero the integrators of the selected rows (bool mask or indices along the first axis)."""
        mask = row_mask(rows, self.ie.shape[0])
        for a in (self.ie, self.ist, self.imst, self._e, self._s):
            a[mask] = 0.0

    def sliding_variable(self, e: Array, ed: Array) -> tuple[Array, Array]:
        """(s, alpha): the sliding variables and the part of s' without Kd e'' (eqs. 3.18-3.19, 3.48-3.51)."""
        g = self.gains
        if g.surface == "pid":
            return g.kp * e + g.ki * self.ie + g.kd * ed, g.kp * ed + g.ki * e
        if g.surface == "pd":
            return g.kp * e + g.kd * ed, g.kp * ed
        # Nonlinear surface: beyond e_nl the term saturates, so its derivative vanishes
        # (docs/controllers.md#mstftsmc-1).
        inside = np.abs(e) <= g.e_nl
        ec = np.where(inside, e, np.copysign(g.e_nl, e))
        edc = np.where(inside, ed, 0.0)
        if g.odd_power:
            nl = g.gam * np.abs(ec) ** g.mu * np.sign(ec)
            dnl = g.gam * g.mu * np.abs(ec) ** (g.mu - 1.0) * edc
        else:
            nl = g.gam * ec**g.mu
            dnl = g.gam * g.mu * ec ** (g.mu - 1.0) * edc
        return g.kp * e + g.kd * ed + nl, g.kp * ed + dnl

    def reaching(self, s: Array) -> Array:
        """Reaching law R(s) at the s' level, with the current integrators (docs/controllers.md#chapter-3)."""
        g = self.gains
        w = switch(s, g.sw, g.xi)
        return (g.ks * w + (g.k1 + g.c1) * np.sqrt(np.abs(s)) * np.sign(s) + g.k2 * self.ist + g.c2 * s
                + self.imst)

    def output(self, e: Array, ed: Array, rdd: Array) -> tuple[Array, Array]:
        """Commanded channel accelerations a = r'' - (alpha + R(s)) / Kd, and s.

        Args:
            e: Tracking errors, state minus reference [m or rad], shape of the integrators.
            ed: Their derivatives [m/s or rad/s].
            rdd: The references' second derivatives [m/s^2 or rad/s^2].

        Returns:
            (a [m/s^2 or rad/s^2], s), each of the shape of ``e``.
        """
        s, alpha = self.sliding_variable(e, ed)
        self._e, self._s = e, s
        return rdd - (alpha + self.reaching(s)) / self.gains.kd, s

    def integrate(self, dt: float, active: Array | None = None) -> None:
        """Advance the integrators these gains use over ``dt`` [s] with the last output's e and s.

        Args:
            dt: Control period [s].
            active: Boolean array of the integrators' shape; False holds that channel (anti-windup).
        """
        g, s = self.gains, self._s
        # A new array each time (never in place: reset snapshots and callers may hold the old one); without
        # a mask the update is taken everywhere, exactly what np.where with an all-True mask returns.
        if g.surface == "pid":
            new = self.ie + self._e * dt
            self.ie = new if active is None else np.where(active, new, self.ie)
        if g.k2 != 0.0:
            new = self.ist + np.sign(s) * dt
            self.ist = new if active is None else np.where(active, new, self.ist)
        if g.c3 != 0.0 or g.c4 != 0.0:
            new = self.imst + (g.c3 * np.sign(s) + g.c4 * s) * dt
            self.imst = new if active is None else np.where(active, new, self.imst)

    @property
    def state(self) -> Array:
        """(int e, int sign s, int(C3 sign s + C4 s)) stacked on a new last axis: shape (..., 3)."""
        return np.stack([self.ie, self.ist, self.imst], axis=-1)


# --- Gain tables ------------------------------------------------------------------------------------------
# Table A.2 (ST-PID-ISMC; ISMC uses it without K1, K2, docs/controllers.md#ismc-1) and Table A.8 (MSTFTSMC, NSMC,
# ST-SMC).
_A2_ATT = {"kp": 6.89, "ki": 0.003, "kd": 0.32, "k1": 6.92, "k2": 42.16, "ks": 6.6037}
_A2_POS = {"kp": 2.47, "ki": 0.002, "kd": 0.53, "k1": 1.134, "k2": 1.2059, "ks": 1.1894}
_A8_ATT = {"kp": 6.89, "kd": 0.32, "mu": 2.0, "gam": 10.0, "k1": 6.92, "k2": 42.16, "ks": 6.6037,
           "c1": 26.0, "c2": 26.0, "c3": 0.5, "c4": 0.5}
_A8_POS = {"kp": 2.47, "kd": 0.53, "mu": 2.0, "gam": 5.0, "k1": 1.134, "k2": 1.2059, "ks": 1.1894,
           "c1": 26.0, "c2": 26.0, "c3": 0.5, "c4": 0.5}
#: Position-loop reconstruction of MSTFTSMC (docs/controllers.md#mstftsmc-1): C1 = C2 = 1.0, nonlinear-term error clip
#: 0.5 m.
_MST_POS_RECON = {"c1": 1.0, "c2": 1.0, "e_nl": 0.5}
#: Realistic-preset attitude gains of MSTFTSMC (docs/controllers.md#mstftsmc-2): C1 = C2 = 5.
_MST_ATT_REALISTIC = {"c1": 5.0, "c2": 5.0}


class Ch3Cascade(ControllerBase):
    """The Ch. 3 cascade around :class:`SlidingChannel` (book section 3.2, Figs. 3.5/3.14).

    See docs/controllers.md#the-cascade.

    Subclasses define :meth:`_gain_tables`, which returns the position and attitude :class:`ChannelGains` of
    the chosen configuration. Common configuration keywords:

    Args:
        gains: ``"book"`` (the book's gains with the documented fixes) or ``"realistic"`` (differs only where
            a realistic set is documented, docs/controllers.md#common-7).
        literal: Use the printed gains where a documented fix replaced them (MSTFTSMC, NSMC).
        sw: Switching function of the Ks term, ``"sign"``, ``"tanh"`` or ``"sat"`` (default per controller).
        xi: Boundary layer of ``"tanh"``/``"sat"`` (default 0.05).
        st_placement: ``"surface"`` (default: super-twisting gains at the s' level, eq. 3.33) or
            ``"control"`` (gains outside the 1/Kd bracket as printed in eq. 3.34, i.e. the s'-level gains
            are the table's times Kd).
        pos_gains: Overrides of :class:`ChannelGains` fields for the x, y, z channels, e.g. ``{"c1": 2.6}``,
            read like table entries (so ``st_placement="control"`` still multiplies K1, K2, C1..C4 by Kd).
        att_gains: Overrides for the phi, theta, psi channels.

    The cascade is batched: every quantity carries a leading axis of the n vehicles and
    the law is evaluated once for all of them (two :class:`SlidingChannel` blocks of shape (n, 3)).

    ``internal_state()`` is (n, 22): per row (int e, int sign s, int mst) for x, y, z, phi, theta, psi (18),
    then the command filter states (phi_f, phi_f', theta_f, theta_f') (4). Unused integrators stay 0.

    ``diagnostics`` after each call, each with leading axis n (row 0 alone after a single-mode call):
    ``att_ref_raw`` (phi_d, theta_d, psi_d) [rad] from the extraction, ``att_ref`` (filtered phi_d, theta_d,
    and psi_d) [rad], ``s`` (6 sliding variables), ``v`` (V_x, V_y, V_z) [m/s^2], ``limited`` (extraction
    limit active), ``sat_flags`` (nominal mixer saturation bits) and ``frozen`` (6 booleans: integrators
    held this step).
    """

    #: V goes through baselines.common.extract, where an ``acceleration`` residual is added.
    supports_acceleration_residual = True

    name = "ch3-cascade"
    _default_sw = "tanh"
    _configurable = frozenset({"gains", "literal", "sw", "xi", "st_placement", "pos_gains", "att_gains"})

    def __init__(self, **config: Any) -> None:
        unknown = set(config) - self._configurable
        if unknown:
            raise TypeError(f"{self.name}: unknown configuration {sorted(unknown)}; "
                            f"accepted: {sorted(self._configurable)}")
        super().__init__(**config)
        self.gain_set = str(config.get("gains", "book"))
        if self.gain_set not in ("book", "realistic"):
            raise ValueError(f"{self.name}: gains must be 'book' or 'realistic', got {self.gain_set!r}")
        self.literal = bool(config.get("literal", False))
        self.sw = str(config.get("sw", self._default_sw))
        self.xi = float(config.get("xi", 0.05))
        self.st_placement = str(config.get("st_placement", "surface"))
        if self.st_placement not in ("surface", "control"):
            raise ValueError(f"{self.name}: st_placement must be 'surface' or 'control', "
                             f"got {self.st_placement!r}")
        pos_table, att_table = self._gain_tables()
        pos_table = {**pos_table, **dict(config.get("pos_gains") or {})}
        att_table = {**att_table, **dict(config.get("att_gains") or {})}
        #: Gains of the x, y, z and phi, theta, psi channels (identical within a loop).
        self.pos_gains = self._finish(pos_table)
        self.att_gains = self._finish(att_table)
        self._pos = SlidingChannel(self.pos_gains)
        self._att = SlidingChannel(self.att_gains)

    # Subclass hook ---------------------------------------------------------------------------------------
    def _gain_tables(self) -> tuple[dict[str, Any], dict[str, Any]]:
        raise NotImplementedError

    def _finish(self, table: Mapping[str, Any]) -> ChannelGains:
        t = dict(table)
        t.setdefault("sw", self.sw)
        t.setdefault("xi", self.xi)
        if self.st_placement == "control":
            # Printed eq. 3.34 puts the super-twisting terms outside 1/Kd: their s'-level gains are Kd K.
            for k in ("k1", "k2", "c1", "c2", "c3", "c4"):
                t[k] = t.get(k, 0.0) * t["kd"]
        return ChannelGains(**t)

    # ControllerBase --------------------------------------------------------------------------------------
    def _reset(self) -> None:
        assert self.params is not None
        self.model = BookModel.from_params(self.params)
        self.limits = extract_limits(self.params, "ch3")
        self._nominal: QuadParams = self.params
        self._limited_actuators = not self.params.ideal_actuators
        self._pos.reset((self.n, 3))
        self._att.reset((self.n, 3))
        self._filters = (CommandFilter(FILTER_OMEGA_N, self.dt, n=self.n),
                         CommandFilter(FILTER_OMEGA_N, self.dt, n=self.n))

    def _compute(self, t: Array, state: State, ref: RefPoint) -> Array:
        x = book_vector(state)  # (n, 12)
        # Outer loop: commanded accelerations, drift cancelled, inverted into thrust and attitude references.
        # state.pos / state.vel hold the very values of x[:, 6::2] / x[:, 7::2], so the differences are the same.
        a_pos, s_pos = self._pos.output(state.pos - ref.pos, state.vel - ref.vel, ref.acc)
        v = a_pos - self.model.position_drift(x)
        psi_d = ref.yaw
        u1, phi_d, theta_d, limited = extract(v, psi_d, self.model.m, self.model.g, self.limits,
                                              self._take_acceleration_residual())
        phi_f, phid_f, phidd_f = self._filters[0](phi_d)
        th_f, thd_f, thdd_f = self._filters[1](theta_d)
        # Inner loop: attitude errors against the filtered references (psi analytic, error wrapped).
        n = self.n
        e_att, ed_att, rdd_att = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        e_att[:, 0], e_att[:, 1], e_att[:, 2] = x[:, 0] - phi_f, x[:, 2] - th_f, wrap(x[:, 4] - psi_d)
        ed_att[:, 0], ed_att[:, 1], ed_att[:, 2] = x[:, 1] - phid_f, x[:, 3] - thd_f, x[:, 5] - ref.yaw_rate
        rdd_att[:, 0], rdd_att[:, 1], rdd_att[:, 2] = phidd_f, thdd_f, ref.yaw_acc
        a_att, s_att = self._att.output(e_att, ed_att, rdd_att)
        torques = self.model.torques(a_att, x, omega_r(state.rotor_speeds))
        u = np.empty((n, 4))
        u[:, 0], u[:, 1:] = u1, torques
        # Anti-windup (docs/controllers.md#common-5, docs/controllers.md#common-3): hold the position integrators while
        # the extraction limited V, an attitude channel's while the nominal mixer clips its torque. Thrust clipping by
        # the priority mixer is deliberately not a position freeze: it is not needed, and it made the
        # realistic Scenario 1 landing limit-cycle (z IAE 11.9 against 1.8 m s without it).
        frozen = np.empty((n, 6), dtype=bool)
        frozen[:, :3] = limited[:, None]
        if self._limited_actuators:
            flags = saturation_flags(u, self._nominal)
            frozen[:, 3], frozen[:, 4], frozen[:, 5] = (flags & SAT_ROLL) != 0, (flags & SAT_PITCH) != 0, \
                (flags & SAT_YAW) != 0
        else:
            flags = np.zeros(n, np.int64)
            frozen[:, 3:] = False
        self._pos.integrate(self.dt, ~frozen[:, :3])
        self._att.integrate(self.dt, ~frozen[:, 3:])
        att_ref_raw, att_ref, s_all = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 6))
        att_ref_raw[:, 0], att_ref_raw[:, 1], att_ref_raw[:, 2] = phi_d, theta_d, psi_d
        att_ref[:, 0], att_ref[:, 1], att_ref[:, 2] = phi_f, th_f, psi_d
        s_all[:, :3], s_all[:, 3:] = s_pos, s_att
        self.diagnostics = {"att_ref_raw": att_ref_raw, "att_ref": att_ref, "s": s_all, "v": v, "limited": limited,
                            "sat_flags": flags, "frozen": frozen}
        return u

    def internal_state(self) -> Array:
        """(n, 22): 3 integrators each of x, y, z, phi, theta, psi; phi_f, phi_f', theta_f, theta_f'."""
        out = np.zeros((self.n, 22))
        if self.params is not None:
            # (int e, int sign s, int mst) interleaved per channel, as SlidingChannel.state reshaped (n, 9).
            for k, ch in ((0, self._pos), (9, self._att)):
                out[:, k:k + 9:3], out[:, k + 1:k + 9:3], out[:, k + 2:k + 9:3] = ch.ie, ch.ist, ch.imst
            out[:, 18:20] = self._filters[0].state
            out[:, 20:22] = self._filters[1].state
        return out


class ISMC(Ch3Cascade):
    """Integral sliding-mode control with PID sliding surfaces (book section 3.2, eqs. 3.16-3.22).

    s = Kp e + Ki int(e) + Kd e' (3.18) with the reaching law s' = -Ks sign(s) (3.20-3.21); control (3.22).
    ``sw="sign"`` (default) is the book's chattering reference; ``sw="tanh"`` is ISMC_tanh (xi = 0.05), the
    usable baseline for the realistic environment (docs/controllers.md#ismc).

    Deviations from the book:
        * Gains: the book gives none for ISMC; Table A.2 without K1, K2 is used (docs/controllers.md#ismc-1).
        * phi_d', phi_d'' (and theta) come from a 40 rad/s command filter (docs/controllers.md#common-4); the book does
          not say.
        * The extraction of (u1, phi_d, theta_d) from V is reconstructed (docs/controllers.md#common-3) and guarded by
          V_z + g >= 0.05 g; realistic preset: tilt/thrust limits and anti-windup (docs/controllers.md#common-5).
    """

    name = "ismc"
    _default_sw = "sign"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table A.2 (without K1, K2).
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.kp": around(2.47), "pos.ki": around(0.002), "pos.kd": around(0.53), "pos.ks": around(1.1894),
        "att.kp": around(6.89), "att.ki": around(0.003), "att.kd": around(0.32), "att.ks": around(6.6037),
    }

    def _gain_tables(self) -> tuple[dict[str, Any], dict[str, Any]]:
        drop = ("k1", "k2")
        pos = {"surface": "pid", **{k: v for k, v in _A2_POS.items() if k not in drop}}
        att = {"surface": "pid", **{k: v for k, v in _A2_ATT.items() if k not in drop}}
        return pos, att


class STPIDISMC(Ch3Cascade):
    """Super-twisting PID integral SMC, ST-PID-ISMC (book section 3.3, eqs. 3.29-3.41, Table A.2).

    u = u_ISMC + u_ST (3.31), with s' = -K1 |s|^1/2 sign(s) - K2 int(sign s) - Ks sw(s) (3.33).

    Deviations from the book:
        * K1, K2 are read as s'-level gains (the book's K = kappa Kd, eq. 3.33), i.e. inside the 1/Kd bracket;
          the printed (3.34)/(3.35) put them outside with inconsistent signs (``st_placement="control"``
          gives that placement with stabilising signs; docs/controllers.md#st-pid-ismc-1).
        * Ks term with tanh(s / 0.05) instead of sign, because the book reports smooth, chattering-free
          inputs (docs/controllers.md#st-pid-ismc-2); ``sw="sign"`` is the literal version.
        * Command filter for phi_d, theta_d derivatives and the reconstructed extraction, as for ISMC.
    """

    name = "st-pid-ismc"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table A.2.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.kp": around(2.47), "pos.ki": around(0.002), "pos.kd": around(0.53), "pos.ks": around(1.1894),
        "pos.k1": around(1.134), "pos.k2": around(1.2059),
        "att.kp": around(6.89), "att.ki": around(0.003), "att.kd": around(0.32), "att.ks": around(6.6037),
        "att.k1": around(6.92), "att.k2": around(42.16),
    }

    def _gain_tables(self) -> tuple[dict[str, Any], dict[str, Any]]:
        return {"surface": "pid", **_A2_POS}, {"surface": "pid", **_A2_ATT}


class NSMC(Ch3Cascade):
    """SMC on a nonlinear sliding surface, the book's "novel terminal SMC" (section 3.6, eqs. 3.48-3.66).

    s = Kp e + Kd e' + gamma sig^mu(e) (3.48) with the switching law s' = -Ks sw(s) (3.56); Table A.8 gains
    without the C's. The book never simulates it alone; it is the base of MSTFTSMC.

    Deviations from the book:
        * e^mu is read as sig^mu(e) (the literal e^2 is not odd and repels e < -Kp/gamma, docs/controllers.md#nsmc-1);
          ``att_gains={"odd_power": False}`` / ``pos_gains=...`` give the literal term.
        * The switching term is -(Ks/Kd) sw(s) in the control (proof result 3.63), not the printed
          "Kd Ks s sign(s)" of (3.57) (docs/controllers.md#nsmc-2).
        * Ks with tanh(s / 0.05) by default (``sw="sign"`` for the literal switch).
        * Position loop: the nonlinear term is evaluated on clip(e, -0.5 m, 0.5 m) as for MSTFTSMC
          (docs/controllers.md#nsmc-4); ``literal=True`` removes the clip.
    """

    name = "nsmc"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table A.8; the exponent mu uniform in [1, 3]
    #: (mu >= 1 keeps |e|^(mu - 1) finite).
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.kp": around(2.47), "pos.kd": around(0.53), "pos.gam": around(5.0), "pos.ks": around(1.1894),
        "pos.mu": uniform(1.0, 3.0),
        "att.kp": around(6.89), "att.kd": around(0.32), "att.gam": around(10.0), "att.ks": around(6.6037),
        "att.mu": uniform(1.0, 3.0),
    }

    def _gain_tables(self) -> tuple[dict[str, Any], dict[str, Any]]:
        keep = ("kp", "kd", "mu", "gam", "ks")
        pos = {"surface": "nsmv", **{k: _A8_POS[k] for k in keep}}
        att = {"surface": "nsmv", **{k: _A8_ATT[k] for k in keep}}
        if not self.literal:
            pos["e_nl"] = _MST_POS_RECON["e_nl"]
        return pos, att


class MSTFTSMC(Ch3Cascade):
    """Modified super-twisting fast terminal SMC, MSTFTSMC (book section 3.7, eqs. 3.67-3.74, Table A.8).

    U = U_nsmc + U_mst (3.67) with U_mst = -c1 |s|^1/2 sign(s) - c2 s + eps, eps' = -c3 sign(s) - c4 s
    (3.68), on the nonlinear surface of NSMC; C_i = c_i Kd are s'-level gains (3.72-3.74).

    Deviations from the book:
        * Position loop C1 = C2 = 1.0 (printed 26) and the nonlinear term on clip(e, -0.5 m, 0.5 m): the
          printed gains diverge in every scenario in the reconstructed cascade (docs/controllers.md#mstftsmc-1).
          ``literal=True`` restores the printed C1 = C2 = 26 and removes the clip.
        * ``gains="realistic"``: attitude C1 = C2 = 5 (printed 26 demands 3-8 N m against +-0.6 N m
          available and limit-cycles under saturation, docs/controllers.md#mstftsmc-2).
        * e^mu read as sig^mu(e) (docs/controllers.md#nsmc-1); the signs of the garbled (3.69)-(3.72) brackets fixed
          from (3.68)/(3.74); Ks with tanh(s / 0.05) (``sw="sign"`` for the literal switch).
        * Command filter for phi_d, theta_d derivatives and the reconstructed extraction, as for ISMC.
    """

    name = "mstftsmc"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table A.8 with the position reconstruction
    #: (C1 = C2 = 1) and both attitude C1, C2 (26 book, 5 realistic); mu uniform in [1, 3] as for NSMC.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.kp": around(2.47), "pos.kd": around(0.53), "pos.gam": around(5.0), "pos.ks": around(1.1894),
        "pos.mu": uniform(1.0, 3.0), "pos.c1": around(1.0), "pos.c2": around(1.0), "pos.c3": around(0.5),
        "pos.c4": around(0.5),
        "att.kp": around(6.89), "att.kd": around(0.32), "att.gam": around(10.0), "att.ks": around(6.6037),
        "att.mu": uniform(1.0, 3.0), "att.c1": around(5.0, 26.0), "att.c2": around(5.0, 26.0),
        "att.c3": around(0.5), "att.c4": around(0.5),
    }

    def _gain_tables(self) -> tuple[dict[str, Any], dict[str, Any]]:
        keep = ("kp", "kd", "mu", "gam", "ks", "c1", "c2", "c3", "c4")
        pos = {"surface": "nsmv", **{k: _A8_POS[k] for k in keep}}
        att = {"surface": "nsmv", **{k: _A8_ATT[k] for k in keep}}
        if not self.literal:
            pos.update(_MST_POS_RECON)
        if self.gain_set == "realistic":
            att.update(_MST_ATT_REALISTIC)
        return pos, att


class STSMC(Ch3Cascade):
    """The "traditional super-twisting SMC" MSTFTSMC is compared with (book section 3.8, Table 3.2).

    The book gives no equations. Reconstruction (docs/controllers.md#st-smc-1): PD surface s = Kp e + Kd e' with the
    Table A.8 Kp, Kd and s' = -K1 |s|^1/2 sign(s) - K2 int(sign s) with the Table A.8 K1, K2, no Ks term.

    Deviations from the book:
        * The whole law is reconstructed (see above); K1, K2 at the s' level (``st_placement="control"``
          for the alternative, which gives about twice the Scenario 3 IAE).
        * Command filter for phi_d, theta_d derivatives and the reconstructed extraction, as for ISMC.
    """

    name = "st-smc"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around the Table A.8 Kp, Kd, K1, K2.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.kp": around(2.47), "pos.kd": around(0.53), "pos.k1": around(1.134), "pos.k2": around(1.2059),
        "att.kp": around(6.89), "att.kd": around(0.32), "att.k1": around(6.92), "att.k2": around(42.16),
    }

    def _gain_tables(self) -> tuple[dict[str, Any], dict[str, Any]]:
        keep = ("kp", "kd", "k1", "k2")
        return ({"surface": "pd", **{k: _A8_POS[k] for k in keep}},
                {"surface": "pd", **{k: _A8_ATT[k] for k in keep}})


CONTROLLERS: dict[str, type] = {"ismc": ISMC, "st-pid-ismc": STPIDISMC, "nsmc": NSMC, "mstftsmc": MSTFTSMC,
                                "st-smc": STSMC}
