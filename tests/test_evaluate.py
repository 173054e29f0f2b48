"""Paired evaluation: seeds, statistics, determinism, jobs, batches, recompute, policies and backends."""

import math
import subprocess
import sys
import types

import gymnasium as gym
import numpy as np
import pytest

import baselines
import quav_gym  # noqa: F401
from agents import evaluate as ev
from agents import policies as pol
from agents import runio as rio
from agents import seeds as sd
from agents import stats as st
from agents.policies import ControllerPolicy
from agents.rollout import LOG_KEYS, attitude_refs, has_attitude_ref, rollout, rollout_batch
from quav_gym import interface, metrics

POLICIES = ["st-smc", "mstftsmc"]
SHORT = {"episode_s": 0.5}


def _files(folder):
    return {name: (folder / name).read_text() for name in ("episodes.csv", "summary.md", "summary.csv")}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    seeds = sd.eval_seeds(3)
    a = ev.evaluate(POLICIES, ev.EvalConfig(seeds=seeds, env_kwargs=SHORT, out=root / "a", progress=False, n_boot=500))
    b = ev.evaluate(POLICIES, ev.EvalConfig(seeds=seeds, env_kwargs=SHORT, out=root / "b", progress=False, n_boot=500))
    c = ev.evaluate(POLICIES, ev.EvalConfig(seeds=seeds, env_kwargs=SHORT, out=root / "c", progress=False, n_boot=500,
                                            jobs=2))
    d = ev.evaluate(POLICIES, ev.EvalConfig(seeds=seeds, env_kwargs=SHORT, out=root / "d", progress=False, n_boot=500,
                    batch_size=1))
    return a, b, c, d


# ------------------------------------------------------------------------------------------- seeds


def test_eval_seeds_disjoint_from_training_range():
    assert set(sd.EVAL_SEEDS).isdisjoint(sd.TRAIN_SEED_RANGE)
    assert sd.EVAL_SEEDS[0] == 10_000 and sd.EVAL_SEEDS[-1] == 10_999
    assert sd.eval_seeds(3) == [10_000, 10_001, 10_002]
    assert sd.check_train_seed(0, n_envs=8) == 0
    with pytest.raises(ValueError, match="reserved for evaluation"):
        sd.check_train_seed(9_995, n_envs=8)  # 9995..10002 overlaps the evaluation block
    with pytest.raises(ValueError, match="training range"):
        sd.resolve_seeds([3, 10_000])
    assert sd.resolve_seeds([3], allow_train_seeds=True) == [3]
    with pytest.raises(ValueError, match="duplicates"):
        sd.resolve_seeds([10_001, 10_001])


# -------------------------------------------------------------------------------------- statistics


def test_iqm_hand_values():
    assert st.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # keeps 3, 4, 5, 6
    assert st.iqm([5, 1, 100, 2, 3, 4, -50, 6]) == pytest.approx(3.5)  # sorted: -50 1 | 2 3 4 5 | 6 100
    assert st.iqm([1.0, 2.0, 9.0]) == pytest.approx(4.0)  # n < 4: nothing cut
    assert st.iqm(np.arange(10)) == pytest.approx(4.5)  # cuts 2 each side: mean of 2..7
    scipy_stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(1)
    for n in (4, 5, 7, 10, 13):
        x = rng.normal(size=n)
        assert st.iqm(x) == pytest.approx(scipy_stats.trim_mean(x, 0.25), rel=1e-12)


def test_bootstrap_ci_hand_values():
    # Two points: the resampled mean is 0, 0.5 or 1 with probabilities 1/4, 1/2, 1/4 -> 95 % CI = (0, 1).
    assert st.bootstrap_ci([0.0, 1.0], "mean", n_boot=2000, seed=0) == (0.0, 1.0)
    assert st.bootstrap_ci([2.5] * 5, "mean") == (2.5, 2.5)
    # Same numbers as an explicit loop over the seeded resamples.
    x = np.array([0.3, 1.2, 0.7, 2.9, 0.1, 0.8])
    rng = np.random.default_rng(7)
    idx = rng.integers(0, x.size, size=(300, x.size))
    means = np.array([x[i].mean() for i in idx])
    assert st.bootstrap_ci(x, "mean", n_boot=300, seed=7) == pytest.approx(tuple(np.quantile(means, [0.025, 0.975])))
    iqms = np.array([st.iqm(x[i]) for i in idx])
    assert st.bootstrap_ci(x, "iqm", n_boot=300, seed=7) == pytest.approx(tuple(np.quantile(iqms, [0.025, 0.975])))
    lo, hi = st.bootstrap_ci(x, "mean")
    assert x.min() <= lo < x.mean() < hi <= x.max()


