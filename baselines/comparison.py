"""The comparison controllers of Ch. 4-7 (SMC, B-SMC, IB-SMC, SMC-2) and the cascade shared with Ch. 4-5.

The book names its comparators but gives neither equations nor gains (Remarks 4.3
and 5.3; docs/controllers.md#registry-ids). The forms and gains here are our representative ones;
controllers of the same structure share one registry id with per-chapter gain sets (docs/controllers.md#registry-ids).

:class:`ChannelCascade` is the cascade of docs/controllers.md#the-cascade that every controller of this module
and of :mod:`baselines.backstepping` and :mod:`baselines.global_smc` runs. Each step:

1. The position law returns commanded accelerations a = (a_x, a_y, a_z) [m/s^2] of the model
   X8' = rho_X X8 + V_x + d_x (likewise y, z); the virtual control V = a - (rho_X x', rho_Y y', rho_Z z')
   excludes g.
2. :func:`baselines.common.extract` turns V into (u1, phi_d, theta_d) with the chapter scope's limits
   (docs/controllers.md#common-3), using the raw psi_d.
3. :class:`baselines.common.CommandFilter` (omega_n = 40 rad/s) gives the attitude references and their first
   two derivatives; psi_d is filtered too in the Ch. 4-5 scope, analytic in the Ch. 6-7 scope
   (docs/controllers.md#common-4).
4. The attitude law returns commanded angular accelerations, and :meth:`baselines.common.BookModel.torques`
   turns them into (u2, u3, u4) by cancelling the drift f_i with Omega_r of the measured rotor speeds
   (docs/controllers.md#common-1).
5. Controller states are advanced with forward Euler **after** the output is computed, and frozen
   (anti-windup) while the extraction was limited (position channels; z also while the mixer cut thrust) or
   the nominal mixer saturated that torque (attitude channels).

When the reference carries direct roll/pitch references (``RefPoint.att``, Ch. 7 scenarios), steps 2-3 are
replaced as in docs/controllers.md#the-cascade: phi_d, theta_d and their derivatives come from the reference, x
and y are left free, and u1 = m (V_z + g) / (cos phi cos theta) with the measured angles (cos product floored
at 0.2).
"""

from __future__ import annotations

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
from baselines.gains import GainRange, around
from quav_gym.dynamics import State
from quav_gym.reference import RefPoint

Array = npt.NDArray[np.float64]

#: Options every gain set may carry besides its gains: extraction scope ("ch4" or "ch6"), whether psi_d goes
#: through the command filter, switching function kind, boundary-layer width, and optional per-loop widths
#: (``layer_pos``, ``layer_att``; None means ``xi``), and the command filter's initialisation (``filter_init``:
#: ``"ref"`` at (r(0), 0), the default everywhere, or ``"zero"``, Ch. 6's option; docs/controllers.md#common-4).
_OPTION_KEYS = ("scope", "filter_yaw", "sw", "xi", "layer_pos", "layer_att", "filter_init")

#: Natural frequency of the attitude command filter of Ch. 3-7 [rad/s] (docs/controllers.md#common-4).
FILTER_OMEGA_N = 40.0

#: Floor of cos(phi) cos(theta) in the direct-attitude (Ch. 7) thrust law (docs/controllers.md#the-cascade).
COS_FLOOR = 0.2

#: Optional wrench clip of docs/controllers.md#common-10, eq. (4.35): u1 in [0, 3 m g] N, |u2|, |u3| <= 1 N m,
#: |u4| <= 0.5 N m. Off by default (docs/controllers.md#common-10).
CLIP_THRUST_FACTOR = 3.0  # times m g
CLIP_TORQUE = (1.0, 1.0, 0.5)  # N m


