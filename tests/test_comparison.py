"""The comparison controllers SMC, B-SMC, IB-SMC, SMC-2 and the reproducible comparison claims of Ch. 4-5.

See docs/controllers.md#registry-ids, docs/controllers.md#b-smc, docs/controllers.md#smc.

Reproducible orderings are asserted (with our measured margins):

* S4.3 (``ch4-s1``): B-ITSMC beats SMC and B-SMC in z (RMSE, and its z error returns to 0 after the d_z
  step while theirs keep an offset), and needs far less control activity (claim 5).
* S5.2 +30 % (``ch5-s2-plus``): AB-ABFTSMC has the smallest position RMSE on every axis, against SMC-2 and the
  integral ("full") backstepping (claim 14, first half).
* S4.5 (``ch4-s2``): AGNSMC's inputs are far smoother than the sign ST-PID-ISMC variant (claim 8).

Not reproduced, documented only (docs/controllers.md#chapters-4-and-5): B-ITSMC beating SMC/B-SMC in x and y (it loses
there under persistent steps: no integral action); full backstepping "cannot track / large oscillations"
(it tracks, RMSE within 15 % of AB-ABFTSMC's in x/y); AGNSMC beating ST-PID-ISMC in position (ST-PID-ISMC's IAE
is lower). The ch6-set B-SMC/IB-SMC fail the 10 ms hover (a 6 Hz limit cycle through the thin position layer,
see ``baselines.comparison.BSMC``) and the ch4-set SMC sags about 5 cm in z at 10 ms; their ``realistic`` sets
(what ControllerPolicy uses on the realistic preset) hold it.
"""

from __future__ import annotations

import numpy as np
import pytest

import baselines
from baselines.common import BookModel, book_vector, omega_r, sig, wrap
from quav_gym.dynamics import State
from quav_gym.params import BOOK_QUAV, CH67_QUAV
from quav_gym.reference import RefPoint
from quav_gym.rotation import euler_to_rotmat
from tests.helpers import hover_offset_log
from tests.helpers import simulate_direct as simulate

REL = 0.15  # reference tolerance +-10-20 %
SETS = [("smc", "ch4"), ("smc", "ch7"), ("b-smc", "ch6"), ("b-smc", "ch4"), ("ib-smc", "ch6"), ("ib-smc", "ch4"),
        ("smc2", "ch4")]
ALL_IDS = ["b-itsmc", "agnsmc", "ab-abftsmc", "smc", "b-smc", "ib-smc", "smc2"]


# ---------------------------------------------------------------------------------------------- helpers
_CACHE: dict = {}


def run(cid, scenario, **kw):
    key = (cid, scenario, tuple(sorted(kw.items())))
    if key not in _CACHE:
        _CACHE[key] = simulate(cid, scenario, **kw)
        assert _CACHE[key]["termination"] == "", f"{cid} diverged in {scenario}"
        assert np.all(np.isfinite(_CACHE[key]["u"]))
    return _CACHE[key]


def rmse(log):
    return np.sqrt((log["err"] ** 2).mean(axis=0))


def ise(log):
    return (log["err"] ** 2).sum(axis=0) * (log["t"][1] - log["t"][0])


def tv_total(log):
    return np.abs(np.diff(log["u"], axis=0)).sum(axis=0)


def random_state(rng, center):
    euler = rng.uniform(-0.15, 0.15, 3)
    rate = rng.uniform(-0.8, 0.8, 3)
    return State(pos=center + rng.uniform(-0.3, 0.3, 3), vel=rng.uniform(-0.5, 0.5, 3), euler=euler,
                 euler_rate=rate, body_rate=rate.copy(), rotor_speeds=rng.uniform(150.0, 250.0, 4))


def random_ref(rng, att=False):
    a = None
    if att:
        a = np.concatenate([rng.uniform(-0.1, 0.1, 2), rng.uniform(-0.3, 0.3, 2), rng.uniform(-1, 1, 2)])
    return RefPoint(pos=np.array([0.6, 0.6, 0.6]) + rng.uniform(-0.1, 0.1, 3), vel=rng.uniform(-0.3, 0.3, 3),
                    acc=rng.uniform(-0.5, 0.5, 3), yaw=float(rng.uniform(-0.5, 0.5)),
                    yaw_rate=float(rng.uniform(-0.2, 0.2)), yaw_acc=float(rng.uniform(-0.2, 0.2)), att=a)