def test_paired_difference_and_describe():
    ref = np.array([1.0, 2.0, 3.0, 4.0])
    d = st.paired_difference(ref + 0.5, ref)
    assert d["diff_mean"] == pytest.approx(0.5) and (d["diff_lo"], d["diff_hi"]) == pytest.approx((0.5, 0.5))
    assert d["wins"] == 0 and d["n"] == 4
    # Pairing removes the between-seed spread: unpaired CIs overlap, the paired one excludes 0.
    x = ref - np.array([0.1, 0.2, 0.1, 0.2])
    dp = st.paired_difference(x, ref)
    assert dp["wins"] == 4 and dp["diff_hi"] < 0
    s = st.describe([1.0, np.nan, 3.0])
    assert s["n"] == 2 and s["mean"] == pytest.approx(2.0) and s["std"] == pytest.approx(math.sqrt(2))


# ---------------------------------------------------------------------------- determinism and jobs


def test_same_seed_list_gives_identical_tables_twice(runs):
    a, b, _, _ = runs
    assert _files(a.out) == _files(b.out)
    assert len(a.rows) == len(POLICIES) * 3
    assert [r["seed"] for r in a.rows] == sd.eval_seeds(3) * len(POLICIES)
    assert set(a.rows[0]) >= {"policy", "seed", *metrics.SUMMARY_KEYS, "return", "termination"}


def test_jobs_two_equals_jobs_one(runs):
    a, _, c, _ = runs
    assert _files(a.out) == _files(c.out)


def test_batched_evaluation_equals_one_episode_at_a_time(runs):
    a, _, _, d = runs
    assert _files(a.out) == _files(d.out)
    for f in sorted((d.out / "episodes").rglob("*.npz")):
        one, _ = rio.load_log(f)
        batched, _ = rio.load_log(a.out / f.relative_to(d.out))
        assert one is not None and batched is not None
        assert set(one) == set(batched)
        for k, v in one.items():
            assert np.array_equal(v, batched[k]) if isinstance(v, np.ndarray) else v == batched[k], (f.name, k)


