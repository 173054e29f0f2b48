"""Search spaces beside the gains, gains="tuned", and agents.tune (docs/controllers.md#tuning)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import baselines
from baselines import gains as G
from quav_gym.dynamics import State
from quav_gym.params import QuadParams
from quav_gym.reference import RefPoint

optuna = pytest.importorskip("optuna")

from agents import tune as T  # noqa: E402

IDS = baselines.names()
#: A small, fast study: few seeds, a short horizon (the objective's code path, not a tuning result).
QUICK = {"seeds": (0, 1, 2, 3), "max_steps": 120}


# ------------------------------------------------------------------------------------------ search spaces


def _perturbed_hover():
    state = State(pos=np.array([0.3, -0.2, 1.1]), vel=np.array([0.1, 0.0, -0.1]), euler=np.array([0.02, -0.01, 0.1]),
                  euler_rate=np.array([0.1, 0.0, 0.0]), body_rate=np.array([0.1, 0.0, 0.0]),
                  rotor_speeds=np.full(4, 400.0))
    ref = RefPoint(pos=np.array([0.0, 0.0, 1.0]), vel=np.zeros(3), acc=np.zeros(3), yaw=0.0, yaw_rate=0.0,
                   yaw_acc=0.0)
    return state, ref


def test_every_id_has_a_search_space():
    assert len(IDS) == 22
    for cid in IDS:
        space = G.search_space(cid)
        assert space, cid
        assert all(isinstance(r, G.GainRange) for r in space.values()), cid


@pytest.mark.parametrize("cid", IDS)
def test_space_names_are_real_gains_and_hold_book_and_realistic(cid):
    space = G.search_space(cid)
    for gain_set in ("book", "realistic"):
        values = G.set_values(cid, gain_set)  # raises if a name addresses no gain
        assert set(values) == set(space)
        outside = {k: (v, space[k]) for k, v in values.items() if v not in space[k]}
        assert not outside, f"{cid} {gain_set}: {outside}"


@pytest.mark.parametrize("cid", IDS)
def test_gain_config_applies_exactly_the_named_gains(cid):
    space = G.search_space(cid)
    # Geometric / arithmetic middle of every range: a valid law by construction of the ranges.
    mid = {k: float(np.sqrt(r.low * r.high)) if r.log else 0.5 * (r.low + r.high) for k, r in space.items()}
    ctrl = baselines.make(cid, **G.gain_config(cid, mid, base="book"))
    got = G.gain_values(ctrl)
    np.testing.assert_allclose([got[k] for k in mid], [mid[k] for k in mid], rtol=1e-12)


@pytest.mark.parametrize("cid", IDS)
def test_book_values_through_gain_config_reproduce_the_set(cid):
    """Applying a set's own values changes nothing: same wrench at a perturbed hover state."""
    p = QuadParams()
    for gain_set in ("book", "realistic"):
        ref_ctrl = baselines.make(cid, p, 0.01, gains=gain_set)
        ctrl = baselines.make(cid, p, 0.01, **G.gain_config(cid, G.set_values(cid, gain_set), base=gain_set))
        state, ref = _perturbed_hover()
        for t in (0.0, 0.01):  # two steps: the integrators and adaptive laws act too
            np.testing.assert_array_equal(ctrl(t, state, ref), ref_ctrl(t, state, ref))


def test_bad_gain_names():
    with pytest.raises(ValueError, match="not tunable"):
        G.gain_config("st-smc", {"pos.nope": 1.0})
    with pytest.raises(ValueError, match="different values"):
        G.gain_values(baselines.make("b-itsmc"), ["c1_pos"])  # x, y, z differ: must be indexed
    with pytest.raises(ValueError, match="unknown controller"):
        G.search_space("st-smcc")


# ------------------------------------------------------------------------------------------ gains="tuned"


def _write_tuned(directory: Path, cid: str, gains: dict, **extra) -> Path:
    prov = {k: "x" for k in G.PROVENANCE_KEYS}
    data = {"controller": cid, "base": "realistic", "gains": gains, "provenance": prov, **extra}
    path = directory / f"{cid}.json"
    path.write_text(json.dumps(data))
    return path