class ChannelCascade(ControllerBase):
    """Position -> extraction -> command filter -> attitude cascade of docs/controllers.md#the-cascade.

    Subclasses define ``GAIN_SETS`` (name -> gains and options), ``DEFAULT_SET``, and implement
    :meth:`_position_law`, :meth:`_attitude_law` and :meth:`_advance`. Gains of a set are scalars (same for
    the three channels of the loop) or 3-tuples (x, y, z or phi, theta, psi). Every law works on a batch of
    n vehicles: errors, states and masks carry a leading axis n, the subclasses' states are (n, 2, 3) arrays
    indexed ``[:, LOOP[loop]]`` (or (n, 3) / (n,) ones), and a row of every state belongs to one vehicle.

    Args:
        gains: Gain-set name; ``"book"`` (the book's gains with the documented fixes) and ``"realistic"`` (no
            separate realistic set exists for these controllers, docs/controllers.md#common-8) both select
            ``DEFAULT_SET``.
        sw: Switching function ``"sign"``, ``"tanh"`` or ``"sat"`` (None: the gain set's).
        xi: Boundary-layer width of ``tanh``/``sat``, in the units of the sliding variable (None: the set's).
        clip_wrench: Apply the optional wrench clip of docs/controllers.md#common-10 (off by default).
        **overrides: Individual gains or options of the chosen set: ``scope``, ``filter_yaw``, ``layer_pos``
            and ``layer_att`` (the boundary-layer widths of the position and attitude loops, default ``xi``),
            ``filter_init`` (``"ref"`` or ``"zero"``).
    """

    GAIN_SETS: ClassVar[dict[str, dict[str, Any]]] = {}
    DEFAULT_SET: ClassVar[str] = "book"
    #: Set used by ``gains="realistic"`` (what ControllerPolicy picks on the realistic preset); the default set
    #: where no realistic set is needed.
    REALISTIC_SET: ClassVar[str | None] = None

    def __init__(self, gains: str = "book", sw: str | None = None, xi: float | None = None,
                 clip_wrench: bool = False, **overrides: Any) -> None:
        super().__init__(gains=gains, sw=sw, xi=xi, clip_wrench=clip_wrench, **overrides)
        if gains == "realistic":
            set_name = self.REALISTIC_SET or self.DEFAULT_SET
        else:
            set_name = self.DEFAULT_SET if gains == "book" else gains
        if set_name not in self.GAIN_SETS:
            known = ", ".join(["book", "realistic", *self.GAIN_SETS])
            raise ValueError(f"{self.name}: unknown gain set {gains!r}; known: {known}")
        cfg = {"layer_pos": None, "layer_att": None, "filter_init": "ref", **self.GAIN_SETS[set_name]}
        unknown = set(overrides) - set(cfg)
        if unknown:
            raise TypeError(f"{self.name}: unknown gain(s) {sorted(unknown)}; gains of set {set_name!r}: "
                            f"{', '.join(sorted(cfg))}")
        cfg.update(overrides)
        if sw is not None:
            cfg["sw"] = sw
        if xi is not None:
            cfg["xi"] = xi
        switch(0.0, cfg["sw"], 1.0)  # validates the kind now rather than at the first call
        if cfg["scope"] not in ("ch4", "ch6"):
            raise ValueError(f"{self.name}: scope must be 'ch4' or 'ch6', got {cfg['scope']!r}")
        self.gain_set = set_name
        self.scope: str = cfg["scope"]
        self.filter_yaw: bool = bool(cfg["filter_yaw"])
        self.sw_kind: str = cfg["sw"]
        self.xi: float = float(cfg["xi"])
        self.xi_loop = {loop: float(cfg["layer_" + loop] if cfg["layer_" + loop] is not None else cfg["xi"])
                        for loop in ("pos", "att")}
        if not (self.xi > 0 and min(self.xi_loop.values()) > 0):
            raise ValueError(f"{self.name}: boundary-layer widths must be > 0, got xi={self.xi}, {self.xi_loop}")
        if cfg["filter_init"] not in ("ref", "zero"):
            raise ValueError(f"{self.name}: filter_init must be 'ref' or 'zero', got {cfg['filter_init']!r}")
        self.filter_init: str = cfg["filter_init"]
        self.clip_wrench = bool(clip_wrench)
        self.gains: dict[str, Array] = {k: np.broadcast_to(np.asarray(v, dtype=np.float64), (3,)).copy()
                                        for k, v in cfg.items() if k not in _OPTION_KEYS}
        # Sliding variables (n, 3) of the last call, per loop.
        self._s: dict[str, Array] = {"pos": np.zeros((self.n, 3)), "att": np.zeros((self.n, 3))}
        self._reset_states()  # so internal_state() has its fixed size even before reset()

    # ------------------------------------------------------------------ plumbing
    def _reset(self) -> None:
        p = self.params
        assert p is not None
        self.model = BookModel.from_params(p)
        self.limits = extract_limits(p, self.scope)
        self._filters = [CommandFilter(FILTER_OMEGA_N, self.dt, init=self.filter_init) for _ in range(3)]
        for f in self._filters:
            f.reset(self.n)
        self._s = {"pos": np.zeros((self.n, 3)), "att": np.zeros((self.n, 3))}
        self._reset_states()

    def _sw(self, s: Array, loop: str) -> Array:
        """Switching function of loop ``"pos"`` or ``"att"`` with that loop's boundary-layer width."""
        return np.asarray(switch(s, self.sw_kind, self.xi_loop[loop]))

    def _compute(self, t: Array, state: State, ref: RefPoint) -> Array:
        p, mdl = self.params, self.model
        assert p is not None
        n = self.n
        x = book_vector(state)  # (n, 12)
        om_r = omega_r(state.rotor_speeds)  # (n,)
        e_p = state.pos - ref.pos
        ed_p = state.vel - ref.vel
        # ControllerBase hands _compute float64 arrays of the batch shapes, so no conversions are needed here.
        a_p = self._position_law(t, e_p, ed_p, ref.acc, x)
        v = a_p - mdl.position_drift(x)  # (n, 3)
        yaw = ref.yaw
        if ref.att is None:
            u1, phi_raw, theta_raw, limited = extract(v, yaw, p.m, p.g, self.limits)
            f_phi, f_theta = self._filters[0](phi_raw), self._filters[1](theta_raw)
        else:
            att = ref.att
            phi_raw, theta_raw = att[:, 0], att[:, 1]
            f_phi, f_theta = (att[:, 0], att[:, 2], att[:, 4]), (att[:, 1], att[:, 3], att[:, 5])
            cc = np.maximum(np.cos(state.euler[:, 0]) * np.cos(state.euler[:, 1]), COS_FLOOR)
            w = v[:, 2] + p.g
            limited = w < 0.0
            u1 = p.m * np.maximum(w, 0.0) / cc
        if self.filter_yaw:
            f_psi = self._filters[2](yaw)
        else:
            f_psi = (yaw, ref.yaw_rate, ref.yaw_acc)
        # (value, rate, acceleration) x (n,) x (phi, theta, psi), filled column by column (no np.stack).
        refs = np.empty((3, n, 3))
        refs[:, :, 0], refs[:, :, 1], refs[:, :, 2] = f_phi, f_theta, f_psi
        r_att, rd_att, rdd_att = refs[0], refs[1], refs[2]
        e_a = state.euler - r_att
        e_a[:, 2] = wrap(e_a[:, 2])
        ed_a = state.euler_rate - rd_att
        a_a = self._attitude_law(t, e_a, ed_a, rdd_att, x)
        tau = mdl.torques(a_a, x, om_r)
        u = np.empty((n, 4))
        u[:, 0], u[:, 1:] = u1, tau
        flags = saturation_flags(u, p)
        if self.clip_wrench:
            u, clip_flags = _clip_wrench(u, p.m * p.g)
            flags = flags | clip_flags
        # Freeze masks of the position loop (x, y, z) in [:, 0] and of the attitude loop in [:, 1].
        frozen = np.empty((n, 2, 3), dtype=bool)
        frozen[:, 0, :2] = limited[:, None]
        frozen[:, 0, 2] = limited | ((flags & SAT_THRUST) != 0)
        frozen[:, 1] = (flags[:, None] & _ATT_BITS) != 0
        self._advance(t, frozen[:, 0], frozen[:, 1])
        raw = np.empty((n, 3))
        raw[:, 0], raw[:, 1], raw[:, 2] = phi_raw, theta_raw, yaw
        self.diagnostics = {"att_ref_raw": raw, "att_ref": r_att,
                            "att_ref_rate": rd_att, "att_ref_acc": rdd_att, "v_cmd": v,
                            "limited": limited, "sat_flags": flags, **self._diag()}
        return u

    def internal_state(self) -> Array:
        """Controller memory (n, k): the subclass's integrators/adaptive gains, then the three filters' (x, x')."""
        if hasattr(self, "_filters"):
            filt = np.concatenate([f.state for f in self._filters], axis=1)
        else:
            filt = np.zeros((self.n, 6))
        return np.concatenate([self._memory(), filt], axis=1)

    # ------------------------------------------------------------------ subclass hooks
    def _reset_states(self) -> None:
        """Clear the integrators and adaptive gains (arrays with leading axis ``self.n``)."""

    def _position_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        """Commanded accelerations (n, 3) [m/s^2] from position errors e [m] and rates ed [m/s], each (n, 3)."""
        raise NotImplementedError

    def _attitude_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        """Commanded angular accelerations (n, 3) [rad/s^2] from attitude errors e [rad] and rates ed [rad/s]."""
        raise NotImplementedError

    def _advance(self, t: Array, frozen_p: Array, frozen_a: Array) -> None:
        """Forward-Euler update of the states, skipping frozen channels (masks (n, 3) over x/y/z, phi/theta/psi)."""

    def _memory(self) -> Array:
        return np.zeros((self.n, 0))

    def _diag(self) -> dict[str, Any]:
        return {}


