"""The scripts behind results/ tables: light_seeds, ablation_table, catchup_feedforward, residual_magnitude,
tail_episode and pilot_score."""

from __future__ import annotations

import numpy as np
import pytest

from scripts import ablation_table, light_seeds


def test_light_seeds_are_the_lightest_vehicles_plus_a_typical_block():
    m = light_seeds.masses(200)
    assert m.shape == (200,) and np.all((m > 0.3) & (m < 0.7))  # the default task's mass draw [kg]
    seeds, q = light_seeds.light_seeds(quantile=0.2, below=150, plus=20, n=200)
    assert q == pytest.approx(np.quantile(m, 0.2))
    assert set(range(20)) <= set(seeds) and seeds == sorted(seeds)
    extra = [s for s in seeds if s >= 20]
    assert extra and all(m[s] <= q and s < 150 for s in extra)
    assert {s for s in range(20, 150) if m[s] <= q} == set(extra)  # every light one, none missed
    with pytest.raises(ValueError, match="quantile: must lie in"):
        light_seeds.light_seeds(quantile=1.0, n=10)


def test_ablation_reads_report_tables(tmp_path):
    md = tmp_path / "agents_x.md"
    head = ablation_table.SETTLED_HEAD
    md.write_text("# x\n\n| configuration | steps/seed | RMSE mean [95 % CI] | agent - prior [95 % CI] | relative | "
                  f"P(improve) | crash | torque TV [N m/s] | {head} |\n|---|---|---|---|---|---|---|---|---|\n"
                  "| PPO residual (`ppo-acc`) | 1000 | 0.03 [0.02, 0.04] | +0.01 [+0.00, +0.02] | +5.0 % | 0.2 | "
                  "0.000 | 1.5 | -0.001 [-0.002, -0.000] (-9.0 %) |\n\nText | not a table row\n\n"
                  "| configuration (split at 2 s) | prior start RMSE [m] |\n|---|---|\n"
                  "| `ppo-acc` (`ppo-acc`) | 0.07 |\n")
    rows = ablation_table.report_rows(md)
    assert list(rows) == ["ppo-acc"] and rows["ppo-acc"]["relative"] == "+5.0 %"  # the split table is not read
    assert rows["ppo-acc"][head] == "-0.001 [-0.002, -0.000] (-9.0 %)"
    assert ablation_table.axes("ppo-acc-h4-asym")["critic"] == "asymmetric"
    assert ablation_table.axes("ppo-scratch")["level"] == "-"
    assert ablation_table.axes("sac-acc")["algorithm"] == "SAC"
    # The residual scale: the level's default unless the configuration sets one; none without a prior.
    assert ablation_table.axes("ppo-wrench")["scale"] == "0.2"
    assert ablation_table.axes("ppo-acc-s2-5m")["scale"] == "2 m/s^2"
    assert ablation_table.axes("ppo-scratch")["scale"] == "-"
    assert ablation_table.axes("ppo-acc-s2-sq-5m")["reward"] == "+ tracking_sq 100"


def test_catchup_feedforward_is_piecewise_linear_in_time_and_zero_after():
    from scripts import catchup_feedforward as cf

    t = cf.knots_times()
    assert t[0] == 0.0 and t[-1] == pytest.approx(cf.T_FF) and np.allclose(np.diff(t), cf.KNOT_DT)
    knots = np.zeros((3, t.size))
    knots[1, 1] = 2.0  # y: a triangle peaking at the second knot
    assert np.allclose(cf.correction(knots.ravel(), t[1]), [0.0, 2.0, 0.0])
    assert np.allclose(cf.correction(knots.ravel(), 0.5 * (t[0] + t[1])), [0.0, 1.0, 0.0])
    assert np.allclose(cf.correction(knots.ravel(), cf.T_FF), 0.0)  # off from T_FF on
    flown = cf.fly(np.zeros(3 * t.size), {**cf.CALM_NOMINAL, "episode_s": 0.5}, None)
    assert flown["crashed"] == 0.0 and np.isnan(flown["settled"]) and flown["start"] == flown["rmse"] > 0
    # A smaller bound clips the same knots: a 2 m/s^2 knot flown within +-0.5 equals a 0.5 m/s^2 one.
    big, small = np.zeros(3 * t.size), np.zeros(3 * t.size)
    big[t.size] = 2.0
    small[t.size] = 0.5
    kw = {**cf.CALM_NOMINAL, "episode_s": 0.3}
    assert cf.fly(big, kw, None, bound=0.5) == cf.fly(small, kw, None)
    assert cf.fly(big, kw, None) != cf.fly(small, kw, None)


def test_catchup_feedforward_batched_equals_one_env_at_a_time():
    from scripts import catchup_feedforward as cf

    knots = np.zeros(3 * cf.knots_times().size)
    knots[[0, 12, 25]] = [1.5, -2.0, 0.7]  # a correction on every axis
    kw = {"episode_s": 2.1}  # past the split, so every metric is a number
    batched = cf.fly_many(knots, kw, [3, 5], bound=1.0)
    assert batched == [cf.fly(knots, kw, 3, bound=1.0), cf.fly(knots, kw, 5, bound=1.0)]
    assert batched != cf.fly_many(np.zeros_like(knots), kw, [3, 5])