def test_tuned_loads_from_the_overridable_directory(tmp_path, monkeypatch):
    monkeypatch.setenv(G.TUNED_DIR_ENV, str(tmp_path))
    values = G.set_values("st-smc", "realistic")
    values["pos.kp"] = 3.0
    _write_tuned(tmp_path, "st-smc", values)
    ctrl = baselines.make("st-smc", gains="tuned")
    assert ctrl.pos_gains.kp == 3.0 and ctrl.att_gains.kp == values["att.kp"]
    assert ctrl.config["gains"] == "tuned" and ctrl.config["tuned_file"].endswith("st-smc.json")
    # book and realistic stay selectable and keep their gains
    assert baselines.make("st-smc", gains="book").pos_gains.kp == 2.47


def test_tuned_without_file_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv(G.TUNED_DIR_ENV, str(tmp_path))
    with pytest.raises(ValueError, match=r"st-smc: no tuned gains .*st-smc\.json"):
        baselines.make("st-smc", gains="tuned")


def test_tuned_missing_or_extra_names_fail_at_load(tmp_path, monkeypatch):
    monkeypatch.setenv(G.TUNED_DIR_ENV, str(tmp_path))
    values = G.set_values("smc", "realistic")
    del values["k_att"]
    values["k_yaw"] = 1.0
    _write_tuned(tmp_path, "smc", values)
    with pytest.raises(ValueError, match=r"missing \['k_att'\], extra \['k_yaw'\]"):
        baselines.make("smc", gains="tuned")


def test_tuned_needs_provenance(tmp_path):
    path = _write_tuned(tmp_path, "fl", G.set_values("fl", "book"))
    data = json.loads(path.read_text())
    del data["provenance"]["seeds"]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="provenance"):
        G.load_tuned("fl", tmp_path)


def test_every_controller_ships_a_valid_tuned_set_with_provenance():
    """The committed tuned sets (docs/controllers.md#tuning): one per id, loadable, tuned on training seeds."""
    import baselines

    shipped = Path(G.__file__).parent / "tuned"
    assert sorted(p.stem for p in shipped.glob("*.json")) == sorted(baselines.names())
    for cid in baselines.names():
        t = G.load_tuned(cid, shipped)  # raises on missing/extra gain names or missing provenance
        prov = json.loads((shipped / f"{cid}.json").read_text())["provenance"]
        assert T.parse_seeds(str(prov["seeds"])), cid  # raises on an evaluation seed (or any seed outside 0..9999)
        assert prov["trials"] >= 1 and prov["study"].startswith(f"tune-{cid}")  # tune-<id>, or a refinement
        if prov.get("warm_start"):  # refined from an earlier study, itself on training seeds
            assert prov["warm_start"]["study"].startswith(f"tune-{cid}")
        assert t is not None


# ------------------------------------------------------------------------------------------ agents.tune


def test_bad_inputs(tmp_path):
    base = T.TuneConfig("st-smc", run_dir=str(tmp_path), **QUICK)
    with pytest.raises(ValueError, match=r"controller: unknown controller id 'st-smcc'.*Did you mean 'st-smc'"):
        T.tune(T.TuneConfig("st-smcc"))
    for n in (0, -3):
        with pytest.raises(ValueError, match="n_trials: must be a positive integer"):
            T.tune(T.TuneConfig("st-smc", n_trials=n))
    with pytest.raises(ValueError, match=r"seeds: 10000 is an evaluation seed.*0\.\.9999"):
        T.tune(T.TuneConfig("st-smc", seeds=(0, 10_000)))
    with pytest.raises(ValueError, match="seeds: need at least one"):
        T.tune(T.TuneConfig("st-smc", seeds=()))
    with pytest.raises(ValueError, match="n_jobs"):
        T.check_config(T.TuneConfig("st-smc", n_jobs=0))
    (tmp_path / "file.txt").write_text("")
    (tmp_path / "garbage.db").write_bytes(b"not a database" * 100)
    for url in ("not a url", "nosuchdb://x/y", f"sqlite:///{tmp_path}/file.txt/sub/tune.db",
                f"sqlite:///{tmp_path}/garbage.db"):
        with pytest.raises(ValueError, match=r"storage: .*accepted: an SQLAlchemy URL"):
            T.tune(T.TuneConfig("st-smc", storage=url, **QUICK))
    with pytest.raises(ValueError, match="seeds: 12345 is an evaluation seed"):
        T.evaluate_gains(T.TuneConfig("st-smc", seeds=(12345,)), {})
    with pytest.raises(ValueError, match="seeds: 'a-b' is not a seed list"):
        T.parse_seeds("a-b")
    assert T.parse_seeds("0-3,7") == (0, 1, 2, 3, 7)
    assert T.check_config(base).seeds == (0, 1, 2, 3)