#: Saturation bits of the wrench channels (u1, u2, u3, u4) and of the attitude channels (u2, u3, u4).
_WRENCH_BITS = np.array([SAT_THRUST, SAT_ROLL, SAT_PITCH, SAT_YAW], dtype=np.int64)
_ATT_BITS = _WRENCH_BITS[1:]

#: Index of a loop in the (n, 2, 3) state arrays of the subclasses: [:, 0] position (x, y, z), [:, 1] attitude.
LOOP = {"pos": 0, "att": 1}


def frozen_loops(frozen_p: Array, frozen_a: Array) -> Array:
    """The (n, 2, 3) freeze mask of the (n, 2, 3) state arrays (position loop, then attitude loop)."""
    out = np.empty((frozen_p.shape[0], 2, 3), dtype=bool)
    out[:, 0], out[:, 1] = frozen_p, frozen_a
    return out


def _clip_wrench(u: Array, mg: float) -> tuple[Array, Array]:
    """Clip wrenches (n, 4) to the limits suggested in docs/controllers.md#common-10; return them and the flags (n,)."""
    lo = np.array([0.0, -CLIP_TORQUE[0], -CLIP_TORQUE[1], -CLIP_TORQUE[2]])
    hi = np.array([CLIP_THRUST_FACTOR * mg, *CLIP_TORQUE])
    c = np.clip(u, lo, hi)
    return c, np.bitwise_or.reduce(np.where(c != u, _WRENCH_BITS, 0), axis=-1)