def errors(ctrl, p, state, r, u):
    """Position and attitude (e, e', e'') with the model's accelerations: position at the extracted attitude
    (virtual-control level), attitude from phi'' = f + b u."""
    mdl = BookModel.from_params(p)
    d = ctrl.diagnostics
    x = book_vector(state)
    assert not d["limited"]
    rot = euler_to_rotmat(d["att_ref_raw"])
    v = u[0] / p.m * rot[:, 2] - np.array([0.0, 0.0, p.g])
    np.testing.assert_allclose(v, d["v_cmd"], rtol=1e-12, atol=1e-12)
    acc_p = v + mdl.position_drift(x)
    acc_a = mdl.attitude_drift(x, omega_r(state.rotor_speeds)) + np.array([mdl.b1, mdl.b2, mdl.b3]) * u[1:]
    e_a = state.euler - d["att_ref"]
    e_a[2] = wrap(e_a[2])
    return {"pos": (state.pos - r.pos, state.vel - r.vel, acc_p - r.acc),
            "att": (e_a, state.euler_rate - d["att_ref_rate"], acc_a - d["att_ref_acc"])}


def sw(ctrl, s, loop):
    if ctrl.sw_kind == "sign":
        return np.sign(s)
    return np.tanh(s / ctrl.xi_loop[loop])


def close(actual, expected):
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-9 * max(1.0, float(np.abs(expected).max())))


# ---------------------------------------------------------------------------------------------- C1
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("cid", "gains"), SETS)
def test_c1_laws_substituted_into_model(cid, gains, seed):
    rng = np.random.default_rng(seed)
    p = BOOK_QUAV
    ctrl = baselines.make(cid, p, 0.001, gains=gains)
    r0 = random_ref(rng)
    ctrl(0.0, random_state(rng, r0.pos), r0)
    mem = ctrl.internal_state().reshape(-1)[:6].copy()  # (n, k) with n = 1
    r = random_ref(rng)
    st = random_state(rng, r.pos)
    u = ctrl(0.001, st, r)
    g = ctrl.gains
    for i, (loop, (e, ed, edd)) in enumerate(errors(ctrl, p, st, r, u).items()):
        if cid == "smc":
            s = ed + g["lam_" + loop] * e
            close(edd + g["lam_" + loop] * ed, -g["eta_" + loop] * s - g["k_" + loop] * sw(ctrl, s, loop))
        elif cid == "b-smc":
            z2 = ed + g["c1_" + loop] * e
            close(edd + g["c1_" + loop] * ed, -e - g["c2_" + loop] * z2 - g["k_" + loop] * sw(ctrl, z2, loop))
        elif cid == "ib-smc":
            chi = mem[3 * i:3 * i + 3]
            c1, c2, k, lam = (g[n + "_" + loop] for n in ("c1", "c2", "k", "lam"))
            z2 = ed + c1 * e + lam * chi
            close(edd + c1 * ed + lam * e, -e - c2 * z2 - k * sw(ctrl, z2, loop))
            # docs/controllers.md#registry-ids: the same law as r'' - (c1 + c2) e' - (1 + lam + c1 c2) e - c2 lam chi -
            # k sw.
            close(edd, -(c1 + c2) * ed - (1 + lam + c1 * c2) * e - c2 * lam * chi - k * sw(ctrl, z2, loop))
        else:
            w = mem[3 * i:3 * i + 3]
            s = ed + g["lam_" + loop] * e
            close(edd + g["lam_" + loop] * ed, -g["k1_" + loop] * sig(s, 0.5) - w)


@pytest.mark.parametrize(("cid", "gains"), [("smc", "ch7"), ("b-smc", "ch6")])
def test_c1_direct_attitude_mode_of_ch7(cid, gains):
    # Ch. 7 references give phi_d, theta_d directly; x, y are free and u1 = m (V_z + g)/(cos phi cos theta).
    rng = np.random.default_rng(5)
    p = CH67_QUAV
    mdl = BookModel.from_params(p)
    ctrl = baselines.make(cid, p, 0.001, gains=gains)
    r = random_ref(rng, att=True)
    ctrl(0.0, random_state(rng, r.pos), r)
    st = random_state(rng, r.pos)
    r = random_ref(rng, att=True)
    u = ctrl(0.001, st, r)
    d = ctrl.diagnostics
    np.testing.assert_array_equal(d["att_ref"][:2], r.att[:2])
    np.testing.assert_array_equal(d["att_ref_rate"][:2], r.att[2:4])
    np.testing.assert_array_equal(d["att_ref_acc"][:2], r.att[4:6])
    assert d["att_ref"][2] == r.yaw  # Ch. 6-7 scope: analytic psi_d
    g = ctrl.gains
    zdd = np.cos(st.euler[0]) * np.cos(st.euler[1]) * u[0] / p.m - p.g + mdl.rho_z * st.vel[2]
    e, ed, edd = st.pos[2] - r.pos[2], st.vel[2] - r.vel[2], zdd - r.acc[2]
    if cid == "smc":
        s = ed + g["lam_pos"][2] * e
        close(edd + g["lam_pos"][2] * ed, -g["eta_pos"][2] * s - g["k_pos"][2] * np.tanh(s / 0.01))
        np.testing.assert_allclose(g["lam_pos"], [2, 2, 5])
        np.testing.assert_allclose(g["eta_pos"], [2, 2, 10])
    else:
        z2 = ed + g["c1_pos"][2] * e
        close(edd + g["c1_pos"][2] * ed, -e - g["c2_pos"][2] * z2 - g["k_pos"][2] * np.tanh(z2 / 0.01))