def test_objective_terms_from_logs():
    log = {"steps": 3, "t": np.array([0.0, 0.1, 0.2, 0.3]), "pos": np.array([[0, 0, 1.0]] * 4),
           "ref_pos": np.zeros((4, 3)), "wrench": np.array([[5, 0, 0, 0], [5, 1, 0, 0], [5, 0, 0, 0], [0, 0, 0, 0.0]]),
           "termination": ""}
    rmse, tv, crashed, peak = T.episode_terms(log)
    # RMSE of a 1 m error; TV of u2 over the first 3 rows: |1| + |-1| over 0.3 s (the padding row left out).
    assert rmse == pytest.approx(1.0) and tv == pytest.approx(2.0 / 0.3) and not crashed and peak == 1.0
    assert T.objective_value([1.0], [10.0], [1.0], crash_penalty=10, chatter_weight=0.01) == pytest.approx(11.1)
    # A crashed episode's peak is the crash bound, whatever it reached before (here a tilt crash at 1 m).
    assert T.episode_terms({**log, "termination": "tilt"})[3] == 5.0


def test_tail_term_is_the_mean_of_the_worst_fraction():
    peaks = np.arange(1.0, 101.0)  # 1..100 m
    assert T.tail_mean(peaks, 0.05) == pytest.approx(np.mean([96, 97, 98, 99, 100]))
    assert T.tail_mean(peaks, 0.001) == 100.0  # at least one episode
    assert T.tail_mean(peaks, 1.0) == pytest.approx(50.5)
    assert T.tail_mean(np.arange(600.0), 0.05) == pytest.approx(np.mean(np.arange(570.0, 600.0)))  # 30, not 31
    r, v, c = np.full(100, 0.1), np.zeros(100), np.zeros(100)
    base = T.objective_value(r, v, c, 10, 0.01)
    assert T.objective_value(r, v, c, 10, 0.01, peaks, tail_weight=0.1) == pytest.approx(base + 0.1 * 98.0)
    assert T.objective_value(r, v, c, 10, 0.01, None, tail_weight=0.0) == base
    with pytest.raises(ValueError, match=r"peak: .*tail_weight > 0"):
        T.objective_value(r, v, c, 10, 0.01, None, tail_weight=0.1)
    for bad in (0.0, -0.1, 1.5, float("nan"), True):
        with pytest.raises(ValueError, match=r"tail_fraction: must be a fraction in \(0, 1\]"):
            T.check_config(T.TuneConfig("st-smc", tail_fraction=bad))
    for bad in (-1.0, float("inf")):
        with pytest.raises(ValueError, match="tail_weight: must be a finite number >= 0"):
            T.check_config(T.TuneConfig("st-smc", tail_weight=bad))


def test_tail_weighted_study_records_its_objective(tmp_path):
    cfg = T.TuneConfig("st-smc", n_trials=2, run_dir=str(tmp_path), tail_weight=0.1, tail_fraction=0.25, **QUICK)
    study = T.tune(cfg)
    t0 = study.trials[0]
    # J of the base-set trial is its terms put together: the tail term on top of the usual objective.
    assert t0.value == pytest.approx(t0.user_attrs["rmse"] + 10 * t0.user_attrs["crash_rate"]
                                     + 0.01 * t0.user_attrs["tv_torque"] + 0.1 * t0.user_attrs["tail_peak"])
    assert 0 < t0.user_attrs["tail_peak"] < 5.0
    data = json.loads(T.write_tuned(study, tmp_path / "tuned", command="x").read_text())
    assert "0.1 * mean of the worst 0.25 of the episode peak position errors" in data["provenance"]["objective"]
    assert "tail_peak" in data["provenance"]["best_terms"]
    assert study.user_attrs["config"]["tail_weight"] == 0.1


