"""Tests of the Chapter 6-7 controllers (terminal.py, time_varying.py, feedback_linearization.py) and the
scenarios of quav_gym/scenarios/ch6_ch7.py.

Algebraic checks substitute each law into the control-oriented model (docs/controllers.md#control-oriented-model, the
controllers' ``BookModel``) and compare the closed-loop s' with the reaching law written out independently
from docs/controllers.md#ranftsmc and docs/controllers.md#gtvsmc. Closed-loop checks fly the public env +
ControllerPolicy path (tests/helpers.py). The book runs are 20-120 s at 1 kHz; the default tests fly shortened windows,
the full acceptance checks are ``slow``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import baselines
from agents.policies import ControllerPolicy
from baselines.base import internal_states
from baselines.common import BookModel, omega_r
from baselines.terminal import NFTSMC, RANFTSMC, nftsm_axis
from baselines.time_varying import GTVSMC
from quav_gym import dynamics as dyn
from quav_gym import metrics as M
from quav_gym import scenarios
from quav_gym.dynamics import State
from quav_gym.params import CH67_QUAV, apply_preset
from quav_gym.reference import RefPoint
from quav_gym.scenarios.ch3 import book_piecewise_reference
from quav_gym.scenarios.ch6_ch7 import RandomDragSchedule
from tests.helpers import fly, hover_offset_log

IDS = ("ranftsmc", "nftsmc", "fl", "gtvsmc", "ragtvsmc")
CH6_IDS = ("ranftsmc", "nftsmc", "fl")
CH7_IDS = ("gtvsmc", "ragtvsmc")
SCENARIOS = ("ch6-s1", "ch6-s2", "ch6-s3", "ch6-s4", "ch6-s5", "ch7-s1", "ch7-s2")
NOM = CH67_QUAV

# Table A.7 decoded (docs/controllers.md#ranftsmc-4), written out independently of the module: (b1, b2, c, h, Y, L, mu0,
# mu1, mu2).
_ATT = (8.7406, 0.4838, 11.7180, 0.5, 1.2, 1.0885, 0.0118, 6.2942e-4, 0.01)
_POS = (0.03, 0.8, 1.21, 0.5, 2.0, 5.0 / 3.0, 0.5, 0.001, 0.01)


def _state(rng: np.random.Generator, z0: float = 1.0) -> State:
    return State(pos=np.array([0.0, 0.0, z0]) + rng.uniform(-0.3, 0.3, 3), vel=rng.uniform(-0.3, 0.3, 3),
                 euler=rng.uniform(-0.2, 0.2, 3) + np.array([0.0, 0.0, 0.3]), euler_rate=rng.uniform(-0.5, 0.5, 3),
                 body_rate=np.zeros(3), rotor_speeds=rng.uniform(150.0, 250.0, 4))


def _ref(t: float, att: bool = False) -> RefPoint:
    a = None
    if att:
        a = np.array([0.1 * math.sin(0.5 * t), 0.1 * math.cos(0.5 * t), 0.05 * math.cos(0.5 * t),
                      -0.05 * math.sin(0.5 * t), -0.025 * math.sin(0.5 * t), -0.025 * math.cos(0.5 * t)])
    return RefPoint(pos=np.array([0.1 * t, 0.2, 1.0 + 0.05 * t]), vel=np.array([0.1, 0.0, 0.05]),
                    acc=np.array([0.02 * math.sin(t), -0.03, 0.01]), yaw=0.3 + 0.1 * math.sin(t),
                    yaw_rate=0.1 * math.cos(t), yaw_acc=-0.1 * math.sin(t), att=a)


def _mem(c) -> np.ndarray:
    """The (k,) memory of a single-vehicle controller (batched classes return (1, k) from internal_state)."""
    return internal_states(c)[0]


def _bvec(st: State) -> np.ndarray:
    e, ed, p, v = st.euler, st.euler_rate, st.pos, st.vel
    return np.array([e[0], ed[0], e[1], ed[1], e[2], ed[2], p[0], v[0], p[1], v[1], p[2], v[2]])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _nftsm_sdot_expected(e: float, ed: float, gains: tuple, h: float, xi: float) -> tuple[float, float]:
    """(s, s') of the NFTSM surface on the nominal model with K = h (estimates 0): (6.4) and (6.48)."""
    b1, b2, c, _h, y, lam = gains[:6]
    s = e + b1 * abs(e) ** y * np.sign(e) + b2 * abs(ed) ** lam * np.sign(ed)
    return s, -lam * b2 * abs(ed) ** (lam - 1) * (c * s + h * math.tanh(s / xi))


def _nftsm_sdot_actual(e: float, ed: float, edd: float, gains: tuple) -> float:
    b1, b2, _c, _h, y, lam = gains[:6]
    return ed + y * b1 * abs(e) ** (y - 1) * ed + lam * b2 * abs(ed) ** (lam - 1) * edd


def _fly_ise(log: dict, t_end: float | None = None) -> np.ndarray:
    """ISE (6.57) of x, y, z, phi, theta, psi over the log (filtered attitude reference).

    See docs/conventions.md#metrics.
    """
    n = len(log["t"]) - 1
    t = log["t"][:n]
    k = n if t_end is None else int(np.searchsorted(t, t_end))
    e = np.column_stack([log["pos"][:k] - log["ref_pos"][:k], M.attitude_error(log["euler"][:k], log["euler_ref"][:k])])
    return np.asarray(M.ise(t[:k], e))


# ------------------------------------------------------------------------------------------ registry
def test_registry_ids_and_config():
    for cid in IDS:
        assert cid in baselines.names()
        c = baselines.make(cid, NOM, 1e-3)
        assert c.name == cid
        size = {"ranftsmc": 22, "nftsmc": 22, "fl": 4, "gtvsmc": 20, "ragtvsmc": 20}[cid]
        assert _mem(c).shape == (size,) and np.all(_mem(c) == 0.0)
        assert _mem(type(c)()).shape == (size,)  # fixed size even before reset
    assert isinstance(baselines.make("nftsmc"), RANFTSMC) and isinstance(baselines.make("ragtvsmc"), GTVSMC)
    with pytest.raises(ValueError):
        RANFTSMC(preset="nope")
    with pytest.raises(ValueError):
        RANFTSMC(gains="ch4")
    with pytest.raises(ValueError):
        GTVSMC(surface_sign="minus")
    with pytest.raises(ValueError):
        GTVSMC(n=5.0, p=4.0)  # p - n + 1 = 0: the analytic solution of docs/controllers.md#gtvsmc-1 is undefined
    with pytest.raises(ValueError):
        baselines.make("fl", kp_pos=-1.0)


def test_ranftsmc_presets():
    book, sharp, repro, lit = RANFTSMC(preset="book"), RANFTSMC(), RANFTSMC(preset="repro"), RANFTSMC(preset="literal")
    assert book.preset == sharp.preset == "sharp"
    assert sharp.xi == repro.xi == 0.01 and lit.xi == 1.0
    assert sharp.pos_gains.h == lit.pos_gains.h == (0.5, 0.5, 0.5) and repro.pos_gains.h == (1.5, 1.5, 6.0)
    assert sharp.att_gains.h == repro.att_gains.h == (0.5, 0.5, 0.5)
    g = sharp.pos_gains
    assert (g.b1, g.b2, g.c, g.upsilon, g.lam, g.mu) == (_POS[0], _POS[1], _POS[2], _POS[4], _POS[5], _POS[6:])
    g = sharp.att_gains
    assert (g.b1, g.b2, g.c, g.upsilon, g.lam, g.mu) == (_ATT[0], _ATT[1], _ATT[2], _ATT[4], _ATT[5], _ATT[6:])
    # Default realistic gain set = book (no documented realistic set).
    r = RANFTSMC(gains="realistic")
    assert r.pos_gains == sharp.pos_gains and r.att_gains == sharp.att_gains


def test_nftsm_axis_matches_spec_reference_code():
    """The module's law against the vectorised reference code of docs/controllers.md#ranftsmc (written out here)."""
    rng = np.random.default_rng(3)
    ctrl = RANFTSMC()
    for gains, g in ((_POS, ctrl.pos_gains), (_ATT, ctrl.att_gains)):
        b1, b2, c, h, y, lam, mu0, mu1, mu2 = gains
        for _ in range(20):
            e, de, dd = rng.normal(0, 0.5, 3), rng.normal(0, 0.5, 3), rng.normal(0, 1, 3)
            ahat = np.abs(rng.normal(0, 0.3, (3, 3)))
            e[0], de[1] = 0.0, 0.0  # exact zeros: 0^a = 0, no NaN
            s = e + b1 * np.abs(e) ** y * np.sign(e) + b2 * np.abs(de) ** lam * np.sign(de)
            k = ahat[:, 0] + ahat[:, 1] * np.abs(e) + ahat[:, 2] * np.abs(de) + h
            v = (dd - np.abs(de) ** (2 - lam) * np.sign(de) * (1 + y * b1 * np.abs(e) ** (y - 1)) / (lam * b2)
                 - c * s - k * np.tanh(s / 0.01))
            w = np.abs(de) ** (lam - 1)
            abs_s = np.abs(s)
            adot = np.stack([mu0 * abs_s * w, mu1 * abs_s * np.abs(e) * w, mu2 * abs_s * np.abs(de) ** lam], 1)
            v2, s2, adot2 = nftsm_axis(e, de, dd, g, np.full(3, h), ahat, "tanh", 0.01)
            np.testing.assert_allclose(v2, v, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(s2, s, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(adot2, adot, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("cid", ["ranftsmc", "nftsmc"])
@pytest.mark.parametrize("preset", ["sharp", "literal"])
def test_ranftsmc_closed_loop_sliding_dynamics(cid, preset):
    """Substituting the law into the control-oriented model gives s' = -L b2 |e'|^(L-1) (c s + h tanh(s/xi))
    on every axis at the first call (estimates 0; filter at (phi_d, 0, 0))."""
    rng = np.random.default_rng(7)
    xi = 0.01 if preset == "sharp" else 1.0
    mdl = BookModel.from_params(NOM)
    for _ in range(5):
        st, ref = _state(rng), _ref(0.4)
        c = baselines.make(cid, NOM, 1e-3, preset=preset)
        u = c(0.0, st, ref)
        x = _bvec(st)
        # Position: e'' = rho x' + V - r'' with V of the law (before the inversion).
        v = c.diagnostics["v"]
        e, ed = st.pos - ref.pos, st.vel - ref.vel
        edd = mdl.position_drift(x) + v - ref.acc
        for i in range(3):
            s, want = _nftsm_sdot_expected(e[i], ed[i], _POS, 0.5, xi)
            assert c.diagnostics["s"][i] == pytest.approx(s, rel=1e-12, abs=1e-14)
            assert _nftsm_sdot_actual(e[i], ed[i], edd[i], _POS) == pytest.approx(want, rel=1e-9, abs=1e-12)
        # Attitude: e'' = f(X) + b u - r''; at the first call the filtered reference is (phi_d, 0, 0).
        raw = c.diagnostics["att_ref_raw"]
        acc = mdl.attitude_drift(x, float(omega_r(st.rotor_speeds))) + np.array([mdl.b1, mdl.b2, mdl.b3]) * u[1:]
        ea = np.array([st.euler[0] - raw[0], st.euler[1] - raw[1], _wrap(st.euler[2] - ref.yaw)])
        eda = st.euler_rate - np.array([0.0, 0.0, ref.yaw_rate])
        edda = acc - np.array([0.0, 0.0, ref.yaw_acc])
        np.testing.assert_allclose(c.diagnostics["att_ref"][:2], raw[:2], rtol=0, atol=0)
        for i in range(3):
            s, want = _nftsm_sdot_expected(ea[i], eda[i], _ATT, 0.5, xi)
            assert c.diagnostics["s"][3 + i] == pytest.approx(s, rel=1e-12, abs=1e-14)
            assert _nftsm_sdot_actual(ea[i], eda[i], edda[i], _ATT) == pytest.approx(want, rel=1e-9, abs=1e-10)


def test_ranftsmc_adaptation_and_nftsmc_equivalence():
    """Estimates integrate (6.22)-(6.24) and never decrease; NFTSMC equals RANFTSMC with mu = 0.

    See docs/controllers.md#nftsmc-1.
    """
    rng = np.random.default_rng(11)
    states = [_state(rng) for _ in range(30)]
    r = baselines.make("ranftsmc", NOM, 1e-3)
    n = baselines.make("nftsmc", NOM, 1e-3)
    no_mu = (0.0, 0.0, 0.0)
    r0 = RANFTSMC(pos_gains=replace(r.pos_gains, mu=no_mu), att_gains=replace(r.att_gains, mu=no_mu))
    r0.reset(NOM, 1e-3)
    prev = _mem(r)[:18]
    for k, st in enumerate(states):
        t = k * 1e-3
        u_r, u_n, u_0 = r(t, st, _ref(t)), n(t, st, _ref(t)), r0(t, st, _ref(t))
        np.testing.assert_array_equal(u_n, u_0)
        est = _mem(r)[:18]
        assert np.all(est >= prev) and np.all(np.isfinite(u_r))
        # One explicit Euler step of (6.22)-(6.24) with this call's s and errors (position axes).
        e, de, sp = np.abs(st.pos - _ref(t).pos), np.abs(st.vel - _ref(t).vel), np.abs(r.diagnostics["s"][:3])
        lam = _POS[5]
        adot = np.column_stack([_POS[6] * sp * de ** (lam - 1), _POS[7] * sp * e * de ** (lam - 1),
                                _POS[8] * sp * de**lam])
        np.testing.assert_allclose(est[:9] - prev[:9], 1e-3 * adot.ravel(), rtol=1e-9, atol=1e-15)
        prev = est
    assert np.all(_mem(n)[:18] == 0.0) and np.any(_mem(r)[:18] > 0.0)
    # Known-bound variant: K = a0 + h.
    nk = NFTSMC(a_known_pos=(1.0, 0.0, 0.0))
    nk.reset(NOM, 1e-3)
    assert _mem(nk)[0] == 1.0 and _mem(nk)[3] == 1.0


@pytest.mark.parametrize("cid", ["gtvsmc", "ragtvsmc"])
def test_gtvsmc_closed_loop_sliding_dynamics(cid):
    """With the law substituted, s' = -K s - (a0 + a1|e| + a2|e'| + eta) tanh(s / 0.01) on all four channels,
    for lambda = n / (t_f - t) (t = 0.7 s) and in the clipped region (t = 1.9 s > t_f - delta = 1.8 s)."""
    rng = np.random.default_rng(5)
    mdl = BookModel.from_params(NOM)
    for t1 in (0.7, 1.9, 2.5):
        c = baselines.make(cid, NOM, 1e-3)
        st0 = _state(rng)
        c(0.0, st0, _ref(0.0, att=True))
        a_lat = c.diagnostics["A"].copy()
        c(0.3, _state(rng), _ref(0.3, att=True))  # s != 0 here: RAGTVSMC's estimates move
        ahat = _mem(c)[:12].reshape(4, 3).copy()  # the estimates the next call uses
        st, ref = _state(rng), _ref(t1, att=True)
        u = c(t1, st, ref)
        np.testing.assert_array_equal(c.diagnostics["A"], a_lat)  # latched once
        x = _bvec(st)
        acc = mdl.attitude_drift(x, float(omega_r(st.rotor_speeds))) + np.array([mdl.b1, mdl.b2, mdl.b3]) * u[1:]
        zdd = math.cos(x[0]) * math.cos(x[2]) * u[0] / NOM.m - NOM.g + mdl.rho_z * x[11]
        att = ref.att
        e = np.array([x[0] - att[0], x[2] - att[1], _wrap(x[4] - ref.yaw), x[10] - ref.pos[2]])
        ed = np.array([x[1] - att[2], x[3] - att[3], x[5] - ref.yaw_rate, x[11] - ref.vel[2]])
        edd = np.array([acc[0] - att[4], acc[1] - att[5], acc[2] - ref.yaw_acc, zdd - ref.acc[2]])
        n, p, tf, K = 5.0, 5.0, 2.0, 120.0
        if t1 < tf - 0.2:
            lam, dlam = n / (tf - t1), n / (tf - t1) ** 2
        else:
            lam, dlam = n / 0.2, 0.0
        r = max(tf - t1, 0.0) / tf
        ups, dups = a_lat * r**p, -a_lat * p / tf * r ** (p - 1)
        s = ed + lam * e - ups
        np.testing.assert_allclose(c.diagnostics["s"], s, rtol=1e-12, atol=1e-12)
        if cid == "ragtvsmc":
            assert np.all(ahat > 0.0)
        else:
            assert np.all(ahat == 0.0)
        bound = ahat[:, 0] + ahat[:, 1] * np.abs(e) + ahat[:, 2] * np.abs(ed) + 0.5
        sdot = edd + lam * ed + dlam * e - dups
        np.testing.assert_allclose(sdot, -K * s - bound * np.tanh(s / 0.01), rtol=1e-9, atol=1e-8)


@pytest.mark.parametrize("att", [True, False])
def test_gtvsmc_no_reaching_phase(att):
    """Check 9: A_j latched on the first call makes s_j(0) = 0 to 1e-12, with the direct attitude reference
    (book scenarios) and with the [ours] x/y outer loop (hover, default task); reset clears the latch."""
    rng = np.random.default_rng(2)
    for cid in CH7_IDS:
        c = baselines.make(cid, NOM, 1e-3)
        for _ in range(3):
            st = _state(rng)
            c(0.0, st, _ref(0.0, att=att))
            assert c.diagnostics["xy_loop"] is (not att)
            np.testing.assert_allclose(c.diagnostics["s"], 0.0, atol=1e-12)
            a0 = c.diagnostics["A"].copy()
            c(1e-3, _state(rng), _ref(1e-3, att=att))
            np.testing.assert_array_equal(c.diagnostics["A"], a0)
            c.reset(NOM, 1e-3)
            assert np.all(_mem(c) == 0.0)


def test_gtvsmc_predefined_time_nominal_solution():
    """On the nominal model (level, no disturbance) the z error follows the analytic solution of the surface,
    e(t) = C (t_f - t)^n - A (t_f - t)^(p+1) / (t_f^p (p - n + 1)), and reaches e(t_f) ~ 0 (check 9)."""
    plant = apply_preset(NOM, "book").to_array()
    ctrl = baselines.make("gtvsmc", NOM, 1e-3)
    ref = RefPoint(pos=np.array([0.0, 0.0, 1.0]), vel=np.zeros(3), acc=np.zeros(3), att=np.zeros(6))
    x = dyn.initial_state((0.0, 0.0, 0.0))
    e0 = None
    errs, ts = [], []
    for k in range(2200):
        t = k * 1e-3
        st = State.from_vector(x)
        u = ctrl(t, st, ref)
        if e0 is None:
            e0 = np.array([0.0, 0.0, 0.0, st.pos[2] - 1.0])
        errs.append(st.pos[2] - 1.0)
        ts.append(t)
        dyn.step_1(x, u, np.zeros((1, 3)), np.zeros(6), plant, 1e-3)
    errs, ts = np.array(errs), np.array(ts)
    nominal = np.array([ctrl.nominal_error(t, e0)[3] for t in ts])
    mask = ts < 1.8  # exact solution only before the gain is clipped at t_f - delta
    assert np.max(np.abs(errs[mask] - nominal[mask])) < 2e-3  # drag and ZOH are the only differences
    assert abs(errs[ts.searchsorted(2.0)]) < 1e-3
    assert np.max(np.abs(errs[ts > 2.05])) < 1e-4


@pytest.mark.parametrize("cid", IDS)
def test_nonsingular_on_reference(cid):
    """Check 2 (and 1): finite outputs at e = e' = 0 and at e = e' = 1e-12; on the reference at rest the wrench
    is the hover wrench (u1 = m g = 7.2594 N for m = 0.74 kg, zero torques)."""
    z = 1.0
    att = cid in CH7_IDS
    ref = RefPoint(pos=np.array([0.0, 0.0, z]), vel=np.zeros(3), acc=np.zeros(3), att=np.zeros(6) if att else None)
    for off in (0.0, 1e-12):
        c = baselines.make(cid, NOM, 1e-3)
        st = State(pos=np.array([off, off, z + off]), vel=np.full(3, off), euler=np.full(3, off),
                   euler_rate=np.full(3, off), body_rate=np.zeros(3), rotor_speeds=np.zeros(4))
        for k in range(3):
            u = c(k * 1e-3, st, ref)
            assert np.all(np.isfinite(u)) and np.all(np.isfinite(_mem(c)))
        if off == 0.0:
            np.testing.assert_allclose(u, [NOM.m * NOM.g, 0.0, 0.0, 0.0], atol=1e-12)
            assert u[0] == pytest.approx(7.2594, abs=5e-5)


def test_fl_closed_loop_is_linear():
    """FL: on the nominal model e'' = -k_d e' - k_p e with (4, 4) position and (100, 20) attitude.

    See docs/controllers.md#fl.
    """
    rng = np.random.default_rng(9)
    mdl = BookModel.from_params(NOM)
    for _ in range(5):
        st, ref = _state(rng), _ref(0.3)
        c = baselines.make("fl", NOM, 1e-3)
        u = c(0.0, st, ref)
        x = _bvec(st)
        e, ed = st.pos - ref.pos, st.vel - ref.vel
        np.testing.assert_allclose(mdl.position_drift(x) + c.diagnostics["v"] - ref.acc, -4 * ed - 4 * e, atol=1e-12)
        raw = c.diagnostics["att_ref_raw"]
        acc = mdl.attitude_drift(x, float(omega_r(st.rotor_speeds))) + np.array([mdl.b1, mdl.b2, mdl.b3]) * u[1:]
        ea = np.array([st.euler[0] - raw[0], st.euler[1] - raw[1], _wrap(st.euler[2] - ref.yaw)])
        eda = st.euler_rate - np.array([0.0, 0.0, ref.yaw_rate])
        np.testing.assert_allclose(acc - np.array([0, 0, ref.yaw_acc]), -20 * eda - 100 * ea, atol=1e-9)


@pytest.mark.parametrize("cid", IDS)
def test_reset_repeats_outputs_exactly(cid):
    rng = np.random.default_rng(4)
    states = [_state(rng) for _ in range(40)]
    c = baselines.make(cid, NOM, 1e-3)
    runs = []
    for _ in range(2):
        c.reset(NOM, 1e-3)
        out = [np.concatenate([c(k * 1e-3, st, _ref(k * 1e-3)), _mem(c)]) for k, st in enumerate(states)]
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.all(np.isfinite(runs[0]))


def test_realistic_preset_freezes_adaptation():
    """With limited actuators the estimates stop while the inversion is limited or the channel saturates."""
    real = apply_preset(NOM, "realistic").replace(k_trans=NOM.k_trans)
    far = State(pos=np.array([30.0, 0.0, 1.0]), vel=np.array([1.0, 0.5, 0.5]), euler=np.array([0.0, 0.0, 3.0]),
                euler_rate=np.array([0.0, 0.0, 5.0]), body_rate=np.zeros(3), rotor_speeds=np.full(4, 200.0))
    ref = RefPoint(pos=np.array([0.0, 0.0, 1.0]), vel=np.zeros(3), acc=np.zeros(3))
    for cid in ("ranftsmc", "ragtvsmc"):
        c = baselines.make(cid, real, 1e-3)
        for k in range(5):
            c(k * 1e-3, far, ref)
        assert c.diagnostics["limited"] and c.diagnostics["sat_flags"] != 0
        est = _mem(c)
        if cid == "ranftsmc":
            assert np.all(est[:9] == 0.0)  # position estimates frozen (tilt-limited inversion)
            assert np.all(est[15:18] == 0.0)  # yaw estimates frozen (yaw torque saturated)
        else:
            assert np.all(est[6:9] == 0.0)  # psi estimates frozen (yaw torque saturated)
        c2 = baselines.make(cid, NOM, 1e-3)  # ideal actuators: never frozen
        for k in range(5):
            c2(k * 1e-3, far, ref)
        assert np.any(_mem(c2)[:9] > 0.0)


def _stack_states(sts: list[State]) -> State:
    return State(**{f: np.stack([getattr(st, f) for st in sts])
                    for f in ("pos", "vel", "euler", "euler_rate", "body_rate", "rotor_speeds")})


def _stack_refs(refs: list[RefPoint]) -> RefPoint:
    return RefPoint(pos=np.stack([r.pos for r in refs]), vel=np.stack([r.vel for r in refs]),
                    acc=np.stack([r.acc for r in refs]), yaw=np.array([r.yaw for r in refs]),
                    yaw_rate=np.array([r.yaw_rate for r in refs]), yaw_acc=np.array([r.yaw_acc for r in refs]),
                    att=None if refs[0].att is None else np.stack([r.att for r in refs]))


@pytest.mark.parametrize("cid,att,preset", [("ranftsmc", False, "realistic"), ("nftsmc", False, "book"),
                                            ("gtvsmc", True, "book"), ("ragtvsmc", False, "realistic"),
                                            ("ragtvsmc", True, "realistic")])
def test_batched_equals_single_with_row_clocks_and_row_reset(cid, att, preset):
    """One batched controller (n = 3, rows in different episodes: per-row clocks around t_f - delta, row 1
    restarted mid-run by reset_rows) equals three single controllers to 1e-9: wrench, memory, diagnostics."""
    params = NOM if preset == "book" else apply_preset(NOM, "realistic").replace(k_trans=NOM.k_trans)
    rng = np.random.default_rng(21)
    n, dt, steps, restart = 3, 1e-3, 30, 12
    singles = [baselines.make(cid, params, dt) for _ in range(n)]
    batch = baselines.make(cid)
    batch.reset(params, dt, n)
    t0 = np.array([0.0, 1.79, 2.3])  # row 2 starts past t_f: lambda clipped, Upsilon = 0
    steps_i = np.zeros(n, dtype=int)
    for k in range(steps):
        if k == restart:
            singles[1].reset(params, dt)
            batch.reset_rows(np.array([False, True, False]))
            steps_i[1], t0[1] = 0, 0.0
        sts = [_state(rng) for _ in range(n)]
        if preset == "realistic":
            sts[0] = replace(sts[0], pos=sts[0].pos + np.array([30.0, 0.0, 0.0]))  # limited inversion
        ts = t0 + steps_i * dt
        refs = [_ref(float(ts[i]), att=att) for i in range(n)]
        u_s = np.array([singles[i](float(ts[i]), sts[i], refs[i]) for i in range(n)])
        u_b = batch(ts, _stack_states(sts), _stack_refs(refs))
        np.testing.assert_allclose(u_b, u_s, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(batch.internal_state(), np.stack([_mem(c) for c in singles]), rtol=1e-9,
                                   atol=1e-12)
        for key, val in batch.diagnostics.items():
            want = np.stack([np.asarray(c.diagnostics[key], dtype=np.float64) for c in singles])
            np.testing.assert_allclose(np.asarray(val, dtype=np.float64), want, rtol=1e-9, atol=1e-12, err_msg=key)
        steps_i += 1


def test_gtvsmc_batched_time_helpers():
    """gain / upsilon / nominal_error take one time per row; single-vehicle shapes are unchanged."""
    c = baselines.make("gtvsmc")
    c.reset(NOM, 1e-3, 2)
    c.A[:] = [[0.1, 0.2, 0.3, 0.4], [-0.4, 0.3, -0.2, 0.1]]
    lam, dlam = c.gain(np.array([0.5, 1.9]))
    assert lam.shape == dlam.shape == (2, 4)
    np.testing.assert_allclose(lam[:, 0], [5.0 / 1.5, 5.0 / 0.2])
    np.testing.assert_allclose(dlam[:, 0], [5.0 / 1.5**2, 0.0])
    assert c.gain(0.5)[0].shape == (4,)
    ups, _ = c.upsilon(np.array([1.0, 3.0]))
    np.testing.assert_allclose(ups, [c.A[0] * 0.5**5, np.zeros(4)])
    e0 = np.array([[0.0, 0.0, 0.0, -1.0], [0.0, 0.0, 0.0, 0.5]])
    np.testing.assert_allclose(c.nominal_error(np.zeros(2), e0), e0, atol=1e-12)
    one = baselines.make("gtvsmc", NOM, 1e-3)
    assert one.nominal_error(0.3, np.zeros(4)).shape == (4,)


# ------------------------------------------------------------------------------------------ scenarios
def test_scenario_fields():
    for name in SCENARIOS:
        sc = scenarios.get(name)
        assert sc.name == name and sc.preset == "book" and sc.nominal == CH67_QUAV
        assert sc.ctrl_dt == sc.sim_dt == 1e-3 and not sc.strict_termination
        assert sc.chapter == (6 if name.startswith("ch6") else 7)
        assert all(c in baselines.names() for c in sc.controllers)
    assert [scenarios.get(n).duration for n in SCENARIOS] == [60, 40, 80, 80, 120, 20, 20]
    assert scenarios.get("ch6-s4").obs_noise == 0.005 and scenarios.get("ch7-s2").obs_noise == 0.001
    assert scenarios.get("ch6-s3").obs_noise == 0.0 and scenarios.get("ch7-s1").obs_noise == 0.0
    assert dict(scenarios.get("ch6-s5").plant_factors) == {"m": 0.5, "ixx": 0.5, "iyy": 0.5, "izz": 0.5,
                                                           "k_trans": 0.5, "k_rot": 0.5}
    assert scenarios.get("ch6-s2").init.pos == (0.0, 0.0, 1.5)
    for n in ("ch6-s3", "ch6-s4", "ch6-s5"):
        assert scenarios.get(n).init.pos == (0.5, 0.5, 0.5) and scenarios.get(n).init.euler == (0.0, 0.0, 0.5)


def test_scenario_references():
    s1 = scenarios.get("ch6-s1").reference
    assert np.allclose(s1(0).pos, [0.6, 0.6, 0.6]) and s1(0).yaw == 0.5
    assert np.allclose(s1(15).pos, [0.3, 0.6, 0.6]) and np.allclose(s1(25).pos, [0.3, 0.3, 0.6])
    assert np.allclose(s1(35).pos, [0.6, 0.3, 0.6]) and np.allclose(s1(45).pos, [0.6, 0.6, 0.6])
    assert np.allclose(s1(55).pos, [0.6, 0.6, 0.0]) and s1(55).yaw == 0.0
    s2 = scenarios.get("ch6-s2").reference
    for t in (0.0, 7.0, 33.0):
        w = math.pi / 20
        np.testing.assert_allclose(s2(t).pos, [0.5 * math.cos(w * t), 0.5 * math.sin(w * t), 2 - 0.5 * math.cos(w * t)])
        np.testing.assert_allclose(s2(t).acc, [-0.5 * w * w * math.cos(w * t), -0.5 * w * w * math.sin(w * t),
                                               0.5 * w * w * math.cos(w * t)], atol=1e-15)
    shared = book_piecewise_reference(0.0)
    for name in ("ch6-s3", "ch6-s4"):
        r = scenarios.get(name).reference
        for t in np.linspace(0, 80, 41):
            a, b = r(t), shared(t)
            np.testing.assert_array_equal(a.pos, b.pos)
            assert a.yaw == 0.0 and a.att is None
    # docs/tasks.md#shared-piecewise-reference: with the book's assignment the 0.5 m initial error lies in y.
    assert r(0.0).pos[0] == pytest.approx(0.5) and r(0.0).pos[1] == pytest.approx(0.0)
    s5 = scenarios.get("ch6-s5").reference
    assert np.allclose(s5(54.9).pos, [0, 0, 0.7]) and np.allclose(s5(90).pos, [0.3 * math.cos(15 * math.pi),
                                                                               0.3 * math.sin(15 * math.pi), 0.8])
    assert s5(10).pos[2] == 0.5
    r7 = scenarios.get("ch7-s1").reference
    for t in (0.0, 3.0):
        p = r7(t)
        np.testing.assert_allclose(p.att, [0.1 * math.sin(0.5 * t), 0.1 * math.cos(0.5 * t), 0.05 * math.cos(0.5 * t),
                                           -0.05 * math.sin(0.5 * t), -0.025 * math.sin(0.5 * t),
                                           -0.025 * math.cos(0.5 * t)], atol=1e-15)
        assert p.pos[2] == 1.0 and p.yaw == 0.5


def test_scenario_disturbances():
    d2 = scenarios.get("ch6-s2").disturbance
    np.testing.assert_array_equal(d2(4.9), np.zeros(6))
    np.testing.assert_array_equal(d2(12.0), [1, 0, 0, 1, 0, 0])
    np.testing.assert_array_equal(d2(39.0), np.ones(6))
    d3 = scenarios.get("ch6-s3").disturbance
    t = 20.0
    gust = -(0.8 * math.sin(0.1013 * t - 3.0403) + 0.4 * math.sin(0.4488 * t - 13.464)
             + 0.08 * math.sin(1.5708 * t - 15 * math.pi) + 0.056 * math.sin(0.2856 * t - 8.568))
    np.testing.assert_allclose(d3(t), [gust, 0.5 * math.sin(8) + 0.5 * math.cos(14), 0.5 * math.cos(14),
                                       0.5 * math.cos(8), 0.5 * math.sin(10), 0.5 * math.sin(14)], rtol=1e-12)
    assert d3(9.0)[0] == 0.0 and d3(31.0)[0] == 0.0 and d3(51.0)[1] == 0.0
    assert abs(d3(29.999)[0]) < 0.01  # the four phases align at t = 30 s
    d5 = scenarios.get("ch6-s5").disturbance
    np.testing.assert_allclose(d5(60.0)[2:], [0.5 * math.cos(42) + 0.7 * math.sin(18), 0.5 * math.cos(24) + 1,
                                              0.5 * math.sin(30) + 1, 0.5 * math.sin(42) + 1], rtol=1e-12)
    # Ch. 7: Gaussian, held 0.1 s, on z, phi, theta, psi only, reproducible from the generator.
    d7 = scenarios.get("ch7-s1").disturbance
    d7.reset(np.random.default_rng(1))
    a = np.array([d7(k * 1e-3) for k in range(2000)])
    assert np.all(a[:, :2] == 0.0)
    assert np.all(a[:100] == a[0]) and np.any(a[100] != a[99])
    assert 0.3 < a[::100, 2:].std() < 0.7
    d7.reset(np.random.default_rng(1))
    np.testing.assert_array_equal([d7(k * 1e-3) for k in range(2000)], a)


def test_random_drag_schedule():
    plant = apply_preset(NOM, "book")
    sched = scenarios.get("ch7-s1").param_schedule
    assert isinstance(sched, RandomDragSchedule)
    sched.reset(plant, np.random.default_rng(3))
    ps = [sched(k * 1e-3) for k in range(3000)]
    f = np.array([np.r_[p.k_trans, p.k_rot] for p in ps]) / np.r_[plant.k_trans, plant.k_rot]
    assert np.all(f >= 0.0) and np.all(f[:100] == f[0]) and np.any(f[100] != f[99])
    assert 0.15 < f[::100].std() < 0.45 and abs(f[::100].mean() - 1.0) < 0.15
    assert all(p.m == plant.m and p.ixx == plant.ixx for p in ps)
    sched.reset(plant, np.random.default_rng(3))
    assert [sched(k * 1e-3) for k in range(0, 3000, 50)] == ps[::50]
    sched.reset(plant, np.random.default_rng(4))
    assert sched(0.0) != ps[0]


# ------------------------------------------------------------------------------------------ closed loop
@pytest.mark.parametrize("cid", IDS)
def test_hover_from_offset(cid):
    """Every id holds hover from a 0.5 m / 0.2 rad offset in calm air on the full realistic model at 10 ms
    (ranftsmc with its default ``sharp`` preset; Ch. 7 ids with the [ours] x/y loop, docs/controllers.md#gtvsmc-8)."""
    log = hover_offset_log(cid, seconds=10.0, ctrl_dt=0.01)
    assert log["termination"] == ""
    assert np.all(np.isfinite(log["pos"])) and np.all(np.isfinite(log["wrench"]))
    assert log["pos_err"][0] == pytest.approx(0.5, abs=1e-6)
    assert log["pos_err"][-1] < 0.05
    assert abs(_wrap(log["euler"][-1][2])) < 0.05


def test_env_reset_repeats_episode():
    """Same seed -> identical episode (random disturbance and drag of ch7-s1); another seed differs."""
    logs = [fly("ragtvsmc", "ch7-s1", seed=s, episode_s=0.5) for s in (3, 3, 4)]
    for key in ("pos", "euler", "wrench"):
        np.testing.assert_array_equal(logs[0][key], logs[1][key])
    assert not np.array_equal(logs[0]["wrench"], logs[2]["wrench"])


@pytest.mark.parametrize("cid", CH6_IDS)
def test_ch6_s2_window(cid):
    """The first 8 s of ch6-s2 (0.5 m initial x error, d_x step at 5 s). With ``repro`` (filter from zero, as
    in docs/controllers.md#ranftsmc) ISE_x reaches check 4's band [0.10, 0.17] (the x transient is over by 3 s) and |e|
    < 2 cm after the step onset; every id tracks without crashing with an RMSE bound from section 10.1's S2 rows."""
    kw = {"preset": "repro", "filter_init": "zero"} if cid == "ranftsmc" else {}
    log = fly(cid, "ch6-s2", episode_s=8.0, controller_kwargs=kw)
    assert log["termination"] == "" and np.all(np.isfinite(log["pos"]))
    ise = _fly_ise(log)
    t = log["t"]
    err = log["pos_err"]
    if cid == "ranftsmc":
        assert 0.10 <= ise[0] <= 0.17
        assert ise[1] < 5e-3 and ise[2] < 5e-3
        assert np.max(err[t > 5.0]) < 0.02
    # FL and nftsmc (K = h = 0.5) do not reject the 1 m/s^2 x step: the offset grows to ~0.25 m by 8 s (reference:
    # ~0.30 m steady for `sharp`); measured RMSE 0.128 (repro), 0.19-0.20 (others).
    assert M.rmse_3d(log["pos"], log["ref_pos"]) < (0.15 if cid == "ranftsmc" else 0.3)
    assert np.max(err[t > 3.0]) < (0.02 if cid == "ranftsmc" else 0.4)


@pytest.mark.parametrize("cid", CH7_IDS)
def test_ch7_s1_window(cid):
    """The first 4 s of ch7-s1: the four channels converge at the predefined time t_f = 2 s and stay within
    1e-3 under the N(0, 0.5^2) disturbances and random drag (check 9)."""
    log = fly(cid, "ch7-s1", episode_s=4.0, seed=0)
    assert log["termination"] == ""
    n = len(log["t"]) - 1
    t = log["t"][:n]
    e = np.column_stack([M.attitude_error(log["euler"][:n], log["euler_ref"][:n]),
                         log["pos"][:n, 2] - log["ref_pos"][:n, 2]])
    k = int(np.searchsorted(t, 2.0))
    assert np.all(np.abs(e[k]) < 1e-3)
    assert np.all(np.abs(e[t > 2.5]) < 1e-3)
    assert np.abs(e[0]).max() > 0.4  # psi_d = 0.5 rad and z_d = 1 m start far away
    assert np.max(np.abs(log["wrench"][:n, 0])) < 20.0  # docs/controllers.md#ragtvsmc-2: max u1 = 13 N at t = 0


def test_ch7_printed_surface_sign_diverges():
    """Check 9 negative test: the printed n / (t - t_f) surface diverges before t_f (docs/controllers.md#gtvsmc-1)."""
    log = fly("gtvsmc", "ch7-s1", episode_s=1.8, controller_kwargs={"surface_sign": "printed"})
    assert log["termination"] != "" or np.nanmax(np.abs(log["pos"][:, 2] - 1.0)) > 5.0


# ------------------------------------------------------------------------------ acceptance checks (slow)
def _fly_memory(cid: str, scenario: str, controller_kwargs: dict | None = None, seed: int = 0,
                **env_kwargs) -> dict:
    """Like ``fly`` but also records the controller's internal state and sliding variables every step."""
    env = gym.make("QuavWind-v0", scenario=scenario, **env_kwargs)
    pol = ControllerPolicy(cid, env, **(controller_kwargs or {}))
    obs, info = env.reset(seed=seed)
    rec: dict[str, list] = {k: [] for k in ("t", "pos", "ref_pos", "euler", "att_ref", "wrench", "mem", "s")}
    start, term = True, ""
    while True:
        a, _ = pol.predict(obs, episode_start=np.array([start]))
        start = False
        ctrl = pol.controller
        rec["t"].append(info["t"])
        rec["pos"].append(info["ref_pos"] + info["pos_error"])
        rec["ref_pos"].append(info["ref_pos"])
        rec["euler"].append(info["euler"])
        rec["att_ref"].append(np.asarray(ctrl.diagnostics["att_ref"]).reshape(-1))
        rec["mem"].append(internal_states(ctrl).reshape(-1))
        rec["s"].append(np.asarray(ctrl.diagnostics.get("s", np.zeros(1))).reshape(-1))
        obs, _, terminated, truncated, info = env.step(a)
        rec["wrench"].append(info["wrench"])
        if terminated or truncated:
            term = info["termination"] if terminated else ""
            break
    env.close()
    out = {k: np.array(v) for k, v in rec.items()}
    out["termination"] = term
    out["pos_err"] = np.linalg.norm(out["pos"] - out["ref_pos"], axis=1)
    e = np.column_stack([out["pos"] - out["ref_pos"], M.attitude_error(out["euler"], out["att_ref"])])
    out["ise"] = np.asarray(M.ise(out["t"], e))
    return out


@pytest.mark.slow
def test_check3_s1_square_sharp():
    """Check 3 (S1, ``sharp``): hover inputs (7.259 N, 0, 0, 0), < 1 mm within 3 s of each waypoint step,
    estimates constant at the end."""
    log = _fly_memory("ranftsmc", "ch6-s1", {"filter_init": "zero"})
    t, u = log["t"], log["wrench"]
    assert log["termination"] == ""
    last = u[t >= 59.0].mean(axis=0)
    assert last[0] == pytest.approx(7.259, abs=0.02)
    assert abs(last[1]) <= 0.01 and abs(last[2]) <= 0.01 and abs(last[3]) <= 1e-3
    edges = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0)
    for a, b in itertools.pairwise(edges):
        window = (t >= a + 3.0) & (t < b)
        assert np.max(log["pos_err"][window]) < 1e-3, f"step at {a} s"
    est = log["mem"][:, :18]
    assert np.all(np.diff(est, axis=0) >= 0.0)
    k59 = int(np.searchsorted(t, 59.0))
    assert np.max(est[-1] - est[k59]) / (t[-1] - t[k59]) < 1e-4


@pytest.mark.slow
def test_check4_s2_table_6_1():
    """Check 4 (S2, ``repro``, z(0) = z_d(0), filter from zero): the Table 6.1 ISE bands, RANFTSMC below FL on
    every position axis and |e| < 2 cm after every step onset."""
    r = _fly_memory("ranftsmc", "ch6-s2", {"preset": "repro", "filter_init": "zero"})
    f = _fly_memory("fl", "ch6-s2", {"filter_init": "zero"})
    ise = r["ise"]
    assert 0.10 <= ise[0] <= 0.17 and ise[1] < 5e-3 and ise[2] < 5e-3
    assert 1e-3 <= ise[3] <= 6e-3 and 8e-4 <= ise[4] <= 4e-3 and 0.02 <= ise[5] <= 0.2
    assert np.all(ise[:3] < f["ise"][:3])
    assert np.max(r["pos_err"][r["t"] >= 5.0]) < 0.02


@pytest.mark.slow
def test_check5_check6_s3_s4():
    """Checks 5-6 (S3 and S4, ``repro``) with the x/y bounds swapped: ISE_y < 0.2, ISE_x < 5e-3,
    ISE_z < 0.2; < 5 mm over the last 5 s; with sigma = 0.005 noise the large position ISEs stay within 50 %."""
    s3 = _fly_memory("ranftsmc", "ch6-s3", {"preset": "repro", "filter_init": "zero"})
    assert s3["termination"] == ""
    assert s3["ise"][1] < 0.2 and s3["ise"][0] < 5e-3 and s3["ise"][2] < 0.2
    assert np.max(s3["pos_err"][s3["t"] >= 75.0]) < 5e-3
    s4 = _fly_memory("ranftsmc", "ch6-s4", {"preset": "repro", "filter_init": "zero"})
    assert s4["termination"] == "" and np.all(np.isfinite(s4["pos"]))
    for i in (1, 2):  # the y and z ISE are dominated by the initial errors; x's is a few 1e-4 (documented)
        assert abs(s4["ise"][i] / s3["ise"][i] - 1.0) < 0.5
    assert s4["ise"][0] < 5e-3


@pytest.mark.slow
def test_check7_s5_table_6_2():
    """Check 7 (S5, plant 0.5 x nominal, ``repro``): ISE_x, ISE_y within 35 % of Table 6.2, ISE_z < 0.05,
    phi/theta ISE < 0.1."""
    log = _fly_memory("ranftsmc", "ch6-s5", {"preset": "repro", "filter_init": "zero"})
    ise = log["ise"]
    assert abs(ise[0] / 0.1551 - 1.0) < 0.35 and abs(ise[1] / 0.1253 - 1.0) < 0.35
    assert ise[2] < 0.05 and ise[3] < 0.1 and ise[4] < 0.1


@pytest.mark.slow
def test_check8_literal_regression():
    """Check 8 (``literal`` on S2): ISE_x = 9.0 +- 10 % and |e_x| ~ 0.5 m at the end (the creep of).

    See docs/controllers.md#ranftsmc-2.
    """
    log = _fly_memory("ranftsmc", "ch6-s2", {"preset": "literal", "filter_init": "zero"})
    assert abs(log["ise"][0] / 9.0 - 1.0) < 0.1
    ex = log["pos"][:, 0] - log["ref_pos"][:, 0]
    assert 0.3 < np.abs(ex[log["t"] >= 35.0]).mean() < 0.7


@pytest.mark.slow
@pytest.mark.parametrize("cid", CH7_IDS)
@pytest.mark.parametrize("variant", [{}, {"tf": 1.0}, {"tf": 5.0}, {"_ctrl_dt": 0.01}])
def test_check9_ch7_predefined_time(cid, variant):
    """Check 9: |e(t_f)| < 1e-3 on all four channels for t_f in {1, 2, 5} s, |e| < 1e-3 after t_f + 0.5 s under
    the Gaussian disturbances, s(0) = 0, and convergence at ctrl_dt = 10 ms."""
    kw = dict(variant)
    env_kw = {"ctrl_dt": kw.pop("_ctrl_dt")} if "_ctrl_dt" in kw else {}
    tf = kw.get("tf", 2.0)
    log = _fly_memory(cid, "ch7-s1", kw, **env_kw)
    assert log["termination"] == ""
    t = log["t"]
    e = np.column_stack([M.attitude_error(log["euler"], log["att_ref"]), log["pos"][:, 2] - log["ref_pos"][:, 2]])
    np.testing.assert_allclose(log["s"][0], 0.0, atol=1e-9)
    tol = 1e-3 if not env_kw else 3e-3
    assert np.all(np.abs(e[int(np.searchsorted(t, tf - 1e-9))]) < tol)
    assert np.all(np.abs(e[t > tf + 0.5]) < tol)


@pytest.mark.slow
def test_check10_ch7_noise():
    """Check 10 (ch7-s2, sigma_n = 0.001, delta_frac = 0.5): stable, std(u1) < 1 N after 5 s, |s| < 0.05
    after t_f."""
    log = _fly_memory("ragtvsmc", "ch7-s2", {"delta_frac": 0.5})
    assert log["termination"] == ""
    t = log["t"]
    assert np.std(log["wrench"][t > 5.0, 0]) < 1.0
    assert np.max(np.abs(log["s"][t > 2.0])) < 0.05
