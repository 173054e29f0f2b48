"""Fast checks of scripts/integrator_accuracy.py: RK4 at the default sim_dt against the DOP853 reference."""

from __future__ import annotations

import importlib.util
import math
import pathlib
import sys

import numpy as np
import pytest

from quav_gym import scenarios
from quav_gym.rotation import euler_to_quat

_PATH = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "integrator_accuracy.py"


@pytest.fixture(scope="module")
def ia():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("integrator_accuracy", _PATH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_attitude_error_is_the_relative_rotation_angle(ia) -> None:  # type: ignore[no-untyped-def]
    q0 = euler_to_quat([0.1, -0.2, 0.3])
    angle = 0.05  # rad, about body x
    dq = np.array([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0])
    w0, v0 = q0[0], q0[1:]
    q1 = np.array([w0 * dq[0] - v0 @ dq[1:], *(w0 * dq[1:] + dq[0] * v0 + np.cross(v0, dq[1:]))])
    assert ia.attitude_error(q1[None], q0[None])[0] == pytest.approx(angle, rel=1e-9)
    assert ia.attitude_error(-q1[None], q0[None])[0] == pytest.approx(angle, rel=1e-9)  # double cover


def test_rk4_at_default_sim_dt_matches_reference_over_1s(ia) -> None:  # type: ignore[no-untyped-def]
    setup = ia.build_setup(duration=1.0)
    p = setup.p
    _, commands = ia.fly(setup, ia.rk4_advance(p, ia.RECORD_DT))
    xs_ref, _ = ia.fly(setup, ia.reference_advance(p), commands)
    sim_dt = scenarios.get("default").sim_dt
    err = ia.errors(ia.fly(setup, ia.rk4_advance(p, sim_dt), commands)[0], xs_ref)
    err_coarse = ia.errors(ia.fly(setup, ia.rk4_advance(p, ia.CTRL_DT), commands)[0], xs_ref)
    assert err["pos_max_mm"] < 1e-3  # 1 um over 1 s (20 s open loop: 0.18 mm, results/integrator_accuracy.md)
    assert err["att_max_mrad"] < 1e-3
    assert err["rotor_max_rad_s"] < 1e-3
    # The comparison resolves RK4's convergence: 10x the step gives far more than 10x the error.
    assert err_coarse["pos_max_mm"] > 1e3 * err["pos_max_mm"]


def test_run_core_and_report(ia) -> None:  # type: ignore[no-untyped-def]
    res = ia.run(duration=0.2, sim_dts=(0.001, 0.005), closed_loop=True, check_reference=False, timing_repeats=1)
    assert [r["sim_dt_ms"] for r in res["open_loop"]] == [1.0, 5.0]
    assert all(r["finite"] and r["pos_max_mm"] < 1.0 for r in res["open_loop"])
    assert res["verdict_sim_dt_ms"] == 5.0
    assert len(res["closed_loop"]) == 2
    res["machine"], res["date"] = {"cpu": "test", "nproc": "1", "python": "3"}, "today"
    text = ia.write_markdown(res, "python scripts/integrator_accuracy.py --duration 0.2")
    assert "| 5 | 2 |" in text and "## Verdict" in text
