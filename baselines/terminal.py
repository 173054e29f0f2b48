"""Chapter 6: nonsingular fast terminal sliding-mode control, known-bound (NFTSMC) and adaptive (RANFTSMC).

Both controllers are a cascade (docs/controllers.md#ranftsmc): three position axes give the virtual
accelerations V = (V_x, V_y, V_z) (gravity excluded), :func:`~baselines.common.extract` turns them into the
thrust u1 and the desired roll and pitch, a :class:`~baselines.common.CommandFilter` supplies their first two
derivatives, and three attitude axes give the torques (u2, u3, u4). Every axis uses the same law, written once
in :func:`nftsm_axis`:

    s    = e + b_k sig^Y(e) + b_k1 sig^L(e')                                     (6.4), (6.36)
    v    = r'' - sig^(2-L)(e') (1 + Y b_k |e|^(Y-1)) / (L b_k1) - c s - K sw(s)  (6.6)-(6.8), (6.19)-(6.21)
    K    = a0 + a1 |e| + a2 |e'| + h                                              (6.7)
    a0^' = mu0 |s| |e'|^(L-1),  a1^' = mu1 |s| |e| |e'|^(L-1),  a2^' = mu2 |s| |e'|^L   (6.22)-(6.24), (6.40)-(6.42)

with e = actual - desired, and then V = v - rho x' (position) or u = (v - f(X)) / b (attitude). In NFTSMC the
bound coefficients a are known constants; in RANFTSMC they are the adaptive estimates.

The laws run on a leading batch axis of n vehicles: errors (n, 3), bound
coefficients (n, 3, 3), wrench (n, 4); the freezes of the estimates are per row and per channel.
"""

from __future__ import annotations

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
    switch,
    wrap,
)
from baselines.gains import GainRange, around, uniform
from quav_gym.dynamics import State
from quav_gym.reference import RefPoint

Array = npt.NDArray[np.float64]

#: Saturation bits of the attitude channels (phi, theta, psi), for the per-channel freeze.
_ATT_BITS = np.array([SAT_ROLL, SAT_PITCH, SAT_YAW], dtype=np.int64)


@dataclass(frozen=True)
class NFTSMGains:
    """Gains of one loop (three axes) of the NFTSM law (docs/controllers.md#ranftsmc-4, Table A.7 decoded).

    Attributes:
        b1: b_k, weight of sig^Y(e) in the surface [1/unit(e)^(Y-1)].
        b2: b_k+1, weight of sig^L(e') in the surface [s^L / unit(e)^(L-1)].
        c: Linear reaching gain [1/s^2 times unit(e)/unit(s)].
        h: Constant part of the switching gain per axis [m/s^2 (position) or rad/s^2 (attitude)].
        upsilon: First exponent Y (> L).
        lam: Second exponent L (1 < L < 2).
        mu: Adaptation rates (mu0, mu1, mu2).
        a_known: Known bound coefficients (a0, a1, a2) of NFTSMC (ignored by the adaptive law's estimates).
    """

    b1: float
    b2: float
    c: float
    h: tuple[float, float, float]
    upsilon: float
    lam: float
    mu: tuple[float, float, float]
    a_known: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not 1.0 < self.lam < 2.0:
            raise ValueError(f"NFTSM needs 1 < Lambda < 2, got {self.lam}")
        if not self.upsilon > self.lam:
            raise ValueError(f"NFTSM needs Upsilon > Lambda, got {self.upsilon} <= {self.lam}")
        if min(self.b1, self.b2) <= 0 or self.c < 0 or min(self.h) < 0 or min(self.mu) < 0:
            raise ValueError("NFTSM gains b1, b2 must be > 0 and c, h, mu >= 0")


#: Table A.7, attitude loop (j = 1, 3, 5).
ATT_GAINS = NFTSMGains(b1=8.7406, b2=0.4838, c=11.7180, h=(0.5, 0.5, 0.5), upsilon=1.2, lam=1.0885,
                       mu=(0.0118, 6.2942e-4, 0.01))
#: Table A.7, position loop (n = 7, 9, 11).
POS_GAINS = NFTSMGains(b1=0.03, b2=0.8, c=1.21, h=(0.5, 0.5, 0.5), upsilon=2.0, lam=5.0 / 3.0,
                       mu=(0.5, 0.001, 0.01))

