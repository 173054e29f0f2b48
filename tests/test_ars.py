"""ARS residual agents (agents.ars, agents.ars_policy): the policy's features, its batched form against the saved
model, the update rule, a tiny run end to end (deterministic, loadable, training path = evaluation path), and bad
input."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium import spaces

import quav_gym  # noqa: F401
from agents import ars
from agents import evaluate as ev
from agents.policies import build_policy
from agents.residual import CLOCK_SCALE
from agents.rollout import rollout_batch
from agents.tune import episode_terms

TINY = {"iterations": 2, "directions": 2, "top": 1, "episodes": 2, "stats_episodes": 2, "snapshot_every": 1,
        "knots": 3, "knot_scale": 5.0, "env_kwargs": {"episode_s": 0.3}}  # knots at 0, 0.1, 0.2 s: all flown


def _model(dim=5, taus=(0.5,), clock_mean=0.1, clock_std=0.05, **kwargs):
    from agents.ars_policy import make_model

    obs = spaces.Box(-10.0, 10.0, (dim,), np.float32)
    act = spaces.Box(-1.0, 1.0, (3,), np.float32)
    return make_model(obs, act, taus, clock_mean, clock_std, seed=0, **kwargs)


def test_features_are_the_observation_and_its_clock_modulated_copies():
    import torch as th

    m = _model(taus=(0.5, 2.0))
    z = np.array([[1.0, -2.0, 0.5, 3.0, 2.0]], np.float32)  # last entry: the normalised clock
    t = (2.0 * 0.05 + 0.1) * CLOCK_SCALE  # 2 s
    got = m.policy.features_extractor(th.as_tensor(z)).numpy()
    want = np.concatenate([z, z * np.exp(-t / 0.5), z * np.exp(-t / 2.0)], axis=1)
    assert m.policy.features_dim == 15 and np.allclose(got, want, rtol=1e-6)
    plain = _model(taus=())
    assert plain.policy.features_dim == 5
    assert np.array_equal(plain.policy.features_extractor(th.as_tensor(z)).numpy(), z)


def test_the_time_basis_is_hat_functions_of_the_clock_and_survives_a_save(tmp_path):
    import torch as th
    from sb3_contrib import ARS

    from agents.ars_policy import make_model

    obs = spaces.Box(-10.0, 10.0, (5,), np.float32)
    act = spaces.Box(-1.0, 1.0, (3,), np.float32)
    m = make_model(obs, act, (0.5,), 0.1, 0.05, 0, knots=3, knot_dt=0.1, knot_scale=5.0)
    assert m.policy.features_dim == 2 * 5 + 3
    t = np.array([0.0, 0.05, 0.1, 0.25, 0.3, 2.0])  # s
    z = np.zeros((len(t), 5), np.float32)
    z[:, -1] = (t / CLOCK_SCALE - 0.1) / 0.05
    got = m.policy.features_extractor(th.as_tensor(z)).numpy()[:, -3:]
    want = 5.0 * np.array([[1, 0, 0], [0.5, 0.5, 0], [0, 1, 0], [0, 0, 0.5], [0, 0, 0], [0, 0, 0]])
    assert np.allclose(got, want, atol=1e-5)
    m.save(tmp_path / "model.zip")
    fx = ARS.load(tmp_path / "model.zip", device="cpu").policy.features_extractor
    assert (fx.knots, fx.knot_dt, fx.knot_scale, fx.plain) == (3, 0.1, 5.0, True)
    # Without the plain copy every feature fades with the clock: long after the start the agent is its prior.
    faded = make_model(obs, act, (0.5,), 0.1, 0.05, 0, knots=3, knot_dt=0.1, knot_scale=5.0, plain=False)
    assert faded.policy.features_dim == 5 + 3
    z[:, :-1] = 1.0
    f = faded.policy.features_extractor(th.as_tensor(z)).numpy()
    assert np.allclose(f[:, :5], z * np.exp(-t / 0.5)[:, None], rtol=1e-5) and np.allclose(f[:, 5:], want, atol=1e-5)


def test_knot_inputs_are_the_hat_functions_times_those_inputs_and_survive_a_save(tmp_path):
    import torch as th
    from sb3_contrib import ARS

    from agents.ars_policy import batch_residuals

    m = _model(knots=3, knot_dt=0.1, knot_scale=5.0, plain=False, knot_inputs=(2, 0), feedback_bound=0.5)
    assert m.policy.features_dim == 5 + 3 * 2 + 3
    t = np.array([0.0, 0.05, 0.25, 2.0])  # s
    z = np.random.default_rng(0).normal(size=(len(t), 5)).astype(np.float32)
    z[:, -1] = (t / CLOCK_SCALE - 0.1) / 0.05
    hats = np.array([[1, 0, 0], [0.5, 0.5, 0], [0, 0, 0.5], [0, 0, 0]])
    f = m.policy.features_extractor(th.as_tensor(z)).numpy()
    # Knot-major: h_0 z_2, h_0 z_0, h_1 z_2, h_1 z_0, h_2 z_2, h_2 z_0; then the basis, last (the feedforward part).
    want = (hats[:, :, None] * z[:, None, [2, 0]]).reshape(len(t), 6)
    assert np.allclose(f[:, 5:11], want, atol=1e-5) and np.allclose(f[:, 11:], 5.0 * hats, atol=1e-5)
    w = np.random.default_rng(1).normal(size=(3, 14)).astype(np.float32)
    m.policy.set_weights(w)
    # The products are feedback: held to the bound with the faded copies, the basis added after.
    ff = np.clip(np.clip(f[:, :11] @ w[:, :11].T, -0.5, 0.5) + f[:, 11:] @ w[:, 11:].T, -1.0, 1.0)
    assert np.allclose(m.predict(z, deterministic=True)[0], ff, atol=1e-6)
    m.save(tmp_path / "model.zip")
    loaded = ARS.load(tmp_path / "model.zip", device="cpu")
    assert loaded.policy.features_extractor.knot_inputs == (2, 0)
    assert np.array_equal(loaded.predict(z, deterministic=True)[0], batch_residuals(m.policy, z, w[None], 4))
    tall = _model(knots=3, knot_dt=0.1, knot_scale=5.0, plain=False, knot_inputs=(2, 0), knot_input_scale=4.0)
    assert np.allclose(tall.policy.features_extractor(th.as_tensor(z)).numpy()[:, 5:11], 4.0 * want, atol=1e-5)
    tall.save(tmp_path / "tall.zip")
    assert ARS.load(tmp_path / "tall.zip", device="cpu").policy.features_extractor.knot_input_scale == 4.0
    for kwargs, match in (({"knot_inputs": (1,)}, "knot_inputs need knots"),
                          ({"knots": 2, "knot_inputs": (1, 1)}, "distinct indices into the residual observation"),
                          ({"knots": 2, "knot_inputs": (5,)}, r"\(0\.\.4\), got \[5\]")):
        with pytest.raises(ValueError, match=match):
            _model(**kwargs)


def test_a_fresh_policy_is_zero_and_batched_rows_equal_the_saved_policy(tmp_path):
    from sb3_contrib import ARS

    from agents.ars_policy import batch_residuals

    m = _model()
    z = np.random.default_rng(0).normal(size=(6, 5)).astype(np.float32)
    assert np.array_equal(m.predict(z, deterministic=True)[0], np.zeros((6, 3), np.float32))
    w = np.random.default_rng(1).normal(size=(2, 3, 10)).astype(np.float32)
    rows = batch_residuals(m.policy, z, w, 3)
    for k in range(2):
        m.policy.set_weights(w[k])
        m.save(tmp_path / "model.zip")
        loaded = ARS.load(tmp_path / "model.zip", device="cpu")
        assert np.array_equal(loaded.policy.weights, w[k])
        assert np.array_equal(loaded.predict(z[3 * k:3 * k + 3], deterministic=True)[0], rows[3 * k:3 * k + 3])
    with pytest.raises(ValueError, match=r"ARS weights must be a finite array of shape \(3, 10\)"):
        m.policy.set_weights(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="6 rows for 2 weight sets of 2 rows each"):
        batch_residuals(m.policy, z, w, 2)


def test_a_feedback_bound_holds_the_feedback_and_leaves_the_feedforward_the_rest(tmp_path):
    import torch as th
    from sb3_contrib import ARS

    from agents.ars_policy import batch_residuals

    m = _model(knots=2, knot_dt=0.1, knot_scale=1.0, plain=False, feedback_bound=0.25)
    z = np.random.default_rng(0).normal(size=(4, 5)).astype(np.float32)
    z[:, -1] = (0.05 / CLOCK_SCALE - 0.1) / 0.05  # the clock at t = 0.05 s: both hats at 0.5
    w = np.random.default_rng(1).normal(size=(3, 7)).astype(np.float32)
    w[:, 5:] = [[0.1, 0.1], [0.8, 0.8], [-3.0, -3.0]]  # feedforward 0.1, 0.8, -3 at 0.05 s
    m.policy.set_weights(w)
    f = m.policy.features_extractor(th.as_tensor(z)).numpy()
    want = np.clip(np.clip(f[:, :5] @ w[:, :5].T, -0.25, 0.25) + f[:, 5:] @ w[:, 5:].T, -1.0, 1.0)
    got = m.predict(z, deterministic=True)[0]
    assert np.allclose(got, want, atol=1e-6)
    assert np.all(np.abs(got[:, 0] - 0.1) <= 0.25 + 1e-6) and np.all(got[:, 2] == -1.0)
    m.save(tmp_path / "model.zip")
    loaded = ARS.load(tmp_path / "model.zip", device="cpu")
    assert loaded.policy.feedback_bound == 0.25
    assert np.array_equal(loaded.predict(z, deterministic=True)[0], batch_residuals(m.policy, z, w[None], 4))


def test_update_steps_toward_the_better_directions():
    deltas = np.zeros((3, 1, 2))
    deltas[0, 0, 0], deltas[1, 0, 1], deltas[2, 0, 0] = 1.0, 1.0, -1.0
    r_plus, r_minus = np.array([2.0, 0.0, 0.5]), np.array([0.0, 0.1, 0.4])
    w = ars.ars_update(np.zeros((1, 2)), deltas, r_plus, r_minus, top=1, step_size=0.5)
    # The best direction is the first (max 2.0); sigma of its returns (2, 0) is 1: a step of 0.5 * 2 along it.
    assert np.allclose(w, [[1.0, 0.0]])
    same = ars.ars_update(np.ones((1, 2)), deltas, np.ones(3), np.ones(3), top=2, step_size=0.5)
    assert np.array_equal(same, np.ones((1, 2)))


def test_a_tiny_run_is_deterministic_loads_and_flies_as_it_trained(tmp_path):
    a = ars.train(ars.ARSArgs(seed=3, out=str(tmp_path / "a"), **TINY))
    b = ars.train(ars.ARSArgs(seed=3, out=str(tmp_path / "b"), **TINY))
    spec_a, spec_b = ev.load_agent(a), ev.load_agent(b)
    wa, wb = spec_a.target.model.model.policy.weights, spec_b.target.model.model.policy.weights
    assert np.array_equal(wa, wb) and np.any(wa != 0)
    assert spec_a.name == "ars+nlimc" and spec_a.config["level"] == "acceleration"
    assert spec_a.target.model.model.policy.features_dim == 2 * spec_a.target.feature_dim + 3
    # 2 episodes for the statistics and 2 directions x 2 signs x 2 seeds in the first iteration, 30 steps each.
    assert sorted(int(p.name) for p in (a / "snapshots").iterdir()) == [30 * (2 + 8), 30 * (2 + 8 + 8)]
    kw = {"scenario": "default", "episode_s": 0.3}
    flown = rollout_batch(spec_a.target, [9000, 9001], kw)
    # The trainer's path: the same weights as the one candidate of a bank.
    import pickle

    from sb3_contrib import ARS

    from agents.residual import ResidualPolicy

    model = ARS.load(a / "model.zip", device="cpu")
    with open(a / "vecnormalize.pkl", "rb") as fh:
        vn = pickle.load(fh)
    rp = ResidualPolicy("unused.zip", "nlimc", 2.0, kw, algo="ars", prior_config={"gains": "tuned"},
                        level="acceleration")
    bank = ars._Bank(3, model.policy, vn)
    bank.weights, bank.rows_per = model.policy.weights[None], 2
    rp.model = bank
    for x, y in zip(flown, rollout_batch(rp, [9000, 9001], kw), strict=True):
        assert np.array_equal(x["pos"], y["pos"]) and np.array_equal(x["action"], y["action"])
    rows = (a / "progress.csv").read_text().splitlines()
    assert rows[0].startswith("iteration,env_steps") and len(rows) == 3


def test_selection_keeps_the_best_snapshot_and_changes_nothing_else(tmp_path):
    import json

    from sb3_contrib import ARS

    plain_run = ars.train(ars.ARSArgs(seed=3, out=str(tmp_path / "plain"), **{**TINY, "iterations": 3}))
    run = ars.train(ars.ARSArgs(seed=3, out=str(tmp_path / "sel"), select_seeds=2, **{**TINY, "iterations": 3}))
    assert ars.read_state(run)["weights"] == ars.read_state(plain_run)["weights"]  # no draw of the generator
    best = json.loads((run / "best" / "best.json").read_text())
    assert best["seeds"] == "9500..9501" and best["iteration"] in (1, 2, 3)
    assert ars.read_state(run)["best"] == best
    # best/ is a run folder: its agent flies the snapshot it names, and its J on those seeds is the recorded one.
    spec = ev.load_agent(run / "best")
    snaps = {int(p.name): p for p in (run / "snapshots").iterdir()}
    snap = ARS.load(snaps[best["env_steps"]] / "model.zip", device="cpu")
    assert np.array_equal(spec.target.model.model.policy.weights, snap.policy.weights)
    logs = rollout_batch(spec.target, [9500, 9501], {"scenario": "default"})  # the task: no training keywords
    args = ars.ARSArgs()
    assert ars.episode_objective(logs, args.crash_penalty, args.chatter_weight).mean() == best["objective"]


def test_the_tail_term_adds_the_worst_peak_error_of_each_candidate():
    kw = {"scenario": "default", "episode_s": 0.5}
    logs = rollout_batch(build_policy(ev.parse_policy("nlimc@tuned"), gym.make("QuavWind-v0", **kw)), [1, 2, 3, 4], kw)
    plain_args = ars.ARSArgs()
    j = ars.episode_objective(logs, plain_args.crash_penalty, plain_args.chatter_weight)
    # Without the tail: -(mean J) of each block of two episodes, exactly as the trainer computed it before the term.
    assert np.array_equal(ars.candidate_returns(logs, 2, plain_args), -j.reshape(2, 2).mean(axis=1))
    peaks = np.array([episode_terms(log)[3] for log in logs])
    assert np.all(peaks > 0)
    # 0.05 of two episodes is the worst one (at least one); a fraction of 1 is their mean.
    tail = ars.candidate_returns(logs, 2, dataclasses.replace(plain_args, tail_weight=0.5))
    assert np.allclose(tail, -j.reshape(2, 2).mean(axis=1) - 0.5 * peaks.reshape(2, 2).max(axis=1))
    mean = ars.candidate_returns(logs, 2, dataclasses.replace(plain_args, tail_weight=0.5, tail_fraction=1.0))
    assert np.allclose(mean, -j.reshape(2, 2).mean(axis=1) - 0.5 * peaks.reshape(2, 2).mean(axis=1))


def test_a_stopped_run_resumes_to_the_same_weights_bit_for_bit(tmp_path, monkeypatch, capsys):
    import os
    import signal

    from agents import cli

    three = {**TINY, "iterations": 3}
    full = ars.train(ars.ARSArgs(seed=3, out=str(tmp_path / "full"), **three))
    real = ars.write_csv

    def stop_after_the_first(path, rows, *a, **k):  # SIGINT as the first iteration ends, as a user would send it
        out = real(path, rows, *a, **k)
        if len(rows) == 1:
            os.kill(os.getpid(), signal.SIGINT)
        return out

    monkeypatch.setattr(ars, "write_csv", stop_after_the_first)
    part = ars.train(ars.ARSArgs(seed=3, out=str(tmp_path / "part"), **three))
    monkeypatch.undo()
    state = ars.read_state(part)
    assert state["iteration"] == 1 and state["reason"] == "SIGINT" and not (part / "model.zip").exists()
    assert len((part / "progress.csv").read_text().splitlines()) == 2
    assert cli.main(["ars", "--resume", str(part)]) == 0
    assert "wrote" in capsys.readouterr().out
    a, b = ev.load_agent(full), ev.load_agent(part)
    assert np.array_equal(a.target.model.model.policy.weights, b.target.model.model.policy.weights)
    assert ars.read_state(part)["weights"] == ars.read_state(full)["weights"]  # float64, bit for bit

    def progress(run):  # without the wall time
        return [line.rsplit(",", 1)[0] for line in (run / "progress.csv").read_text().splitlines()]

    assert progress(part) == progress(full) and len(progress(part)) == 4
    assert sorted(p.name for p in (part / "snapshots").iterdir()) == \
        sorted(p.name for p in (full / "snapshots").iterdir())
    assert (part / "timing.json").is_file()


def test_iterations_extend_a_finished_run_to_the_longer_run_bit_for_bit(tmp_path, capsys):
    from agents import cli

    kw = {**TINY, "knot_inputs": (38, 54)}  # time-varying feedback on x's error and NLIMC's x disturbance estimate
    full = ars.train(ars.ARSArgs(seed=5, out=str(tmp_path / "full"), **{**kw, "iterations": 3}))
    short = ars.train(ars.ARSArgs(seed=5, out=str(tmp_path / "short"), **{**kw, "iterations": 1}))
    assert (short / "model.zip").exists() and ars.read_state(short)["iteration"] == 1
    assert cli.main(["ars", "--resume", str(short), "--iterations", "3"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert ars.read_state(short)["weights"] == ars.read_state(full)["weights"]  # float64, bit for bit
    a, b = ev.load_agent(full), ev.load_agent(short)
    assert np.array_equal(a.target.model.model.policy.weights, b.target.model.model.policy.weights)
    config = yaml.safe_load((short / "config.yml").read_text())
    assert config["args"]["iterations"] == config["hyperparams"]["iterations"] == 3
    assert len(config["extended_by"]) == 1
    assert ars.resume_args(short).iterations == 3  # a later resume continues the extended run
    assert ars.resume_args(short).knot_inputs == (38, 54)
    with pytest.raises(SystemExit) as exc:  # fewer than done
        cli.main(["ars", "--resume", str(short), "--iterations", "2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and "--iterations: iterations must be at least the 3" in err[0], err


def test_resume_needs_a_checkpoint_and_no_other_option(tmp_path, capsys):
    from agents import cli

    for argv, match in ((["--resume", str(tmp_path)], "--resume: no run folder with a config.yml"),
                        (["--resume", str(tmp_path), "--noise", "0.1"], "--noise: cannot be combined with --resume"),
                        (["--resume", str(tmp_path), "--no-plain"], "--no-plain: cannot be combined with --resume")):
        with pytest.raises(SystemExit) as exc:
            cli.main(["ars", *argv])
        err = capsys.readouterr().err.strip().splitlines()
        assert exc.value.code == 2 and len(err) == 1 and match in err[0], err
    (tmp_path / "config.yml").write_text("args: {}\n")
    with pytest.raises(FileNotFoundError, match="no ARS checkpoint"):
        ars.resume_args(tmp_path)


@pytest.mark.parametrize(("change", "match"), [
    ({"top": 3, "directions": 2}, "top must be at most directions"),
    ({"noise": 0.0}, "noise must be a positive number"),
    ({"iterations": 0}, "iterations must be an integer >= 1"),
    ({"taus": (0.5, -1.0)}, "taus must be positive time constants"),
    ({"knots": -1}, "knots must be an integer >= 0"),
    ({"plain": False, "taus": ()}, "plain=False needs taus or knots"),
    ({"knot_dt": 0.0}, "knot_dt must be a positive number"),
    ({"knot_scale": float("nan")}, "knot_scale must be a positive number"),
    ({"knot_input_scale": 0.0}, "knot_input_scale must be a positive number"),
    ({"select_seeds": 501}, "select_seeds must be at most 500"),
    ({"select_seeds": 8, "snapshot_every": 0}, "select_seeds needs snapshots"),
    ({"tail_weight": -0.1}, "tail_weight must be a number >= 0"),
    ({"feedback_bound": 0.0}, "feedback_bound must be a fraction in \\(0, 1\\] of residual_scale"),
    ({"feedback_bound": 0.5}, "feedback_bound < 1 needs knots"),
    ({"knot_inputs": (38,)}, "knot_inputs need knots"),
    ({"knots": 2, "knot_inputs": (3, 3)}, "knot_inputs must be distinct indices >= 0"),
    ({"knots": 2, "knot_inputs": (-1,)}, "knot_inputs must be distinct indices >= 0"),
    ({"tail_fraction": 0.0}, "tail_fraction must be a fraction in \\(0, 1\\]"),
    ({"tail_fraction": 1.5}, "tail_fraction must be a fraction in \\(0, 1\\]"),
    ({"level": "torque"}, "level must be one of wrench, acceleration"),
    ({"prior": "gtvsmc"}, "residual level 'acceleration' is not supported by controller"),
    ({"seed": 10_000}, "10000"),
    ({"env_kwargs": {"scenario": "hover"}}, "without the scenario"),
])
def test_bad_ars_settings_name_the_setting(change, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(ars.ARSArgs(), **change).validate()


@pytest.mark.parametrize(("argv", "match"), [
    (["--top", "9"], "--top: top must be at most directions (8), got 9"),
    (["--taus", "0.5,x"], "--taus: expected comma-separated time constants"),
    (["--prior", "gtvsmc"], "not supported by controller"),
    (["--noise", "-1"], "--noise: noise must be a positive number"),
    (["--knots", "-1"], "--knots: knots must be an integer >= 0"),
    (["--no-plain", "--taus", ""], "plain=False needs taus or knots"),
    (["--tail-fraction", "2"], "--tail-fraction: tail_fraction must be a fraction in (0, 1], got 2.0"),
    (["--knot-inputs", "38:a"], "--knot-inputs: expected comma-separated indices or ranges like 38:41,3"),
    (["--knot-inputs", "38"], "--knot-inputs: knot_inputs need knots"),
    (["--knots", "2", "--knot-inputs", "60:70"], "--knot-inputs: knot_inputs must index the residual observation "
     "of nlimc (0..64), got [60, 61, 62, 63, 64, 65, 66, 67, 68, 69]"),
])
def test_the_ars_command_rejects_bad_options_in_one_line(argv, match, capsys):
    from agents import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["ars", *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0], err


def test_the_ars_command_trains_a_run(tmp_path, capsys):
    from agents import cli

    out = tmp_path / "run"
    rc = cli.main(["ars", "--iterations", "1", "--directions", "1", "--top", "1", "--episodes", "1",
                   "--stats-episodes", "1", "--episode-s", "0.2", "--taus", "", "--out", str(out)])
    assert rc == 0 and "wrote" in capsys.readouterr().out
    spec = ev.load_agent(out)
    assert spec.target.model.model.policy.features_dim == spec.target.feature_dim  # no modulated copy
