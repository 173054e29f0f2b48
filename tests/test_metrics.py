"""Tests of quav_gym.metrics against hand-computed values, properties, the summary contract and bad input."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from quav_gym import metrics as M

DT = 0.1
T10 = np.arange(10) * DT  # 10 samples, duration 1.0 s


# ------------------------------------------------------------------------------ hand-computed values


def test_constant_error():
    e = np.full(10, 2.0)
    assert M.rmse(e) == pytest.approx(2.0)
    assert M.mean_error(e) == pytest.approx(2.0)
    assert M.max_error(e) == pytest.approx(2.0)
    assert M.iae(T10, e) == pytest.approx(2.0)  # 2 * 1 s
    assert M.ise(T10, e) == pytest.approx(4.0)
    # sum_k t_k * 2 * 0.1 = 0.2 * (0 + 0.1 + ... + 0.9) = 0.2 * 4.5
    assert M.itae(T10, e) == pytest.approx(0.9)
    assert M.duration(T10) == pytest.approx(1.0)


def test_ramp_error_left_rectangle():
    e = T10.copy()  # e = t
    assert M.iae(T10, e) == pytest.approx(0.45)  # 0.1 * sum(k/10), k = 0..9
    assert M.ise(T10, e) == pytest.approx(0.285)  # 0.1 * sum(k^2/100) = 0.1 * 2.85
    assert M.itae(T10, e) == pytest.approx(0.285)  # t * |t| * dt, same sum
    assert M.rmse(e) == pytest.approx(math.sqrt(np.mean(T10**2)))
    assert M.max_error(-e) == pytest.approx(0.9)


def test_negative_error_uses_magnitude():
    e = -np.ones(10)
    assert M.iae(T10, e) == pytest.approx(1.0)
    assert M.itae(T10, e) == pytest.approx(0.45)
    assert M.mean_error(e) == pytest.approx(1.0)


def test_step_error_and_settling():
    e = np.where(T10 < 0.45, 1.0, 0.0)  # 1 on the first 5 samples
    assert M.iae(T10, e) == pytest.approx(0.5)
    assert M.ise(T10, e) == pytest.approx(0.5)
    assert M.settling_time(T10, e, band=0.5) == pytest.approx(0.5)
    # a step *away* from zero at the end never settles
    assert M.settling_time(T10, 1.0 - e, band=0.5) == math.inf


def test_per_axis_shapes_and_values():
    e = np.column_stack([np.full(10, 1.0), np.full(10, -2.0), np.zeros(10)])
    np.testing.assert_allclose(M.rmse(e), [1.0, 2.0, 0.0])
    np.testing.assert_allclose(M.iae(T10, e), [1.0, 2.0, 0.0])
    np.testing.assert_allclose(M.ise(T10, e), [1.0, 4.0, 0.0])
    np.testing.assert_allclose(M.itae(T10, e), [0.45, 0.9, 0.0])
    np.testing.assert_allclose(M.mean_error(e, per_axis=True), [1.0, 2.0, 0.0])
    np.testing.assert_allclose(M.max_error(e, per_axis=True), [1.0, 2.0, 0.0])
    assert M.rmse(e, axis=None) == pytest.approx(math.sqrt(5.0 / 3.0))


def test_rmse_3d_mean_max_norm():
    ref = np.zeros((4, 3))
    pos = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 6.0, 8.0]])
    # squared norms 25, 0, 1, 100
    assert M.rmse_3d(pos, ref) == pytest.approx(math.sqrt(126.0 / 4.0))
    assert M.mean_error(pos - ref) == pytest.approx((5.0 + 0.0 + 1.0 + 10.0) / 4.0)
    assert M.max_error(pos - ref) == pytest.approx(10.0)
    # 3-D RMSE is the root of the summed per-axis mean squares
    assert M.rmse_3d(pos, ref) == pytest.approx(math.sqrt(np.sum(M.rmse(pos - ref) ** 2)))


def test_square_wave_total_variation():
    u = np.tile([0.0, 1.0], 5)  # 9 jumps of 1 over 1 s
    assert M.total_variation_rate(T10, u) == pytest.approx(9.0)
    w = np.column_stack([u, 2.0 * u, np.zeros(10), -u])
    np.testing.assert_allclose(M.total_variation_rate(T10, w), [9.0, 18.0, 0.0, 9.0])


def test_total_variation_of_ramp_is_slope():
    t = np.arange(1000) * 1e-3
    u = 3.0 * t  # monotone: TV = (u[-1] - u[0]) / duration
    assert M.total_variation_rate(t, u) == pytest.approx(3.0 * 0.999 / 1.0)


def test_nonuniform_grid_weights():
    t = np.array([0.0, 1.0, 3.0])
    e = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(M.time_weights(t), [1.0, 2.0, 2.0])  # last interval repeated
    assert M.duration(t) == pytest.approx(5.0)
    assert M.iae(t, e) == pytest.approx(1.0 + 4.0 + 6.0)
    assert M.ise(t, e) == pytest.approx(1.0 + 8.0 + 18.0)
    assert M.itae(t, e) == pytest.approx(0.0 * 1 * 1 + 1.0 * 2 * 2 + 3.0 * 3 * 2)
    assert M.total_variation_rate(t, e) == pytest.approx(2.0 / 5.0)


def test_uniform_grid_equals_dt_formula_and_book_sampling_accuracy():
    dt = 1e-3
    t = np.arange(80_000) * dt  # 80 s at 1 ms, as the book tables
    e = 0.3 * np.sin(0.7 * t) + 0.05
    assert M.iae(t, e) == pytest.approx(dt * np.sum(np.abs(e)), rel=1e-12)
    assert M.ise(t, e) == pytest.approx(dt * np.sum(e**2), rel=1e-12)
    assert M.duration(t) == pytest.approx(80.0, rel=1e-12)
    # against the exact integral of e^2 over [0, 80 s]
    a, b, w, T = 0.3, 0.05, 0.7, 80.0
    exact_ise = (
        a * a * (T / 2 - math.sin(2 * w * T) / (4 * w)) + 2 * a * b * (1 - math.cos(w * T)) / w + b * b * T
    )
    assert M.ise(t, e) == pytest.approx(exact_ise, rel=1e-3)


def test_control_effort_action_and_scaled_wrench():
    a = np.full((10, 4), 0.5)
    assert M.control_effort(T10, a) == pytest.approx(4 * 0.25 * 1.0)
    np.testing.assert_allclose(M.control_effort(T10, a, per_channel=True), [0.25] * 4)
    wrench = np.tile([10.0, 1.0, 1.0, 0.5], (10, 1))
    scale = np.array([20.0, 2.0, 2.0, 1.0])
    assert M.control_effort(T10, wrench, scale=scale) == pytest.approx(1.0)
    assert M.control_effort(T10, np.zeros((10, 4))) == 0.0


def test_saturation_fraction():
    flags = np.array([0, 1, 0, 3, 0, 0, 8, 0])
    assert M.saturation_fraction(flags) == pytest.approx(3 / 8)
    assert M.saturation_fraction(flags, mask=2) == pytest.approx(1 / 8)
    assert M.saturation_fraction(flags, mask=1 | 8) == pytest.approx(3 / 8)
    assert M.saturation_fraction(np.array([True, False, False, False])) == pytest.approx(0.25)
    action = np.zeros((5, 4))
    action[1, 2] = 1.0
    action[3, 0] = -1.0 + 1e-9  # within eps of the bound
    action[4, 1] = 0.99  # not saturated
    assert M.saturation_fraction(action) == pytest.approx(2 / 5)
    assert M.saturation_fraction(action, eps=0.02) == pytest.approx(3 / 5)
    assert M.saturation_fraction(np.array([0.0, 1.0]), kind="action") == pytest.approx(0.5)


def test_saturation_flags_from_motors_constants():
    from quav_gym.motors import SAT_PITCH, SAT_ROLL, SAT_THRUST, SAT_YAW

    flags = np.array([0, SAT_THRUST, SAT_ROLL | SAT_YAW, SAT_PITCH])
    assert M.saturation_fraction(flags, mask=SAT_ROLL | SAT_PITCH) == pytest.approx(0.5)


def test_settling_time_cases():
    t = np.arange(6) * 1.0
    e = np.array([[3.0, 4.0], [0.0, 0.2], [0.5, 0.0], [0.0, 0.1], [0.0, 0.0], [0.1, 0.0]])
    # norms 5, 0.2, 0.5, 0.1, 0, 0.1 -> last outside 0.3 is k = 2 -> settles at t[3]
    assert M.settling_time(t, e, band=0.3) == pytest.approx(3.0)
    assert M.settling_time(t, e, band=0.5) == pytest.approx(1.0)  # band is inclusive
    assert M.settling_time(t, e, band=10.0) == pytest.approx(0.0)  # always inside -> t[0]
    assert M.settling_time(t, e, band=0.05) == math.inf
    assert M.settling_time(np.array([2.0]), np.array([0.0]), band=0.1) == 2.0


@pytest.mark.parametrize(
    ("reason", "expected"),
    [
        ("", False),
        ("none", False),
        ("  None ", False),
        (None, False),
        ("diverged", True),
        (b"tilt", True),
        (np.array("diverged"), True),
        (np.array(""), False),
        (np.array(["", "", "ground"]), True),
        (np.array([False, False]), False),
        (np.array([False, True]), True),
        (True, True),
        (0, False),
    ],
)
def test_crashed(reason, expected):
    assert M.crashed(reason) is expected


# ------------------------------------------------------------------------------------------ properties


def test_zero_error_is_zero_everywhere():
    e = np.zeros((10, 3))
    np.testing.assert_array_equal(M.rmse(e), 0.0)
    assert M.rmse_3d(e, e) == 0.0
    np.testing.assert_array_equal(M.iae(T10, e), 0.0)
    np.testing.assert_array_equal(M.ise(T10, e), 0.0)
    np.testing.assert_array_equal(M.itae(T10, e), 0.0)
    assert M.settling_time(T10, e, band=1e-9) == 0.0


def test_total_variation_of_constant_is_zero():
    u = np.tile([4.77, 0.1, -0.2, 0.0], (10, 1))
    np.testing.assert_array_equal(M.total_variation_rate(T10, u), 0.0)


def test_itae_weights_late_errors_more():
    early = np.zeros(10)
    late = np.zeros(10)
    early[1] = 1.0
    late[8] = 1.0
    assert M.iae(T10, early) == pytest.approx(M.iae(T10, late))
    assert M.ise(T10, early) == pytest.approx(M.ise(T10, late))
    assert M.itae(T10, late) > 5 * M.itae(T10, early)


def test_total_variation_scales_with_rate_not_length():
    # the same square wave over twice the time has the same TV per second
    t20 = np.arange(20) * DT
    u10 = np.tile([0.0, 1.0], 5)
    u20 = np.tile([0.0, 1.0], 10)
    assert M.total_variation_rate(t20, u20) == pytest.approx(19 / 2.0)
    assert M.total_variation_rate(T10, u10) == pytest.approx(9 / 1.0)


def test_angle_wrapping():
    assert M.wrap_angle(math.pi) == pytest.approx(math.pi)
    assert M.wrap_angle(-math.pi) == pytest.approx(math.pi)  # (-pi, pi]
    assert M.wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert M.wrap_angle(2 * math.pi + 0.3) == pytest.approx(0.3)
    assert M.wrap_angle(-0.3) == pytest.approx(-0.3)
    euler = np.tile([0.0, 0.0, math.pi - 0.1], (10, 1))
    ref = np.tile([0.0, 0.0, -math.pi + 0.1], (10, 1))
    np.testing.assert_allclose(M.attitude_error(euler, ref)[:, 2], -0.2, atol=1e-12)
    assert M.attitude_rmse(euler, ref) == pytest.approx(0.2)
    np.testing.assert_allclose(M.attitude_rmse(euler, ref, per_axis=True), [0.0, 0.0, 0.2], atol=1e-12)
    # a full turn of yaw is no error
    assert M.attitude_rmse(ref + np.array([0.0, 0.0, 2 * math.pi]), ref) == pytest.approx(0.0, abs=1e-12)


def test_settling_time_monotone_in_band():
    rng = np.random.default_rng(0)
    t = np.arange(200) * 0.01
    e = np.exp(-3 * t)[:, None] * rng.normal(size=(200, 3))
    bands = [0.01, 0.05, 0.1, 0.5, 5.0]
    times = [M.settling_time(t, e, b) for b in bands]
    assert all(a >= b for a, b in itertools.pairwise(times))


# ------------------------------------------------------------------------------------------- summarize


def _synthetic_log(n: int = 1000, dt: float = 1e-3) -> dict:
    t = np.arange(n) * dt  # duration 1.0 s
    ref = np.column_stack([np.sin(t), np.cos(t), 1.0 + t])
    err = np.zeros((n, 3))
    err[:, 0] = 0.1  # constant x error
    err[t < 0.5 - dt / 2, 2] = 0.2  # z step error on the first half
    euler = np.tile([0.01, 0.0, math.pi - 0.05], (n, 1))
    euler_ref = np.tile([0.0, 0.0, -math.pi + 0.05], (n, 1))  # psi error -0.1 after wrapping
    wrench = np.zeros((n, 4))
    wrench[:, 0] = 4.7677
    wrench[:, 1] = np.where(np.arange(n) % 2 == 0, 0.1, -0.1)  # square wave in u2
    sat = np.zeros(n, dtype=np.int64)
    sat[:100] = 2
    return {
        "t": t,
        "pos": ref + err,
        "ref_pos": ref,
        "euler": euler,
        "euler_ref": euler_ref,
        "wrench": wrench,
        "action": np.full((n, 4), 0.5),
        "sat_flags": sat,
        "termination": "",
    }


def test_summarize_keys_and_values():
    s = M.summarize(_synthetic_log(), settle_band=0.15, settle_after=0.5)
    assert tuple(s) == M.SUMMARY_KEYS
    assert all(type(v) is float for v in s.values())
    assert all(math.isfinite(v) for v in s.values())
    dt, n = 1e-3, 1000
    assert s["rmse_x"] == pytest.approx(0.1)
    assert s["rmse_y"] == pytest.approx(0.0, abs=1e-12)
    assert s["rmse_z"] == pytest.approx(math.sqrt(0.5 * 0.04))
    assert s["rmse_3d"] == pytest.approx(math.sqrt(0.01 + 0.5 * 0.04))
    assert s["mean_err_3d"] == pytest.approx(0.5 * math.sqrt(0.05) + 0.5 * 0.1)
    assert s["max_err_3d"] == pytest.approx(math.sqrt(0.05))
    assert s["rmse_start"] == pytest.approx(math.sqrt(0.05))  # x and z error on the first half
    assert s["rmse_settled"] == pytest.approx(0.1)  # x error only
    assert s["rmse_start"] ** 2 + s["rmse_settled"] ** 2 == pytest.approx(2 * s["rmse_3d"] ** 2)  # equal halves
    assert s["iae_x"] == pytest.approx(0.1)
    assert s["iae_z"] == pytest.approx(0.1)  # 0.2 m over 0.5 s
    assert s["ise_x"] == pytest.approx(0.01)
    assert s["ise_z"] == pytest.approx(0.02)
    assert s["itae_x"] == pytest.approx(0.1 * dt * dt * n * (n - 1) / 2)
    assert s["iae_phi"] == pytest.approx(0.01)
    assert s["iae_theta"] == pytest.approx(0.0, abs=1e-15)
    assert s["iae_psi"] == pytest.approx(0.1)  # wrapped, not 2*pi - 0.1
    assert s["ise_psi"] == pytest.approx(0.01)
    assert s["att_rmse"] == pytest.approx(math.sqrt(1e-4 + 1e-2))
    assert s["effort"] == pytest.approx(1.0)
    assert s["tv_u1"] == pytest.approx(0.0, abs=1e-12)
    assert s["tv_u2"] == pytest.approx(0.2 * (n - 1) / 1.0)
    assert s["tv_u3"] == 0.0
    assert s["sat_frac"] == pytest.approx(0.1)
    assert s["settling_time"] == pytest.approx(0.5)
    assert s["crashed"] == 0.0
    assert s["duration"] == pytest.approx(1.0)


def test_summarize_settled_split():
    log = _synthetic_log()  # 1 s long: nothing from the default 2 s on
    s = M.summarize(log)
    assert s["rmse_start"] == pytest.approx(s["rmse_3d"])
    assert math.isnan(s["rmse_settled"])  # not available, documented
    s = M.summarize(log, settle_after=1e-4)  # only the first sample before the split
    assert s["rmse_start"] == pytest.approx(math.sqrt(0.05))
    for bad in (0.0, -1.0, math.nan, math.inf, True, "2"):
        with pytest.raises(ValueError, match="settle_after"):
            M.summarize(log, settle_after=bad)


def test_summarize_variants():
    log = _synthetic_log()
    log["termination"] = "diverged"
    assert M.summarize(log)["crashed"] == 1.0
    del log["termination"]
    log["terminated"] = np.array([False, True])
    assert M.summarize(log)["crashed"] == 1.0

    log = _synthetic_log()
    del log["sat_flags"]  # falls back to the action (0.5: never saturated)
    assert M.summarize(log)["sat_frac"] == 0.0

    log = _synthetic_log()
    del log["action"]
    scale = np.array([4.7677, 0.2, 1.0, 1.0])
    s = M.summarize(log, wrench_scale=scale)
    assert s["effort"] == pytest.approx(1.0 + 0.25)  # (u1/mg)^2 + (0.1/0.2)^2 over 1 s
    assert s["sat_frac"] == pytest.approx(0.1)  # still from the flags

    log = _synthetic_log()
    log["euler_raw"] = log["euler"].copy()
    assert M.summarize(log, att_ref_key="euler_raw")["att_rmse"] == 0.0


def test_summarize_missing_optional_is_documented_nan_or_strict_error():
    log = _synthetic_log()
    for key in ("euler_ref", "action", "sat_flags"):
        del log[key]
    s = M.summarize(log, settle_after=0.5)
    nan_keys = {k for k, v in s.items() if math.isnan(v)}
    att = {f"{m}_{a}" for m in ("iae", "ise") for a in ("phi", "theta", "psi")}
    assert nan_keys == att | {"att_rmse", "effort", "sat_frac"}
    with pytest.raises(ValueError, match="euler_ref"):
        M.summarize(log, strict=True)


# ------------------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "call",
    [
        lambda: M.rmse(np.array([])),
        lambda: M.rmse(np.zeros((0, 3))),
        lambda: M.iae(np.array([0.0]), np.array([1.0])),  # one sample: no dt
        lambda: M.iae(np.array([]), np.array([])),
        lambda: M.iae(T10, np.ones(9)),  # length mismatch
        lambda: M.iae(T10[::-1], np.ones(10)),  # decreasing t
        lambda: M.ise(np.array([0.0, 0.0, 1.0]), np.ones(3)),  # repeated time
        lambda: M.itae(np.array([0.0, np.nan, 1.0]), np.ones(3)),
        lambda: M.iae(T10, np.ones((10, 2, 2))),
        lambda: M.rmse_3d(np.zeros((4, 3)), np.zeros((5, 3))),
        lambda: M.attitude_rmse(np.zeros((4, 3)), np.zeros((4, 2))),
        lambda: M.total_variation_rate(T10, np.ones(11)),
        lambda: M.control_effort(T10, np.ones((10, 4)), scale=[1.0, 2.0]),
        lambda: M.control_effort(T10, np.ones((10, 4)), scale=[1.0, 0.0, 1.0, 1.0]),
        lambda: M.saturation_fraction(np.array([])),
        lambda: M.saturation_fraction(np.zeros((3, 2)), kind="flags"),
        lambda: M.saturation_fraction(np.array([0.5, 1.5]), mask=1),
        lambda: M.saturation_fraction(np.array([0.0, np.nan])),
        lambda: M.settling_time(T10, np.ones(10), band=0.0),
        lambda: M.settling_time(T10, np.ones(10), band=math.nan),
        lambda: M.crashed(np.array([np.nan])),
    ],
)
def test_bad_input_raises(call):
    with pytest.raises(ValueError):
        call()


@pytest.mark.parametrize(
    "fn",
    [
        lambda e: M.rmse(e),
        lambda e: M.mean_error(e),
        lambda e: M.max_error(e),
        lambda e: M.iae(T10, e),
        lambda e: M.ise(T10, e),
        lambda e: M.itae(T10, e),
        lambda e: M.total_variation_rate(T10, e),
        lambda e: M.control_effort(T10, e),
        lambda e: M.settling_time(T10, e, 0.1),
        lambda e: M.rmse_3d(e, np.zeros_like(e)),
        lambda e: M.attitude_rmse(np.column_stack([e, e, e]), np.zeros((10, 3))),
    ],
)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_nonfinite_signal_raises_unless_allowed(fn, bad):
    e = np.zeros(10)
    e[3] = bad
    with pytest.raises(ValueError, match="NaN"):
        fn(e)


def test_allow_nan_propagates():
    e = np.zeros(10)
    e[3] = np.nan
    assert math.isnan(M.rmse(e, allow_nan=True))
    assert math.isnan(M.iae(T10, e, allow_nan=True))
    assert math.isnan(M.total_variation_rate(T10, e, allow_nan=True))
    e[-1] = np.nan  # NaN counts as outside the band
    assert M.settling_time(T10, e, 0.1, allow_nan=True) == math.inf
    log = _synthetic_log()
    log["pos"][-1] = np.nan
    with pytest.raises(ValueError, match="pos"):
        M.summarize(log)
    s = M.summarize(log, allow_nan=True)
    assert math.isnan(s["rmse_x"]) and math.isnan(s["iae_x"])
    assert math.isfinite(s["iae_psi"]) and math.isfinite(s["tv_u2"])


@pytest.mark.parametrize(
    "mutate",
    [
        lambda log: log.pop("t"),
        lambda log: log.pop("wrench"),
        lambda log: log.pop("termination"),
        lambda log: log.update(t=log["t"][:1]),  # too short
        lambda log: log.update(pos=log["pos"][:-1]),  # length mismatch
        lambda log: log.update(wrench=log["wrench"][:, :3]),  # wrong width
        lambda log: log.update(euler_ref=log["euler_ref"][:, :2]),
        lambda log: log.update(sat_flags=log["sat_flags"][:-1]),
        lambda log: log.update(action=log["action"] * np.nan),
    ],
)
def test_summarize_bad_logs_raise(mutate):
    log = _synthetic_log()
    mutate(log)
    with pytest.raises(ValueError):
        M.summarize(log)


def _rollout_style(log: dict) -> dict:
    """Append the final-state row of agents.rollout.rollout: state repeated, commands padded with zeros."""
    out = dict(log)
    n = len(log["t"])
    dt = log["t"][1] - log["t"][0]
    out["t"] = np.append(log["t"], log["t"][-1] + dt)
    for key in ("pos", "ref_pos", "euler", "euler_ref"):
        out[key] = np.vstack([log[key], log[key][-1:]])
    out["pos"][-1] += 100.0  # a wild final state must not enter any metric
    for key in ("wrench", "action"):
        out[key] = np.vstack([log[key], np.zeros((1, 4))])
    out["sat_flags"] = np.append(log["sat_flags"], 0)
    out["steps"] = n
    return out


def test_summarize_drops_rollout_padding_row():
    base = M.summarize(_synthetic_log(), settle_band=0.15, settle_after=0.5)
    padded = _rollout_style(_synthetic_log())
    s = M.summarize(padded, settle_band=0.15, settle_after=0.5)
    assert s == pytest.approx(base, rel=1e-12, abs=1e-15)
    # without the detection the zero padding adds a jump of 4.7677 N to TV(u1) and the final state counts
    s_all = M.summarize(padded, settle_band=0.15, drop_last=False)
    assert s_all["tv_u1"] == pytest.approx(4.7677 / 1.001)
    assert s_all["max_err_3d"] > 100.0
    # explicit drop works without "steps"
    del padded["steps"]
    assert M.summarize(padded, settle_band=0.15, settle_after=0.5, drop_last=True) == pytest.approx(
        base, rel=1e-12, abs=1e-15)
    # a final non-finite state (divergence) is not read
    padded = _rollout_style(_synthetic_log())
    padded["pos"][-1] = np.nan
    assert math.isfinite(M.summarize(padded)["rmse_3d"])


def test_summarize_drop_last_too_short():
    log = _synthetic_log(n=2)
    with pytest.raises(ValueError, match="padded"):
        M.summarize(log, drop_last=True)