#: The presets (docs/controllers.md#ranftsmc): tanh width xi and the position h_n.
PRESETS: dict[str, dict[str, Any]] = {
    "literal": {"xi": 1.0, "h_pos": (0.5, 0.5, 0.5)},
    "sharp": {"xi": 0.01, "h_pos": (0.5, 0.5, 0.5)},
    "repro": {"xi": 0.01, "h_pos": (1.5, 1.5, 6.0)},
}
_PRESET_ALIASES = {"book": "sharp"}


def _triple(v: Any) -> tuple[float, float, float]:
    a, b, c = (float(x) for x in v)
    return a, b, c


def nftsm_axis(e: Array, de: Array, ddref: Array, g: NFTSMGains, h: Array, a: Array, sw: str,
               xi: float) -> tuple[Array, Array, Array]:
    """The NFTSM law of docs/controllers.md#ranftsmc on three axes at once, drift excluded.

    Shape-polymorphic over a leading batch shape (...): one vehicle passes (3,) errors and (3, 3) coefficients,
    a batch of n passes (n, 3) and (n, 3, 3).

    Args:
        e: Tracking errors (actual - desired), (..., 3) [m or rad].
        de: Their rates, (..., 3) [m/s or rad/s].
        ddref: Reference accelerations, (..., 3) [m/s^2 or rad/s^2].
        g: The loop's gains.
        h: Constant switching gain per axis, (3,).
        a: Bound coefficients, (..., 3, 3): a[..., i, :] = (a0, a1, a2) of axis i.
        sw: Switching function kind (``"tanh"``, ``"sign"``, ``"sat"``).
        xi: Boundary-layer width of the switching function.

    Returns:
        (v, s, adot): the commanded accelerations before drift cancellation (..., 3), the sliding variables
        (..., 3) and the adaptive-law rates (..., 3, 3) of the bound coefficients.
    """
    y, lam, b1, b2, c, mu0, mu1, mu2 = g.upsilon, g.lam, g.b1, g.b2, g.c, g.mu[0], g.mu[1], g.mu[2]
    k_eq = 1.0 / (lam * b2)
    e, de = np.asarray(e, dtype=np.float64), np.asarray(de, dtype=np.float64)
    ae, ad = np.abs(e), np.abs(de)
    ae_y1 = ae ** (y - 1.0)  # |e|^(Y-1); every exponent is positive, so 0^a = 0 (Remark 6.3)
    ad_l1 = ad ** (lam - 1.0)  # |e'|^(L-1)
    s = e + b1 * np.copysign(ae * ae_y1, e) + b2 * np.copysign(ad * ad_l1, de)
    k = a[..., 0] + a[..., 1] * ae + a[..., 2] * ad + h
    v = (ddref - np.copysign(ad ** (2.0 - lam), de) * (1.0 + y * b1 * ae_y1) * k_eq - c * s
         - k * switch(s, sw, xi))
    base = np.abs(s) * ad_l1
    adot = np.empty((*s.shape, 3))
    adot[..., 0], adot[..., 1], adot[..., 2] = mu0 * base, mu1 * base * ae, mu2 * base * ad
    return v, s, adot


