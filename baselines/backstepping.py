"""Backstepping-based designs of Chapters 4 and 5: B-ITSMC (Ch. 4.2) and AB-ABFTSMC (Ch. 5).

Both run the cascade of :class:`baselines.comparison.ChannelCascade` (docs/controllers.md#the-cascade):
the position law gives virtual accelerations, :func:`baselines.common.extract` with the Ch. 4-5 limits gives
(u1, phi_d, theta_d), the command filter (omega_n = 40 rad/s, psi_d filtered too) gives the attitude
references, and the attitude law cancels the drift f_i of the control-oriented model.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from baselines.common import sig
from baselines.comparison import Array, ChannelCascade
from baselines.gains import GainRange, around, uniform


class BITSMC(ChannelCascade):
    """B-ITSMC, the hybrid finite-time controller of Ch. 4.2 (eqs. 4.1-4.21, Table A.3; docs/controllers.md#b-itsmc).

    Altitude, adaptive backstepping (4.3)-(4.6)::

        e11 = z - z_d,  ez2 = z' - (-cz1 e11 + z_d') = e12 + cz1 e11
        V_z = -e11 - cz1 (ez2 - cz1 e11) - cz2 ez2 - rho_Z z' + g + z_d'' - dz_hat,   dz_hat' = gamma_z ez2

    so ez2' = -e11 - cz2 ez2 + (d_z - dz_hat). The law contains g (W = V_z), so V_z - g is what goes to
    :func:`~baselines.common.extract` (docs/controllers.md#common-3).

    x and y, plain backstepping (4.10)-(4.15)::

        ex2 = x' + cx1 e7 - x_d',   V_x = -(e7 + cx1 (ex2 - cx1 e7) + cx2 ex2) - rho_X x' + x_d''

    (no integral action: a constant d_x leaves e7 = d_x / (1 + cx1 cx2)).

    Attitude, integral ("full") terminal SMC (4.16)-(4.19), for roll (pitch, yaw alike)::

        s1 = e1' + I1,  I1' = alpha sig^(q/p)(e1') + beta sig^(q/(2p-q))(e1),  I1(0) = 0
        u2 = (1/b1) [-f_phi + phi_d'' - alpha sig^(q/p)(e1') - beta sig^(q/(2p-q))(e1) - lambda s1 - k sw(s1)]

    so s1' = -lambda s1 - k sw(s1) + d_phi.

    Gains (Table A.3): cx1 = 1.68, cx2 = 2.34, cy1 = 1, cy2 = 2.25, cz1 = 6.4, cz2 = 20, alpha = 59.78,
    beta = 974.57, p = 54, q = 52. Not in the book [ASSUMED, docs/controllers.md#b-itsmc-4]: lambda = 5, k = 0.5,
    gamma_z = 10.

    Deviations from the book:
        * (4.5) prints ``+ dz_hat`` and omits ``z_d''``: with ``+`` the estimator is positive feedback and
          diverges; we use ``- dz_hat + z_d''`` from the Lyapunov proof (4.7)-(4.9) (docs/controllers.md#b-itsmc-1).
        * (4.15) prints rho_X X10 in V_y (typo for rho_Y); x_d'' and y_d'' added (zero for the book's steps).
        * (4.16) exponent placement, integral sign and alpha/beta pairing rebuilt as the standard full-order
          TSM, every fractional power written as sig^a (docs/controllers.md#b-itsmc-3); (4.19) sign typos in f fixed.
        * lambda, k and gamma_z are not given (docs/controllers.md#b-itsmc-4).
        * The book's u1 = m V_z / (cos phi cos theta) with the measured angles is replaced by the common
          extraction (W >= 1 m/s^2, tilt <= 0.6 rad by scaling V_x, V_y; docs/controllers.md#common-3).
        * dz_hat and the integrals I are frozen while the extraction is limited / the torque saturates.
        * ``sw="sign"`` is the book's default; ``sw="sat"`` (xi = 0.05) is the smooth option
          (docs/controllers.md#b-itsmc-6).
    """

    name = "b-itsmc"
    DEFAULT_SET = "book"
    GAIN_SETS: ClassVar[dict[str, dict[str, Any]]] = {
        "book": {"scope": "ch4", "filter_yaw": True, "sw": "sign", "xi": 0.05,
                 "c1_pos": (1.68, 1.0, 6.4), "c2_pos": (2.34, 2.25, 20.0), "gamma_z": 10.0,
                 "alpha": 59.78, "beta": 974.57, "p": 54.0, "q": 52.0, "lam": 5.0, "k": 0.5},
    }
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table A.3 per axis (c1, c2 differ between x, y
    #: and z); p stays 54 and q is uniform in [30, 53.5], so q < p keeps both terminal exponents q/p and
    #: q/(2p - q) in (0, 1) (only their ratio matters, so tuning q alone loses nothing).
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "c1_pos[0]": around(1.68), "c1_pos[1]": around(1.0), "c1_pos[2]": around(6.4),
        "c2_pos[0]": around(2.34), "c2_pos[1]": around(2.25), "c2_pos[2]": around(20.0),
        "gamma_z": around(10.0), "alpha": around(59.78), "beta": around(974.57), "lam": around(5.0),
        "k": around(0.5), "q": uniform(30.0, 53.5),
    }

    def _reset_states(self) -> None:
        self.dz_hat = np.zeros(self.n)  # m/s^2, estimate of the altitude disturbance d_z
        self.integral = np.zeros((self.n, 3))  # rad/s, the integral terms I1, I3, I5 of the attitude surfaces
        self._di = np.zeros((self.n, 3))  # rad/s^2, the integrands of the current call
        g = self.gains
        if np.ptp(g["p"]) > 0 or np.ptp(g["q"]) > 0:
            raise ValueError("b-itsmc: p and q are common to the three attitude channels (Table A.3)")
        p, q = float(g["p"][0]), float(g["q"][0])
        self._a = q / p  # exponent of e' (52/54)
        self._b = q / (2.0 * p - q)  # exponent of e (52/56)

    def _position_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        g, mdl = self.gains, self.model
        c1, c2 = g["c1_pos"], g["c2_pos"]
        e2 = ed + c1 * e  # ex2, ey2, ez2: second backstepping errors [m/s]
        self._s["pos"] = e2
        drift = mdl.position_drift(x)
        # Virtual controls (4.14), (4.15) and (4.5) as printed (corrected); only V_z contains + g.
        v_book = -(e + c1 * (e2 - c1 * e) + c2 * e2) - drift + rdd
        v_book[:, 2] += mdl.g - self.dz_hat
        # extract takes V_z without g (docs/controllers.md#common-3); the cascade expects accelerations (it subtracts
        # drift).
        return v_book - np.array([0.0, 0.0, mdl.g]) + drift

    def _attitude_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        g = self.gains
        di = g["alpha"] * np.asarray(sig(ed, self._a)) + g["beta"] * np.asarray(sig(e, self._b))
        s = ed + self.integral
        self._di = di
        self._s["att"] = s
        return rdd - di - g["lam"] * s - g["k"] * self._sw(s, "att")

    def _advance(self, t: Array, frozen_p: Array, frozen_a: Array) -> None:
        self.dz_hat = self.dz_hat + self.dt * np.where(frozen_p[:, 2], 0.0,
                                                       self.gains["gamma_z"][2] * self._s["pos"][:, 2])
        self.integral = self.integral + self.dt * np.where(frozen_a, 0.0, self._di)

    def _memory(self) -> Array:
        return np.concatenate([self.integral, self.dz_hat[:, None]], axis=1)

    def _diag(self) -> dict[str, Any]:
        return {"s_att": self._s["att"], "s_pos": self._s["pos"], "dz_hat": self.dz_hat.copy()}


class ABABFTSMC(ChannelCascade):
    """AB-ABFTSMC of Ch. 5 (eqs. 5.1-5.39, Table A.6; docs/controllers.md#ab-abftsmc).

    Adaptive backstepping position loop and adaptive backstepping fast-terminal SMC attitude loop.

    Position, adaptive backstepping (5.3)-(5.10), for x (y, z alike; V_z excludes g)::

        e7 = x - x_d,  e8 = x' - (-c1 e7 + x_d') = e7' + c1 e7
        V_x = -e7 - c2_hat e8 - c1 (e8 - c1 e7) - rho_X x' + x_d'',   c2_hat' = gamma e8^2,  c2_hat(0) = 0

    so e8' = -e7 - c2_hat e8 + d_x.

    Attitude (5.19)-(5.33), for roll (pitch, yaw alike), with r = p/q and the C^1 singularity-free power
    beta(e) = sig^r(e) for |e| > mu, l1 e + l2 sig^2(e) otherwise, l1 = (2 - r) mu^(r-1),
    l2 = (r - 1) mu^(r-2)::

        s = e' + Ups e + Lam beta(e)
        book:  a = phi_d'' - Ups (s - c e) - Lam beta'(e) e' - k_hat sw(s)
               -> s' = -Ups (Ups - c) e - Ups Lam beta(e) - k_hat sw(s) + d
        exact: a = phi_d'' - Ups e' - e - c s - Lam beta'(e) e' - k_hat sw(s)
               -> s' = -e - c s - k_hat sw(s) + d
        k_hat' = gamma_att |s|,  k_hat(0) = 0;   u2 = (a - f_phi) / b1

    Gains (Table A.6, mapping of docs/controllers.md#ab-abftsmc-4): c = 0.0527, Ups = 9.3414, q = 4.3864, gamma
    (position) = 2.0, Lam = 0.2146, p = 2.4429, gamma_att = 17.4513, c1 (position) = 3.227. Not given [ASSUMED]: mu =
    0.01, c2_hat(0) = k_hat(0) = 0. sw = tanh(s / eps) with the literal eps = 1 (Remark 5.2).

    Args:
        variant: ``"book"`` (default, closest to the printed (5.26)/(5.29)) or ``"exact"`` (Lyapunov-clean).
        **kwargs: See :class:`~baselines.comparison.ChannelCascade`.

    Deviations from the book:
        * The printed derivation mixes backstepping and SMC and drops the cross term e1 s1
          (docs/controllers.md#ab-abftsmc-1): ``book`` keeps the printed structure -Ups (s - c e); ``exact`` is offered
          as a variant.
        * (5.26): the p/q term's sign is fixed and the missing factor Lam restored, -Lam beta'(e) e'
            (docs/controllers.md#ab-abftsmc-2);
          the f-terms use -f throughout.
        * (5.22) singularity-avoidance function rebuilt as the standard C^1 blend, mu = 0.01
          (docs/controllers.md#ab-abftsmc-3).
        * The common extraction replaces u1 = m (V_z + g)/(cos phi cos theta) (docs/controllers.md#common-3).
        * c2_hat and k_hat are frozen while the extraction is limited / the torque saturates.
    """

    name = "ab-abftsmc"
    DEFAULT_SET = "book"
    GAIN_SETS: ClassVar[dict[str, dict[str, Any]]] = {
        "book": {"scope": "ch4", "filter_yaw": True, "sw": "tanh", "xi": 1.0,
                 "c1_pos": 3.227, "gamma_pos": 2.0, "c": 0.0527, "ups": 9.3414, "lam": 0.2146,
                 "p": 2.4429, "q": 4.3864, "gamma_att": 17.4513, "mu": 0.01},
    }
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table A.6; q stays 4.3864 and p is uniform in
    #: [0.5, 4.2], so the fast-terminal power r = p/q stays in (0, 1) as in the book (r = 0.557). mu, the
    #: singularity-avoidance margin, is not a gain of the law and is kept.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "c1_pos": around(3.227), "gamma_pos": around(2.0), "c": around(0.0527), "ups": around(9.3414),
        "lam": around(0.2146), "gamma_att": around(17.4513), "p": uniform(0.5, 4.2),
    }

    def __init__(self, variant: str = "book", **kwargs: Any) -> None:
        if variant not in ("book", "exact"):
            raise ValueError(f"ab-abftsmc: variant must be 'book' or 'exact', got {variant!r}")
        super().__init__(**kwargs)
        self.config["variant"] = variant
        self.variant = variant

    def _reset_states(self) -> None:
        g = self.gains
        self.c2_hat = np.zeros((self.n, 3))  # 1/s, adaptive second backstepping gains of x, y, z
        self.k_hat = np.zeros((self.n, 3))  # rad/s^2, adaptive switching gains of phi, theta, psi
        self._r = g["p"] / g["q"]
        mu = g["mu"]
        self._l1 = (2.0 - self._r) * mu ** (self._r - 1.0)
        self._l2 = (self._r - 1.0) * mu ** (self._r - 2.0)

    def beta(self, e: Array) -> tuple[Array, Array]:
        """Singularity-free power of eq. (5.22) (docs/controllers.md#ab-abftsmc-3): returns (beta(e), beta'(e))."""
        mu, r = self.gains["mu"], self._r
        ae = np.abs(e)
        outer = ae > mu
        safe = np.where(outer, ae, 1.0)
        b = np.where(outer, np.sign(e) * safe**r, self._l1 * e + self._l2 * e * ae)
        db = np.where(outer, r * safe ** (r - 1.0), self._l1 + 2.0 * self._l2 * ae)
        return b, db

    def _position_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        c1 = self.gains["c1_pos"]
        e8 = ed + c1 * e
        self._s["pos"] = e8
        return rdd - e - self.c2_hat * e8 - c1 * (e8 - c1 * e)

    def _attitude_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        g = self.gains
        b, db = self.beta(e)
        s = ed + g["ups"] * e + g["lam"] * b
        self._s["att"] = s
        if self.variant == "book":
            core = -g["ups"] * (s - g["c"] * e)
        else:
            core = -g["ups"] * ed - e - g["c"] * s
        return rdd + core - g["lam"] * db * ed - self.k_hat * self._sw(s, "att")

    def _advance(self, t: Array, frozen_p: Array, frozen_a: Array) -> None:
        g = self.gains
        self.c2_hat = self.c2_hat + self.dt * np.where(frozen_p, 0.0, g["gamma_pos"] * self._s["pos"] ** 2)
        self.k_hat = self.k_hat + self.dt * np.where(frozen_a, 0.0, g["gamma_att"] * np.abs(self._s["att"]))

    def _memory(self) -> Array:
        return np.concatenate([self.c2_hat, self.k_hat], axis=1)

    def _diag(self) -> dict[str, Any]:
        return {"s_att": self._s["att"], "s_pos": self._s["pos"], "c2_hat": self.c2_hat.copy(),
                "k_hat": self.k_hat.copy()}


CONTROLLERS: dict[str, type] = {"b-itsmc": BITSMC, "ab-abftsmc": ABABFTSMC}

__all__ = ["ABABFTSMC", "BITSMC", "CONTROLLERS"]
