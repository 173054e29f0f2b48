"""Tests of the Chapter 3 controllers (baselines/ismc.py) and scenarios (quav_gym/scenarios/ch3.py).

Algebraic checks substitute the control law into the control-oriented model (docs/controllers.md#control-oriented-model)
and compare the closed-loop s' with the reaching law written out independently from the book's tables
(docs/controllers.md#chapter-3). Closed-loop checks fly the public env + ControllerPolicy path (tests/helpers.py). The
book runs are 40-80 s at 1 kHz; the default tests fly shortened windows, the full reproductions are ``slow``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import baselines
from baselines.ismc import CONTROLLERS
from quav_gym import metrics as M
from quav_gym import scenarios
from quav_gym.dynamics import State
from quav_gym.params import BOOK_QUAV, apply_preset
from quav_gym.reference import Const, RefPoint, steps
from quav_gym.rotation import euler_to_rotmat
from quav_gym.scenarios.ch3 import book_piecewise_reference
from tests.helpers import fly

IDS = ("ismc", "st-pid-ismc", "nsmc", "mstftsmc", "st-smc")
REALISTIC = apply_preset(BOOK_QUAV, "realistic").replace(k_trans=BOOK_QUAV.k_trans)

# Gains written out from Tables A.2, A.8 and the reconstructed MSTFTSMC position loop (docs/controllers.md#mstftsmc-1),
# independently of the module: (Kp, Ki, Kd, Ks, K1, K2, C1, C2, C3, C4, gamma, mu, e_nl).
_T = {
    ("ismc", "att"): (6.89, 0.003, 0.32, 6.6037, 0, 0, 0, 0, 0, 0, 0, 2, math.inf),
    ("ismc", "pos"): (2.47, 0.002, 0.53, 1.1894, 0, 0, 0, 0, 0, 0, 0, 2, math.inf),
    ("st-pid-ismc", "att"): (6.89, 0.003, 0.32, 6.6037, 6.92, 42.16, 0, 0, 0, 0, 0, 2, math.inf),
    ("st-pid-ismc", "pos"): (2.47, 0.002, 0.53, 1.1894, 1.134, 1.2059, 0, 0, 0, 0, 0, 2, math.inf),
    ("nsmc", "att"): (6.89, 0, 0.32, 6.6037, 0, 0, 0, 0, 0, 0, 10, 2, math.inf),
    ("nsmc", "pos"): (2.47, 0, 0.53, 1.1894, 0, 0, 0, 0, 0, 0, 5, 2, 0.5),
    ("mstftsmc", "att"): (6.89, 0, 0.32, 6.6037, 0, 0, 26, 26, 0.5, 0.5, 10, 2, math.inf),
    ("mstftsmc", "pos"): (2.47, 0, 0.53, 1.1894, 0, 0, 1.0, 1.0, 0.5, 0.5, 5, 2, 0.5),
    ("st-smc", "att"): (6.89, 0, 0.32, 0, 6.92, 42.16, 0, 0, 0, 0, 0, 2, math.inf),
    ("st-smc", "pos"): (2.47, 0, 0.53, 0, 1.134, 1.2059, 0, 0, 0, 0, 0, 2, math.inf),
}
_SURFACE = {"ismc": "pid", "st-pid-ismc": "pid", "nsmc": "nsmv", "mstftsmc": "nsmv", "st-smc": "pd"}


def _state(rng: np.random.Generator, pos_scale: float = 0.3, ang_scale: float = 0.2) -> State:
    euler = rng.uniform(-ang_scale, ang_scale, 3) + np.array([0.0, 0.0, 0.3])
    return State(pos=np.array([0.0, 0.0, 5.0]) + rng.uniform(-pos_scale, pos_scale, 3),
                 vel=rng.uniform(-0.3, 0.3, 3), euler=euler, euler_rate=rng.uniform(-0.5, 0.5, 3),
                 body_rate=np.zeros(3), rotor_speeds=rng.uniform(150.0, 250.0, 4))


def _ref(t: float) -> RefPoint:
    return RefPoint(pos=np.array([0.1 * t, 0.2, 5.0 + 0.05 * t]), vel=np.array([0.1, 0.0, 0.05]),
                    acc=np.array([0.02 * math.sin(t), -0.03, 0.01]), yaw=0.3 + 0.1 * math.sin(t),
                    yaw_rate=0.1 * math.cos(t), yaw_acc=-0.1 * math.sin(t))


def _expected_sdot(cid: str, loop: str, e: float, ed: float, edd: float, ie: float, ist: float, imst: float,
                   sw: str) -> tuple[float, float, float]:
    """(s, s' of the closed loop, -R(s)) from the formulas of docs/controllers.md#chapter-3."""
    kp, ki, kd, ks, k1, k2, c1, c2, _c3, _c4, gam, mu, e_nl = _T[(cid, loop)]
    surf = _SURFACE[cid]
    if surf == "pid":
        s, sdot = kp * e + ki * ie + kd * ed, kp * ed + ki * e + kd * edd
    elif surf == "pd":
        s, sdot = kp * e + kd * ed, kp * ed + kd * edd
    else:
        ec = max(-e_nl, min(e_nl, e))
        s = kp * e + kd * ed + gam * abs(ec) ** mu * np.sign(ec)
        sdot = kp * ed + kd * edd + (gam * mu * abs(e) ** (mu - 1) * ed if abs(e) <= e_nl else 0.0)
    w = np.sign(s) if sw == "sign" else math.tanh(s / 0.05)
    r = ks * w + (k1 + c1) * math.sqrt(abs(s)) * np.sign(s) + k2 * ist + c2 * s + imst
    return s, sdot, -r


# ------------------------------------------------------------------------------------------ registry


def test_registry_ids():
    assert set(IDS) <= set(baselines.names())
    for cid in IDS:
        assert baselines.REGISTRY[cid] is CONTROLLERS[cid]
        assert baselines.make(cid).name == cid


def test_config_validation():
    with pytest.raises(TypeError):
        baselines.make("st-pid-ismc", gain="book")
    with pytest.raises(ValueError):
        baselines.make("mstftsmc", gains="sharp")
    with pytest.raises(ValueError):
        baselines.make("ismc", sw="signum")
    with pytest.raises(ValueError):
        baselines.make("st-smc", st_placement="outside")
    with pytest.raises(RuntimeError):
        baselines.make("ismc")(0.0, _state(np.random.default_rng(0)), _ref(0.0))


def test_gain_sets():
    m = baselines.make("mstftsmc")
    assert (m.pos_gains.c1, m.pos_gains.c2, m.pos_gains.e_nl) == (1.0, 1.0, 0.5)
    assert (m.att_gains.c1, m.att_gains.c2, m.att_gains.c3, m.att_gains.c4) == (26.0, 26.0, 0.5, 0.5)
    lit = baselines.make("mstftsmc", literal=True)
    assert (lit.pos_gains.c1, lit.pos_gains.c2, lit.pos_gains.e_nl) == (26.0, 26.0, math.inf)
    real = baselines.make("mstftsmc", gains="realistic")
    assert (real.att_gains.c1, real.att_gains.c2) == (5.0, 5.0)
    assert real.pos_gains == m.pos_gains
    # Realistic equals book for the controllers without a documented realistic set.
    for cid in ("ismc", "st-pid-ismc", "nsmc", "st-smc"):
        a, b = baselines.make(cid), baselines.make(cid, gains="realistic")
        assert a.pos_gains == b.pos_gains and a.att_gains == b.att_gains
    assert baselines.make("ismc").att_gains.sw == "sign"
    assert baselines.make("ismc", sw="tanh").att_gains.sw == "tanh"
    assert baselines.make("st-pid-ismc").att_gains.sw == "tanh"
    ctl = baselines.make("st-pid-ismc", st_placement="control")
    assert ctl.pos_gains.k1 == pytest.approx(1.134 * 0.53) and ctl.att_gains.k2 == pytest.approx(42.16 * 0.32)
    assert baselines.make("nsmc", literal=True).pos_gains.e_nl == math.inf
    assert baselines.make("st-smc", att_gains={"k1": 3.0}).att_gains.k1 == 3.0


# ----------------------------------------------------------------- the law substituted into the model


@pytest.mark.parametrize("sw", ["default", "sign"])
@pytest.mark.parametrize("cid", IDS)
def test_closed_loop_sliding_dynamics(cid, sw):
    """On the control-oriented model, every channel obeys s' = -R(s) (docs/controllers.md#chapter-3)."""
    cfg = {} if sw == "default" else {"sw": "sign"}
    law_sw = sw if sw == "sign" else ("sign" if cid == "ismc" else "tanh")
    rng = np.random.default_rng(7)
    ctrl = baselines.make(cid, BOOK_QUAV, 0.001, **cfg)
    model = ctrl.model
    for k in range(4):  # warm-up calls make the integrators and the command filter non-trivial
        ctrl(k * 0.001, _state(rng), _ref(k * 0.001))
    st, t = _state(rng), 0.004
    r = _ref(t)
    mem = ctrl.internal_state()[0]
    u = ctrl(t, st, r)
    d = ctrl.diagnostics
    # Position: X8' = rho_X X8 + V with V = (u1/m) R(phi_d, theta_d, psi_d) e3 - g e3
    # (docs/controllers.md#control-oriented-model).
    phi_d, theta_d, psi_d = d["att_ref_raw"]
    v = u[0] / model.m * euler_to_rotmat([phi_d, theta_d, psi_d])[:, 2] - np.array([0.0, 0.0, model.g])
    acc = np.array([model.rho_x * st.vel[0], model.rho_y * st.vel[1], model.rho_z * st.vel[2]]) + v
    for i in range(3):
        e, ed, edd = st.pos[i] - r.pos[i], st.vel[i] - r.vel[i], acc[i] - r.acc[i]
        s, sdot, minus_r = _expected_sdot(cid, "pos", e, ed, edd, *mem[3 * i:3 * i + 3], law_sw)
        assert d["s"][i] == pytest.approx(s, rel=1e-9, abs=1e-12)
        assert sdot == pytest.approx(minus_r, rel=1e-7, abs=1e-9), f"{cid} position channel {i}"
    # Attitude: eta'' = f(X, Omega_r) + b u; the filtered reference is the filter state before this call.
    x = np.array([st.euler[0], st.euler_rate[0], st.euler[1], st.euler_rate[1], st.euler[2], st.euler_rate[2]])
    om_r = st.rotor_speeds[0] - st.rotor_speeds[1] + st.rotor_speeds[2] - st.rotor_speeds[3]
    f = model.attitude_drift(np.concatenate([x, np.zeros(6)]), om_r)
    eta_dd = f + np.array([model.b1, model.b2, model.b3]) * u[1:]
    w = 40.0
    refs = []
    for j, raw in enumerate((phi_d, theta_d)):
        xf, xfd = mem[18 + 2 * j], mem[19 + 2 * j]
        refs.append((xf, xfd, w * w * (raw - xf) - 2.0 * w * xfd))
    refs.append((r.yaw, r.yaw_rate, r.yaw_acc))
    np.testing.assert_allclose(d["att_ref"][:2], [refs[0][0], refs[1][0]], rtol=0, atol=1e-12)
    for j in range(3):
        e = x[2 * j] - refs[j][0]
        e = (e + math.pi) % (2 * math.pi) - math.pi
        ed, edd = x[2 * j + 1] - refs[j][1], eta_dd[j] - refs[j][2]
        s, sdot, minus_r = _expected_sdot(cid, "att", e, ed, edd, *mem[9 + 3 * j:12 + 3 * j], law_sw)
        assert d["s"][3 + j] == pytest.approx(s, rel=1e-9, abs=1e-12)
        assert sdot == pytest.approx(minus_r, rel=1e-7, abs=1e-9), f"{cid} attitude channel {j}"


def test_nonlinear_term_clipped_beyond_e_nl():
    """MSTFTSMC position: for |e| > 0.5 m the nonlinear term is gamma sig^2(0.5) and drops out of alpha."""
    ctrl = baselines.make("mstftsmc", BOOK_QUAV, 0.001)
    st = State(pos=np.array([2.0, 0.0, 5.0]), vel=np.array([0.1, 0.0, 0.0]), euler=np.zeros(3),
               euler_rate=np.zeros(3), body_rate=np.zeros(3), rotor_speeds=np.full(4, 200.0))
    ctrl(0.0, st, _ref(0.0))
    e, ed = 2.0 - 0.0, 0.1 - 0.1
    assert ctrl.diagnostics["s"][0] == pytest.approx(2.47 * e + 0.53 * ed + 5.0 * 0.25)
    lit = baselines.make("mstftsmc", BOOK_QUAV, 0.001, literal=True)
    lit(0.0, st, _ref(0.0))
    assert lit.diagnostics["s"][0] == pytest.approx(2.47 * e + 0.53 * ed + 5.0 * 4.0)


@pytest.mark.parametrize("cid", IDS)
def test_hover_equilibrium_is_exact(cid):
    """At hover on the reference, u = (m g, 0, 0, 0) and nothing integrates (docs/controllers.md#chapter-3)."""
    ctrl = baselines.make(cid, BOOK_QUAV, 0.001)
    st = State(pos=np.array([1.0, -2.0, 5.0]), vel=np.zeros(3), euler=np.zeros(3), euler_rate=np.zeros(3),
               body_rate=np.zeros(3), rotor_speeds=np.full(4, 199.85))
    r = RefPoint(pos=np.array([1.0, -2.0, 5.0]), vel=np.zeros(3), acc=np.zeros(3))
    for k in range(50):
        u = ctrl(k * 0.001, st, r)
        np.testing.assert_allclose(u, [BOOK_QUAV.m * BOOK_QUAV.g, 0, 0, 0], rtol=0, atol=1e-12)
    assert not np.any(ctrl.internal_state()[0])


@pytest.mark.parametrize("cid", IDS)
def test_internal_state_and_diagnostics(cid):
    rng = np.random.default_rng(3)
    ctrl = baselines.make(cid, BOOK_QUAV, 0.001)
    assert ctrl.internal_state().shape == (1, 22) and not np.any(ctrl.internal_state())
    for k in range(20):
        ctrl(k * 0.001, _state(rng), _ref(k * 0.001))
    z = ctrl.internal_state()[0]
    assert z.shape == (22,) and np.all(np.isfinite(z)) and np.any(z[18:])
    assert np.any(z[:18]) == (cid != "nsmc")  # NSMC is the only one without integrators
    d = ctrl.diagnostics
    assert d["att_ref_raw"].shape == (3,) and d["att_ref"].shape == (3,)
    assert d["att_ref"][2] == d["att_ref_raw"][2] == pytest.approx(_ref(0.019).yaw)
    ctrl.reset(BOOK_QUAV, 0.001)
    assert not np.any(ctrl.internal_state()[0])


def test_reset_repeats_outputs_exactly():
    rng = np.random.default_rng(5)
    states = [_state(rng) for _ in range(30)]
    for cid in IDS:
        ctrl = baselines.make(cid, BOOK_QUAV, 0.001)
        a = [ctrl(k * 0.001, s, _ref(k * 0.001)) for k, s in enumerate(states)]
        ctrl.reset(BOOK_QUAV, 0.001)
        b = [ctrl(k * 0.001, s, _ref(k * 0.001)) for k, s in enumerate(states)]
        np.testing.assert_array_equal(np.array(a), np.array(b))


def test_anti_windup_realistic():
    """Realistic limits: a 50 m position error saturates V, so the position integrators stay frozen; with
    ideal actuators (book preset) they integrate."""
    st = State(pos=np.array([50.0, 0.0, 5.0]), vel=np.zeros(3), euler=np.zeros(3), euler_rate=np.zeros(3),
               body_rate=np.zeros(3), rotor_speeds=np.full(4, 199.85))
    r = RefPoint(pos=np.array([0.0, 0.0, 5.0]), vel=np.zeros(3), acc=np.zeros(3))
    real = baselines.make("st-pid-ismc", REALISTIC, 0.001)
    book = baselines.make("st-pid-ismc", BOOK_QUAV, 0.001)
    for k in range(10):
        real(k * 0.001, st, r)
        book(k * 0.001, st, r)
    assert real.diagnostics["limited"] and real.diagnostics["frozen"][:3].all()
    assert not np.any(real.internal_state()[0][:9])
    assert book.internal_state()[0][0] == pytest.approx(50.0 * 0.01)
    # The realistic tilt limit holds: |phi_d|, |theta_d| <= 0.6 rad.
    assert np.all(np.abs(real.diagnostics["att_ref_raw"][:2]) <= 0.6 + 1e-12)
    # A yaw error far beyond the yaw authority (+-0.05 N m at hover) freezes only the yaw integrators.
    st_yaw = State(pos=np.array([0.0, 0.0, 5.0]), vel=np.zeros(3), euler=np.array([0.0, 0.0, 1.0]),
                   euler_rate=np.zeros(3), body_rate=np.zeros(3), rotor_speeds=np.full(4, 199.85))
    ctrl = baselines.make("st-pid-ismc", REALISTIC, 0.001)
    for k in range(10):
        ctrl(k * 0.001, st_yaw, r)
    assert ctrl.diagnostics["frozen"].tolist() == [False] * 5 + [True]
    assert not np.any(ctrl.internal_state()[0][15:18]) and ctrl.internal_state()[0][9] == 0.0


# ------------------------------------------------------------------------------------------ scenarios


def test_scenario_ids_and_fields():
    assert {"ch3-s1", "ch3-s2", "ch3-s3", "ch3-wind-hover"} <= set(scenarios.names())
    assert scenarios.get("ch3-constant-steps").name == "ch3-s1"
    spec = {"ch3-s1": (80.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.5), ("st-pid-ismc", "ismc")),
            "ch3-s2": (40.0, (0.5, 0.5, 1.0), (0.0, 0.0, 0.5), ("st-pid-ismc", "ismc")),
            "ch3-s3": (40.0, (0.0, -2.0, -2.0), (0.0, 0.0, 0.0), ("mstftsmc", "st-smc"))}
    for name, (dur, pos, eul, ctrls) in spec.items():
        sc = scenarios.get(name)
        assert (sc.duration, sc.init.pos, sc.init.euler, sc.controllers) == (dur, pos, eul, ctrls)
        assert (sc.preset, sc.nominal, sc.ctrl_dt, sc.sim_dt, sc.chapter) == ("book", BOOK_QUAV, 0.001, 0.001, 3)
        assert not sc.strict_termination and sc.wind is None and sc.randomization is None
        assert set(sc.controllers) <= set(baselines.names())