def _ch4(**gains: Any) -> dict[str, Any]:
    """A Ch. 4-5 gain set: ch4 extraction scope, psi_d filtered, sign switching unless stated."""
    return {"scope": "ch4", "filter_yaw": True, "sw": "sign", "xi": 0.05, **gains}


def _ch6(**gains: Any) -> dict[str, Any]:
    """A Ch. 6-7 gain set: ch6 extraction scope, analytic psi_d, tanh(s / 0.01) switching unless stated."""
    return {"scope": "ch6", "filter_yaw": False, "sw": "tanh", "xi": 0.01, **gains}


class SMC(ChannelCascade):
    """First-order sliding-mode control, "SMC" of Ch. 4.3 and Ch. 5, and Xiong & Zheng's SMC of Ch. 7.

    Per channel (docs/controllers.md#smc; the Ch. 4 and Ch. 7 forms are the same with c <-> lam,
    k <-> eta, eps <-> k)::

        s = e' + lam e,      a_cmd = r'' - lam e' - eta s - k sw(s)

    which gives s' = -eta s - k sw(s) + d on the nominal model.

    Gain sets:
        ``ch4`` (default): position lam = 2, eta = 2, k = 0.5; attitude lam = 15, eta = 10, k = 2; ``sign``,
        to reproduce the chattering the book criticises; Ch. 4-5 cascade (psi_d filtered, W >= 1 m/s^2,
        tilt 0.6 rad).
        ``ch7``: altitude (c, k, eps) = (5, 10, 1), attitude (10, 10, 1) (docs/controllers.md#smc);
        x and y (free in the Ch. 7 scenarios) get lam = eta = 2, k = 0, i.e. the PD a = -4 e' - 4 e of
        docs/controllers.md#smc-3 so the controller can hover and fly the default task; Ch. 6-7 cascade; tanh(s / 0.01).

    Deviations from the book:
        * The book gives no equations or gains for this comparator (Remarks 4.3, 5.3); everything is our
          representative law (docs/controllers.md#smc-1).
        * ``ch7`` switching is tanh(s / 0.01), as in our Ch. 7 checks, not the printed sign.
        * ``ch7`` x/y loop is ours (docs/controllers.md#smc-3).

    With ``ch4`` (sign) on the realistic preset at ctrl_dt = 10 ms, the chattering rotor commands lose thrust
    through the motor lag and hover sags by about 5 cm in z (3.5 mm at 5 ms). The ``realistic`` set (ours,
    docs/controllers.md#common-8: every controller must work at the default 10 ms) is ``ch4`` with tanh(s / 0.05)
    switching in place of sign; it is what ControllerPolicy uses on the realistic preset.
    """

    name = "smc"
    DEFAULT_SET = "ch4"
    REALISTIC_SET = "realistic"
    GAIN_SETS: ClassVar[dict[str, dict[str, Any]]] = {
        "ch4": _ch4(lam_pos=2.0, eta_pos=2.0, k_pos=0.5, lam_att=15.0, eta_att=10.0, k_att=2.0),
        "realistic": {**_ch4(lam_pos=2.0, eta_pos=2.0, k_pos=0.5, lam_att=15.0, eta_att=10.0, k_att=2.0),
                      "sw": "tanh"},
        "ch7": _ch6(lam_pos=(2.0, 2.0, 5.0), eta_pos=(2.0, 2.0, 10.0), k_pos=(0.0, 0.0, 1.0),
                    lam_att=10.0, eta_att=10.0, k_att=1.0),
    }
    #: Tuning ranges (docs/controllers.md#tuning): a decade around the ch4 / realistic gains.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "lam_pos": around(2.0), "eta_pos": around(2.0), "k_pos": around(0.5),
        "lam_att": around(15.0), "eta_att": around(10.0), "k_att": around(2.0),
    }

    def _law(self, e: Array, ed: Array, rdd: Array, loop: str) -> Array:
        g = self.gains
        s = ed + g["lam_" + loop] * e
        self._s[loop] = s
        return rdd - g["lam_" + loop] * ed - g["eta_" + loop] * s - g["k_" + loop] * self._sw(s, loop)

    def _position_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(e, ed, rdd, "pos")

    def _attitude_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(e, ed, rdd, "att")

    def _diag(self) -> dict[str, Any]:
        return {"s_pos": self._s["pos"], "s_att": self._s["att"]}


