"""Global sliding-mode designs: AGNSMC, the adaptive global nonlinear SMC of Ch. 4.4 (docs/controllers.md#agnsmc).

A global surface subtracts its own initial value, decaying exponentially, so s(0) = 0 for any initial state
and there is no reaching phase at the start (Mobayen, Tchier & Ragoub 2017, Ref. [7] of Ch. 4).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from baselines.comparison import LOOP, Array, ChannelCascade, frozen_loops
from baselines.gains import GainRange, around


class AGNSMC(ChannelCascade):
    """AGNSMC of Ch. 4.4 (eqs. 4.22-4.34, Table A.9), the same structure on all six channels.

    For channel i in (x, y, z, phi, theta, psi), with e the tracking error (state - reference)::

        g_i = e_i' + lambda_i e_i,  s_i = H_i (g_i - g_i(0) exp(-beta_i t))                 (4.22)-(4.23)
        a_i = r_i'' - lambda_i e_i' - beta_i g_i(0) exp(-beta_i t) - Gamma_i s_i - K_i_hat sw(s_i)
                                                                                            (4.29)-(4.34)
        K_i_hat' = xi_i |H_i s_i|,   K_i_hat(0) = 0                                         (4.28)

    so s_i' = H_i (-Gamma_i s_i - K_i_hat sw(s_i) + d_i). g_i(0) is latched on the first call after
    :meth:`reset` (docs/controllers.md#controller-interface); for the attitude channels it uses the desired angles of
    that first call. The position laws give V = a - rho chi' with V_z excluding g; the attitude laws give torques
    (a_i - f_i) / b_i.

    Gains (Table A.9): attitude lambda = 30, beta = 10, xi = 3, H = 1.9, Gamma = 0.001; position
    lambda = 4, beta = 5, xi = 1, H = 1.1, Gamma = 0.1. sw = tanh(s / eps), literal eps = 1 (Remark 4.5);
    the constructor's ``xi=0.1`` (boundary layer, not the adaptation rate) is the tighter option.

    Deviations from the book:
        * The printed switching term -sign(s)[Gamma s + K_hat sign(H s)] = -Gamma |s| - K_hat carries no sign
          information; it is read as -Gamma s - K_hat sw(s), which matches the Lyapunov proof (4.36)-(4.39)
          (docs/controllers.md#agnsmc-1). The name Gamma stands for a lost Greek letter (docs/controllers.md#agnsmc-1).
        * Pitch law (4.33) typos ddphi_d and lambda3 e_dot5 corrected to ddtheta_d and lambda3 e_dot3
          (docs/controllers.md#agnsmc-2).
        * K_hat(0) = 0 is not given (docs/controllers.md#agnsmc-3). K_hat only grows (no leakage,
          docs/controllers.md#agnsmc-4); it is frozen while the extraction is limited (position channels) or the nominal
          mixer saturates the torque (attitude).
        * The common extraction (W >= 1 m/s^2, tilt <= 0.6 rad) replaces the book's
          u1 = m (V_z + g) / (cos phi cos theta) (docs/controllers.md#common-3).
    """

    name = "agnsmc"
    DEFAULT_SET = "book"
    GAIN_SETS: ClassVar[dict[str, dict[str, Any]]] = {
        "book": {"scope": "ch4", "filter_yaw": True, "sw": "tanh", "xi": 1.0,
                 "lam_pos": 4.0, "beta_pos": 5.0, "xi_pos": 1.0, "h_pos": 1.1, "gamma_pos": 0.1,
                 "lam_att": 30.0, "beta_att": 10.0, "xi_att": 3.0, "h_att": 1.9, "gamma_att": 0.001},
    }
    #: Tuning ranges (docs/controllers.md#tuning): a decade around Table A.9 (xi_* are adaptation rates, not the
    #: boundary layer, which stays the set's).
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "lam_pos": around(4.0), "beta_pos": around(5.0), "xi_pos": around(1.0), "h_pos": around(1.1),
        "gamma_pos": around(0.1),
        "lam_att": around(30.0), "beta_att": around(10.0), "xi_att": around(3.0), "h_att": around(1.9),
        "gamma_att": around(0.001),
    }

    def _reset_states(self) -> None:
        # Adaptive switching gains K_hat: m/s^2 (x, y, z) in [:, 0] and rad/s^2 (phi, theta, psi) in [:, 1].
        self.k_hat = np.zeros((self.n, 2, 3))
        # Latched g_i(0): m/s (x, y, z) in [:, 0] and rad/s (phi, theta, psi) in [:, 1].
        self.g0 = np.zeros((self.n, 2, 3))
        # Rows whose next call is the first since their reset (g_i(0) is latched then).
        self._first = np.ones(self.n, dtype=bool)

    def _law(self, t: Array, e: Array, ed: Array, rdd: Array, loop: str) -> Array:
        g = self.gains
        lam, beta, h = g["lam_" + loop], g["beta_" + loop], g["h_" + loop]
        i = LOOP[loop]
        gi = ed + lam * e
        if self._first.any():  # latch g_i(0) of the rows whose first call this is
            self.g0[:, i] = np.where(self._first[:, None], gi, self.g0[:, i])
        decay = self.g0[:, i] * np.exp(-beta * t[:, None])
        s = h * (gi - decay)
        self._s[loop] = s
        return rdd - lam * ed - beta * decay - g["gamma_" + loop] * s - self.k_hat[:, i] * self._sw(s, loop)

    def _position_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(t, e, ed, rdd, "pos")

    def _attitude_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(t, e, ed, rdd, "att")

    def _advance(self, t: Array, frozen_p: Array, frozen_a: Array) -> None:
        g = self.gains
        # (4.28): K_hat' = xi |H s| with s already containing H (what the Lyapunov function (4.36) needs).
        dk = np.empty((self.n, 2, 3))
        dk[:, 0] = g["xi_pos"] * np.abs(g["h_pos"] * self._s["pos"])
        dk[:, 1] = g["xi_att"] * np.abs(g["h_att"] * self._s["att"])
        self.k_hat = self.k_hat + self.dt * np.where(frozen_loops(frozen_p, frozen_a), 0.0, dk)
        if self._first.any():
            self._first = np.zeros(self.n, dtype=bool)

    def _memory(self) -> Array:
        return np.concatenate([self.k_hat.reshape(self.n, 6), self.g0.reshape(self.n, 6)], axis=1)

    def _diag(self) -> dict[str, Any]:
        return {"s_pos": self._s["pos"], "s_att": self._s["att"], "k_hat": self.k_hat.reshape(self.n, 6).copy()}


CONTROLLERS: dict[str, type] = {"agnsmc": AGNSMC}

__all__ = ["AGNSMC", "CONTROLLERS"]