def test_gain_sets_and_options():
    assert baselines.make("smc").gain_set == "ch4" and baselines.make("smc", gains="book").gain_set == "ch4"
    assert baselines.make("b-smc").gain_set == "ch6" and baselines.make("ib-smc").gain_set == "ch6"
    for cid in ("b-smc", "ib-smc"):
        c = baselines.make(cid, gains="realistic")
        assert c.gain_set == "realistic" and c.xi_loop == {"pos": 0.1, "att": 0.01}
    c = baselines.make("smc", gains="realistic")
    assert c.gain_set == "realistic" and c.sw_kind == "tanh" and c.scope == "ch4"
    assert baselines.make("smc2", gains="realistic").gain_set == "ch4"  # no realistic set: the default one
    c = baselines.make("b-smc", gains="ch4")
    assert c.sw_kind == "sign" and c.scope == "ch4" and c.filter_yaw
    c = baselines.make("b-smc")
    assert c.sw_kind == "tanh" and c.xi == 0.01 and c.scope == "ch6" and not c.filter_yaw
    np.testing.assert_allclose(baselines.make("ib-smc", gains="ch4").gains["k_pos"], 0.0)
    np.testing.assert_allclose(baselines.make("ib-smc", gains="ch4").gains["lam_att"], 2.0)
    assert baselines.make("b-smc", layer_pos=0.1).xi_loop == {"pos": 0.1, "att": 0.01}
    with pytest.raises(ValueError, match="unknown gain set"):
        baselines.make("smc2", gains="ch6")
    with pytest.raises(TypeError, match="unknown gain"):
        baselines.make("smc", c1_pos=2.0)
    with pytest.raises(ValueError):
        baselines.make("smc", sw="signum")
    with pytest.raises(ValueError):
        baselines.make("smc", filter_init="none")


def test_wrench_clip_option():
    p = BOOK_QUAV
    st = State(pos=np.zeros(3), vel=np.zeros(3), euler=np.zeros(3), euler_rate=np.zeros(3),
               body_rate=np.zeros(3), rotor_speeds=np.full(4, 199.85))
    r = RefPoint(pos=np.array([0.6, 0.6, 0.6]), vel=np.zeros(3), acc=np.zeros(3), yaw=0.5)
    free = baselines.make("b-itsmc", p, 0.001)(0.0, st, r)
    clipped = baselines.make("b-itsmc", p, 0.001, clip_wrench=True)(0.0, st, r)
    assert free[0] > 3 * p.m * p.g  # the book's 42 N initial thrust request
    np.testing.assert_allclose(clipped, np.clip(free, [0, -1, -1, -0.5], [3 * p.m * p.g, 1, 1, 0.5]))


