"""B-ITSMC, AGNSMC and AB-ABFTSMC (docs/controllers.md#chapters-4-and-5) and the Ch. 4-5 scenarios.

* Algebraic checks of the algebraic checks C1, C2: substitute each law into the control-oriented model
  (``BookModel``) at arbitrary states and compare the sliding-variable derivative with the designed reaching
  dynamics, to floating-point precision. Position channels are checked at the virtual-control level, with the
  attitude placed at the extracted (phi_d, theta_d) and no limit active.
* Closed loop on the book scenarios (full model, ``book`` preset, 1 ms): the reference numbers with a
  +-10-20 % tolerance (we use 15 %), C4-C6, and the reproducible claims of section 7.2.
* Hover from a 0.5 m / 0.2 rad offset in calm air on the realistic full model at ctrl_dt = 10 ms, through
  ``gym.make("QuavWind-v0", scenario="hover")`` and ``ControllerPolicy``.

Claims of the book that the reconstruction does **not** reproduce (documented, not asserted;
docs/controllers.md#chapters-4-and-5): B-ITSMC holding x/y under persistent steps (it keeps d / (1 + c1 c2)); AB-ABFTSMC
with zero z error under +-30 % mass (a slowly decaying offset remains); AGNSMC's adaptive gains levelling off under
persistent disturbances with eps = 1 (they keep creeping, 6.6-10 at 60 s).
"""

from __future__ import annotations

import numpy as np
import pytest

import baselines
from baselines.backstepping import ABABFTSMC
from baselines.common import BookModel, book_vector, omega_r, sig, wrap
from quav_gym import reference as ref
from quav_gym import scenarios
from quav_gym.disturbances import channels
from quav_gym.dynamics import State
from quav_gym.params import BOOK_QUAV
from quav_gym.reference import RefPoint
from quav_gym.rotation import euler_to_rotmat
from quav_gym.scenarios.base import InitialState, Scenario
from quav_gym.scenarios.ch4_ch5 import DragVariation
from tests.helpers import CALM, fly, hover_offset_log
from tests.helpers import simulate_direct as simulate

IDS = ["b-itsmc", "agnsmc", "ab-abftsmc"]
P = BOOK_QUAV
MDL = BookModel.from_params(P)
B = np.array([MDL.b1, MDL.b2, MDL.b3])
REL = 0.15  # reference tolerance +-10-20 %


# ---------------------------------------------------------------------------------------------- helpers
def rmse(log):
    return np.sqrt((log["err"] ** 2).mean(axis=0))


def torque_tv(log):
    """Total variation per second of (u1, u2, u3, u4) (docs/conventions.md#metrics)."""
    return np.abs(np.diff(log["u"], axis=0)).sum(axis=0) / (log["t"][-1] - log["t"][0])


def at(log, t):
    return int(np.searchsorted(log["t"], t - 1e-9))


_CACHE: dict = {}


def run(cid, scenario, **kw):
    key = (cid, scenario, tuple(sorted(kw.items())))
    if key not in _CACHE:
        log = simulate(cid, scenario, **kw)
        log["mem"] = log["mem"].reshape(len(log["mem"]), -1)  # internal_state() is (n, k) with n = 1
        _CACHE[key] = log
    return _CACHE[key]


def random_state(rng, center):
    euler = rng.uniform(-0.15, 0.15, 3)
    rate = rng.uniform(-0.8, 0.8, 3)
    return State(pos=center + rng.uniform(-0.3, 0.3, 3), vel=rng.uniform(-0.5, 0.5, 3), euler=euler,
                 euler_rate=rate, body_rate=rate.copy(), rotor_speeds=rng.uniform(150.0, 250.0, 4))