class BSMC(ChannelCascade):
    """Backstepping sliding-mode control, "B-SMC" of Ch. 4.3 / 5.3.1 and "BSMC" of Ch. 6-8.

    Per channel (docs/controllers.md#b-smc)::

        z1 = e,  z2 = e' + c1 z1,      a_cmd = r'' - c1 e' - z1 - c2 z2 - k sw(z2)

    which gives z2' = -z1 - c2 z2 - k sw(z2) + d.

    Gain sets:
        ``ch6`` (default): (c1, c2, k) = (2, 2, 1.5) position, (10, 10, 1.5) attitude, sw = tanh(z2 / 0.01);
        Ch. 6 cascade (W >= 0.1 g, no tilt limit, analytic psi_d). Also the Ch. 7-8 BSMC
        (docs/controllers.md#common-12).
        ``ch4``: (2, 2, 0.5) position, (15, 10, 2) attitude, sw = sign; Ch. 4-5 cascade.

    Known behaviour (measured): with ``ch6`` the position loop's thin layer tanh(z2 / 0.01)
    has a linearised gain k / xi = 150 1/s; through the 40 rad/s command filter the loop gain at the -180 deg
    crossover (40 rad/s) is about 1.9, so roll/pitch limit-cycle at about 6 Hz (phi std 0.08 rad at hover on
    the book plant; position errors stay below 1 mm there). On the realistic preset the priority mixer turns
    this into a thrust loss and hover drifts (the hover test fails at ctrl_dt = 10 ms). ``layer_pos=0.05`` or
    ``0.1`` removes it; the ``ch6`` set keeps the documented 0.01, and the ``realistic`` set (ours,
    docs/controllers.md#common-8: every controller must hold the default task at 10 ms) is ``ch6`` with
    ``layer_pos=0.1``.

    Deviations from the book:
        * No equations or gains in the book; our representative law and gains.
        * ``realistic`` gain set: position boundary layer 0.1 instead of 0.01 (ours).
    """

    name = "b-smc"
    DEFAULT_SET = "ch6"
    REALISTIC_SET = "realistic"
    GAIN_SETS: ClassVar[dict[str, dict[str, Any]]] = {
        "ch6": _ch6(c1_pos=2.0, c2_pos=2.0, k_pos=1.5, c1_att=10.0, c2_att=10.0, k_att=1.5),
        "realistic": _ch6(c1_pos=2.0, c2_pos=2.0, k_pos=1.5, c1_att=10.0, c2_att=10.0, k_att=1.5, layer_pos=0.1),
        "ch4": _ch4(c1_pos=2.0, c2_pos=2.0, k_pos=0.5, c1_att=15.0, c2_att=10.0, k_att=2.0),
    }
    #: Tuning ranges (docs/controllers.md#tuning): a decade around the ch6 / realistic gains.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "c1_pos": around(2.0), "c2_pos": around(2.0), "k_pos": around(1.5),
        "c1_att": around(10.0), "c2_att": around(10.0), "k_att": around(1.5),
    }

    def _law(self, e: Array, ed: Array, rdd: Array, loop: str) -> Array:
        g = self.gains
        z2 = ed + g["c1_" + loop] * e
        self._s[loop] = z2
        return rdd - g["c1_" + loop] * ed - e - g["c2_" + loop] * z2 - g["k_" + loop] * self._sw(z2, loop)

    def _position_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(e, ed, rdd, "pos")

    def _attitude_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(e, ed, rdd, "att")

    def _diag(self) -> dict[str, Any]:
        return {"s_pos": self._s["pos"], "s_att": self._s["att"]}