class RANFTSMC(ControllerBase):
    """Robust adaptive nonsingular fast terminal SMC, Chapter 6 (eqs. 6.4, 6.19-6.24, 6.36-6.42).

    Position loop: NFTSM law per axis (x, y, z) with adaptive bound estimates (6.19)-(6.24) -> V; the
    inversion of docs/controllers.md#common-3 (:func:`~baselines.common.extract`, scope ``"ch6"``) -> u1, phi_d,
    theta_d; a critically damped command filter (omega_n = 40 rad/s) -> phi_c, theta_c and their rates;
    attitude loop: NFTSM law per angle with the drift f(X) of the control-oriented model cancelled
    (6.36)-(6.42) -> u2, u3, u4. psi_d and its derivatives are taken from the reference unfiltered.

    Args:
        preset: ``"sharp"`` (default; alias ``"book"``): tanh(s / 0.01), Table A.7. ``"repro"``: as sharp with
            h_n = (1.5, 1.5, 6.0), reproduces Tables 6.1/6.2 position ISE. ``"literal"``: tanh(s), Table A.7
            (the equations as printed; position errors creep).
        gains: ``"book"`` (default) or ``"realistic"``; no realistic set is documented, so both are Table A.7.
        sw: Switching function ``"tanh"`` (default), ``"sign"`` or ``"sat"``.
        xi: Override of the preset's boundary-layer width (both loops).
        h_pos: Override of h_n for (x, y, z) [m/s^2].
        h_att: Override of h_j for (phi, theta, psi) [rad/s^2].
        ahat0_pos: Initial estimates (a0, a1, a2) of every position axis (default zeros, [OURS]).
        ahat0_att: Initial estimates of every attitude axis (default zeros).
        adapt: Integrate the adaptive laws (False gives the known-bound NFTSMC with a = a_known).
        a_known_pos: Known bound coefficients (a0, a1, a2) of the position axes when ``adapt=False``.
        a_known_att: Known bound coefficients of the attitude axes when ``adapt=False``.
        filter_init: ``"ref"`` (default, docs/controllers.md#common-4) or ``"zero"`` (docs/controllers.md#common-4).
        omega_n: Command filter natural frequency [rad/s].
        pos_gains: Replacement :class:`NFTSMGains` of the position loop.
        att_gains: Replacement :class:`NFTSMGains` of the attitude loop.

    Deviations from the book:
        * sign(s) is replaced by tanh(s / xi) with xi = 0.01 (``sharp``); the book says only "tanh" and Ch. 3
          defines tanh(s / xi) with xi "small enough" (docs/controllers.md#ranftsmc-1). ``literal`` keeps xi = 1.
        * ``repro`` raises h_n to (1.5, 1.5, 6.0) (docs/controllers.md#ranftsmc-2): with the |e'|^(L-1) factor
          adaptation stalls and the printed h_n cannot reject the 1 m/s^2 steps the book's tables show rejected.
        * The adaptive estimates start at 0 (not given). They are frozen while the inversion is limited or
          the nominal mixer saturates the channel (docs/controllers.md#common-3; only with the realistic preset).
        * The position -> attitude inversion, its 0.1 g floor on V_z + g and the command filter for the
          derivatives of phi_d, theta_d are reconstructions (docs/controllers.md#ranftsmc-5); the book's pages are lost.
        * The filter starts at (phi_d(0), 0) (docs/controllers.md#common-4); ``filter_init="zero"`` gives Ch. 6's (0,
          0).
        * f_phi, f_theta use the measured Omega_r of :func:`quav_gym.motors.omega_r` (docs/controllers.md#common-1), not
          0.
        * Table A.7 is scrambled in the extraction; the decoding of docs/controllers.md#ranftsmc-4 is used.
    """

    name = "ranftsmc"
    _adaptive_default = True
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table A.7 (decoded); the exponents uniform
    #: in disjoint intervals, Lambda below Upsilon, so 1 < Lambda < 2 and Upsilon > Lambda hold for any draw.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.b1": around(0.03), "pos.b2": around(0.8), "pos.c": around(1.21), "pos.h": around(0.5),
        "pos.lam": uniform(1.05, 1.95), "pos.upsilon": uniform(2.0, 4.0),
        "pos.mu[0]": around(0.5), "pos.mu[1]": around(0.001), "pos.mu[2]": around(0.01),
        "att.b1": around(8.7406), "att.b2": around(0.4838), "att.c": around(11.7180), "att.h": around(0.5),
        "att.lam": uniform(1.01, 1.19), "att.upsilon": uniform(1.2, 2.5),
        "att.mu[0]": around(0.0118), "att.mu[1]": around(6.2942e-4), "att.mu[2]": around(0.01),
    }

    def __init__(self, preset: str = "sharp", gains: str = "book", sw: str = "tanh", xi: float | None = None,
                 h_pos: tuple[float, float, float] | None = None, h_att: tuple[float, float, float] | None = None,
                 ahat0_pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 ahat0_att: tuple[float, float, float] = (0.0, 0.0, 0.0), adapt: bool | None = None,
                 a_known_pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 a_known_att: tuple[float, float, float] = (0.0, 0.0, 0.0), filter_init: str = "ref",
                 omega_n: float = 40.0, pos_gains: NFTSMGains | None = None,
                 att_gains: NFTSMGains | None = None) -> None:
        preset = _PRESET_ALIASES.get(preset, preset)
        if preset not in PRESETS:
            raise ValueError(f"{self.name}: preset must be one of {[*PRESETS, *_PRESET_ALIASES]}, got {preset!r}")
        if gains not in ("book", "realistic"):
            raise ValueError(f"{self.name}: gains must be 'book' or 'realistic', got {gains!r}")
        if filter_init not in ("ref", "zero"):
            raise ValueError(f"{self.name}: filter_init must be 'ref' or 'zero', got {filter_init!r}")
        switch(0.0, sw, 1.0)  # validates the kind
        super().__init__(preset=preset, gains=gains, sw=sw, xi=xi, h_pos=h_pos, h_att=h_att,
                         ahat0_pos=ahat0_pos, ahat0_att=ahat0_att, adapt=adapt, a_known_pos=a_known_pos,
                         a_known_att=a_known_att, filter_init=filter_init, omega_n=omega_n)
        cfg = PRESETS[preset]
        self.preset = preset
        self.sw = sw
        self.xi = float(cfg["xi"] if xi is None else xi)
        if self.xi <= 0:
            raise ValueError(f"{self.name}: xi must be > 0, got {self.xi}")
        self.adapt = self._adaptive_default if adapt is None else bool(adapt)
        pg = pos_gains or replace(POS_GAINS, h=_triple(cfg["h_pos"]))
        ag = att_gains or ATT_GAINS
        if h_pos is not None:
            pg = replace(pg, h=_triple(h_pos))
        if h_att is not None:
            ag = replace(ag, h=_triple(h_att))
        self.pos_gains = replace(pg, a_known=_triple(a_known_pos))
        self.att_gains = replace(ag, a_known=_triple(a_known_att))
        self._ahat0_pos = np.tile(np.asarray(ahat0_pos, dtype=np.float64), (3, 1))
        self._ahat0_att = np.tile(np.asarray(ahat0_att, dtype=np.float64), (3, 1))
        self.filter_init = filter_init
        self.omega_n = float(omega_n)

    def _reset(self) -> None:
        assert self.params is not None
        n = self.n
        self.model = BookModel.from_params(self.params)
        self.limits = extract_limits(self.params, "ch6")
        if self.adapt:
            self.a_pos = np.tile(self._ahat0_pos, (n, 1, 1))
            self.a_att = np.tile(self._ahat0_att, (n, 1, 1))
        else:
            self.a_pos = np.tile(np.asarray(self.pos_gains.a_known, dtype=np.float64), (n, 3, 1))
            self.a_att = np.tile(np.asarray(self.att_gains.a_known, dtype=np.float64), (n, 3, 1))
        self._h_pos = np.asarray(self.pos_gains.h, dtype=np.float64)
        self._h_att = np.asarray(self.att_gains.h, dtype=np.float64)
        self.filters = (CommandFilter(self.omega_n, self.dt, init=self.filter_init),
                        CommandFilter(self.omega_n, self.dt, init=self.filter_init))
        for f in self.filters:
            f.reset(n)

    def _compute(self, t: Array, state: State, ref: RefPoint) -> Array:
        x = book_vector(state)  # (n, 12)
        om_r = omega_r(state.rotor_speeds)
        m = self.model
        # Position loop (6.19)-(6.21): V excludes gravity.
        e_p = state.pos - ref.pos
        de_p = state.vel - ref.vel
        v, s_p, adot_p = nftsm_axis(e_p, de_p, ref.acc, self.pos_gains, self._h_pos, self.a_pos, self.sw, self.xi)
        v = v - m.position_drift(x)
        u1, phi_d, theta_d, limited = extract(v, ref.yaw, m.m, m.g, self.limits)
        phi_c, dphi_c, ddphi_c = self.filters[0](phi_d)
        theta_c, dtheta_c, ddtheta_c = self.filters[1](theta_d)
        # Attitude loop (6.36)-(6.39); psi_d is analytic (docs/controllers.md#common-4).
        # Per-axis arrays (n, 3) filled column by column (no np.stack): errors, rates, reference accelerations.
        n = self.n
        e_a, de_a, dd_a = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        e_a[:, 0], e_a[:, 1], e_a[:, 2] = x[:, 0] - phi_c, x[:, 2] - theta_c, wrap(x[:, 4] - ref.yaw)
        de_a[:, 0], de_a[:, 1], de_a[:, 2] = x[:, 1] - dphi_c, x[:, 3] - dtheta_c, x[:, 5] - ref.yaw_rate
        dd_a[:, 0], dd_a[:, 1], dd_a[:, 2] = ddphi_c, ddtheta_c, ref.yaw_acc
        a_cmd, s_a, adot_a = nftsm_axis(e_a, de_a, dd_a, self.att_gains, self._h_att, self.a_att, self.sw, self.xi)
        tau = m.torques(a_cmd, x, om_r)
        u = np.empty((n, 4))
        u[:, 0], u[:, 1:] = u1, tau
        sat = saturation_flags(u, self.params)  # type: ignore[arg-type]
        if self.adapt:
            # Pure integrators (no leakage, no projection), frozen while the command is limited
            # (docs/controllers.md#common-3).
            pos_on = ~limited & ((sat & SAT_THRUST) == 0)
            self.a_pos = np.where(pos_on[:, None, None], self.a_pos + self.dt * adot_p, self.a_pos)
            att_on = (sat[:, None] & _ATT_BITS) == 0  # (n, 3): roll, pitch, yaw channels
            self.a_att = np.where(att_on[:, :, None], self.a_att + self.dt * adot_a, self.a_att)
        raw, filt, s = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 6))
        raw[:, 0], raw[:, 1], raw[:, 2] = phi_d, theta_d, ref.yaw
        filt[:, 0], filt[:, 1], filt[:, 2] = phi_c, theta_c, ref.yaw
        s[:, :3], s[:, 3:] = s_p, s_a
        self.diagnostics = {"att_ref_raw": raw, "att_ref": filt,
                            "limited": np.asarray(limited, dtype=bool), "sat_flags": np.asarray(sat),
                            "v": v, "s": s,
                            "ahat_pos": self.a_pos.copy(), "ahat_att": self.a_att.copy()}
        return u

    def internal_state(self) -> Array:
        """The controller's memory: (n, 22) floats.

        Adaptive estimates (position x, y, z then attitude phi, theta, psi; (a0, a1, a2) each), then the two
        command filter states (phi_c, phi_c', theta_c, theta_c').
        """
        if self.params is None:
            return np.zeros((self.n, 22))
        n = self.n
        return np.concatenate([self.a_pos.reshape(n, 9), self.a_att.reshape(n, 9), self.filters[0].state,
                               self.filters[1].state], axis=-1)