def test_batched_clip_and_freeze_masks_are_per_row():
    # One row starts 2.6 m away (its wrench clipped; IB-SMC's extraction limited, its x/y/z integrals frozen);
    # the other hovers at the reference: each row's wrench and memory are those of a single run.
    p = BOOK_QUAV
    hover = State(pos=np.array([0.6, 0.6, 0.6]), vel=np.zeros(3), euler=np.array([0.0, 0.0, 0.5]),
                  euler_rate=np.zeros(3), body_rate=np.zeros(3), rotor_speeds=np.full(4, 199.85))
    far = State(pos=np.array([-2.0, -2.0, 0.0]), vel=np.zeros(3), euler=np.zeros(3), euler_rate=np.zeros(3),
                body_rate=np.zeros(3), rotor_speeds=np.full(4, 199.85))
    r = RefPoint(pos=np.array([0.6, 0.6, 0.6]), vel=np.zeros(3), acc=np.zeros(3), yaw=0.5)
    fields = ("pos", "vel", "euler", "euler_rate", "body_rate", "rotor_speeds")
    st = State(**{f: np.stack([getattr(far, f), getattr(hover, f)]) for f in fields})
    rb = RefPoint(pos=np.stack([r.pos, r.pos]), vel=np.zeros((2, 3)), acc=np.zeros((2, 3)), yaw=np.full(2, 0.5),
                  yaw_rate=np.zeros(2), yaw_acc=np.zeros(2))
    for cid in ("ib-smc", "b-itsmc"):
        b = baselines.make(cid, clip_wrench=True, **({"gains": "ch4"} if cid == "ib-smc" else {}))
        b.reset(p, 0.001, n=2)
        singles = [baselines.make(cid, p, 0.001, clip_wrench=True, **({"gains": "ch4"} if cid == "ib-smc" else {}))
                   for _ in range(2)]
        for k in range(3):
            u = b(k * 0.001, st, rb)
            for i, x in enumerate((far, hover)):
                np.testing.assert_array_equal(u[i], singles[i](k * 0.001, x, r))
                np.testing.assert_array_equal(b.internal_state()[i], singles[i].internal_state().reshape(-1))
        assert b.diagnostics["limited"].tolist() == [cid == "ib-smc", False]
        assert b.diagnostics["sat_flags"][0] != 0 and b.diagnostics["sat_flags"][1] == 0
        np.testing.assert_allclose(u[1], [p.m * p.g, 0, 0, 0], atol=1e-12)


# ---------------------------------------------------------------------------------------------- C3
@pytest.mark.parametrize("cid", ALL_IDS)
def test_c3_every_id_and_set_hovers_with_weight_at_reference(cid):
    sets = [s for c, s in SETS if c == cid] or ["book"]
    for gains in sets:
        p = CH67_QUAV if gains == "ch7" else BOOK_QUAV
        r = RefPoint(pos=np.array([0.6, 0.6, 0.6]), vel=np.zeros(3), acc=np.zeros(3), yaw=0.5)
        st = State(pos=r.pos.copy(), vel=np.zeros(3), euler=np.array([0.0, 0.0, 0.5]), euler_rate=np.zeros(3),
                   body_rate=np.zeros(3), rotor_speeds=np.full(4, 199.85))
        c = baselines.make(cid, p, 0.001, gains=gains)
        for k in range(3):
            np.testing.assert_allclose(c(k * 0.001, st, r), [p.m * p.g, 0, 0, 0], atol=1e-12)


# ---------------------------------------------------------------------------------------------- hover (env)
def _final(cid, ctrl_dt=0.01, **kw):
    log = hover_offset_log(cid, seconds=10.0, ctrl_dt=ctrl_dt, controller_kwargs=kw or None)
    assert log["termination"] == "" and np.all(np.isfinite(log["pos"])) and np.all(np.isfinite(log["wrench"]))
    return float(log["pos_err"][-1])


def test_hover_smc2_10ms():
    assert _final("smc2") < 0.05


@pytest.mark.parametrize("cid", ["smc", "b-smc", "ib-smc"])
def test_hover_default_policy_gains_10ms(cid):
    # ControllerPolicy picks gains="realistic" on the realistic preset: tanh switching for smc, the 0.1
    # position layer for b-smc / ib-smc (docs/controllers.md#b-smc-2, documented in the classes).
    assert _final(cid) < 0.05


@pytest.mark.xfail(strict=False, reason="sign switching at 10 ms loses thrust through the motor lag: the z "
                   "error settles at about 5.0 cm (measured 5.03 cm), right at the bound")
def test_hover_smc_ch4_sign_10ms():
    assert _final("smc", gains="ch4") < 0.05


@pytest.mark.parametrize("cid", ["b-smc", "ib-smc"])
@pytest.mark.xfail(strict=True, reason="ch6 set: tanh(z2/0.01) in the position loop limit-cycles at ~6 Hz "
                   "through the 40 rad/s command filter; on the realistic plant hover drifts (1.4 m / 0.24 m)")
def test_hover_ch6_sets_10ms(cid):
    assert _final(cid, gains="ch6") < 0.05


@pytest.mark.parametrize(("cid", "ctrl_dt", "kw"), [
    ("smc", 0.005, {"gains": "ch4"}),
    ("smc", 0.01, {"gains": "ch7"}),
    ("b-smc", 0.01, {"gains": "ch4"}),
    ("ib-smc", 0.01, {"gains": "ch4"}),
    ("b-smc", 0.01, {"layer_pos": 0.1}),
    ("ib-smc", 0.01, {"layer_pos": 0.1}),
])
def test_hover_holds_where_it_should(cid, ctrl_dt, kw):
    assert _final(cid, ctrl_dt, **kw) < 0.05