def test_scenario_disturbances():
    d1 = scenarios.get("ch3-s1").disturbance
    # Channel order x, y, z, phi, theta, psi; steps at x 5, phi 10, y 15, theta 20, z 25, psi 30 s.
    np.testing.assert_array_equal(d1(4.999), np.zeros(6))
    np.testing.assert_array_equal(d1(5.0), [1, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(d1(12.0), [1, 0, 0, 1, 0, 0])
    np.testing.assert_array_equal(d1(22.0), [1, 1, 0, 1, 1, 0])
    np.testing.assert_array_equal(d1(29.9), [1, 1, 1, 1, 1, 0])
    np.testing.assert_array_equal(d1(70.0), np.ones(6))
    for name, amp in (("ch3-s2", 0.5), ("ch3-s3", 0.4)):
        d = scenarios.get(name).disturbance
        np.testing.assert_allclose(d(0.0), np.full(6, amp))
        np.testing.assert_allclose(d(2.0), np.full(6, amp * math.cos(2.0)))


def test_scenario_references():
    r2, r3 = scenarios.get("ch3-s2").reference, scenarios.get("ch3-s3").reference
    t = 1.3
    p = r2(t)
    np.testing.assert_allclose(p.pos, [math.cos(t) + 1, math.sin(t) + 1, 0.5 * t + 1])
    np.testing.assert_allclose(p.acc, [-math.cos(t), -math.sin(t), 0.0])
    assert (p.yaw, p.yaw_rate, p.yaw_acc) == pytest.approx((0.5 * math.sin(t), 0.5 * math.cos(t),
                                                           -0.5 * math.sin(t)))
    p = r3(t)
    np.testing.assert_allclose(p.pos, [math.cos(t), math.cos(t) + 2, 0.5 * t + 5])
    assert p.yaw == 0.5 and p.yaw_rate == 0.0


def test_book_piecewise_reference():
    ref = scenarios.get("ch3-s1").reference
    np.testing.assert_allclose(ref(0.0).pos, [0.5, 0.0, 1.0])
    np.testing.assert_allclose(ref(0.0).vel, [0.0, 0.25, 0.125], atol=1e-15)
    np.testing.assert_allclose(ref(16.0).pos, [0.5, 0.25 * 16 - 3.14, 0.5 * math.pi + 1])
    np.testing.assert_allclose(ref(25.0).vel, [0.25, 0.0, 0.0])
    np.testing.assert_allclose(ref(35.0).pos, [3.0, -0.2358 * 35 + 8.94, 0.5 * math.pi + 1])
    np.testing.assert_allclose(ref(60.0).pos, [3.0, -0.5, math.exp(-12.0 + 8.944)])
    np.testing.assert_allclose(ref(60.0).acc[2], 0.04 * math.exp(-12.0 + 8.944))
    assert ref(49.9).yaw == pytest.approx(math.pi / 4) and ref(50.0).yaw == 0.0
    # Continuous (C0) at every joint, to the rounding of the printed constants (3.14, 0.2358, 8.944).
    for tb in (4 * math.pi, 20.0, 30.0, 40.0):
        np.testing.assert_allclose(ref(tb - 1e-9).pos, ref(tb).pos, atol=1e-2)
    # Shared with Ch. 6/8: only the yaw differs.
    r0 = book_piecewise_reference()
    np.testing.assert_array_equal(r0(33.0).pos, ref(33.0).pos)
    assert r0(10.0).yaw == 0.0 and book_piecewise_reference(0.7)(1.0).yaw == 0.7
    assert book_piecewise_reference(steps((0.0, 1.0), (0.0, 2.0)))(1.5).yaw == 2.0
    assert book_piecewise_reference(Const(0.1))(3.0).yaw == 0.1


# ------------------------------------------------------------------------------- closed loop (env)

#: Reference measurements (book preset, 1 kHz): full-run IAE [x y z phi theta psi] and TV(u1) [N/s].
SPEC_82 = {
    ("ch3-s1", "ismc"): ((0.95, 0.45, 1.30, 0.19, 0.28, 0.44), 1023.0),
    ("ch3-s1", "st-pid-ismc"): ((0.30, 0.04, 0.67, 0.007, 0.05, 0.16), 0.97),
    ("ch3-s1", "st-pid-ismc-sign"): ((0.38, 0.13, 0.67, 0.22, 0.33, 0.20), 1548.0),
    ("ch3-s1", "mstftsmc"): ((0.26, 0.03, 0.47, 0.011, 0.03, 0.06), 0.73),
    ("ch3-s1", "st-smc"): ((0.46, 0.09, 1.04, 0.003, 0.03, 0.23), 0.97),
    ("ch3-s2", "ismc"): ((2.70, 0.99, 0.009, 0.23, 0.11, 0.15), 1571.0),
    ("ch3-s2", "st-pid-ismc"): ((1.20, 0.43, 0.004, 0.08, 0.04, 0.07), 0.91),
    ("ch3-s2", "mstftsmc"): ((0.76, 0.30, 0.02, 0.05, 0.05, 0.03), 1.2),
    ("ch3-s2", "st-smc"): ((1.67, 0.65, 0.007, 0.10, 0.03, 0.09), 0.97),
    ("ch3-s3", "ismc"): ((1.22, 27.4, 51.0, 0.12, 0.07, 0.16), 1093.0),
    ("ch3-s3", "st-pid-ismc"): ((0.65, 7.32, 12.1, 0.02, 0.04, 0.07), 1.0),
    ("ch3-s3", "mstftsmc"): ((0.45, 3.82, 5.53, 0.02, 0.03, 0.03), 2.4),
    ("ch3-s3", "st-smc"): ((0.91, 10.1, 16.6, 0.03, 0.04, 0.10), 0.92),
}
SPEC_T = {"ch3-s1": 80.0, "ch3-s2": 40.0, "ch3-s3": 40.0}
#: Episode length of the default tests [s]: S2 and S3 in full (about 7 s of wall time each); S1 (80 s) is
#: cut to its first 20 s (the transient and the first four step disturbances), the full run is ``slow``.
WINDOW: dict[str, float | None] = {"ch3-s1": 20.0, "ch3-s2": None, "ch3-s3": None}
_LOGS: dict[tuple[str, str, float | None, float], dict] = {}


def _variant(key: str) -> tuple[str, dict]:
    return ("st-pid-ismc", {"sw": "sign"}) if key == "st-pid-ismc-sign" else (key, {})


def book_log(key: str, scen: str, seconds: float | None = None, ctrl_dt: float = 0.001) -> dict:
    """Fly controller ``key`` in book scenario ``scen`` (cached per test session)."""
    k = (key, scen, seconds, ctrl_dt)
    if k not in _LOGS:
        cid, cfg = _variant(key)
        _LOGS[k] = fly(cid, scen, episode_s=seconds, ctrl_dt=ctrl_dt, controller_kwargs=cfg)
    return _LOGS[k]


def _window(log: dict, t1: float | None = None, t0: float = 0.0) -> dict:
    t = log["t"][:-1]  # the last sample carries no command (agents.rollout)
    sel = (t >= t0) & (t < (np.inf if t1 is None else t1))
    tt = t[sel]
    e_pos = (log["pos"] - log["ref_pos"])[:-1][sel]
    e_att = M.attitude_error(log["euler"][:-1][sel], log["euler_ref"][:-1][sel])
    u = log["wrench"][:-1][sel]
    return {"t": tt, "iae": np.concatenate([M.iae(tt, e_pos), M.iae(tt, e_att)]), "rmse": M.rmse(e_pos),
            "tv": M.total_variation_rate(tt, u), "u": u}


def _finite(log: dict) -> bool:
    return all(np.all(np.isfinite(log[k])) for k in ("pos", "euler", "wrench", "euler_ref"))


CALM_OFFSET: dict[str, Any] = {"wind_mean": 0.0, "turbulence": "none", "gusts": [], "randomize": False}
_D, _A = 0.5 / math.sqrt(3.0), 0.2 / math.sqrt(2.0)
HOVER_OPTIONS = {"init_pos": [_D, -_D, 5.0 + _D], "init_euler": [_A, -_A, 0.2]}

# (id, config, preset, ctrl_dt): every id holds hover at the largest ctrl_dt it supports (see the report).
HOVER_CASES: list[tuple[str, dict[str, Any], str, float]] = [
    ("ismc", {}, "book", 0.01),  # sign-ISMC is allowed to fail with real rotors (docs/controllers.md#chapter-3)
    ("ismc", {"sw": "tanh"}, "realistic", 0.01),
    ("st-pid-ismc", {}, "realistic", 0.005),
    ("nsmc", {}, "realistic", 0.01),
    ("mstftsmc", {}, "realistic", 0.005),
    ("st-smc", {}, "realistic", 0.01),
    ("st-pid-ismc", {}, "book", 0.01),
    ("mstftsmc", {}, "book", 0.01),
]
# Known limits with real rotors (10 ms motor lag, priority mixer): sign-ISMC drifts at any rate
# (docs/controllers.md#chapter-3 allows it); ST-PID-ISMC and MSTFTSMC (realistic gains) fall into an attitude limit
# cycle (~0.3 rad) from ctrl_dt = 8 ms on.
HOVER_KNOWN_FAIL: list[tuple[str, dict[str, Any], str, float]] = [
    ("ismc", {}, "realistic", 0.002),
    ("st-pid-ismc", {}, "realistic", 0.01),
    ("mstftsmc", {}, "realistic", 0.01),
]


def _hover(cid: str, cfg: dict, preset: str, ctrl_dt: float) -> dict:
    # The cases and limits above were measured with the realistic gain set on the realistic preset; pinned, since
    # ControllerPolicy's default there is now the tuned set (tuned on the windy helix, not on this offset hover:
    # the tuned ismc and nsmc sets are still 0.07 and 0.15 m away after 10 s, the tuned st-pid-ismc and mstftsmc
    # hold it).
    if preset == "realistic" and "gains" not in cfg:
        cfg = {**cfg, "gains": "realistic"}
    return fly(cid, "hover", preset=preset, episode_s=10.0, ctrl_dt=ctrl_dt, controller_kwargs=cfg,
               options=HOVER_OPTIONS, **CALM_OFFSET)


@pytest.mark.parametrize(("cid", "cfg", "preset", "ctrl_dt"), HOVER_CASES)
def test_hover_from_offset(cid, cfg, preset, ctrl_dt):
    """0.5 m / 0.2 rad offset, calm air, full model: within 5 cm after 10 s."""
    log = _hover(cid, cfg, preset, ctrl_dt)
    assert log["termination"] == "" and _finite(log)
    assert log["pos_err"][0] == pytest.approx(0.5, abs=1e-6)
    late = log["pos_err"][log["t"] >= 9.0]  # the last second: rules out passing through in a limit cycle
    assert late.max() < 0.05, f"{cid} {cfg} {preset} {ctrl_dt}: {late.max():.3f} m"
    assert abs(M.wrap_angle(log["euler"][-1, 2])) < 0.02


@pytest.mark.parametrize(("cid", "cfg", "preset", "ctrl_dt"), HOVER_KNOWN_FAIL)
@pytest.mark.xfail(strict=True, reason="known limit of the book gains with real rotors (see HOVER_KNOWN_FAIL)")
def test_hover_known_limits(cid, cfg, preset, ctrl_dt):
    log = _hover(cid, cfg, preset, ctrl_dt)
    assert log["termination"] == "" and log["pos_err"][log["t"] >= 5.0].max() < 0.05


BOOK_PAIRS = [("ch3-s1", "ismc"), ("ch3-s1", "st-pid-ismc"), ("ch3-s2", "ismc"), ("ch3-s2", "st-pid-ismc"),
              ("ch3-s3", "mstftsmc"), ("ch3-s3", "st-smc"), ("ch3-s3", "nsmc")]


@pytest.mark.slow  # a book reproduction of 25-47 s: run with -m slow (the default suite stays < 15 min)
@pytest.mark.parametrize(("scen", "key"), BOOK_PAIRS)
def test_book_scenario_tracking(scen, key):
    """Book run (S1 shortened): no divergence, finite, and bounds from the reference measurements.

    * IAE over the window <= 1.5x the reference full-run IAE (the full run's IAE bounds any window's);
    * position RMSE over the window's last third (after the transient) <= 2x the reference IAE / T.
    NSMC is not in the book's simulations; it is held to ISMC's numbers (same first-order switching law).
    """
    t1 = WINDOW[scen] or SPEC_T[scen]
    log = book_log(key, scen, WINDOW[scen])
    assert log["termination"] == "" and _finite(log)
    assert log["t"][-1] == pytest.approx(t1)
    iae, _ = SPEC_82[(scen, "ismc" if key == "nsmc" else key)]
    w = _window(log)
    assert np.all(w["iae"][:3] <= 1.5 * np.array(iae[:3])), f"{key} {scen} IAE {w['iae'][:3]} vs reference {iae[:3]}"
    tail = _window(log, t1, t0=2.0 * t1 / 3.0)
    bound = 2.0 * np.array(iae[:3]) / SPEC_T[scen]
    assert np.all(tail["rmse"] <= bound), f"{key} {scen} tail RMSE {tail['rmse']} vs {bound}"


@pytest.mark.parametrize("scen", ["ch3-s1", "ch3-s2"])
def test_claim_st_pid_ismc_beats_ismc(scen):
    """Book claim: IAE_x, IAE_y, IAE_z of ST-PID-ISMC < ISMC in S1 and S2 (book section 3.4).

    See docs/controllers.md#chapter-3.
    """
    a = _window(book_log("st-pid-ismc", scen, WINDOW[scen]))["iae"][:3]
    b = _window(book_log("ismc", scen, WINDOW[scen]))["iae"][:3]
    assert np.all(a < b), f"{scen}: ST-PID-ISMC {a} vs ISMC {b}"


def test_claim_sign_ismc_chatters_in_s2():
    """Book claim: TV(u1) of sign-ISMC >= 100x ST-PID-ISMC's in S2 (book section 3.4.2, Remark 3).

    See docs/controllers.md#chapter-3.
    """
    a = _window(book_log("ismc", "ch3-s2", WINDOW["ch3-s2"]))["tv"][0]
    b = _window(book_log("st-pid-ismc", "ch3-s2", WINDOW["ch3-s2"]))["tv"][0]
    assert a >= 100.0 * b, f"TV(u1) ISMC {a:.1f} vs ST-PID-ISMC {b:.2f} N/s"


def test_claim_mstftsmc_beats_st_smc_in_s3():
    """Table 3.2 directions (docs/controllers.md#mstftsmc): MSTFTSMC IAE < ST-SMC IAE in x and z in S3."""
    a = _window(book_log("mstftsmc", "ch3-s3", WINDOW["ch3-s3"]))["iae"]
    b = _window(book_log("st-smc", "ch3-s3", WINDOW["ch3-s3"]))["iae"]
    assert a[0] < b[0] and a[2] < b[2], f"MSTFTSMC {a[:3]} vs ST-SMC {b[:3]}"


@pytest.mark.parametrize("key", ["mstftsmc", "st-smc"])
def test_claim_no_chattering_in_s3(key):
    """Book claim: MSTFTSMC and ST-SMC inputs have TV <= 20 (N or N m)/s (chattering-free, book section 3.8).

    See docs/controllers.md#chapter-3.
    """
    tv = _window(book_log(key, "ch3-s3", WINDOW["ch3-s3"]))["tv"]
    assert np.all(tv <= 20.0), f"{key} TV {tv}"


@pytest.mark.parametrize("scen", ["ch3-s1", pytest.param("ch3-s3", marks=pytest.mark.slow)])
def test_100hz_position_iae_matches_1khz(scen):
    """Control rate: ST-PID-ISMC at 100 Hz (ZOH) changes the position IAE by < 5 % versus 1 kHz (first 10 s).

    See docs/controllers.md#common-8.
    """
    fast = _window(book_log("st-pid-ismc", scen, WINDOW[scen]), 10.0)["iae"][:3]
    slow = _window(book_log("st-pid-ismc", scen, 10.0, ctrl_dt=0.01))["iae"][:3]
    assert book_log("st-pid-ismc", scen, 10.0, ctrl_dt=0.01)["termination"] == ""
    np.testing.assert_allclose(slow, fast, rtol=0.05)


@pytest.mark.parametrize("scen", ["ch3-s2", "default"])
def test_reset_gives_identical_runs(scen):
    """The same env and policy, reset with the same seed, repeat every logged array exactly."""
    import gymnasium as gym

    from agents.policies import ControllerPolicy
    from agents.rollout import rollout

    for cid in IDS:
        env = gym.make("QuavWind-v0", scenario=scen, episode_s=1.0 if scen != "default" else 3.0)
        policy = ControllerPolicy(cid, env)
        a, b = rollout(env, policy, seed=3), rollout(env, policy, seed=3)
        env.close()
        for k in ("pos", "euler", "wrench", "euler_ref", "wind"):
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{cid} {scen} {k}")
        assert np.all(np.isfinite(a["wrench"]))


# ------------------------------------------------------------------------- full reproduction (slow)


@pytest.mark.slow
@pytest.mark.parametrize(("scen", "key"), sorted(SPEC_82))
def test_full_book_reproduction(scen, key):
    """Full-length reference runs: position IAE within 1.5x of the reference, TV(u1) within 2x, and the
    attitude IAE within 2x (+0.01 rad s) for the continuous laws. The sign-switching laws' attitude IAE is
    dominated by chattering and depends on the plant (the reference numbers came from the control-oriented
    model; ours is the full model): only bounded by 5x + 0.05."""
    log = book_log(key, scen)
    assert log["termination"] == "" and _finite(log)
    assert log["t"][-1] == pytest.approx(SPEC_T[scen])
    iae_ref, tv_ref = SPEC_82[(scen, key)]
    w = _window(log)
    ref = np.array(iae_ref)
    assert np.all(w["iae"][:3] <= 1.5 * ref[:3]) and np.all(w["iae"][:3] >= ref[:3] / 1.5), w["iae"][:3]
    assert tv_ref / 2.0 <= w["tv"][0] <= 2.0 * tv_ref, w["tv"][0]
    sign_law = key in ("ismc", "st-pid-ismc-sign")
    hi = 5.0 * ref[3:] + 0.05 if sign_law else 2.0 * ref[3:] + 0.01
    assert np.all(w["iae"][3:] <= hi), w["iae"][3:]
    if not sign_law:
        assert np.all(w["iae"][3:] >= ref[3:] / 2.0 - 0.01), w["iae"][3:]


@pytest.mark.slow
def test_full_book_claims():
    """The book's claims over the full runs of every scenario (S1 80 s, S2 and S3 40 s).

    See docs/controllers.md#chapter-3.
    """
    for scen in SPEC_T:
        a, b = _window(book_log("st-pid-ismc", scen)), _window(book_log("ismc", scen))
        assert np.all(a["iae"][:3] < b["iae"][:3])
        assert b["tv"][0] >= 100.0 * a["tv"][0]
        for key in ("mstftsmc", "st-smc"):
            assert np.all(_window(book_log(key, scen))["tv"] <= 20.0)
    a, b = _window(book_log("mstftsmc", "ch3-s3")), _window(book_log("st-smc", "ch3-s3"))
    assert a["iae"][0] < b["iae"][0] and a["iae"][2] < b["iae"][2]