def test_tune_resumes_and_writes_tuned_file(tmp_path, monkeypatch):
    cfg = T.TuneConfig("st-smc", n_trials=3, run_dir=str(tmp_path / "run"), pruning=False, **QUICK)
    study = T.tune(cfg)
    assert len(study.trials) == 3
    # Trial 0 is the base set, enqueued.
    assert study.trials[0].params == G.set_values("st-smc", "realistic")
    assert (tmp_path / "run" / "tune.db").is_file()
    study = T.tune(T.TuneConfig("st-smc", n_trials=4, run_dir=str(tmp_path / "run"), pruning=False, **QUICK))
    assert len(study.trials) == 4  # resumed: one more, not four
    out = T.write_tuned(study, tmp_path / "tuned", command="train.py tune --controller st-smc")
    data = json.loads(out.read_text())
    assert set(data["gains"]) == set(G.search_space("st-smc"))
    assert data["provenance"]["trials"] == 4 and data["provenance"]["seeds"] == "0-3"
    assert data["provenance"]["best_value"] == pytest.approx(study.best_value)
    monkeypatch.setenv(G.TUNED_DIR_ENV, str(tmp_path / "tuned"))
    ctrl = baselines.make("st-smc", gains="tuned")
    assert G.gain_values(ctrl) == pytest.approx(study.best_params)
    with pytest.raises(ValueError, match=r"study_name: .*other seeds"):
        T.tune(T.TuneConfig("st-smc", n_trials=5, run_dir=str(tmp_path / "run"), seeds=(5, 6), max_steps=120))


def test_warm_start_refines_the_committed_tuned_set(tmp_path, monkeypatch):
    cfg = T.TuneConfig("st-smc", n_trials=2, run_dir=str(tmp_path / "run"), pruning=False, warm_start=True, **QUICK)
    study = T.tune(cfg)
    # Trial 0 is the base set, trial 1 the committed tuned set; the provenance names what was refined.
    assert study.trials[0].params == G.set_values("st-smc", "realistic")
    assert study.trials[1].params == pytest.approx(G.load_tuned("st-smc").gains)
    data = json.loads(T.write_tuned(study, tmp_path / "tuned", command="x").read_text())
    assert data["provenance"]["warm_start"]["study"] == G.load_tuned("st-smc").provenance["study"]
    monkeypatch.setenv(G.TUNED_DIR_ENV, str(tmp_path / "empty"))
    with pytest.raises(ValueError, match=r"warm_start: st-smc: no tuned gains"):
        T.check_config(cfg)
    with pytest.raises(ValueError, match=r"warm_start: must be True or False"):
        T.check_config(T.TuneConfig("st-smc", warm_start="yes"))  # type: ignore[arg-type]


def test_refinement_searches_a_neighbourhood_of_the_committed_set(tmp_path):
    committed = G.load_tuned("fo-st-pid-smc").gains
    declared = G.search_space("fo-st-pid-smc")
    space = T.refined_space("fo-st-pid-smc", committed, 2.0)
    assert list(space) == list(declared)
    for name, r in space.items():
        v, d = committed[name], declared[name]
        assert d.low <= r.low <= v <= r.high <= d.high and r.log == d.log
        if d.log:  # a factor 2 each side, cut to the declared range
            assert r.low == pytest.approx(max(d.low, v / 2)) and r.high == pytest.approx(min(d.high, v * 2))
        else:  # a quarter of the declared width each side
            assert r.high - r.low <= (d.high - d.low) / 2 + 1e-12
    cfg = T.TuneConfig("st-smc", n_trials=3, run_dir=str(tmp_path), pruning=False, warm_start=True,
                       refine_factor=1.5, **QUICK)
    study = T.tune(cfg)
    # No base-set trial: the committed set is trial 0, every later draw lies in its neighbourhood.
    assert study.trials[0].params == pytest.approx(G.load_tuned("st-smc").gains)
    near = T.refined_space("st-smc", G.load_tuned("st-smc").gains, 1.5)
    for t in study.trials[1:]:
        assert all(near[k].low <= v <= near[k].high for k, v in t.params.items())
    data = json.loads(T.write_tuned(study, tmp_path / "tuned", command="x").read_text())
    assert data["provenance"]["refine_factor"] == 1.5
    for bad in (1.0, 0.5, float("nan"), True):
        with pytest.raises(ValueError, match=r"refine_factor: must be a finite number > 1"):
            T.check_config(T.TuneConfig("st-smc", warm_start=True, refine_factor=bad))
    with pytest.raises(ValueError, match=r"refine_factor: .*needs warm_start=True"):
        T.check_config(T.TuneConfig("st-smc", refine_factor=2.0))


