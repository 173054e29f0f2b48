"""Gain sets of ControllerPolicy (tuned by default on the realistic preset, recorded fallback), ``id@set`` policy
specs, the ``gains`` column of evaluations, and smoke runs of scripts/benchmark_v2.py and scripts/soak.py."""

import json
from pathlib import Path

import gymnasium as gym
import pytest

import baselines
import quav_gym  # noqa: F401
from agents import cli
from agents import evaluate as ev
from agents.policies import GAIN_SETS, ControllerPolicy, default_gains
from agents.runio import read_csv
from baselines import gains as G

SHORT = {"episode_s": 0.05}


def _write_tuned(directory: Path, cid: str, **changes: float) -> Path:
    values = {**G.set_values(cid, "realistic"), **changes}
    prov = {k: "x" for k in G.PROVENANCE_KEYS}
    path = directory / f"{cid}.json"
    path.write_text(json.dumps({"controller": cid, "base": "realistic", "gains": values, "provenance": prov}))
    return path


@pytest.fixture
def tuned_dir(tmp_path, monkeypatch):
    """A tuned-gains folder with st-smc only (pos.kp = 3.0); smc has no file."""
    monkeypatch.setenv(G.TUNED_DIR_ENV, str(tmp_path))
    _write_tuned(tmp_path, "st-smc", **{"pos.kp": 3.0})
    return tmp_path


def test_realistic_preset_defaults_to_tuned_and_records_the_fallback(tuned_dir):
    env = gym.make("QuavWind-v0")
    tuned = ControllerPolicy("st-smc", env)
    assert tuned.gains == "tuned" and tuned.gains_fallback == ""
    assert tuned.batch_controller.pos_gains.kp == 3.0
    assert default_gains("st-smc", env) == "tuned"
    # no file: realistic, and the policy says why
    plain = ControllerPolicy("smc", env)
    assert plain.gains == "realistic" and "no tuned gains for smc" in plain.gains_fallback
    assert default_gains("smc", env) == "realistic"
    # the other sets stay selectable, without a fallback note
    for gain_set in ("book", "realistic"):
        p = ControllerPolicy("st-smc", env, gains=gain_set)
        assert p.gains == gain_set and p.gains_fallback == ""
    assert ControllerPolicy("st-smc", env, gains="book").batch_controller.pos_gains.kp == 2.47


def test_book_preset_keeps_the_book_gains(tuned_dir):
    env = gym.make("QuavWind-v0", preset="book")
    assert ControllerPolicy("st-smc", env).gains == "book"
    assert default_gains("st-smc", env) == "book"
    assert ControllerPolicy("st-smc", env).batch_controller.pos_gains.kp == 2.47
    assert ControllerPolicy(baselines.make("st-smc", gains="realistic"), env).gains == "realistic"