def random_ref(rng):
    return RefPoint(pos=np.array([0.6, 0.6, 0.6]) + rng.uniform(-0.1, 0.1, 3), vel=rng.uniform(-0.3, 0.3, 3),
                    acc=rng.uniform(-0.5, 0.5, 3), yaw=float(rng.uniform(-0.5, 0.5)),
                    yaw_rate=float(rng.uniform(-0.2, 0.2)), yaw_acc=float(rng.uniform(-0.2, 0.2)))


def attitude_errors(ctrl, state, u):
    """(e, e', e'') of the attitude channels with e'' from the model phi'' = f + b u (no disturbance)."""
    d = ctrl.diagnostics
    x = book_vector(state)
    acc = MDL.attitude_drift(x, omega_r(state.rotor_speeds)) + B * u[1:]
    e = state.euler - d["att_ref"]
    e[2] = wrap(e[2])
    return e, state.euler_rate - d["att_ref_rate"], acc - d["att_ref_acc"]


def position_errors(ctrl, state, r, u):
    """(e, e', e'') of x, y, z with the attitude placed at the extracted (phi_d, theta_d, psi_d)."""
    d = ctrl.diagnostics
    assert not d["limited"], "pick a state where no extraction limit is active"
    rot = euler_to_rotmat(d["att_ref_raw"])
    v = u[0] / P.m * rot[:, 2] - np.array([0.0, 0.0, P.g])
    np.testing.assert_allclose(v, d["v_cmd"], rtol=1e-12, atol=1e-12)  # the inversion is exact
    acc = v + MDL.position_drift(book_vector(state))
    return state.pos - r.pos, state.vel - r.vel, acc - r.acc


def two_calls(cid, seed, **kw):
    """Latch on a first call at t = 0, then evaluate a second call at t = 0.2 s at another random state;
    returns (controller, memory before the second call, state, ref, u, t)."""
    rng = np.random.default_rng(seed)
    ctrl = baselines.make(cid, P, 0.001, **kw)
    r0 = random_ref(rng)
    ctrl(0.0, random_state(rng, r0.pos), r0)
    mem = ctrl.internal_state().reshape(-1).copy()  # (n, k) with n = 1
    r = random_ref(rng)
    st = random_state(rng, r.pos)
    t = 0.2
    u = ctrl(t, st, r)
    return ctrl, mem, st, r, u, t


def close(actual, expected):
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-9 * max(1.0, float(np.abs(expected).max())))


# ---------------------------------------------------------------------------------------------- registry
def test_registry_and_configuration():
    for cid in IDS:
        c = baselines.make(cid)
        assert c.name == cid
        n = c.internal_state().shape
        c.reset(P, 0.001)
        assert c.internal_state().shape == n and np.all(c.internal_state() == 0.0)
        assert baselines.make(cid, gains="realistic").gains.keys() == c.gains.keys()
    with pytest.raises(ValueError, match="unknown gain set"):
        baselines.make("b-itsmc", gains="ch6")
    with pytest.raises(TypeError, match="unknown gain"):
        baselines.make("agnsmc", lambda_att=3.0)
    with pytest.raises(ValueError, match="variant"):
        baselines.make("ab-abftsmc", variant="literal")
    assert baselines.make("b-itsmc", k=0.2).gains["k"][0] == 0.2