def test_residual_magnitude_of_a_shipped_agent_stays_in_its_bound():
    from scripts import residual_magnitude as rm

    m = rm.magnitudes(rm.ROOT / "results" / "agents" / "ppo-acc-searched", [9000])
    assert m["scale"] == pytest.approx(0.599, abs=1e-3)
    for key in ("start_mean", "start_max", "settled_mean"):
        assert m[key].shape == (3,) and np.all((m[key] >= 0) & (m[key] <= m["scale"]))
    assert np.all(m["start_mean"] <= m["start_max"]) and 0.0 <= m["share_over_half"] <= 1.0
    with pytest.raises(ValueError, match="acceleration-level"):
        rm.magnitudes(rm.ROOT / "results" / "agents" / "ppo-wrench", [9000])


def test_tail_episode_rows_and_bad_arguments(tmp_path, capsys):
    import gymnasium as gym

    from agents.evaluate import parse_policy
    from agents.policies import build_policy
    from agents.rollout import rollout_batch
    from scripts import tail_episode as te

    kw = {"episode_s": 0.3}
    log = rollout_batch(build_policy(parse_policy("nlimc@tuned"), gym.make("QuavWind-v0", **kw)), [1], kw)[0]
    rows = te.trace(log, None)
    assert len(rows) == 7 and rows[0].startswith("| 0.00 | 0.000 | +0.000 |")  # 0, 0.05, ..., 0.30 s
    assert all(r.count("|") == 7 for r in rows)
    with_res = te.trace(log, np.full((31, 3), [0.0, 3.0, 4.0]))
    assert all(r.count("|") == 8 and r.endswith(" 5.00 |") for r in with_res)
    for argv, match in ((["--seed", "10000"], "--seed:"), (["--run", str(tmp_path)], "--run: no run folder")):
        with pytest.raises(SystemExit) as exc:
            te.main([*argv, "--out", str(tmp_path / "x.md")])
        assert exc.value.code == 2 and match in capsys.readouterr().err


def test_pilot_score_writes_a_row_per_run_and_refuses_evaluation_seeds(tmp_path, capsys):
    from scripts import pilot_score as ps

    run = ps.ROOT / "results" / "agents" / "ars-acc-ff30-fade-m40"
    out = tmp_path / "p.md"
    ps.main([str(run), "--seeds", "9000-9001", "--jobs", "1", "--out", str(out)])
    rows = [r for r in out.read_text().splitlines() if r.startswith("| `")]
    assert [r.split("|")[1].strip() for r in rows] == ["`nlimc@tuned`", "`ars-acc-ff30-fade-m40`"]
    assert rows[1].count("|") == 10 and " % |" in rows[1]
    for argv, match in ((["--seeds", "9999-10000"], "--seeds:"), ([], "is not a finished run folder")):
        with pytest.raises(SystemExit) as exc:
            ps.main([str(tmp_path if not argv else run), *argv, "--out", str(out)])
        assert exc.value.code == 2 and match in capsys.readouterr().err


def test_catchup_oracle_fits_each_seed_and_checks_its_arguments(tmp_path, capsys):
    from scripts import catchup_oracle as co

    out = tmp_path / "o.md"
    co.main(["--seeds", "9250-9250", "--evals", "40", "--out", str(out)])
    text = out.read_text()
    rows = [r for r in text.splitlines() if r.startswith("| ") and not r.startswith("| policy")
            and not r.startswith("| seed")]
    assert [r.split("|")[1].strip() for r in rows[:2]] == ["NLIMC", "clairvoyant fit"]
    fit = co.clairvoyant(9250, 40, 2.0)
    assert fit["fit_after"] <= fit["fit_before"] and np.all(np.abs(fit["knots"]) <= 2.0)  # Powell never worsens
    # Fitted in calm air it knows the plant only: the episode it is fitted on is not the one it is scored on.
    plant = co.clairvoyant(9250, 40, 2.0, "plant")
    assert plant["nlimc"] == fit["nlimc"] and plant["fit_before"] != fit["fit_before"]
    for argv, match in ((["--seeds", "10000-10001"], "--seeds:"), (["--bound", "7"], "--bound must lie"),
                        (["--agent", str(tmp_path)], "--agent:"), (["--knows", "turbulence"], "--knows")):
        with pytest.raises(SystemExit) as exc:
            co.main([*argv, "--out", str(out)])
        assert exc.value.code == 2 and match in capsys.readouterr().err


def test_a_selecting_configuration_is_scored_by_its_best_snapshot(tmp_path, monkeypatch):
    from scripts import agents_experiment as ae

    monkeypatch.setattr(ae, "RUNS", tmp_path)
    for name in ("ars-acc-ff30-fade-m40", "ars-acc-ff30-fade-m40-sel"):
        for seed in (1, 0, 2):
            (tmp_path / name / f"seed{seed}").mkdir(parents=True)
            if seed != 2:  # seed 2 has not finished: no model.zip
                (tmp_path / name / f"seed{seed}" / "model.zip").write_bytes(b"")
    plain = ae.agent_folders("ars-acc-ff30-fade-m40")
    assert [(r.name, f.name) for r, f in plain] == [("seed0", "seed0"), ("seed1", "seed1")]
    best = ae.agent_folders("ars-acc-ff30-fade-m40-sel")
    assert [(r.name, f.relative_to(r).as_posix()) for r, f in best] == [("seed0", "best"), ("seed1", "best")]
