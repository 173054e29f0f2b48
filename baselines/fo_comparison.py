"""Comparison controllers of Chapters 8-10 that the book names but does not specify: FO-BSMC and NLIMC.

The book cites them (Ch. 8 refs. [2], [6]; Ch. 9 ref. [9]; Ch. 10 ref. [11]) and says only that their gains were
tuned with MATLAB's optimisation toolbox. The forms are our minimal versions of the cited papers
and the gains are ours, untuned (docs/controllers.md#common-12); both run the Ch. 8-10 cascade of
:class:`baselines.fractional_smc.FOCascade` (inversion W >= 0.1 g, command filter omega_n = 50 rad/s, this
step's phi_d in the attitude errors, Omega_r from the measured rotor speeds). Like it, they are batched: the
loops' arrays have a leading axis of n vehicles (NLIMC's first-call skip of the estimate is a per-row flag).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from baselines.common import switch
from baselines.fractional_smc import OMEGA_N, OPS_CH8_CH10, FOBank, FOBankGroup, FOCascade, OperatorSettings, lead_shape
from baselines.gains import GainRange, around, uniform

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class FOBSMCGains:
    """Gains of one FO-BSMC loop (ours, docs/controllers.md#fo-bsmc-2).

    Attributes:
        c1: Backstepping gain of z2 = e' + c1 e [1/s].
        lam: Weight of the fractional term D^(alpha-1) z1 = I^(1-alpha) e [1/s^alpha].
        k1: Linear reaching gain [1/s].
        k2: Switching gain [m/s^2 or rad/s^2].
        alpha: Fractional order (0 < alpha < 1).
        xi: Width of tanh(s/xi).
    """

    c1: float
    lam: float
    k1: float
    k2: float
    alpha: float = 0.9
    xi: float = 0.05

    def __post_init__(self) -> None:
        if not 0 < self.alpha < 1 or self.xi <= 0 or min(self.c1, self.lam, self.k1, self.k2) < 0:
            raise ValueError("FO-BSMC needs 0 < alpha < 1, xi > 0 and non-negative gains")


#: Position loop (docs/controllers.md#fo-bsmc).
FOBSMC_POS = FOBSMCGains(c1=2.0, lam=0.5, k1=2.0, k2=1.5)
#: Attitude loop (docs/controllers.md#fo-bsmc).
FOBSMC_ATT = FOBSMCGains(c1=10.0, lam=0.5, k1=10.0, k2=1.5)


class _FOBSMCLoop:
    """One FO-BSMC loop; arrays (n, 3) for a batch of n vehicles, (3,) with ``n=None`` (unbatched)."""

    def __init__(self, g: FOBSMCGains, dt: float, ops: OperatorSettings, sw: str, n: int | None = None) -> None:
        self.g, self.sw = g, sw
        self.i_e = FOBank(-(1.0 - g.alpha), dt, ops, n)  # D^(alpha-1) z1 = I^(1-alpha) e
        self.i_de = FOBank(-(1.0 - g.alpha), dt, ops, n)  # D^alpha z1 = I^(1-alpha) e' (Caputo composition)
        self._ops = FOBankGroup((self.i_e, self.i_de))  # advanced in one call
        self.s = np.zeros((*lead_shape(n), 3))

    def __call__(self, e: Array, de: Array) -> Array:
        g = self.g
        ie, ide = self._ops((e, de))
        s = de + g.c1 * e + g.lam * ie
        self.s = s
        return -g.c1 * de - g.lam * ide - g.k1 * s - g.k2 * np.asarray(switch(s, self.sw, g.xi))


class FOBSMC(FOCascade):
    """Fractional-order backstepping sliding-mode control, the Ch. 8-10 comparator (docs/controllers.md#common-12).

    Per axis: z1 = e, z2 = e' + c1 z1, s = z2 + lam D^(alpha-1) z1, and the input chosen so that
    s' = -k1 s - k2 sw(s) on the control-oriented model:

        w   = -c1 e' - lam D^alpha z1 - k1 s - k2 tanh(s/xi),     D^alpha z1 = I^(1-alpha) e'
        V_i = r_i'' - rho_i x_i' + w_i ;   u_j = I_j (-f_j(X) + r_j'' + w_j)

    Args:
        gains: ``"book"`` (default) or ``"realistic"``; both are the one set of docs/controllers.md#fo-bsmc.
        sw: Switching function ``"tanh"`` (default), ``"sign"`` or ``"sat"``.
        pos_gains: Replacement position-loop gains.
        att_gains: Replacement attitude-loop gains.
        operators: Fractional operator settings (default band (0.01, 100) rad/s, N = 5).
        omega_n: Command filter natural frequency [rad/s].
        tilt_max: Optional tilt limit of the inversion [rad] with anti-windup ([ours], off by default).

    Deviations from the book:
        * The structure is our stand-in for Shi et al. (Asian J. Control 21(1), 2019): the
          book gives neither the law nor its gains. Gains are ours, untuned (docs/controllers.md#fo-bsmc-2): position c1
          = 2, lam = 0.5, k1 = 2, k2 = 1.5; attitude c1 = 10, lam = 0.5, k1 = 10, k2 = 1.5; tanh(s/0.05); alpha = 0.9.
        * The book tuned every comparator with one optimiser; these gains were not tuned
          (docs/controllers.md#common-12).
        * Cascade pieces as :class:`~baselines.fractional_smc.FOSTPIDSMC` (no integrators to freeze here).
    """

    name = "fo-bsmc"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around our gains; alpha uniform inside (0, 1).
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.c1": around(2.0), "pos.lam": around(0.5), "pos.k1": around(2.0), "pos.k2": around(1.5),
        "pos.alpha": uniform(0.05, 0.99),
        "att.c1": around(10.0), "att.lam": around(0.5), "att.k1": around(10.0), "att.k2": around(1.5),
        "att.alpha": uniform(0.05, 0.99),
    }

    def __init__(self, gains: str = "book", sw: str = "tanh", pos_gains: FOBSMCGains | None = None,
                 att_gains: FOBSMCGains | None = None, operators: OperatorSettings = OPS_CH8_CH10,
                 omega_n: float = OMEGA_N, tilt_max: float | None = None) -> None:
        if gains not in ("book", "realistic"):
            raise ValueError(f"{self.name}: gains must be 'book' or 'realistic', got {gains!r}")
        switch(0.0, sw, 1.0)
        super().__init__(omega_n=omega_n, tilt_max=tilt_max, gains=gains, sw=sw, pos_gains=pos_gains,
                         att_gains=att_gains, operators=operators)
        self.pos_gains, self.att_gains = pos_gains or FOBSMC_POS, att_gains or FOBSMC_ATT
        self.sw, self.operators = sw, operators

    def _make_loops(self) -> None:
        self.pos = _FOBSMCLoop(self.pos_gains, self.dt, self.operators, self.sw, self.n)
        self.att = _FOBSMCLoop(self.att_gains, self.dt, self.operators, self.sw, self.n)

    def _position(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        return self.pos(e, de)

    def _attitude(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        return self.att(e, de)

    def _commit(self, freeze_pos: Array, freeze_att: Array) -> None:
        self.diagnostics["s"] = np.concatenate([self.pos.s, self.att.s], axis=1)

    def internal_state(self) -> Array:
        """Sliding variables of both loops and the command filter states: (n, 10)."""
        if self.params is None:
            return np.zeros((self.n, 10))
        return np.concatenate([self.pos.s, self.att.s, self._filter_state()], axis=1)


@dataclass(frozen=True)
class NLIMCGains:
    """Gains of one NLIMC loop (ours, docs/controllers.md#nlimc-1: k_p, k_d as ``fl``, tau = 0.1 s).

    Attributes:
        kp: Proportional gain [1/s^2].
        kd: Derivative gain [1/s].
        tau: Time constant of the disturbance-estimate filter F(s) = 1/(tau s + 1) [s].
    """

    kp: float
    kd: float
    tau: float = 0.1

    def __post_init__(self) -> None:
        if min(self.kp, self.kd) < 0 or self.tau <= 0:
            raise ValueError("NLIMC needs kp, kd >= 0 and tau > 0")


#: Position loop, the ``fl`` gains (docs/controllers.md#nlimc).
NLIMC_POS = NLIMCGains(kp=4.0, kd=4.0)
#: Attitude loop, the ``fl`` gains (docs/controllers.md#nlimc).
NLIMC_ATT = NLIMCGains(kp=100.0, kd=20.0)


class _NLIMCLoop:
    """One NLIMC loop; arrays (n, 3) for a batch of n vehicles, (3,) with ``n=None`` (unbatched)."""

    def __init__(self, g: NLIMCGains, dt: float, n: int | None = None) -> None:
        self.g, self.dt, lead = g, dt, lead_shape(n)
        self.a = 1.0 - math.exp(-dt / g.tau)  # exact ZOH discretisation of F(s)
        self.dhat = np.zeros((*lead, 3))
        self.started = np.zeros(lead, dtype=bool)  # per row: rate_prev holds a measurement
        self.rate_prev = np.zeros((*lead, 3))
        self.acc_cmd_prev = np.zeros((*lead, 3))
        self.acc_cmd = np.zeros((*lead, 3))

    def __call__(self, e: Array, de: Array, rate: Array, ref_acc: Array, freeze: Array) -> Array:
        g = self.g
        # Model mismatch over the last step (rows past their first call): measured acceleration (velocity
        # difference) minus the acceleration the inverted model promised, low-passed by F(s).
        raw = (rate - self.rate_prev) / self.dt - self.acc_cmd_prev
        update = self.started[..., None] & ~np.asarray(freeze, dtype=bool)
        self.dhat = np.where(update, self.dhat + self.a * (raw - self.dhat), self.dhat)
        self.started = np.ones_like(self.started)
        self.rate_prev = rate.copy()
        w = -g.kd * de - g.kp * e - self.dhat
        self.acc_cmd = ref_acc + w
        return w

    def commit(self) -> None:
        self.acc_cmd_prev = self.acc_cmd.copy()


class NLIMC(FOCascade):
    """Nonlinear internal-model control, the Ch. 8 comparator (Bouzid et al., Mechatronics 47, 2017).

    Model inversion plus a filtered model-mismatch estimate, per axis (docs/controllers.md#common-12):

        a_cmd = r'' - kd e' - kp e - d^ ,   V_i = a_cmd,i - rho_i x_i' ;   u_j = I_j (a_cmd,j - f_j(X))
        d^    = F(s)[y''_meas - a_cmd(previous step)],   F(s) = 1/(tau s + 1)

    where y''_meas is the difference of the measured velocity (or Euler rate) over the last control step.

    Args:
        gains: ``"book"`` (default) or ``"realistic"``; both are the one set of docs/controllers.md#nlimc.
        pos_gains: Replacement position-loop gains.
        att_gains: Replacement attitude-loop gains.
        omega_n: Command filter natural frequency [rad/s].
        tilt_max: Optional tilt limit of the inversion [rad] with anti-windup ([ours], off by default).

    Deviations from the book:
        * The book gives neither the law nor gains; this is our minimal version with our
          gains (docs/controllers.md#nlimc-1) (kp, kd) = (4, 4) position, (100, 20) attitude, tau = 0.1 s, untuned.
        * The estimate compares with the acceleration the inverted model commanded at the previous step
          (drift cancelled: V + rho x' = a_cmd, f + b u = a_cmd), so d^ also absorbs the attitude-loop lag.
        * d^ starts at 0 and is frozen while the inversion is limited or the channel saturates
          (docs/controllers.md#common-3).
        * Cascade pieces as :class:`~baselines.fractional_smc.FOSTPIDSMC`.
    """

    name = "nlimc"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around our gains and the filter time constant tau [s].
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "pos.kp": around(4.0), "pos.kd": around(4.0), "pos.tau": around(0.1),
        "att.kp": around(100.0), "att.kd": around(20.0), "att.tau": around(0.1),
    }

    def __init__(self, gains: str = "book", pos_gains: NLIMCGains | None = None,
                 att_gains: NLIMCGains | None = None, omega_n: float = OMEGA_N,
                 tilt_max: float | None = None) -> None:
        if gains not in ("book", "realistic"):
            raise ValueError(f"{self.name}: gains must be 'book' or 'realistic', got {gains!r}")
        super().__init__(omega_n=omega_n, tilt_max=tilt_max, gains=gains, pos_gains=pos_gains, att_gains=att_gains)
        self.pos_gains, self.att_gains = pos_gains or NLIMC_POS, att_gains or NLIMC_ATT

    def _make_loops(self) -> None:
        self.pos = _NLIMCLoop(self.pos_gains, self.dt, self.n)
        self.att = _NLIMCLoop(self.att_gains, self.dt, self.n)

    def _position(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        return self.pos(e, de, rate, racc, hold)

    def _attitude(self, t: Array, e: Array, de: Array, hold: Array, racc: Array, rate: Array) -> Array:
        return self.att(e, de, rate, racc, hold)

    def _commit(self, freeze_pos: Array, freeze_att: Array) -> None:
        self.pos.commit()
        self.att.commit()
        self.diagnostics["dhat"] = np.concatenate([self.pos.dhat, self.att.dhat], axis=1)

    def internal_state(self) -> Array:
        """Disturbance estimates of both loops and the command filter states: (n, 10)."""
        if self.params is None:
            return np.zeros((self.n, 10))
        return np.concatenate([self.pos.dhat, self.att.dhat, self._filter_state()], axis=1)


CONTROLLERS: dict[str, type] = {"fo-bsmc": FOBSMC, "nlimc": NLIMC}

__all__ = ["CONTROLLERS", "FOBSMC", "FOBSMC_ATT", "FOBSMC_POS", "NLIMC", "NLIMC_ATT", "NLIMC_POS", "FOBSMCGains",
           "NLIMCGains"]