# ---------------------------------------------------------------------------------------------- S4.3
@pytest.mark.slow  # 25-55 s of 1 ms simulation: run with -m slow (README, Tests)
def test_s43_smc_and_bsmc_match_spec():
    smc, bsmc = run("smc", "ch4-s1"), run("b-smc", "ch4-s1", gains="ch4")
    np.testing.assert_allclose(rmse(smc), [0.136, 0.130, 0.133], rtol=REL)
    np.testing.assert_allclose(rmse(bsmc), [0.114, 0.109, 0.112], rtol=REL)
    np.testing.assert_allclose(smc["err"][-1], [0.125, 0.125, 0.125], atol=0.01)  # k = 0.5 against d = 1
    np.testing.assert_allclose(bsmc["err"][-1], [0.100, 0.100, 0.100], atol=0.01)
    np.testing.assert_allclose(tv_total(smc)[0], 1.2e4, rtol=0.3)  # "heavy chattering: TV(u1) ~ 1.2e4"
    np.testing.assert_allclose(tv_total(bsmc)[0], 1.2e4, rtol=0.3)


@pytest.mark.slow  # 25-55 s of 1 ms simulation: run with -m slow (README, Tests)
def test_s43_bitsmc_wins_in_z_and_in_control_activity():
    b, smc, bsmc = run("b-itsmc", "ch4-s1"), run("smc", "ch4-s1"), run("b-smc", "ch4-s1", gains="ch4")
    assert rmse(b)[2] < 0.5 * min(rmse(smc)[2], rmse(bsmc)[2])
    assert abs(b["err"][-1, 2]) < 1e-3 < 0.05 < min(abs(smc["err"][-1, 2]), abs(bsmc["err"][-1, 2]))
    assert np.all(tv_total(b) < 0.5 * np.minimum(tv_total(smc), tv_total(bsmc)))
    assert tv_total(b)[0] < 0.02 * min(tv_total(smc)[0], tv_total(bsmc)[0])
    # Documented, not a book claim we can reproduce: in x and y B-ITSMC keeps d / (1 + c1 c2).
    assert np.all(rmse(b)[:2] > rmse(bsmc)[:2])


# ---------------------------------------------------------------------------------------------- S5.2
@pytest.mark.slow  # 25-55 s of 1 ms simulation: run with -m slow (README, Tests)
def test_s52_comparators_match_spec_and_ababftsmc_is_best():
    ab, ib = run("ab-abftsmc", "ch5-s2-plus"), run("ib-smc", "ch5-s2-plus", gains="ch4")
    sta = run("smc2", "ch5-s2-plus")
    np.testing.assert_allclose(rmse(ib), [0.078, 0.078, 0.137], rtol=REL)
    np.testing.assert_allclose(rmse(sta), [0.077, 0.080, 0.167], rtol=REL)
    np.testing.assert_allclose(ib["err"][-1], [-0.005, 0.008, -0.014], atol=0.004)  # slow integral settling
    assert np.abs(sta["err"][-1]).max() < 2e-3
    assert np.all(rmse(ab) < np.minimum(rmse(ib), rmse(sta)))


# ---------------------------------------------------------------------------------------------- Ch. 6 sets
@pytest.mark.parametrize(("cid", "expected"), [("b-smc", (0.108, 9.1e-4, 2.5e-4)),
                                               ("ib-smc", (0.108, 1.1e-4, 3.3e-5))])
def test_ch6_sets_on_ch6_s2_match_spec_ise(cid, expected):
    # Reference run "S2*" with the Ch. 6 filter initialisation at (0, 0) (docs/controllers.md#common-4 option).
    log = run(cid, "ch6-s2", filter_init="zero")
    got = ise(log)
    np.testing.assert_allclose(got[0], expected[0], rtol=REL)
    assert expected[1] / 3 < got[1] < 3 * expected[1] and got[2] < 3 * expected[2]


# ---------------------------------------------------------------------------------------------- S4.5
def test_s45_agnsmc_inputs_smoother_than_sign_st_pid_ismc():
    ag = run("agnsmc", "ch4-s2", episode_s=20.0)
    st = run("st-pid-ismc", "ch4-s2", episode_s=20.0, st_placement="control", sw="sign")
    assert np.all(tv_total(ag) < 0.05 * tv_total(st))
    # Reference for S4.5's sign ST-PID-ISMC: TV(u1) = 1.2e5 over 60 s, i.e. ~2e3 N/s.
    assert tv_total(st)[0] / 20.0 > 500.0