class IBSMC(ChannelCascade):
    """Integral backstepping (sliding-mode) control: "IB-SMC" of Ch. 6 and 8, "full backstepping" of Ch. 5.

    Per channel (docs/controllers.md#ib-smc; Ch. 5's form written with e = -z1)::

        chi = int e dt,  z2 = e' + c1 e + lam chi,
        a_cmd = r'' - c1 e' - (1 + lam) e - c2 z2 - k sw(z2)
              = r'' - (c1 + c2) e' - (1 + lam + c1 c2) e - c2 lam chi - k sw(z2)

    from V = e^2/2 + lam chi^2/2 + z2^2/2, V' = -c1 e^2 - c2 z2^2 - k |z2|. Bouabdallah & Siegwart's (2007)
    law of docs/controllers.md#ib-smc is this one with k = 0.

    Gain sets:
        ``ch6`` (default): (c1, c2, k, lam) = (2, 2, 1.5, 0.5) position, (10, 10, 1.5, 0.5) attitude,
        sw = tanh(z2 / 0.01); Ch. 6 cascade.
        ``ch4``: (c1, c2, lam) = (2, 2, 0.5) position, (15, 10, 2) attitude, k = 0; Ch. 4-5 cascade.
        ``realistic`` (ours, docs/controllers.md#common-8; used by ControllerPolicy on the realistic preset): ``ch6``
        with the position boundary layer 0.1 instead of 0.01, which removes the 6 Hz roll/pitch limit cycle that the
        thin layer and the 40 rad/s command filter cause on the rate-limited rotors.

    Deviations from the book:
        * No equations or gains in the book; our representative law and gains.
        * ``realistic`` gain set: position boundary layer 0.1 (ours).
        * The integrals chi are frozen while the extraction is limited or the torque saturates (anti-windup).

    The ``ch6`` set shows the same 6 Hz roll/pitch limit cycle as :class:`BSMC` (position tanh(z2 / 0.01));
    ``layer_pos=0.1`` removes it.
    """

    name = "ib-smc"
    DEFAULT_SET = "ch6"
    REALISTIC_SET = "realistic"
    GAIN_SETS: ClassVar[dict[str, dict[str, Any]]] = {
        "ch6": _ch6(c1_pos=2.0, c2_pos=2.0, k_pos=1.5, lam_pos=0.5, c1_att=10.0, c2_att=10.0, k_att=1.5,
                    lam_att=0.5),
        "realistic": _ch6(c1_pos=2.0, c2_pos=2.0, k_pos=1.5, lam_pos=0.5, c1_att=10.0, c2_att=10.0, k_att=1.5,
                          lam_att=0.5, layer_pos=0.1),
        "ch4": _ch4(c1_pos=2.0, c2_pos=2.0, k_pos=0.0, lam_pos=0.5, c1_att=15.0, c2_att=10.0, k_att=0.0,
                    lam_att=2.0),
    }
    #: Tuning ranges (docs/controllers.md#tuning): a decade around the ch6 / realistic gains.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "c1_pos": around(2.0), "c2_pos": around(2.0), "k_pos": around(1.5), "lam_pos": around(0.5),
        "c1_att": around(10.0), "c2_att": around(10.0), "k_att": around(1.5), "lam_att": around(0.5),
    }

    def _reset_states(self) -> None:
        # Integrals of the errors: m s (x, y, z) in [:, 0] and rad s (phi, theta, psi) in [:, 1].
        self.chi = np.zeros((self.n, 2, 3))
        self._e = np.zeros((self.n, 2, 3))  # errors of the current call, integrated by _advance

    def _law(self, e: Array, ed: Array, rdd: Array, loop: str) -> Array:
        g = self.gains
        z2 = ed + g["c1_" + loop] * e + g["lam_" + loop] * self.chi[:, LOOP[loop]]
        self._s[loop] = z2
        self._e[:, LOOP[loop]] = e
        return (rdd - g["c1_" + loop] * ed - (1.0 + g["lam_" + loop]) * e - g["c2_" + loop] * z2
                - g["k_" + loop] * self._sw(z2, loop))

    def _position_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(e, ed, rdd, "pos")

    def _attitude_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(e, ed, rdd, "att")

    def _advance(self, t: Array, frozen_p: Array, frozen_a: Array) -> None:
        self.chi = self.chi + self.dt * np.where(frozen_loops(frozen_p, frozen_a), 0.0, self._e)

    def _memory(self) -> Array:
        return self.chi.reshape(self.n, 6)

    def _diag(self) -> dict[str, Any]:
        return {"s_pos": self._s["pos"], "s_att": self._s["att"]}