def test_plan_batches_cuts_by_condition_and_size():
    spec = ev.as_spec("st-smc")
    tasks = [ev.EpisodeTask(index=i, policy=spec, seed=10_000 + i % 5, env_kwargs=SHORT,
                            options={"wind_mean": float(i // 5)}) for i in range(10)]
    batches = ev.plan_batches(tasks, batch_size=3)
    assert [b.positions for b in batches] == [(0, 1, 2), (3, 4), (5, 6, 7), (8, 9)]
    assert batches[1].seeds == [10_003, 10_004]
    assert len(ev.plan_batches(tasks)) == 2
    with pytest.raises(ValueError, match="batch_size"):
        ev.plan_batches(tasks, batch_size=0)


def test_single_threaded_restores_the_thread_counts():
    import numba

    before = numba.get_num_threads()
    blas = ev._openblas_controls()
    counts = [get() for get, _ in blas]
    with ev.single_threaded():
        assert numba.get_num_threads() == 1 and all(get() == 1 for get, _ in blas)
    assert numba.get_num_threads() == before and [get() for get, _ in blas] == counts


def test_log_writer_reraises_a_failed_write(tmp_path):
    task = ev.EpisodeTask(index=0, policy=ev.as_spec("st-smc"), seed=10_000, env_kwargs=SHORT)
    (tmp_path / "episodes").write_text("a file where the folder should be")
    writer = ev.log_writer(tmp_path, [task])
    with pytest.raises(OSError):  # at the next result if the write already failed, else at close
        writer(ev.EpisodeResult(0, {"error": ""}, None, 0.0))
        writer.close()
    writer.close()  # closing again is harmless


def test_recompute_rebuilds_the_csv_from_the_logs(runs):
    a, _, _, _ = runs
    rows = ev.recompute(a.out)
    csv_rows = rio.read_csv(a.out / "episodes.csv")
    assert len(rows) == len(csv_rows)
    for r, c in zip(rows, csv_rows, strict=True):
        assert {k: rio.format_value(r[k]) for k in c} == c
    assert len(list((a.out / "episodes").rglob("*.npz"))) == len(rows)


def test_different_seeds_give_different_episodes(runs):
    a, _, _, _ = runs
    rm = [r["rmse_3d"] for r in a.rows if r["policy"] == "st-smc"]
    assert len(set(rm)) == 3


def test_summary_markdown_has_the_statistics(runs):
    a, _, _, _ = runs
    md = a.markdown
    assert "IQM" in md and "95 % CI" in md and "Paired differences against `st-smc`" in md
    s = a.stat("mstftsmc", "rmse_3d")
    x = [r["rmse_3d"] for r in a.rows if r["policy"] == "mstftsmc"]
    assert s["mean"] == pytest.approx(np.mean(x)) and s["iqm"] == pytest.approx(st.iqm(x))
    assert s["mean_lo"] <= s["mean"] <= s["mean_hi"]
    xr = [r["rmse_3d"] for r in a.rows if r["policy"] == "st-smc"]
    assert s["diff_mean"] == pytest.approx(np.mean(np.array(x) - np.array(xr)))


# ------------------------------------------------------------------------------- batched rollout

#: Strong wind: with st-smc seeds 10 001 and 10 002 leave the 5 m tube after 166 and 193 steps, 10 003 flies on.
GALE = {"wind_mean": 11.0, "turbulence": "severe"}


def _assert_same_log(a, b):
    assert list(a) == list(b) == [*LOG_KEYS, "termination", "truncated", "params", "steps", "return"]
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
            assert np.array_equal(a[k], b[k]), k
        else:
            assert type(a[k]) is type(b[k]) and a[k] == b[k], k


# The step counts are those of the realistic set, pinned (the default may be the tuned set once its file exists).
@pytest.mark.parametrize(("episode_s", "expected"), [
    (2.0, [(166, "position_error", False), (193, "position_error", False), (200, "", True)]),
    # 10 001 terminates in the very last step: TimeLimit reports it truncated too, and so does the batch.
    (1.66, [(166, "position_error", True), (166, "", True), (166, "", True)]),
])
def test_rollout_batch_equals_rollout_per_seed(episode_s, expected):
    seeds = [10_001, 10_002, 10_003]
    kw = {"episode_s": episode_s}
    env = gym.make("QuavWind-v0", **kw)

    def policy():
        return ControllerPolicy("st-smc", env, gains="realistic")

    single = [rollout(env, policy(), seed=s, options=GALE) for s in seeds]
    batched = rollout_batch(policy(), seeds, kw, options=GALE)
    assert [(lg["steps"], lg["termination"], lg["truncated"]) for lg in single] == expected
    for a, b in zip(single, batched, strict=True):
        _assert_same_log(a, b)
        assert len(a["t"]) == a["steps"] + 1 and not a["action"][-1].any() and a["euler_ref"][-1, :2].tolist() == [0, 0]
    if episode_s == 2.0:  # batches of two (one of them alone) and a step cap give the same episodes too
        for a, b in zip(single, rollout_batch(policy(), seeds, kw, options=GALE,
                                              batch_size=2), strict=True):
            _assert_same_log(a, b)
        capped = rollout_batch(policy(), seeds, kw, options=GALE, max_steps=170)
        for s, b in zip(seeds, capped, strict=True):
            _assert_same_log(rollout(env, policy(), seed=s, options=GALE, max_steps=170), b)
        assert [b["steps"] for b in capped] == [166, 170, 170]
    env.close()


class _Diags:
    """A policy stub whose diagnostics are given (per-env dicts or one dict of batched arrays)."""

    def __init__(self, diagnostics):
        self.diagnostics = diagnostics


def test_attitude_refs_read_both_diagnostics_forms():
    att = np.array([[0.1, -0.2, 0.3, 9.0], [0.4, 0.5, -0.6, 9.0]])
    raw = att[:, :3] + 1.0
    yaw = np.array([0.7, -0.8])
    per_env = _Diags([{"att_ref": att[0], "att_ref_raw": raw[0]}, {"att_ref": att[1], "att_ref_raw": raw[1]}])
    batched = _Diags({"att_ref": att, "att_ref_raw": raw})
    for p in (per_env, batched):
        f, r = attitude_refs(p, 2, yaw)
        assert np.array_equal(f, att[:, :3]) and np.array_equal(r, raw) and has_attitude_ref(p)
    f, r = attitude_refs(_Diags({"att_ref": att}), 2, yaw)  # no raw reference: the filtered one
    assert np.array_equal(r, att[:, :3])
    fallback = np.array([[0.0, 0.0, 0.7], [0.0, 0.0, -0.8]])
    for p in (_Diags([{}, {}]), _Diags({}), _Diags({"s": np.zeros((2, 3))}), object()):
        f, r = attitude_refs(p, 2, yaw)
        assert np.array_equal(f, fallback) and np.array_equal(r, fallback)
    assert not has_attitude_ref(_Diags({"s": 1})) and not has_attitude_ref(object())
    # The batched ControllerPolicy: its controller's dict of (n, ...) arrays == its per-row view.
    env = gym.make("QuavWind-v0", episode_s=0.1)
    pol = ControllerPolicy("st-smc", env)
    obs = np.stack([env.reset(seed=s)[0] for s in (10_000, 10_001)])
    pol.predict(obs, episode_start=np.ones(2, bool))
    f, r = attitude_refs(pol, 2, yaw)
    rows = [pol.diagnostics[i] for i in range(2)]
    assert np.array_equal(f, np.stack([d["att_ref"][:3] for d in rows]))
    assert np.array_equal(r, np.stack([d["att_ref_raw"][:3] for d in rows])) and has_attitude_ref(pol)


# ------------------------------------------------------------------ controller policy vs direct drive


def _direct_log(name, seed, episode_s):
    """Drive the controller ourselves on the same float32 observations (docs/model.md#action)."""
    env = gym.make("QuavWind-v0", episode_s=episode_s)
    base = env.unwrapped
    nominal, dt = base.nominal, base.dt
    ctrl = baselines.make(name, gains="realistic")
    ctrl.reset(nominal, dt)
    obs, info = env.reset(seed=seed)
    keys = ("t", "pos", "ref_pos", "euler", "euler_ref", "wrench", "action", "sat_flags")
    log = {k: [] for k in keys}
    k, total, termination = 0, 0.0, ""
    prev = info
    while True:
        o = interface.decode_obs(obs)
        u = ctrl(k * dt, o.state, o.ref)
        a = np.clip(interface.wrench_to_action(u, nominal), -1.0, 1.0).astype(np.float32)
        att = np.asarray(ctrl.diagnostics["att_ref"], dtype=float)[:3]
        obs, r, term, trunc, info = env.step(a)
        for key, v in (("t", prev["t"]), ("pos", prev["ref_pos"] + prev["pos_error"]), ("ref_pos", prev["ref_pos"]),
                       ("euler", prev["euler"]), ("euler_ref", att), ("wrench", info["wrench"]),
                       ("action", a.astype(float)), ("sat_flags", info["sat_flags"])):
            log[key].append(v)
        total += float(r)
        k += 1
        prev = info
        if term or trunc:
            termination = info["termination"] if term else ""
            break
    out = {key: np.asarray(v, dtype=float) for key, v in log.items()}
    out["termination"] = termination
    return out, total, k


def test_controller_policy_equals_direct_drive():
    seed = sd.eval_seeds(1)[0]
    # The direct drive builds the realistic set, so the policy names it (the default may be the tuned set).
    res = ev.evaluate(["st-smc@realistic"], ev.EvalConfig(seeds=[seed], env_kwargs=SHORT, progress=False, n_boot=10))
    row = res.rows[0]
    log, total, steps = _direct_log("st-smc", seed, SHORT["episode_s"])
    mine = metrics.summarize(log)
    assert row["steps"] == steps == 50
    assert row["return"] == pytest.approx(total, rel=1e-12, abs=1e-12)
    for key in metrics.SUMMARY_KEYS:
        assert row[key] == pytest.approx(mine[key], rel=1e-12, abs=1e-15, nan_ok=True), key


# ------------------------------------------------------------------------ policies of other kinds


class Hover:
    """An SB3-style policy: zero action (hover thrust of the nominal vehicle)."""

    name = "hover"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(4, dtype=np.float32), state


class NaNPolicy:
    name = "nan"

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.full(4, np.nan, dtype=np.float32), state


def test_single_observation_policy_is_refused_by_batches_and_flown_one_by_one():
    with pytest.raises(ValueError, match=r"needs \(2, 4\)"):
        rollout_batch(Hover(), [10_000, 10_001], {"episode_s": 0.1})
    res = ev.evaluate([Hover()], ev.EvalConfig(seeds=2, env_kwargs={"episode_s": 0.1}, progress=False, n_boot=10))
    env = gym.make("QuavWind-v0", episode_s=0.1)
    for row, seed in zip(res.rows, sd.eval_seeds(2), strict=True):
        assert row == ev.episode_row("hover", seed, {}, rollout(env, Hover(), seed=seed))


def test_object_policies_and_failures_are_reported(tmp_path):
    res = ev.evaluate([Hover(), NaNPolicy()], ev.EvalConfig(seeds=2, env_kwargs={"episode_s": 0.5}, out=tmp_path,
                      progress=False, n_boot=50))
    hover = [r for r in res.rows if r["policy"] == "hover"]
    assert all(r["steps"] > 0 and r["error"] == "" for r in hover)
    bad = [r for r in res.rows if r["policy"] == "nan"]
    assert all(r["error"].startswith("ValueError") and r["crashed"] == 1.0 and math.isnan(r["rmse_3d"])
               for r in bad)
    assert "raised" in res.markdown
    assert res.stat("nan", "crashed")["mean"] == 1.0
    # the failure is in the logs too, and recompute reproduces it
    rows = ev.recompute(tmp_path)
    assert [rio.format_value(r["error"]) for r in rows] == [rio.format_value(r["error"]) for r in res.rows]


def test_parse_policy_forms():
    assert ev.parse_policy("st-smc") == pol.PolicySpec("st-smc", "controller", "st-smc")
    s = ev.parse_policy("best=sac:runs/x/model.zip")
    assert (s.name, s.kind, s.algo, s.target) == ("best", "sb3", "sac", "runs/x/model.zip")
    assert ev.parse_policy("ppo:runs/ppo-1/model.zip").name == "ppo-ppo-1"
    with pytest.raises(ValueError, match="Did you mean"):
        ev.parse_policy("st-smcc")
    with pytest.raises(ValueError, match="unique"):
        ev.evaluate(["st-smc", "st-smc"], ev.EvalConfig(seeds=1, progress=False))


def test_controllers_need_no_torch():
    code = ("import sys\nfrom agents.evaluate import EvalConfig, evaluate\n"
            "evaluate(['st-smc'], EvalConfig(seeds=1, env_kwargs={'episode_s': 0.05}, progress=False, n_boot=10))\n"
            "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules, 'torch imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_saved_sb3_model_is_evaluated(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    env = gym.make("QuavWind-v0", episode_s=0.2)
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu")
    path = tmp_path / "run" / "model.zip"
    path.parent.mkdir()
    model.save(path)
    assert pol.infer_sb3_algo(path) == "ppo"
    vn = VecNormalize(DummyVecEnv([lambda: gym.make("QuavWind-v0", episode_s=0.2)]))
    vn.obs_rms.mean[:] = 0.5  # non-trivial statistics, to see that they are applied
    vn.save(str(tmp_path / "run" / "vecnormalize.pkl"))
    res = ev.evaluate([str(path), "st-smc"],
                      ev.EvalConfig(seeds=2, env_kwargs={"episode_s": 0.2}, progress=False, n_boot=10))
    assert [r["policy"] for r in res.rows][:2] == ["run", "run"]
    assert all(r["steps"] > 0 for r in res.rows)
    loaded = pol.load_sb3(path)
    assert loaded.obs_normalizer is not None
    obs, _ = env.reset(seed=10_000)
    a_norm, _ = loaded.predict(obs)
    expected, _ = model.predict(loaded.obs_normalizer.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(a_norm, expected, rtol=1e-6)
    # Batched: the network runs on the whole batch, equal to one env at a time up to float32 rounding.
    seeds = sd.eval_seeds(3)
    batched = rollout_batch(loaded, seeds, {"episode_s": 0.2})
    for s, b in zip(seeds, batched, strict=True):
        a = rollout(env, loaded, seed=s)
        assert (a["steps"], a["termination"], a["truncated"]) == (b["steps"], b["termination"], b["truncated"])
        for k in LOG_KEYS:
            np.testing.assert_allclose(a[k], b[k], rtol=1e-5, atol=1e-6, err_msg=k)


def test_residual_policy_flies_batches(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    from agents.residual import ResidualPolicy, ResidualWrapper

    kw = {"episode_s": 0.3}
    model = sb3.PPO("MlpPolicy", ResidualWrapper(gym.make("QuavWind-v0", **kw), "st-smc"), n_steps=64,
                    batch_size=32, seed=0, device="cpu")
    model.save(tmp_path / "model.zip")
    agent = ResidualPolicy(tmp_path / "model.zip", "st-smc", 0.2, kw, algo="ppo", name="res")
    seeds = sd.eval_seeds(3)
    env = gym.make("QuavWind-v0", **kw)
    batched = rollout_batch(agent, seeds, kw)
    for s, b in zip(seeds, batched, strict=True):
        a = rollout(env, agent, seed=s)
        assert a["steps"] == b["steps"] == 30
        for k in LOG_KEYS:
            # torch's float32 MLP is not bit-identical between a batch of 3 and a batch of 1 (BLAS blocking); the
            # tuned st-smc prior's higher gains carry that to ~1e-5 relative in the rotor speeds by step 30.
            np.testing.assert_allclose(a[k], b[k], rtol=1e-4, atol=1e-5, err_msg=k)
        assert np.array_equal(a["euler_ref"][:-1, :2] != 0, np.ones((30, 2), bool))  # the prior's reference
    # Row i of a batch is env i: a batch of one equals the single observation, and episode_start restarts a row.
    obs = np.stack([env.reset(seed=s)[0] for s in seeds])
    acts, _ = agent.predict(obs, episode_start=np.ones(3, bool))
    one, _ = agent.predict(obs[1], episode_start=np.ones(1, bool))
    np.testing.assert_allclose(one, acts[1], rtol=1e-5, atol=1e-6)


# ------------------------------------------------------------------------------------------ backends


class ReversedBackend:
    """A fake backend: runs the tasks last-first, to show that results are put back in task order."""

    def __init__(self):
        self.calls = 0

    def run(self, fn, tasks):
        self.calls += 1
        for i in reversed(range(len(tasks))):
            yield i, fn(tasks[i])


def _fake_ray():
    """A stand-in for the ray module: remote tasks that run when their result is asked for, out of order."""
    mod = types.ModuleType("ray")
    state = {"init": False, "submitted": 0}

    class Ref:
        def __init__(self, fn, arg):
            self.fn, self.arg = fn, arg

    def remote(fn=None, **options):
        if fn is None:  # ray.remote(num_cpus=1)(fn)
            return remote

        class Remote:
            @staticmethod
            def remote(arg):
                state["submitted"] += 1
                return Ref(fn, arg)

        return Remote

    def wait(refs, num_returns=1):
        return refs[-num_returns:], refs[:-num_returns]  # the last submitted "finishes" first

    mod.remote = remote
    mod.wait = wait
    mod.get = lambda ref: ref.fn(ref.arg)
    mod.is_initialized = lambda: state["init"]
    mod.init = lambda **kw: state.update(init=True, kwargs=kw)
    mod.state = state
    return mod


def test_backend_dispatch_with_fakes(monkeypatch):
    kw = {"seeds": 2, "env_kwargs": {"episode_s": 0.3}, "progress": False, "n_boot": 50}
    serial = ev.evaluate(POLICIES, ev.EvalConfig(**kw))
    fake = ReversedBackend()
    rev = ev.evaluate(POLICIES, ev.EvalConfig(backend=fake, **kw))
    assert fake.calls == 1 and rev.rows == serial.rows and rev.markdown == serial.markdown
    ray = _fake_ray()
    monkeypatch.setitem(sys.modules, "ray", ray)
    on_ray = ev.evaluate(POLICIES, ev.EvalConfig(backend="ray", **kw))
    assert ray.state["init"] and ray.state["submitted"] == 2  # one batch of seeds per policy
    assert on_ray.rows == serial.rows


def test_ray_backend_without_ray_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` raise ImportError
    with pytest.raises(ImportError, match="pip install"):
        ev.evaluate(["st-smc"], ev.EvalConfig(seeds=1, env_kwargs={"episode_s": 0.05}, backend="ray", progress=False))
    with pytest.raises(ValueError, match="unknown backend"):
        ev.make_backend("dask")