def test_pruning_reports_rungs(tmp_path):
    cfg = T.TuneConfig("st-smc", n_trials=2, run_dir=str(tmp_path), **QUICK)
    study = T.tune(cfg)
    steps = sorted(study.trials[0].intermediate_values)
    assert steps == [30, 60, 90]  # 25/50/75 % of the 120-step horizon


def test_pruned_trial_flies_more_seeds_than_one_rollout_chunk(tmp_path):
    from agents.rollout import MAX_BATCH

    # The rung policy accumulates per row of one batch: every seed of a trial flies in one batch, however many.
    seeds = tuple(range(MAX_BATCH + 4))
    cfg = T.TuneConfig("smc", n_trials=1, run_dir=str(tmp_path), seeds=seeds, max_steps=8)
    study = T.tune(cfg)
    assert sorted(study.trials[0].intermediate_values) == [2, 4, 6]
    assert study.trials[0].state.name == "COMPLETE"


def test_two_worker_processes_share_one_sqlite_study(tmp_path):
    cfg = T.TuneConfig("fl", n_trials=4, n_jobs=2, run_dir=str(tmp_path), pruning=False, **QUICK)
    study = T.tune(cfg)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) >= 4
    by_worker = {}
    for t in done:
        pid, worker = t.user_attrs["worker"].split(":")
        by_worker.setdefault(worker, set()).add(pid)
    # Trial 0 (the enqueued base set) in this process, then trials of both worker processes.
    assert {"1", "2"} <= set(by_worker)
    assert by_worker["1"].isdisjoint(by_worker["2"])


def test_tune_all_and_the_cli_entry(tmp_path):
    with pytest.raises(ValueError, match="controller: unknown controller id 'nope'"):
        T.tune_all(["fl", "nope"], T.TuneConfig("fl", n_trials=1, run_dir=str(tmp_path), **QUICK))
    studies = T.tune_all(["fl", "smc"], T.TuneConfig("fl", n_trials=1, run_dir=str(tmp_path), pruning=False,
                                                     **QUICK))
    assert set(studies) == {"fl", "smc"}
    assert (tmp_path / "fl" / "tune.db").is_file() and (tmp_path / "smc" / "tune.db").is_file()
    assert studies["smc"].study_name == "tune-smc"
    args = {"controller": "fl", "trials": 2, "seeds": "0-1", "out": str(tmp_path / "cli"), "write": True,
            "tuned_dir": str(tmp_path / "tuned"), "max_steps": 60, "no_pruning": True}
    # Options left out take TuneConfig's defaults; the CLI checks this very config before it runs it.
    assert T.config_from_args(args) == T.TuneConfig("fl", n_trials=2, seeds=(0, 1), run_dir=str(tmp_path / "cli"),
                                                    max_steps=60, pruning=False)
    assert T.main_from_args(args) == 0
    tuned = G.load_tuned("fl", tmp_path / "tuned")
    assert tuned.provenance["seeds"] == "0-1" and tuned.provenance["trials"] == 2


def test_mixed_seed_lists_read_the_same_everywhere():
    from agents.seeds import parse_seed_list, parse_seed_spec

    # One parser: the CLI's --seeds, a tuned file's provenance and agents.tune read "0-2,7,9-10" alike.
    assert parse_seed_spec("0-2,7,9-10") == parse_seed_list("0-2,7,9-10") == [0, 1, 2, 7, 9, 10]
    assert T.parse_seeds("0-2,7,9-10") == (0, 1, 2, 7, 9, 10)
    assert parse_seed_spec("5") == 5 and T.parse_seeds("5") == (5,)  # a count on the CLI, one seed in a file


def test_seed_text_round_trips_through_parse_seeds():
    for seeds in ([0, 1, 2, 3], [5], [0, 1, 2, 7, 9, 10], [3, 1]):
        text = T.format_seeds(seeds)
        assert list(T.parse_seeds(text)) == seeds
    assert T.format_seeds([*range(600), 1234, 5000, 5001]) == "0-599,1234,5000-5001"