class SMC2(ChannelCascade):
    """Second-order SMC comparator "SMC-2" of Ch. 5.3.2 (docs/controllers.md#smc2).

    Ref. [7] of Ch. 5 is Zheng, Xiong & Luo (2014); this is a super-twisting stand-in inside the same cascade.

    Per channel::

        s = e' + lam e,   a_cmd = r'' - lam e' - k1 sig^0.5(s) - w,   w' = k2 sign(s),  w(0) = 0

    so s' = -k1 sig^0.5(s) - w + d: the super-twisting algorithm at the sliding-surface level.

    Gains: position lam = 2, k1 = 1.5, k2 = 1.1; attitude lam = 15, k1 = 6, k2 = 20 (one set, ``ch4``).

    Deviations from the book:
        * The original uses hierarchical surfaces for the under-actuated pairs, not reproducible from the
          book; this super-twisting stand-in and its gains are our substitute.
        * w is frozen while the extraction is limited or the torque saturates (anti-windup).
    """

    name = "smc2"
    DEFAULT_SET = "ch4"
    GAIN_SETS: ClassVar[dict[str, dict[str, Any]]] = {
        "ch4": _ch4(lam_pos=2.0, k1_pos=1.5, k2_pos=1.1, lam_att=15.0, k1_att=6.0, k2_att=20.0),
    }
    #: Tuning ranges (docs/controllers.md#tuning): a decade around the ch4 gains.
    SEARCH_SPACE: ClassVar[dict[str, GainRange]] = {
        "lam_pos": around(2.0), "k1_pos": around(1.5), "k2_pos": around(1.1),
        "lam_att": around(15.0), "k1_att": around(6.0), "k2_att": around(20.0),
    }

    def _reset_states(self) -> None:
        # Super-twisting integral states: m/s^2 (x, y, z) in [:, 0] and rad/s^2 (phi, theta, psi) in [:, 1].
        self.w = np.zeros((self.n, 2, 3))

    def _law(self, e: Array, ed: Array, rdd: Array, loop: str) -> Array:
        g = self.gains
        s = ed + g["lam_" + loop] * e
        self._s[loop] = s
        return rdd - g["lam_" + loop] * ed - g["k1_" + loop] * np.asarray(sig(s, 0.5)) - self.w[:, LOOP[loop]]

    def _position_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(e, ed, rdd, "pos")

    def _attitude_law(self, t: Array, e: Array, ed: Array, rdd: Array, x: Array) -> Array:
        return self._law(e, ed, rdd, "att")

    def _advance(self, t: Array, frozen_p: Array, frozen_a: Array) -> None:
        dw = np.empty((self.n, 2, 3))
        dw[:, 0] = self.gains["k2_pos"] * np.sign(self._s["pos"])
        dw[:, 1] = self.gains["k2_att"] * np.sign(self._s["att"])
        self.w = self.w + self.dt * np.where(frozen_loops(frozen_p, frozen_a), 0.0, dw)

    def _memory(self) -> Array:
        return self.w.reshape(self.n, 6)

    def _diag(self) -> dict[str, Any]:
        return {"s_pos": self._s["pos"], "s_att": self._s["att"]}


CONTROLLERS: dict[str, type] = {"smc": SMC, "b-smc": BSMC, "ib-smc": IBSMC, "smc2": SMC2}

__all__ = ["BSMC", "CONTROLLERS", "IBSMC", "LOOP", "SMC", "SMC2", "ChannelCascade"]