# ---------------------------------------------------------------------------------------------- C1, C2
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_c1_bitsmc_laws_on_model(seed):
    ctrl, mem, st, r, u, _ = two_calls("b-itsmc", seed)
    g = ctrl.gains
    # Attitude: s' = e'' + alpha sig^(q/p)(e') + beta sig^(q/(2p-q))(e) must equal -lambda s - k sign(s).
    e, ed, edd = attitude_errors(ctrl, st, u)
    a, b = 52.0 / 54.0, 52.0 / 56.0
    s = ed + mem[:3]
    close(edd + g["alpha"] * sig(ed, a) + g["beta"] * sig(e, b), -g["lam"] * s - g["k"] * np.sign(s))
    np.testing.assert_allclose(ctrl.diagnostics["s_att"], s)
    # Position: e2' = e'' + c1 e' must equal -e - c2 e2 (z: also - dz_hat, the estimator's share; d = 0).
    e, ed, edd = position_errors(ctrl, st, r, u)
    c1, c2 = g["c1_pos"], g["c2_pos"]
    e2 = ed + c1 * e
    close(edd + c1 * ed, -e - c2 * e2 - np.array([0.0, 0.0, mem[3]]))


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("xi", [1.0, 0.1])
def test_c1_agnsmc_laws_on_model(seed, xi):
    ctrl, mem, st, r, u, t = two_calls("agnsmc", seed, xi=xi)
    g = ctrl.gains
    k_hat, g0 = mem[:6], mem[6:12]
    for loop, (e, ed, edd), k, g0_i in (("pos", position_errors(ctrl, st, r, u), k_hat[:3], g0[:3]),
                                        ("att", attitude_errors(ctrl, st, u), k_hat[3:], g0[3:])):
        lam, beta, h, gam = g["lam_" + loop], g["beta_" + loop], g["h_" + loop], g["gamma_" + loop]
        s = h * (ed + lam * e - g0_i * np.exp(-beta * t))
        s_dot = h * (edd + lam * ed + beta * g0_i * np.exp(-beta * t))
        close(s_dot, h * (-gam * s - k * np.tanh(s / xi)))
        np.testing.assert_allclose(ctrl.diagnostics["s_" + loop], s, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("variant", ["book", "exact"])
def test_c1_ababftsmc_laws_on_model(seed, variant):
    ctrl, mem, st, r, u, _ = two_calls("ab-abftsmc", seed, variant=variant)
    g = ctrl.gains
    c2_hat, k_hat = mem[:3], mem[3:6]
    e, ed, edd = attitude_errors(ctrl, st, u)
    beta, dbeta = ctrl.beta(e)
    s = ed + g["ups"] * e + g["lam"] * beta
    s_dot = edd + g["ups"] * ed + g["lam"] * dbeta * ed
    if variant == "book":
        expected = -g["ups"] * (g["ups"] - g["c"]) * e - g["ups"] * g["lam"] * beta - k_hat * np.tanh(s)
    else:
        expected = -e - g["c"] * s - k_hat * np.tanh(s)
    close(s_dot, expected)
    e, ed, edd = position_errors(ctrl, st, r, u)
    e8 = ed + g["c1_pos"] * e
    close(edd + g["c1_pos"] * ed, -e - c2_hat * e8)


def test_ababftsmc_singularity_free_power_is_c1():
    c = baselines.make("ab-abftsmc", P, 0.001)
    assert isinstance(c, ABABFTSMC)
    mu, r = 0.01, 2.4429 / 4.3864
    for e in (np.array([mu * (1 - 1e-9), mu * (1 + 1e-9), -mu * (1 - 1e-9)]),
              np.array([-mu * (1 + 1e-9), mu * (1 - 1e-9), mu * (1 + 1e-9)])):
        b, db = c.beta(e)  # one entry per attitude channel
        np.testing.assert_allclose(b, np.sign(e) * mu**r, rtol=1e-6)
        np.testing.assert_allclose(db, r * mu ** (r - 1), rtol=1e-6)
    b0, db0 = c.beta(np.array([0.0, 0.3, -0.3]))
    assert b0[0] == 0.0 and np.isfinite(db0).all()
    np.testing.assert_allclose(b0[1:], [0.3**r, -(0.3**r)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_c2_agnsmc_global_surfaces_start_at_zero(seed):
    rng = np.random.default_rng(seed)
    c = baselines.make("agnsmc", P, 0.001)
    r = random_ref(rng)
    c(0.0, random_state(rng, r.pos), r)
    assert np.all(c.diagnostics["s_pos"] == 0.0) and np.all(c.diagnostics["s_att"] == 0.0)
    # The S4.5 initial state as well, and a second call is no longer latched.
    c.reset(P, 0.001)
    sc = scenarios.get("ch4-s2")
    st = State(pos=np.array([0.05, 0.05, 0.01]), vel=np.zeros(3), euler=np.full(3, 0.01),
               euler_rate=np.zeros(3), body_rate=np.zeros(3), rotor_speeds=np.full(4, 199.85))
    c(0.0, st, sc.reference(0.0))
    assert np.abs(c.diagnostics["s_pos"]).max() == 0.0 and np.abs(c.diagnostics["s_att"]).max() == 0.0
    g0 = c.internal_state()[0, 6:12].copy()
    c(0.001, st, sc.reference(0.001))
    np.testing.assert_array_equal(c.internal_state()[0, 6:12], g0)


def _batch(states, refs):
    """Stack single states / references into one batch (leading axis n)."""
    st = State(**{f: np.stack([getattr(x, f) for x in states]) for f in
                  ("pos", "vel", "euler", "euler_rate", "body_rate", "rotor_speeds")})
    r = RefPoint(pos=np.stack([x.pos for x in refs]), vel=np.stack([x.vel for x in refs]),
                 acc=np.stack([x.acc for x in refs]), yaw=np.array([x.yaw for x in refs]),
                 yaw_rate=np.array([x.yaw_rate for x in refs]), yaw_acc=np.array([x.yaw_acc for x in refs]))
    return st, r


def test_agnsmc_latches_g0_per_row():
    # Batched: each row latches g_i(0) at its own first call; reset_rows re-latches only the rows it restarts,
    # and t is per row (each vehicle's own episode clock).
    rng = np.random.default_rng(3)
    c = baselines.make("agnsmc")
    c.reset(P, 0.001, n=3)
    refs = [random_ref(rng) for _ in range(3)]
    st, r = _batch([random_state(rng, x.pos) for x in refs], refs)
    c(np.zeros(3), st, r)
    assert np.all(c.diagnostics["s_pos"] == 0.0) and np.all(c.diagnostics["s_att"] == 0.0)
    g0 = c.internal_state()[:, 6:12].copy()
    st, r = _batch([random_state(rng, x.pos) for x in refs], refs)
    c(np.full(3, 0.001), st, r)
    np.testing.assert_array_equal(c.internal_state()[:, 6:12], g0)
    assert np.all(np.abs(c.diagnostics["s_pos"]).max(axis=1) > 0.0)
    c.reset_rows(np.array([False, True, False]))
    assert np.all(c.internal_state()[1] == 0.0)
    st, r = _batch([random_state(rng, x.pos) for x in refs], refs)
    c(np.array([0.002, 0.0, 0.002]), st, r)
    assert np.all(c.diagnostics["s_pos"][1] == 0.0) and np.all(c.diagnostics["s_att"][1] == 0.0)
    assert np.all(np.abs(c.diagnostics["s_pos"][[0, 2]]).max(axis=1) > 0.0)
    np.testing.assert_array_equal(c.internal_state()[[0, 2], 6:12], g0[[0, 2]])
    assert np.any(c.internal_state()[1, 6:12] != g0[1])


# ---------------------------------------------------------------------------------------------- C3
@pytest.mark.parametrize("cid", IDS)
def test_c3_hover_at_reference_gives_weight(cid):
    r = ref.hover((0.6, 0.6, 0.6), yaw=0.5)(0.0)
    st = State(pos=r.pos.copy(), vel=np.zeros(3), euler=np.array([0.0, 0.0, 0.5]), euler_rate=np.zeros(3),
               body_rate=np.zeros(3), rotor_speeds=np.full(4, 199.85))
    c = baselines.make(cid, P, 0.001)
    for k in range(3):
        u = c(k * 0.001, st, r)
        np.testing.assert_allclose(u, [P.m * P.g, 0.0, 0.0, 0.0], atol=1e-12)
    assert abs(P.m * P.g - 4.7677) < 1e-4


# ---------------------------------------------------------------------------------------------- hover (env)
@pytest.mark.parametrize("cid", IDS)
def test_hover_from_offset_realistic_10ms(cid):
    log = hover_offset_log(cid, seconds=10.0, ctrl_dt=0.01)
    assert log["termination"] == ""
    assert np.all(np.isfinite(log["pos"])) and np.all(np.isfinite(log["wrench"]))
    assert log["pos_err"][0] > 0.49
    assert log["pos_err"][-1] < 0.05, f"{cid}: final position error {log['pos_err'][-1]:.4f} m"


@pytest.mark.parametrize("cid", IDS)
def test_reset_gives_identical_runs(cid):
    c = baselines.make(cid)
    a = simulate(cid, "ch4-s2", episode_s=1.0, controller=c)
    n_mem = a["mem"].shape[1]
    b = simulate(cid, "ch4-s2", episode_s=1.0, controller=c)  # simulate() calls c.reset() again
    for k in ("u", "pos", "mem", "att_ref"):
        np.testing.assert_array_equal(a[k], b[k])
    assert b["mem"].shape[1] == n_mem
    # Through the env and ControllerPolicy with the same seed.
    la = fly(cid, "hover", seed=4, episode_s=1.0, options={"init_pos": [0.2, -0.1, 5.1]}, **CALM)
    lb = fly(cid, "hover", seed=4, episode_s=1.0, options={"init_pos": [0.2, -0.1, 5.1]}, **CALM)
    np.testing.assert_array_equal(la["pos"], lb["pos"])
    np.testing.assert_array_equal(la["wrench"], lb["wrench"])


# ---------------------------------------------------------------------------------------------- scenarios
def test_ch4_ch5_scenarios_as_specified():
    s1, s2 = scenarios.get("ch4-s1"), scenarios.get("ch4-s2")
    assert s1.ctrl_dt == s1.sim_dt == 0.001 and s1.preset == "book" and s1.nominal == BOOK_QUAV
    np.testing.assert_allclose(s1.reference(0.0).pos, [0.6, 0.6, 0.6])
    np.testing.assert_allclose(s1.reference(15.0).pos, [0.3, 0.6, 0.6])
    np.testing.assert_allclose(s1.reference(25.0).pos, [0.3, 0.3, 0.6])
    np.testing.assert_allclose(s1.reference(35.0).pos, [0.6, 0.3, 0.6])
    np.testing.assert_allclose(s1.reference(55.0).pos, [0.6, 0.6, 0.0])
    assert s1.reference(49.9).yaw == 0.5 and s1.reference(50.0).yaw == 0.0
    assert s2.reference(55.0).yaw == 0.5
    np.testing.assert_allclose(s1.disturbance(4.9), 0.0)
    np.testing.assert_allclose(s1.disturbance(30.0), [1, 1, 1, 0, 0, 0])
    np.testing.assert_allclose(scenarios.get("ch4-s1-pulse").disturbance(30.0), 0.0)
    np.testing.assert_allclose(scenarios.get("ch4-s1-pulse").disturbance(15.5), [0, 1, 0, 0, 0, 0])
    sched = s2.param_schedule
    assert isinstance(sched, DragVariation)
    sched.reset(BOOK_QUAV, np.random.default_rng(0))
    t_peak = 0.5 * np.pi / 0.2
    np.testing.assert_allclose(sched(t_peak).k_trans, 1.5 * np.array(BOOK_QUAV.k_trans))
    np.testing.assert_allclose(sched(t_peak).k_rot, 1.5 * np.array(BOOK_QUAV.k_rot))
    assert sched(t_peak).m == BOOK_QUAV.m
    plus, minus = scenarios.get("ch5-s2-plus"), scenarios.get("ch5-s2-minus")
    assert dict(plus.plant_factors) == {"m": 1.3, "ixx": 1.3, "iyy": 1.3, "izz": 1.3}
    assert dict(minus.plant_factors) == {"m": 0.7, "ixx": 0.7, "iyy": 0.7, "izz": 0.7}
    np.testing.assert_allclose(plus.disturbance(0.0), [0.01, 0.01, 0.01, 0.5, 0.5, 0.5])
    assert set(s1.controllers) == {"b-itsmc", "smc", "b-smc"} and "agnsmc" in s2.controllers
    assert "ab-abftsmc" in plus.controllers and "smc2" in plus.controllers and "ib-smc" in plus.controllers
    for cid in {*s1.controllers, *s2.controllers, *plus.controllers}:
        assert cid in baselines.REGISTRY


# ---------------------------------------------------------------------------------------------- B-ITSMC
@pytest.mark.slow  # a book reproduction of 25-47 s: run with -m slow (the default suite stays < 15 min)
def test_bitsmc_s43_persistent_steps():
    log = run("b-itsmc", "ch4-s1")
    assert log["termination"] == "" and np.all(np.isfinite(log["u"]))
    np.testing.assert_allclose(rmse(log), [0.205, 0.283, 0.039], rtol=REL)
    # C6: pure backstepping in x, y keeps d / (1 + c1 c2); C5: d_hat_z -> d_z, z error -> 0.
    np.testing.assert_allclose(log["err"][-1, :2], [1 / (1 + 1.68 * 2.34), 1 / (1 + 1.0 * 2.25)], atol=2e-3)
    assert abs(log["err"][-1, 2]) < 1e-3
    assert abs(log["mem"][-1, 3] - 1.0) < 1e-2
    # d_hat_z reaches 90 % of the 1 m/s^2 step about 4.6 s after its onset at 25 s
    # (docs/controllers.md#chapters-4-and-5).
    dz = log["mem"][:, 3]
    t90 = log["t"][np.argmax((log["t"] > 25.0) & (dz > 0.9))] - 25.0
    assert 3.5 < t90 < 6.0
    assert np.abs(log["err"][at(log, 25.0):at(log, 50.0), 2]).max() < 0.01  # peak z deviation 6.4 mm
    tv = torque_tv(log)
    np.testing.assert_allclose(tv[1:] * 80.0, [335, 333, 658], rtol=0.2)  # reference totals over the run


@pytest.mark.slow  # a book reproduction of 25-47 s: run with -m slow (the default suite stays < 15 min)
def test_bitsmc_s43_pulses_return_to_zero():
    log = run("b-itsmc", "ch4-s1-pulse")
    np.testing.assert_allclose(rmse(log), [0.066, 0.074, 0.038], rtol=REL)
    assert np.abs(log["err"][-1]).max() < 1e-3


def test_bitsmc_sat_switching_keeps_tracking_and_cuts_torque_variation():
    a = run("b-itsmc", "ch4-s1", episode_s=20.0)
    b = run("b-itsmc", "ch4-s1", episode_s=20.0, sw="sat")
    np.testing.assert_allclose(rmse(b), rmse(a), rtol=2e-3)
    assert np.all(torque_tv(a)[1:] > 10.0 * torque_tv(b)[1:])


def test_c4_itsmc_rejects_constant_attitude_disturbance():
    # 1 rad/s^2 steps on phi, theta, psi (as Ch. 3 S1) with k = 0.5 < 1: the integral surface rejects them.
    d = channels(phi=ref.steps((0.0, 1.0), (0.0, 1.0)), theta=ref.steps((0.0, 2.0), (0.0, 1.0)),
                 psi=ref.steps((0.0, 3.0), (0.0, 1.0)))
    sc = Scenario(name="c4", description="hover with attitude steps", reference=ref.hover((0.0, 0.0, 1.0)),
                  duration=10.0, disturbance=d, init=InitialState(pos=(0.0, 0.0, 1.0)))
    log = simulate("b-itsmc", sc)
    e_att = log["euler"] - log["att_ref"]
    assert np.abs(e_att[at(log, 1.0):at(log, 4.0)]).max() > 1e-4  # the steps do act
    assert np.abs(e_att[at(log, 8.0):]).max() < 1e-7
    assert np.abs(log["err"][-1]).max() < 1e-3


# ---------------------------------------------------------------------------------------------- AGNSMC
@pytest.mark.slow  # a book reproduction of 25-47 s: run with -m slow (the default suite stays < 15 min)
def test_agnsmc_s45():
    log = run("agnsmc", "ch4-s2")
    assert log["termination"] == "" and np.all(np.isfinite(log["u"]))
    np.testing.assert_allclose(rmse(log), [0.060, 0.061, 0.068], rtol=REL)
    assert np.abs(log["err"][-1]).max() < 0.025
    # Claim 8: continuous control (tanh): torque total variation below 1 N m/s (sign-SMC on S4.3: ~20 N m/s;
    # the only jumps come from the filtered attitude reference at the waypoint steps).
    assert np.all(torque_tv(log)[1:] < 1.0)
    k_hat = log["mem"][-1, :6]
    assert np.all(k_hat > 0) and np.all(np.diff(log["mem"][:, :6], axis=0) >= 0)  # only grows
    # (docs/controllers.md#agnsmc-4)
    # docs/controllers.md#chapters-4-and-5: K_hat(60) = [6.6, 6.6, 7.1, 9.6, 9.6, 9.4] with eps = 1 (still rising).
    np.testing.assert_allclose(k_hat, [6.6, 6.6, 7.1, 9.6, 9.6, 9.4], rtol=0.2)


# ---------------------------------------------------------------------------------------------- AB-ABFTSMC
@pytest.mark.slow  # a book reproduction of 25-47 s: run with -m slow (the default suite stays < 15 min)
def test_ababftsmc_s51():
    log = run("ab-abftsmc", "ch5-s1")
    assert log["termination"] == "" and np.all(np.isfinite(log["u"]))
    np.testing.assert_allclose(rmse(log), [0.068, 0.068, 0.075], rtol=REL)
    assert np.abs(log["err"][-1]).max() < 1e-3
    np.testing.assert_allclose(log["u"][-1], [4.7677, 0.0, 0.0, 0.0], atol=1e-3)  # the book's (4.768, 0, 0, 0)
    np.testing.assert_allclose(log["mem"][-1, :3], [3.09, 3.20, 3.48], rtol=0.1)  # c2_hat(60)
    assert np.abs(log["euler"][:, :2]).max() < 0.35  # max tilt about 0.26 rad
    # Claim 12: x step at 10 s settles without overshoot (reference t_s(2 %) 1.73 s).
    seg = log["err"][at(log, 10.0):at(log, 20.0), 0]
    assert seg.min() > -0.02 * 0.3  # x_d steps down 0.3 m; overshoot would make e negative
    assert np.abs(seg[at(log, 12.5) - at(log, 10.0):]).max() < 0.006


@pytest.mark.slow  # a book reproduction of 25-47 s: run with -m slow (the default suite stays < 15 min)
@pytest.mark.parametrize(("scenario", "sign"), [("ch5-s2-plus", -1.0), ("ch5-s2-minus", 1.0)])
def test_ababftsmc_s52_mass_error_leaves_slowly_decaying_z_offset(scenario, sign):
    log = run("ab-abftsmc", scenario)
    assert log["termination"] == "" and np.all(np.isfinite(log["u"]))
    np.testing.assert_allclose(rmse(log), [0.068, 0.068, 0.119], rtol=REL)
    ez = [log["err"][at(log, t), 2] for t in (20.0, 40.0, 59.99)]
    assert all(sign * e > 0 for e in ez) and abs(ez[0]) > abs(ez[1]) > abs(ez[2])
    np.testing.assert_allclose(ez, sign * np.array([0.089, 0.071, 0.061]), rtol=0.2)
