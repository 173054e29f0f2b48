"""Chapters 8-10: the fractional-order controllers, their comparators and their scenarios.

Fast by default (< ~90 s on 2 cores): sliding-dynamics checks on the control-oriented model, scenario contents,
reset determinism, hover on the full realistic model at 10 ms, and short closed-loop runs of each chapter's
scenario at 1 ms. The full 80 s reproductions are ``slow``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import baselines
from baselines.fo_comparison import FOBSMC, NLIMC
from baselines.fractional_smc import (
    AFONFTSMC,
    AFONFTSMC_ATT,
    AFONFTSMC_ATT_REALISTIC,
    AFONFTSMC_POS,
    FOGSMC,
    FOGSMC_ATT,
    FOGSMC_POS,
    FOSTPID_ATT,
    FOSTPID_ATT_REALISTIC,
    FOSTPID_POS,
    FOSTPIDSMC,
    OPS_CH8_CH10,
    OPS_CH9,
    FOBank,
    _AFONFTSMCLoop,
    _FOGSMCLoop,
    _FOSTPIDLoop,
    bending,
)
from quav_gym import scenarios
from quav_gym.dynamics import State
from quav_gym.engine import SimConfig
from quav_gym.params import BOOK_QUAV
from quav_gym.randomize import sample_params
from quav_gym.reference import RefPoint
from quav_gym.scenarios.ch8_ch10 import Ch8LoadSchedule, RandomDrag
from tests.helpers import DirectSim, fly, hover_offset_log

FO_IDS = ["fo-st-pid-smc", "fogsmc", "afonftsmc", "fo-bsmc", "nlimc"]
CH_IDS = ["ch8-s1", "ch8-s2", "ch8-s2-nominal", "ch8-s3", "ch9-s1", "ch9-s2", "ch9-s3", "ch10-s1", "ch10-s2",
          "ch10-s3"]
NO_HOLD = np.zeros(3, dtype=bool)


# --------------------------------------------------------------------------- sliding dynamics on the model

def _double_integrator(step, e0, de0, d, seconds, dt=1e-3):
    """Close a loop law on e'' = w + d (the control-oriented model with the drift cancelled) with exact ZOH."""
    e, de = np.array(e0, float), np.array(de0, float)
    ts, es, ss = [], [], []
    for k in range(round(seconds / dt)):
        w, s = step(k * dt, e, de)
        ts.append(k * dt)
        es.append(e.copy())
        ss.append(s.copy())
        a = w + d
        e, de = e + dt * de + 0.5 * dt * dt * a, de + dt * a
    return np.array(ts), np.array(es), np.array(ss)


@pytest.mark.parametrize(("gains", "axis", "kappa1", "kappa2"), [
    (AFONFTSMC_POS, 0, 2.6044, 0.2204),  # x: 0.3672 s (reference)
    (replace(AFONFTSMC_POS, c1=(4.4265,) * 3, c2=(3.7049,) * 3, kappa1=(16.1251,) * 3, kappa2=(0.8876,) * 3),
     2, 16.1251, 0.8876),  # z: 0.0603 s
])
def test_afonftsmc_reaching_time_matches_theorem_10_1(gains, axis, kappa1, kappa2):
    # With sign switching, b^ = 0, e(0) = 0 and e'(0) = 1 the surface starts at s = 1 and obeys
    # s' = -(kappa1 + mu) sign s - kappa2 s, whose reaching time is ln(1 + kappa2/(kappa1 + mu))/kappa2.
    loop = _AFONFTSMCLoop(gains, 1e-3, OPS_CH8_CH10, "sign")

    def step(t, e, de):
        w = loop(e, de)
        loop.commit(NO_HOLD)
        return w, loop.s

    t, _, s = _double_integrator(step, np.zeros(3), np.ones(3), np.zeros(3), 1.0)
    assert s[0, axis] == pytest.approx(1.0)
    t_reach = t[np.argmax(s[:, axis] <= 0.0)]
    expected = math.log(1.0 + kappa2 / (kappa1 + 0.01)) / kappa2
    assert t_reach == pytest.approx(expected, abs=2e-3)


@pytest.mark.parametrize("gains", [FOGSMC_POS, FOGSMC_ATT])
def test_fogsmc_has_no_reaching_phase(gains):
    # The bended error starts at rest, so s(0) = 0 and stays there without disturbance (Remark 9.1), and the
    # error follows Upsilon to zero at ts.
    loop = _FOGSMCLoop(gains, 1e-3, OPS_CH9, "tanh")
    e0, de0 = np.array([0.5, -1.0, 0.2]), np.array([0.0, 0.3, -0.5])
    t, e, s = _double_integrator(lambda t, e, de: (loop(t, e, de, NO_HOLD), loop.s), e0, de0, np.zeros(3), 3.0)
    assert np.abs(s).max() < 5e-3
    assert np.abs(e[np.searchsorted(t, gains.ts)]).max() < 1e-3 * np.abs(e0).max()
    y, dy, _ = bending(1.0, e0, de0, gains.ts)
    assert np.abs(e[np.searchsorted(t, 1.0)] - y).max() < 1e-3


def test_bending_polynomial_boundary_values():
    e0, de0, ts = np.array([0.7, -0.2]), np.array([0.3, 1.1]), 2.0
    y, dy, ddy = bending(0.0, e0, de0, ts)
    np.testing.assert_allclose(y, e0)
    np.testing.assert_allclose(dy, de0)
    y, dy, _ = bending(ts, e0, de0, ts)
    np.testing.assert_allclose(y, 0.0, atol=1e-12)
    np.testing.assert_allclose(dy, 0.0, atol=1e-12)
    h = 1e-5
    fd = (bending(1.0 + h, e0, de0, ts)[1] - bending(1.0 - h, e0, de0, ts)[1]) / (2 * h)
    np.testing.assert_allclose(fd, bending(1.0, e0, de0, ts)[2], rtol=1e-6)
    assert all(np.all(v == 0) for v in bending(ts + 0.1, e0, de0, ts))


@pytest.mark.parametrize("gains", [FOSTPID_POS, FOSTPID_ATT])
def test_fo_st_pid_smc_rejects_a_constant_disturbance(gains):
    # The super-twisting integral absorbs a constant disturbance: s -> 0 and the error settles near 0.
    loop = _FOSTPIDLoop(gains, 1e-3, OPS_CH8_CH10, "tanh")

    def step(t, e, de):
        w = loop(e, de, NO_HOLD)
        loop.commit(NO_HOLD)
        return w, loop.s

    d = np.array([0.5, -0.5, 1.0])
    t, e, s = _double_integrator(step, [0.5, -1.0, 0.2], [0.0, 0.3, -0.5], d, 10.0)
    assert np.abs(e[-1]).max() < 5e-3
    assert np.abs(s[-1]).max() < 3e-3
    assert np.abs(loop.ist).max() > 0.1  # the integral did the work


def test_fobank_hold_freezes_the_operator():
    bank = FOBank(-0.9, 1e-3, OPS_CH8_CH10)
    for _ in range(100):
        y = bank(np.ones(3))
    held = bank(np.ones(3) * 5.0, hold=np.array([True, False, True]))
    assert held[0] == y[0] and held[2] == y[2] and held[1] > y[1]
    bank.reset()
    assert np.all(bank.y == 0.0)


def test_fo_st_pid_smc_freezes_position_integrators_while_the_inversion_is_limited():
    c = FOSTPIDSMC()
    c.reset(BOOK_QUAV, 1e-3)
    # 50 m above the reference: V_z + g < 0.1 g, so every step is limited.
    st = State(pos=np.array([0.0, 0.0, 50.0]), vel=np.zeros(3), euler=np.zeros(3), euler_rate=np.zeros(3),
               body_rate=np.zeros(3), rotor_speeds=np.full(4, 200.0))
    ref = RefPoint(pos=np.zeros(3), vel=np.zeros(3), acc=np.zeros(3), yaw=0.3)
    c(0.0, st, ref)
    # The operators learn of the limit one step late (V is needed before the inversion runs); from then on
    # they are held, and the super-twisting integral never moves.
    held = (c.pos.i_lam_e.y, c.pos.d_1ml_e.y)
    for k in range(1, 20):
        c(k * 1e-3, st, ref)
        assert c.diagnostics["limited"]
    assert np.all(c.pos.ist == 0.0)
    np.testing.assert_array_equal(c.pos.i_lam_e.y, held[0])
    np.testing.assert_array_equal(c.pos.d_1ml_e.y, held[1])
    assert c.att.ist[0, 2] != 0.0  # the yaw channel was not frozen (loop arrays are (n, 3), here n = 1)


def test_realistic_gain_sets_meet_the_documented_discrete_rules():
    dt = 0.01
    # docs/controllers.md#fo-st-pid-smc-5: FO-ST-PID-SMC (eps1/k2) 1.6 dt / xi_att < 1; AFONFTSMC xi_att >= 0.6 kappa1
    # dt.
    g = FOSTPID_ATT_REALISTIC
    assert g.eps1 / g.k2 * 1.6 * dt / g.xi < 1.0
    assert FOSTPID_ATT.eps1 / FOSTPID_ATT.k2 * 1.6 * dt / FOSTPID_ATT.xi > 5.0  # the book set fails it
    assert replace(g, xi=FOSTPID_ATT.xi) == FOSTPID_ATT  # only the width differs
    a = AFONFTSMC_ATT_REALISTIC
    assert a.xi >= 0.6 * max(a.kappa1) * dt
    assert AFONFTSMC_ATT.xi < 0.6 * max(AFONFTSMC_ATT.kappa1) * dt
    assert replace(a, xi=AFONFTSMC_ATT.xi) == AFONFTSMC_ATT
    assert FOSTPIDSMC(gains="realistic").att_gains == FOSTPID_ATT_REALISTIC
    assert FOSTPIDSMC().att_gains == FOSTPID_ATT and AFONFTSMC().pos_gains == AFONFTSMC_POS


def test_registry_and_configuration_errors():
    for cid, cls in [("fo-st-pid-smc", FOSTPIDSMC), ("fogsmc", FOGSMC), ("afonftsmc", AFONFTSMC),
                     ("fo-bsmc", FOBSMC), ("nlimc", NLIMC)]:
        assert baselines.REGISTRY[cid] is cls
        c = baselines.make(cid, BOOK_QUAV, 1e-3)
        assert c.internal_state().shape == type(c)().internal_state().shape
        with pytest.raises(ValueError):
            baselines.make(cid, gains="fast")
    with pytest.raises(ValueError):
        FOSTPIDSMC(sw="sgn")


# --------------------------------------------------------------------------------------------- scenarios

def test_chapter_scenarios_settings():
    for name in CH_IDS:
        sc = scenarios.get(name)
        assert sc.preset == "book" and sc.nominal == BOOK_QUAV
        assert sc.ctrl_dt == sc.sim_dt == 0.001
        assert sc.chapter == int(name[2:].split("-")[0])
        assert not sc.strict_termination
        assert all(c in baselines.REGISTRY for c in sc.controllers), sc.controllers
    assert scenarios.get("ch10-random-gaussian").name == "ch10-s2"
    durations = {"ch8-s1": 80, "ch8-s2": 20, "ch8-s3": 80, "ch9-s1": 155, "ch10-s1": 80, "ch10-s3": 50}
    for name, d in durations.items():
        assert scenarios.get(name).duration == d
    assert scenarios.get("ch8-s2").plant_factors == {"m": 1.45, "ixx": 1.45, "iyy": 1.45, "izz": 1.45}
    assert scenarios.get("ch8-s2-nominal").plant_factors == {}
    assert scenarios.get("ch9-s2").plant_factors["k_rot"] == 1.3
    assert scenarios.get("ch9-s1").init.pos == (0.0, 4.6, 0.0)
    assert scenarios.get("ch10-s1").init.euler == (0.01, 0.01, 0.1)


def test_chapter_references_and_disturbances_spot_values():
    r = scenarios.get("ch8-s1").reference
    np.testing.assert_allclose(r(15.0).pos, [0.3, 0.6, 0.6])
    assert r(49.0).yaw == 0.5 and r(51.0).yaw == 0.0 and r(51.0).pos[2] == 0.0
    d = scenarios.get("ch8-s1").disturbance
    assert d(5.0)[0] == 0.0 and d(5.0)[1] == 0.0
    t = 20.0
    dx = -(0.8 * math.sin(0.1 * t - 0.97) + 0.4 * math.sin(0.45 * t - 4.3) + 0.08 * math.sin(math.pi * t / 2 - 15)
           + 0.056 * math.sin(math.pi * t / 11 - 2.73))
    np.testing.assert_allclose(d(t), [dx, 0.5 * math.sin(8) + 0.7 * math.cos(14), 0.5 * math.cos(14)
                                      + 0.5 * math.sin(6), 0.5 * math.cos(8) + 1, 0.5 * math.sin(10) + 1,
                                      0.5 * math.sin(14) + 1])
    d3 = scenarios.get("ch8-s3").disturbance
    assert d3(15.0)[0] == pytest.approx(12.0 + 0.2 * math.sin(35.0))
    assert d3(20.0)[1] == pytest.approx(12.0 + 0.2 * math.sin(45.0))
    assert d3(65.0)[2] == 0.0
    r3 = scenarios.get("ch8-s3").reference
    assert r3(10.0).yaw == pytest.approx(math.pi / 4) and r3(60.0).yaw == 0.0
    r9 = scenarios.get("ch9-s2").reference
    np.testing.assert_allclose(r9(6.99).pos[:2], 0.0, atol=1e-12)
    np.testing.assert_allclose(r9(7.0 + 23.0 / 2).pos[0], 20.0)
    np.testing.assert_allclose(r9(7.0).vel[1], 5.0 * 4.0 * math.pi / 23.0)  # the velocity step of the Ch. 9 reference
    r10 = scenarios.get("ch10-s1").reference
    np.testing.assert_allclose(r10(10.0).pos, [0.0, 0.5, 2.0], atol=1e-12)
    np.testing.assert_allclose(r10(20.0).pos, [-0.5, 0.0, 4.0], atol=1e-12)


def test_random_drag_is_seeded_held_and_bounded():
    a, b = RandomDrag(), RandomDrag()
    a.reset(BOOK_QUAV, np.random.default_rng(4))
    b.reset(BOOK_QUAV, np.random.default_rng(4))
    times = np.arange(0.0, 80.0, 0.05)
    ka = np.array([[*a(t).k_trans, *a(t).k_rot] for t in times])
    kb = np.array([[*b(t).k_trans, *b(t).k_rot] for t in times])
    np.testing.assert_array_equal(ka, kb)
    nominal = np.array([*BOOK_QUAV.k_trans, *BOOK_QUAV.k_rot])
    w = ka - nominal
    assert np.all(ka[:, :3] >= 0.0)  # the plant rejects negative translational drag
    assert np.all(np.abs(w[:, 3:]) <= 0.015 + 1e-12) and w[:, 3:].min() < -0.01 and w[:, 3:].max() > 0.01
    assert 0.003 < w[:, 3:].std() < 0.006
    np.testing.assert_array_equal(ka[0::2], ka[1::2])  # held for 0.1 s: pairs of 0.05 s samples agree
    assert np.any(ka[0::2][1:] != ka[0::2][:-1])
    c = RandomDrag()
    c.reset(BOOK_QUAV, np.random.default_rng(5))
    assert c(3.0).k_rot != a(3.0).k_rot
    assert a(3.0).m == BOOK_QUAV.m


def test_ch8_load_schedule_and_ch10_uncertainty():
    s = Ch8LoadSchedule()
    s.reset(BOOK_QUAV, np.random.default_rng(0))
    assert [s(t).m for t in (5.0, 20.0, 40.0, 60.0, 70.0)] == [0.6, 1.0, 1.8, 1.2, 0.6]
    assert s(math.pi).ixx == pytest.approx(BOOK_QUAV.ixx * (1 + 0.5 * math.sin(0.5 * math.pi)))
    assert s(1.0).izz == pytest.approx(BOOK_QUAV.izz * (1 + 0.5 * math.sin(0.3)))
    sc = scenarios.get("ch10-s3")
    base = BOOK_QUAV.scaled(**sc.plant_factors)
    draws = [sample_params(base, sc.randomization, np.random.default_rng(k)) for k in range(200)]
    f = np.array([[p.m / BOOK_QUAV.m, p.ixx / BOOK_QUAV.ixx, p.izz / BOOK_QUAV.izz] for p in draws])
    assert f.min() >= 1.0 - 1e-12 and f.max() <= 1.3 + 1e-12 and f.min() < 1.02 and f.max() > 1.28


# ------------------------------------------------------------------------------------------ closed loops

def _sim_run(ctrl, name, steps, seed=0):
    sc = scenarios.get(name)
    sim = DirectSim(SimConfig(scenario=sc, preset=sc.preset, ctrl_dt=sc.ctrl_dt, sim_dt=sc.sim_dt,
                              episode_s=sc.duration, randomization=sc.randomization, wind=None, obs_noise=0.0), seed)
    ctrl.reset(sim.nominal, sc.ctrl_dt)
    out = []
    for _ in range(steps):
        u = ctrl(sim.t, sim.observed_state(), sim.reference())
        out.append(u)
        sim.step(u)
    return np.array(out), ctrl.internal_state()


@pytest.mark.parametrize(("cid", "scenario"), [("fo-st-pid-smc", "ch8-s1"), ("fogsmc", "ch9-s1"),
                                               ("afonftsmc", "ch10-s2"), ("fo-bsmc", "ch8-s3"),
                                               ("nlimc", "ch8-s2")])
def test_reset_restores_identical_runs(cid, scenario):
    c = baselines.make(cid)
    u1, z1 = _sim_run(c, scenario, 400)
    assert np.any(z1 != 0.0)  # the run left memory behind, which reset must clear
    u2, z2 = _sim_run(c, scenario, 400)  # same instance, reset by _sim_run
    np.testing.assert_array_equal(u1, u2)
    np.testing.assert_array_equal(z1, z2)


@pytest.mark.parametrize(("cid", "seconds", "final_err"), [
    ("fo-st-pid-smc", 10.0, 0.02),
    ("fogsmc", 10.0, 0.05),
    ("afonftsmc", 30.0, 0.05),  # docs/controllers.md#afonftsmc: slow x/y surface, < 5 cm after 30 s
    ("nlimc", 10.0, 0.02),
])
def test_hover_from_an_offset_on_the_full_model_at_10ms(cid, seconds, final_err):
    # Realistic preset (rotor limits, motor lag, k_t = 0.25), calm air, nominal plant, ctrl_dt = 10 ms, with
    # gains="realistic" (only fo-st-pid-smc and afonftsmc have a distinct set), which these bounds were measured
    # with; ControllerPolicy's default there is now the tuned set (next test).
    log = hover_offset_log(cid, seconds=seconds, ctrl_dt=0.01, controller_kwargs={"gains": "realistic"})
    assert log["termination"] == ""
    assert np.all(np.isfinite(log["wrench"]))
    assert log["pos_err"][0] == pytest.approx(0.5)
    assert log["pos_err"][-1] < final_err
    assert np.abs(log["euler"][-1]).max() < 0.05


@pytest.mark.parametrize(("cid", "seconds", "final_err"), [
    ("fo-st-pid-smc", 10.0, 0.02),
    ("fogsmc", 10.0, 0.05),
    pytest.param("afonftsmc", 30.0, 0.05, marks=pytest.mark.xfail(
        strict=True, reason="the tuned afonftsmc set (tuned on the helix, which starts on the reference) diverges "
        "from a 0.5 m / 0.2 rad offset in calm air: position_error (docs/controllers.md#tuning)")),
    ("nlimc", 10.0, 0.02),
])
def test_tuned_sets_hover_from_an_offset_at_10ms(cid, seconds, final_err):
    log = hover_offset_log(cid, seconds=seconds, ctrl_dt=0.01, controller_kwargs={"gains": "tuned"})
    assert log["termination"] == ""
    assert log["pos_err"][-1] < final_err


def test_fo_bsmc_hovers_at_2ms():
    log = hover_offset_log("fo-bsmc", seconds=6.0, ctrl_dt=0.002)
    assert log["termination"] == "" and log["pos_err"][-1] < 0.01


@pytest.mark.xfail(strict=True, reason="the untuned fo-bsmc gains oscillate at 10 ms on the realistic "
                   "plant (position velocity gain ~34 1/s against the lagged attitude loop); no realistic set")
def test_fo_bsmc_hovers_at_10ms():
    log = hover_offset_log("fo-bsmc", seconds=20.0, ctrl_dt=0.01, controller_kwargs={"gains": "book"})
    assert log["termination"] == "" and log["pos_err"][-1] < 0.05


def test_fo_bsmc_tuned_hovers_at_10ms():
    """The tuned set (ControllerPolicy's default on the realistic preset) removes the 10 ms oscillation."""
    log = hover_offset_log("fo-bsmc", seconds=20.0, ctrl_dt=0.01, controller_kwargs={"gains": "tuned"})
    assert log["termination"] == "" and log["pos_err"][-1] < 0.05


@pytest.mark.parametrize(("cid", "scenario", "seconds", "bound"), [
    ("fo-st-pid-smc", "ch8-s1", 19.5, 0.02),  # settles on the first waypoint and again after the 10 s step
    ("fogsmc", "ch9-s2", 8.0, 0.06),  # through the 2.73 m/s y_d' step at 7 s
    ("afonftsmc", "ch10-s1", 10.0, 0.12),  # x error -0.085 m at 10 s (reference)
    ("fo-bsmc", "ch10-s1", 8.0, 0.05),
    ("nlimc", "ch8-s2", 8.0, 0.3),
])
def test_tracks_its_chapter_scenario(cid, scenario, seconds, bound):
    log = fly(cid, scenario, episode_s=seconds)
    assert log["termination"] == "", log["termination"]
    assert np.all(np.isfinite(log["wrench"])) and np.all(np.isfinite(log["pos"]))
    assert log["pos_err"][-1] < bound
    e, t = log["pos"] - log["ref_pos"], log["t"]
    if cid == "afonftsmc":
        assert -0.085 * 1.3 < e[-1, 0] < -0.085 * 0.7  # reference error history
        assert -0.26 * 1.3 < e[np.searchsorted(t, 3.0), 0] < -0.26 * 0.7
        assert np.abs(e[-1, 1:]).max() < 0.01
    if cid == "fo-st-pid-smc":
        assert np.abs(e[np.searchsorted(t, 9.9)]).max() < 0.01  # on the first waypoint before the step
        assert 0.25 < np.abs(e[np.searchsorted(t, 10.05)]).max() < 0.35  # the 0.3 m step of Table 8.2


def test_t12_fo_st_pid_smc_ch8_s2_iae_against_table_8_3():
    # Table 8.3 scenario 2 (+45 % m and I): the reference accepts x, y within 30 % of the book, z within 2x.
    log = fly("fo-st-pid-smc", "ch8-s2")
    assert log["termination"] == ""
    iae = np.abs(log["pos"] - log["ref_pos"])[:-1].sum(0) * 1e-3
    book = np.array([0.2911, 0.1777, 0.3302])
    assert np.all(np.abs(iae[:2] / book[:2] - 1.0) < 0.3), iae
    assert book[2] / 2 < iae[2] < 2 * book[2], iae


@pytest.mark.slow  # a book reproduction of 25-47 s: run with -m slow (the default suite stays < 15 min)
def test_t13_fogsmc_ch9_s2_first_30s():
    # Reference for t > 10 s: RMSE x 0.0035, y 0.004, z 0.036 m, angles <= 4e-4 rad (accept +-35 %).
    log = fly("fogsmc", "ch9-s2", episode_s=30.0)
    assert log["termination"] == ""
    late = log["t"][:-1] > 10.0  # the log's last sample carries no controller reference
    rmse = np.sqrt(((log["pos"] - log["ref_pos"])[:-1][late] ** 2).mean(0))
    np.testing.assert_allclose(rmse, [0.0035, 0.004, 0.036], rtol=0.35)
    err_att = (log["euler"] - log["euler_ref"])[:-1][late]
    assert np.sqrt((err_att ** 2).mean(0)).max() < 6e-4


@pytest.mark.slow
def test_t8_afonftsmc_ch10_s1_reproduction():
    log = fly("afonftsmc", "ch10-s1")
    e = log["pos"] - log["ref_pos"]
    rmse = np.sqrt((e**2).mean(0))
    assert log["termination"] == ""
    assert 0.085 * 0.7 < rmse[0] < 0.085 * 1.3 and rmse[1] < 0.004 and rmse[2] < 0.0005
    assert np.abs(e[log["t"] > 30.0]).max() < 0.005
    u1 = log["wrench"][:-1, 0]
    assert 4.6 < u1.min() and u1.max() < 5.2


@pytest.mark.slow
def test_t10_afonftsmc_ch10_s3():
    log = fly("afonftsmc", "ch10-s3", seed=0)
    assert log["termination"] == ""
    rmse = np.sqrt(((log["pos"] - log["ref_pos"]) ** 2).mean(0))
    assert rmse[0] < 0.025 and 0.15 < rmse[1] < 0.35 and rmse[2] < 0.02  # reference: 0.016-0.019, 0.26, 0.009
    assert 0.8 < log["pos_err"].max() < 1.5  # the y_d' step at 7 s: max |e_y| ~1.18 m


@pytest.mark.slow
def test_t11_fo_st_pid_smc_ch8_s1_iae():
    log = fly("fo-st-pid-smc", "ch8-s1")
    assert log["termination"] == ""
    iae = np.abs(log["pos"] - log["ref_pos"]).sum(0) * 1e-3
    book = np.array([0.6388, 0.6433, 0.6286])
    assert np.all(iae < 1.5 * book) and np.all(iae > book / 1.5)



# ------------------------------------------------------------------------------------------------ batching

def _stack_states(states):
    return State(**{f: np.stack([getattr(s, f) for s in states])
                    for f in ("pos", "vel", "euler", "euler_rate", "body_rate", "rotor_speeds")})


def _stack_refs(refs):
    return RefPoint(pos=np.stack([r.pos for r in refs]), vel=np.stack([r.vel for r in refs]),
                    acc=np.stack([r.acc for r in refs]), yaw=np.array([r.yaw for r in refs]),
                    yaw_rate=np.array([r.yaw_rate for r in refs]), yaw_acc=np.array([r.yaw_acc for r in refs]))


@pytest.mark.parametrize("preset", ["book", "realistic"])
@pytest.mark.parametrize("cid", FO_IDS)
def test_batch_of_three_equals_three_single_controllers(cid, preset):
    # One controller with n = 3 on three different plants, row 1 restarted (reset_rows) a third of the way in,
    # against three single controllers (row 1's re-created): wrench, internal state and diagnostics agree at every
    # step. The realistic preset at 10 ms drives the inversion limits and the mixer saturation flags (held
    # operators, frozen integrators) in some rows and not others.
    name, dt, steps = ("ch8-s1", 1e-3, 150) if preset == "book" else ("hover", 1e-2, 120)
    kw = {"gains": preset if preset == "realistic" else "book"}
    sc = scenarios.get(name)
    init = {"init_pos": [0.3, -0.3, 5.3], "init_euler": [0.14, -0.14, 0.2]} if preset == "realistic" else {}
    options = [dict(init), {**init, "plant_factors": {"m": 1.2}}, {**init, "plant_factors": {"ixx": 1.4, "m": 0.9}}]

    def make_sims():
        out = []
        for i, o in enumerate(options):
            out.append(DirectSim(SimConfig(scenario=sc, preset=preset, ctrl_dt=dt, sim_dt=sc.sim_dt, episode_s=100.0,
                                           randomization=None, wind=None, obs_noise=0.0), seed=i, options=o))
        return out

    sims_b, sims_s = make_sims(), make_sims()
    nominal = sims_b[0].nominal
    batched = baselines.make(cid, **kw)
    batched.reset(nominal, dt, 3)
    singles = [baselines.make(cid, **kw) for _ in range(3)]
    for c in singles:
        c.reset(nominal, dt)
    t0 = np.zeros(3)
    exercised = False
    for k in range(steps):
        if k == steps // 3:
            batched.reset_rows(np.array([False, True, False]))
            singles[1].reset(nominal, dt)
            t0[1] = sims_b[1].t
        ub = batched(np.array([s.t for s in sims_b]) - t0, _stack_states([s.observed_state() for s in sims_b]),
                     _stack_refs([s.reference() for s in sims_b]))
        us = np.stack([c(s.t - t0[i], s.observed_state(), s.reference())
                       for i, (c, s) in enumerate(zip(singles, sims_s, strict=True))])
        np.testing.assert_allclose(ub, us, rtol=0, atol=1e-9)
        np.testing.assert_allclose(batched.internal_state(), np.concatenate([c.internal_state() for c in singles]),
                                   rtol=0, atol=1e-9)
        for key, val in batched.diagnostics.items():
            np.testing.assert_allclose(np.asarray(val, float),
                                       np.stack([np.asarray(c.diagnostics[key], float) for c in singles]),
                                       rtol=0, atol=1e-9, err_msg=key)
        exercised |= bool(np.any(batched.diagnostics["sat"]) or np.any(batched.diagnostics["limited"]))
        for u, s in zip(ub, sims_b, strict=True):
            s.step(u)
        for u, s in zip(us, sims_s, strict=True):
            s.step(u)
    assert exercised == (preset == "realistic")  # the realistic runs did drive the limits and flags