class NFTSMC(RANFTSMC):
    """Nonsingular fast terminal SMC with known disturbance bounds, Chapter 6 section 6.2.1 (eqs. 6.4-6.10).

    The law of :class:`RANFTSMC` with the bound coefficients fixed: K = a0 + a1 |e| + a2 |e'| + h.
    docs/controllers.md#nftsmc-1 makes the default a0 = a1 = a2 = 0, i.e. K = h (RANFTSMC with mu = 0). Supply
    ``a_known_pos`` / ``a_known_att`` for the known-bound variant (e.g. a0 >= sup |d| + margin,
    docs/controllers.md#nftsmc-1). Accepts the same arguments as :class:`RANFTSMC` (``preset`` defaults to ``"sharp"``).

    Deviations from the book:
        * The book gives no values of the known bounds; a = 0 by default (docs/controllers.md#nftsmc-1) [ours].
        * All deviations of :class:`RANFTSMC` (switching function, inversion, command filter, Omega_r).
    """

    name = "nftsmc"
    _adaptive_default = False
    #: RANFTSMC's ranges without the adaptation rates, which the known-bound law does not use.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        k: v for k, v in RANFTSMC.SEARCH_SPACE.items() if ".mu[" not in k}


CONTROLLERS: dict[str, type] = {"ranftsmc": RANFTSMC, "nftsmc": NFTSMC}

__all__ = ["ATT_GAINS", "CONTROLLERS", "NFTSMC", "POS_GAINS", "PRESETS", "RANFTSMC", "NFTSMGains", "nftsm_axis"]
