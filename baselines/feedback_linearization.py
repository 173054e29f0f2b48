"""Feedback linearisation (FL), the Chapter 6 comparison controller (docs/controllers.md#fl).

The book names FL (after Voos 2009) but gives neither its equations nor its gains. Our representative form
is a cascade of per-axis linearising PD laws on the control-oriented model:

    V_i = x_i,d'' - rho_i x_i' - k_d,p e_i' - k_p,p e_i                  (position, i = x, y, z)
    u_j = (1 / b_j) (-f_j(X) + r_j'' - k_d,a e_j' - k_p,a e_j)            (attitude, j = phi, theta, psi)

with e = actual - desired, the inversion V -> (u1, phi_d, theta_d) of :func:`~baselines.common.extract` and the
attitude command filter in between. docs/controllers.md#common-12 reuses these gains for the Ch. 8-10 FL comparator.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import numpy.typing as npt

from baselines.base import ControllerBase
from baselines.common import (
    BookModel,
    CommandFilter,
    book_vector,
    extract,
    extract_limits,
    omega_r,
    saturation_flags,
    wrap,
)
from baselines.gains import GainRange, around
from quav_gym.dynamics import State
from quav_gym.reference import RefPoint

Array = npt.NDArray[np.float64]

#: Gains (docs/controllers.md#fl): (k_p, k_d) of the position axes [1/s^2, 1/s] and of the attitude axes.
FL_POS_GAINS = (4.0, 4.0)
FL_ATT_GAINS = (100.0, 20.0)


class FeedbackLinearization(ControllerBase):
    """Feedback-linearising PD cascade, the FL comparator of Ch. 6 (Table 6.1; docs/controllers.md#fl).

    Args:
        gains: ``"book"`` (default) or ``"realistic"``; only one set exists, so both are the same.
        kp_pos: Position proportional gain [1/s^2] (critically damped with the default kd_pos).
        kd_pos: Position derivative gain [1/s].
        kp_att: Attitude proportional gain [1/s^2].
        kd_att: Attitude derivative gain [1/s].
        scope: Inversion limits of :func:`~baselines.common.extract_limits` (``"ch6"`` for Ch. 6-10).
        omega_n: Command filter natural frequency [rad/s] (40 for Ch. 6-7, 50 for Ch. 8-10,
            docs/controllers.md#common-4).
        filter_init: ``"ref"`` (default) or ``"zero"``.

    Deviations from the book:
        * The whole law is [ours] (docs/controllers.md#fl, docs/controllers.md#fl-1): the book gives no FL equations or
          gains. Gains (k_p, k_d) = (4, 4) position and (100, 20) attitude are ours.
        * The inversion and the command filter of the derivatives of phi_d, theta_d are the shared
          reconstructions (docs/controllers.md#ranftsmc-5, docs/controllers.md#common-3, docs/controllers.md#common-4);
          f_phi, f_theta use the measured Omega_r (docs/controllers.md#common-1).
    """

    name = "fl"
    #: Tuning ranges (docs/controllers.md#tuning): a decade around our PD gains.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "kp_pos": around(4.0), "kd_pos": around(4.0), "kp_att": around(100.0), "kd_att": around(20.0),
    }

    def __init__(self, gains: str = "book", kp_pos: float = FL_POS_GAINS[0], kd_pos: float = FL_POS_GAINS[1],
                 kp_att: float = FL_ATT_GAINS[0], kd_att: float = FL_ATT_GAINS[1], scope: str = "ch6",
                 omega_n: float = 40.0, filter_init: str = "ref") -> None:
        if gains not in ("book", "realistic"):
            raise ValueError(f"{self.name}: gains must be 'book' or 'realistic', got {gains!r}")
        if min(kp_pos, kd_pos, kp_att, kd_att) <= 0:
            raise ValueError(f"{self.name}: all gains must be > 0")
        super().__init__(gains=gains, kp_pos=kp_pos, kd_pos=kd_pos, kp_att=kp_att, kd_att=kd_att, scope=scope,
                         omega_n=omega_n, filter_init=filter_init)
        self.kp_pos, self.kd_pos = float(kp_pos), float(kd_pos)
        self.kp_att, self.kd_att = float(kp_att), float(kd_att)
        self.scope, self.omega_n, self.filter_init = scope, float(omega_n), filter_init

    def _reset(self) -> None:
        assert self.params is not None
        self.model = BookModel.from_params(self.params)
        self.limits = extract_limits(self.params, self.scope)
        self.filters = (CommandFilter(self.omega_n, self.dt, init=self.filter_init),
                        CommandFilter(self.omega_n, self.dt, init=self.filter_init))
        for f in self.filters:
            f.reset(self.n)

    def _compute(self, t: Array, state: State, ref: RefPoint) -> Array:
        x = book_vector(state)  # (n, 12)
        m = self.model
        n = self.n
        yaw = ref.yaw  # (n,) float64, as ControllerBase hands it over
        e_p, de_p = state.pos - ref.pos, state.vel - ref.vel
        v = ref.acc - m.position_drift(x) - self.kd_pos * de_p - self.kp_pos * e_p
        u1, phi_d, theta_d, limited = extract(v, yaw, m.m, m.g, self.limits)
        phi_c, dphi_c, ddphi_c = self.filters[0](phi_d)
        theta_c, dtheta_c, ddtheta_c = self.filters[1](theta_d)
        # Per-axis arrays (n, 3) filled column by column (no np.stack): errors, rates, reference accelerations.
        e_a, de_a, a_cmd = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        e_a[:, 0], e_a[:, 1], e_a[:, 2] = x[:, 0] - phi_c, x[:, 2] - theta_c, wrap(x[:, 4] - yaw)
        de_a[:, 0], de_a[:, 1], de_a[:, 2] = x[:, 1] - dphi_c, x[:, 3] - dtheta_c, x[:, 5] - ref.yaw_rate
        a_cmd[:, 0], a_cmd[:, 1], a_cmd[:, 2] = ddphi_c, ddtheta_c, ref.yaw_acc
        a_cmd = a_cmd - self.kd_att * de_a - self.kp_att * e_a
        tau = m.torques(a_cmd, x, omega_r(state.rotor_speeds))
        u = np.empty((n, 4))
        u[:, 0], u[:, 1:] = u1, tau
        raw, filt = np.empty((n, 3)), np.empty((n, 3))
        raw[:, 0], raw[:, 1], raw[:, 2] = phi_d, theta_d, yaw
        filt[:, 0], filt[:, 1], filt[:, 2] = phi_c, theta_c, yaw
        self.diagnostics = {"att_ref_raw": raw, "att_ref": filt, "limited": limited,
                            "sat_flags": saturation_flags(u, self.params), "v": v}  # type: ignore[arg-type]
        return u

    def internal_state(self) -> Array:
        """The two command filter states (phi_c, phi_c', theta_c, theta_c'): (n, 4) floats."""
        if self.params is None:
            return np.zeros((self.n, 4))
        return np.concatenate([self.filters[0].state, self.filters[1].state], axis=1)


CONTROLLERS: dict[str, type] = {"fl": FeedbackLinearization}

__all__ = ["CONTROLLERS", "FL_ATT_GAINS", "FL_POS_GAINS", "FeedbackLinearization"]