def test_a_broken_tuned_file_is_an_error_not_a_fallback(tmp_path, monkeypatch):
    monkeypatch.setenv(G.TUNED_DIR_ENV, str(tmp_path))
    (tmp_path / "st-smc.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"cannot read tuned gains"):
        ControllerPolicy("st-smc", gym.make("QuavWind-v0"))


def test_policy_specs_name_a_gain_set():
    assert GAIN_SETS == ("book", "realistic", "tuned")
    for gain_set in GAIN_SETS:
        spec = ev.parse_policy(f"st-smc@{gain_set}")
        assert (spec.name, spec.kind, spec.target, dict(spec.config)) == (f"st-smc@{gain_set}", "controller", "st-smc",
                                                                           {"gains": gain_set})
    assert ev.parse_policy("mine=smc@book").name == "mine"
    assert dict(ev.parse_policy("smc").config) == {}  # the default set is the policy's choice
    assert cli.policies_from(["all@book", "st-smc"]) == [f"{c}@book" for c in baselines.names()] + ["st-smc"]


def test_evaluation_carries_the_gain_set_flown(tuned_dir, tmp_path):
    cfg = ev.EvalConfig(seeds=2, env_kwargs=SHORT, progress=False, n_boot=20, out=tmp_path / "ev", save_logs=True)
    res = ev.evaluate(["st-smc", "smc", "st-smc@book"], cfg)
    assert {(r["policy"], r["gains"]) for r in res.rows} == {("st-smc", "tuned"), ("smc", "realistic"),
                                                              ("st-smc@book", "book")}
    assert "gains_fallback" in res.notes["smc"] and "gains_fallback" not in res.notes["st-smc"]
    assert "**No tuned gains** for smc" in res.markdown
    csv_rows = read_csv(tmp_path / "ev" / "episodes.csv")
    assert [r["gains"] for r in csv_rows] == ["tuned", "tuned", "realistic", "realistic", "book", "book"]
    bench = (tmp_path / "ev" / "benchmark.md").read_text()
    assert "| gains |" in bench and "| st-smc@book | - | book |" in bench
    assert [r["gains"] for r in ev.recompute(tmp_path / "ev")] == [r["gains"] for r in csv_rows]


def test_explicit_tuned_without_a_file_fails_before_any_episode(tmp_path, monkeypatch):
    monkeypatch.setenv(G.TUNED_DIR_ENV, str(tmp_path))
    with pytest.raises(ValueError, match=r"smc: no tuned gains"):
        ev.evaluate(["smc@tuned"], ev.EvalConfig(seeds=1, env_kwargs=SHORT, progress=False))


# ------------------------------------------------------------------------------------------- scripts


def test_benchmark_v2_smoke(tuned_dir, tmp_path):
    from scripts import benchmark_v2 as bv2

    head = bv2.run(["st-smc", "smc"], seeds=2, jobs=1, out=tmp_path / "b", sweep_top=1, sweep_seeds=1,
                   env_kwargs={"episode_s": 0.1}, n_boot=20, progress=False, command="python -m scripts.benchmark_v2")
    root = tmp_path / "b"
    assert head["untuned"] == ["smc"] and head["tuned"] == 1 and head["sweep_policies"] == ["st-smc@tuned"]
    assert head["never_crash_tuned"] == ["st-smc"] and set(head["rmse_tuned_minus_book"]) == {"st-smc"}
    for name in ("benchmark.md", "controllers.csv", "paired.csv", "pareto.png", "rmse_box.png", "headline.json",
                 "eval/episodes.csv", "sweep/sweep.md", "sweep/sweep.png"):
        assert (root / name).exists(), name
    md = (root / "benchmark.md").read_text()
    assert md.startswith("# Benchmark v2") and "```\npython -m scripts.benchmark_v2\n```" in md
    assert (root / "sweep" / "sweep.md").read_text().startswith("```\npython -m scripts.benchmark_v2")
    table = read_csv(root / "controllers.csv")
    assert [(r["controller"], r["gains"]) for r in table] == [("st-smc", "book"), ("st-smc", "tuned"),
                                                              ("smc", "book")]
    paired = read_csv(root / "paired.csv")
    assert {r["metric"] for r in paired} == set(bv2.METRICS) and {r["controller"] for r in paired} == {"st-smc"}
    assert {r["turbulence"] if "turbulence" in r else r["value"] for r in read_csv(root / "sweep" / "sweep.csv")
            if r["axis"] == "turbulence"} == {"none", "mil", "light", "moderate", "severe"}


def test_pareto_front_keeps_the_non_dominated_points():
    from scripts.benchmark_v2 import pareto_front

    pts = [(1.0, 5.0), (2.0, 2.0), (3.0, 3.0), (0.5, 9.0), (float("nan"), 0.1), (2.0, 2.0)]
    assert pareto_front(pts) == [3, 0, 1, 5]


def test_soak_batch_smoke(tuned_dir):
    from scripts import soak

    r = soak.soak_batch("st-smc", [0, 1], env_kwargs={"episode_s": 0.1})
    assert (r.episodes, r.problems, r.gains, r.reasons) == (2, 0, "tuned", {"time_limit": 2})
    merged = soak.soak(["st-smc"], episodes=3, batch=2, env_kwargs={"episode_s": 0.1}, progress=False)[0]
    assert (merged.episodes, merged.crashes, merged.reasons) == (3, 0, {"time_limit": 3})
    md = soak.soak_markdown([merged], "python -m scripts.soak", 3, 2, 1.0, 1)
    assert "| st-smc | tuned | 3 | 0 | time_limit 3 | 0 |" in md
    # Crashed seeds are listed in full, merged in seed order.
    a, b = soak.SoakResult("x", crashes=1, crash_seeds=[7]), soak.SoakResult("x", crashes=1, crash_seeds=[3])
    a.merge(b)
    assert a.crash_seeds == [3, 7]
    assert "* x: 3, 7" in soak.soak_markdown([a], "python -m scripts.soak", 2, 1, 1.0, 1)
    with pytest.raises(ValueError, match=r"training seeds 0..10000 must lie in 0..9999"):
        soak.soak(["st-smc"], episodes=10_001)


def test_soak_update_replaces_only_the_rows_flown(tmp_path, tuned_dir):
    from scripts import soak

    out = tmp_path / "soak.md"
    old = [soak.SoakResult("fl", "tuned", 3, 1, {"time_limit": 2, "position_error": 1}, 0, [], [2], 1.5),
           soak.SoakResult("st-smc", "tuned", 3, 0, {"time_limit": 3}, 0, [], [], 2.0)]
    out.write_text(soak.soak_markdown(old, "python -m scripts.soak --episodes 3", 3, 2, 3.5, 1))
    rows, commands, episodes = soak.read_soak_markdown(out.read_text())
    assert episodes == 3 and commands == ["python -m scripts.soak --episodes 3"]
    assert [(r.controller, r.crashes, r.reasons, r.crash_seeds) for r in rows] == [
        ("fl", 1, {"time_limit": 2, "position_error": 1}, [2]), ("st-smc", 0, {"time_limit": 3}, [])]
    assert soak.main(["--episodes", "3", "--batch", "3", "--controllers", "st-smc", "--episode-s", "0.1",
                      "--out", str(out), "--update", "--quiet"]) == 0
    rows, commands, _ = soak.read_soak_markdown(out.read_text())
    assert [r.controller for r in rows] == ["fl", "st-smc"] and rows[0].crash_seeds == [2]  # fl kept as it was
    assert len(commands) == 2 and "--update" in commands[1]
    assert "flew `st-smc` again" in out.read_text()
    # Another episode count than the file's is refused rather than mixed in.
    assert soak.main(["--episodes", "2", "--batch", "2", "--controllers", "st-smc", "--episode-s", "0.1",
                      "--out", str(out), "--update", "--quiet"]) == 2
