"""Agents layer: residual wrapper, training envs, YAML hyperparameters, training runs, determinism, CLI."""

import dataclasses
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import quav_gym  # noqa: F401
from agents import algos, cli, envs, residual
from agents import evaluate as ev
from agents import policies as pol
from agents import runio as rio
from agents import seeds as sd
from agents import stats as st
from agents import train as tr
from agents.policies import ControllerPolicy
from agents.residual import ResidualPolicy, ResidualWrapper, symlog
from agents.rollout import rollout
from quav_gym import interface

SHORT = {"episode_s": 0.5}
# Tiny off-policy budget: updates start after 100 steps.
TINY_SAC = {"learning_starts": 100, "batch_size": 32, "buffer_size": 2000, "policy_kwargs": {"net_arch": [32, 32]}}


def wrapped(prior="st-smc", scale=0.2, observe_prior=True, **kw):
    return ResidualWrapper(gym.make("QuavWind-v0", **{**SHORT, **kw}), prior, scale=scale, observe_prior=observe_prior)


# --------------------------------------------------------------------------------------- wrapper


@pytest.mark.parametrize("observe_prior", [True, False])
def test_sb3_check_env_on_residual_wrapper(observe_prior):
    from stable_baselines3.common.env_checker import check_env

    check_env(wrapped(observe_prior=observe_prior), warn=True)


@pytest.mark.parametrize("prior", ["st-smc", "fo-st-pid-smc"])
def test_zero_residual_reproduces_the_controller_policy_bit_for_bit(prior):
    kw = {"episode_s": 3.0}
    env = gym.make("QuavWind-v0", **kw)
    base = rollout(env, ControllerPolicy(prior, env), seed=10_003)
    raw_obs = []
    env2 = gym.make("QuavWind-v0", **kw)
    pol = ControllerPolicy(prior, env2)
    o, _ = env2.reset(seed=10_003)
    a, _ = pol.predict(o, episode_start=np.ones(1, bool))
    while True:
        raw_obs.append(o)
        o, _, te, trunc, _ = env2.step(a)
        if te or trunc:
            break
        a, _ = pol.predict(o)

    w = ResidualWrapper(gym.make("QuavWind-v0", **kw), prior)
    w.reset(seed=1)
    for _ in range(40):  # dirty the prior's memory and clock: the next reset must clear both
        w.step(np.full(4, 0.5, np.float32))
    obs, info = w.reset(seed=10_003)
    pos, act, wrench, seen = [info["ref_pos"] + info["pos_error"]], [], [], [obs[: interface.OBS_DIM]]
    while True:
        obs, _, te, trunc, info = w.step(np.zeros(4, np.float32))
        pos.append(info["ref_pos"] + info["pos_error"])
        act.append(info["action"])
        wrench.append(info["wrench"])
        if te or trunc:
            break
        seen.append(obs[: interface.OBS_DIM])
    assert base["steps"] == len(act) == 300
    assert np.array_equal(np.array(pos), base["pos"])
    assert np.array_equal(np.array(act), base["action"][:-1])
    assert np.array_equal(np.array(wrench), base["wrench"][:-1])
    assert np.array_equal(np.array(seen), np.array(raw_obs))


def test_nonzero_residual_applies_clipped_prior_plus_scaled_action():
    scale = 0.3
    w = wrapped(scale=scale, episode_s=1.0)
    check = ControllerPolicy("st-smc", w)  # an independent copy of the prior, fed the wrapper's observations
    obs, info = w.reset(seed=10_004)
    expected_prior, _ = check.predict(obs[: interface.OBS_DIM], episode_start=np.ones(1, bool))
    assert np.array_equal(info["prior_action"], expected_prior)
    rng = np.random.default_rng(0)
    clipped = 0
    for k in range(60):
        r = rng.uniform(-1.5, 1.5, 4) if k % 2 else np.ones(4)  # beyond the box, and all-out +1
        obs, _, te, trunc, info = w.step(r)
        prior = info["prior_action"]
        assert np.array_equal(prior, expected_prior)
        want = np.clip(prior.astype(np.float64) + scale * np.clip(r, -1.0, 1.0), -1.0, 1.0).astype(np.float32)
        assert np.array_equal(info["action"], want.astype(np.float64))
        assert np.all(np.abs(info["action"] - prior) <= scale + 1e-6)
        assert np.array_equal(info["residual"], np.clip(r, -1.0, 1.0))
        clipped += int(np.any(np.abs(prior + scale * np.clip(r, -1, 1)) > 1.0))
        assert not np.array_equal(info["action"], prior)
        if te or trunc:
            break
        expected_prior, _ = check.predict(obs[: interface.OBS_DIM])
    assert clipped > 0  # the yaw torque of the prior sits at its limit: clipping was exercised


def test_observation_layout_and_space():
    w = wrapped()
    n_int = ControllerPolicy("st-smc", w).controller.internal_state().size
    assert n_int == 22
    assert w.observation_space.shape == (interface.OBS_DIM + 4 + n_int + 1,)
    assert w.observation_space.dtype == np.float32
    obs, info = w.reset(seed=10_000)
    for k in range(20):
        assert obs.shape == w.observation_space.shape and obs.dtype == np.float32
        assert w.observation_space.contains(obs)
        d = interface.OBS_DIM
        assert np.array_equal(obs[d : d + 4], info["prior_action"] if k == 0 else w._prior_action)
        assert np.array_equal(obs[d + 4 : d + 4 + n_int],
                              symlog(w.prior.controller.internal_state()).astype(np.float32))
        assert obs[-1] == np.float32((k + 1) * 0.01 / residual.CLOCK_SCALE)
        obs, _, _, _, info = w.step(np.zeros(4))
    assert wrapped(prior="smc").observation_space.shape == (interface.OBS_DIM + 4 + 6 + 1,)
    plain = wrapped(observe_prior=False)
    assert plain.observation_space.shape == (interface.OBS_DIM,)
    o1, _ = plain.reset(seed=10_000)
    o2, _ = gym.make("QuavWind-v0", **SHORT).reset(seed=10_000)
    assert np.array_equal(o1, o2)


def test_symlog_is_invertible_and_orders_large_gains():
    x = np.array([-1e6, -50.0, -1.0, 0.0, 1e-3, 2.0, 99.0, 1e6])
    y = symlog(x)
    assert np.allclose(np.sign(y) * np.expm1(np.abs(y)), x, rtol=1e-12)
    assert np.all(np.diff(symlog(np.array([10.0, 20.0, 40.0]), ).astype(np.float32)) > 0.5)  # tanh would not


def test_wrapper_rejects_unimplemented_levels_and_modes():
    with pytest.raises(ValueError, match="'acceleration' is not supported by controller 'gtvsmc'"):
        ResidualWrapper(gym.make("QuavWind-v0", **SHORT), "gtvsmc", level="acceleration")
    with pytest.raises(ValueError, match="unknown residual level"):
        ResidualWrapper(gym.make("QuavWind-v0", **SHORT), "st-smc", level="rotor")
    with pytest.raises(ValueError, match="action_mode='wrench'"):
        ResidualWrapper(gym.make("QuavWind-v0", action_mode="rotor_speeds", **SHORT), "st-smc")
    with pytest.raises(ValueError, match="positive"):
        ResidualWrapper(gym.make("QuavWind-v0", **SHORT), "st-smc", scale=0.0)
    with pytest.raises(ValueError, match="unknown controller"):
        ResidualWrapper(gym.make("QuavWind-v0", **SHORT), "st-smcc")
    with pytest.raises(ValueError, match="4 entries"):
        w = wrapped()
        w.reset(seed=0)
        w.step(np.zeros(3))


# ------------------------------------------------------------------------------------------ envs


def test_make_vec_env_seeds_wrappers_and_normalisation(tmp_path):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.vec import VecResidual

    with pytest.raises(ValueError, match="reserved for evaluation"):
        envs.make_vec_env(n_envs=2, seed=9_999, env_kwargs=SHORT)
    venv = envs.make_vec_env(n_envs=2, seed=5, prior="st-smc", env_kwargs={"episode_s": 0.05},
                             monitor_dir=tmp_path / "mon", normalize=True)
    assert isinstance(venv, VecNormalize) and isinstance(venv.venv, VecMonitor)
    assert venv.norm_obs and not venv.norm_reward
    assert isinstance(venv.venv.venv, VecResidual)
    venv.reset()
    for _ in range(6):  # 5-step episodes
        venv.step(np.zeros((2, 4), np.float32))
    venv.close()
    lines = (tmp_path / "mon" / "monitor.csv").read_text().splitlines()
    assert lines[1].startswith("r,l,t,termination") and len(lines) >= 3
    # First resets use seeds 5 and 6: env 0 starts like a plain env reset with seed 5.
    raw = envs.make_vec_env(n_envs=2, seed=5, env_kwargs=SHORT)
    first = raw.reset()
    o5, _ = gym.make("QuavWind-v0", **SHORT).reset(seed=5)
    o6, _ = gym.make("QuavWind-v0", **SHORT).reset(seed=6)
    assert np.array_equal(first[0], o5) and np.array_equal(first[1], o6)
    with pytest.raises(ValueError, match="unknown VecNormalize"):
        envs.normalize_options({"norm_obs": True, "norm_rewards": True})


# ------------------------------------------------------------------------------------------ YAML


@pytest.mark.parametrize("algo", sorted(algos.ALGOS))
def test_yaml_files_load_and_build_models(algo):
    hp = algos.read_hyperparams(algo)
    assert hp["n_timesteps"] >= 10_000 and hp["n_envs"] >= 1
    kw = algos.model_kwargs(algo, hp)
    assert "n_timesteps" not in kw and "normalize" not in kw
    venv = envs.make_vec_env(n_envs=1, seed=0, env_kwargs=SHORT, normalize=hp["normalize"])
    model = algos.make_model(algo, venv, {**hp, **({"buffer_size": 1000} if algo != "ppo" else {})}, seed=0)
    assert type(model).__name__ == algos.ALGOS[algo]
    assert model.device.type == "cpu"


def test_yaml_rejects_unknown_activation_keys_and_python_tags(tmp_path):
    with pytest.raises(ValueError, match="unknown activation_fn"):
        algos.read_hyperparams("sac", overrides={"policy_kwargs": {"activation_fn": "os.system"}})
    with pytest.raises(ValueError, match="unknown activation_fn"):
        algos.read_hyperparams("ppo", overrides={"policy_kwargs": {"activation_fn": "nn.Tanh"}})
    with pytest.raises(ValueError, match="not allowed from YAML"):
        algos.read_hyperparams("sac", overrides={"policy_kwargs": {"features_extractor_class": "x"}})
    with pytest.raises(ValueError, match="Did you mean 'learning_rate'"):
        algos.read_hyperparams("sac", overrides={"learning_rat": 1e-3})
    with pytest.raises(ValueError, match="set by the training code"):
        algos.read_hyperparams("td3", overrides={"seed": 3})
    with pytest.raises(TypeError, match=r"3\.0e-4"):
        algos.read_hyperparams("sac", overrides={"learning_rate": "3e-4"})  # YAML 1.1 reads 3e-4 as a string
    with pytest.raises(ValueError, match="action_noise"):
        algos.read_hyperparams("td3", overrides={"action_noise": {"type": "normal"}})
    with pytest.raises(ValueError, match=r"unknown algorithm 'sacc'\. Did you mean 'sac'"):
        algos.read_hyperparams("sacc")
    evil = tmp_path / "evil.yaml"
    marker = tmp_path / "pwned"
    evil.write_text(f"QuavWind-v0:\n  gamma: !!python/object/apply:os.system ['touch {marker}']\n")
    import yaml

    with pytest.raises(yaml.constructor.ConstructorError):
        algos.read_hyperparams("sac", path=evil)
    assert not marker.exists()
    other = tmp_path / "other.yaml"
    other.write_text("Pendulum-v1:\n  gamma: 0.9\n")
    with pytest.raises(KeyError, match="no entry for 'QuavWind-v0'"):
        algos.read_hyperparams("sac", path=other)


def test_yaml_plain_data_is_mapped_to_objects():
    import torch

    hp = algos.read_hyperparams("ppo", overrides={"learning_rate": "lin_1.0e-3",
                                                  "policy_kwargs": {"activation_fn": "ReLU"}})
    assert hp["policy_kwargs"]["net_arch"] == {"pi": [64, 64], "vf": [64, 64]}  # merged, not replaced
    kw = algos.model_kwargs("ppo", hp)
    assert kw["policy_kwargs"]["activation_fn"] is torch.nn.ReLU
    assert kw["learning_rate"](0.5) == pytest.approx(5e-4)
    kw = algos.model_kwargs("td3", algos.read_hyperparams("td3", overrides={"train_freq": [1, "episode"]}))
    assert kw["train_freq"] == (1, "episode")
    assert type(kw["action_noise"]).__name__ == "NormalActionNoise"


# -------------------------------------------------------------------------------------- training


def _tiny_args(tmp_path, **kw):
    base = dict(algo="sac", prior="st-smc", total_timesteps=400, seed=3, env_kwargs={"episode_s": 1.0},
                hyperparams=dict(TINY_SAC), eval_seeds=2, baselines=(), out=str(tmp_path / "run"), progress=False)
    base.update(kw)
    return tr.TrainArgs(**base)


def test_tiny_residual_run_saves_reloads_and_evaluates(tmp_path):
    args = _tiny_args(tmp_path)
    res = tr.train(args)
    run = res.run_dir
    for name in ("model.zip", "vecnormalize.pkl", "config.yml", "timing.json", "summary.md", "result.json",
                 "monitor/monitor.csv", "eval/episodes.csv", "eval/summary.md", "eval/summary.csv"):
        assert (run / name).exists(), name
    import yaml

    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["args"]["prior"] == "st-smc" and config["hyperparams"]["learning_starts"] == 100
    assert config["env_kwargs"] == {"scenario": "default", "episode_s": 1.0}
    assert res.timing["train_steps"] == 400 and res.timing["train_steps_per_s"] > 0
    rows = rio.read_csv(run / "eval" / "episodes.csv")
    assert sorted({r["policy"] for r in rows}) == ["sac+st-smc", "st-smc"]
    assert [int(r["seed"]) for r in rows if r["policy"] == "st-smc"] == sd.eval_seeds(2)
    assert res.headline["reference"] == "st-smc"
    d = st.paired_difference([float(r["rmse_3d"]) for r in rows if r["policy"] == "sac+st-smc"],
                             [float(r["rmse_3d"]) for r in rows if r["policy"] == "st-smc"])
    assert res.headline["diff_rmse_3d"] == pytest.approx(d["diff_mean"], abs=1e-12)

    # Reload from the folder alone and evaluate again: the same numbers.
    agent = ev.load_agent(run)
    again = ev.evaluate([agent], ev.EvalConfig(seeds=2, env_kwargs={"episode_s": 1.0}, progress=False, n_boot=100))
    first = {int(r["seed"]): float(r["rmse_3d"]) for r in rows if r["policy"] == "sac+st-smc"}
    assert {r["seed"]: r["rmse_3d"] for r in again.rows} == first

    # ResidualPolicy on the plain env == the model acting in its training wrapper (same VecNormalize stats).
    model = pol.load_sb3(run / "model.zip", "sac")
    w = ResidualWrapper(gym.make("QuavWind-v0", episode_s=1.0), "st-smc", scale=0.2)
    obs, _ = w.reset(seed=10_001)
    applied = []
    while True:
        a, _ = model.predict(obs, deterministic=True)
        obs, _, te, trunc, info = w.step(a)
        applied.append(info["action"])
        if te or trunc:
            break
    log = rollout(gym.make("QuavWind-v0", episode_s=1.0), agent.target, seed=10_001)
    assert np.array_equal(log["action"][:-1], np.array(applied))
    assert not np.array_equal(np.array(applied), rollout(gym.make("QuavWind-v0", episode_s=1.0),
                                                         ControllerPolicy("st-smc", w), seed=10_001)["action"][:-1])


def test_cli_trains_ppo_from_scratch_and_the_model_evaluates(tmp_path, capsys):
    from agents.cli import main

    out = tmp_path / "ppo"
    rc = main(["train", "--algo", "ppo", "--timesteps", "128", "--n-envs", "2", "--seed", "11", "--episode-s", "0.3",
               "--hyperparams-json", json.dumps({"n_steps": 32, "batch_size": 32, "n_epochs": 1}),
               "--eval-seeds", "2", "--baselines", "st-smc", "--no-eval-logs", "--out", str(out), "--quiet"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "paired difference agent - reference" in text and "`st-smc`" in text
    assert (out / "vecnormalize.pkl").exists() and (out / "monitor" / "monitor.csv").exists()
    spec = ev.parse_policy(f"ppo:{out / 'model.zip'}")
    e = ev.evaluate([spec], ev.EvalConfig(seeds=2, env_kwargs={"episode_s": 0.3}, progress=False, n_boot=100))
    rows = {int(r["seed"]): float(r["rmse_3d"]) for r in rio.read_csv(out / "eval" / "episodes.csv")
            if r["policy"] == "ppo"}
    assert {r["seed"]: r["rmse_3d"] for r in e.rows} == rows


def _learn(algo, seed, hp, steps, prior="st-smc"):
    import torch

    torch.set_num_threads(1)
    hp = algos.read_hyperparams(algo, overrides=hp)
    venv = envs.make_vec_env(n_envs=hp["n_envs"] if algo == "ppo" else 1, seed=seed, prior=prior,
                             env_kwargs={"episode_s": 0.5}, normalize=hp["normalize"])
    model = algos.make_model(algo, venv, hp, seed)
    model.learn(steps)
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


@pytest.mark.parametrize(("algo", "hp", "steps"), [
    ("sac", TINY_SAC, 300),
    ("ppo", {"n_envs": 2, "n_steps": 64, "batch_size": 32, "n_epochs": 2}, 256),
])
def test_same_seed_same_parameters(algo, hp, steps):
    a = _learn(algo, 7, hp, steps)
    b = _learn(algo, 7, hp, steps)
    c = _learn(algo, 8, hp, steps)
    assert a.keys() == b.keys()
    assert all(torch_equal(a[k], b[k]) for k in a)
    assert not all(torch_equal(a[k], c[k]) for k in a)


def torch_equal(x, y):
    import torch

    return bool(torch.equal(x, y))


# ------------------------------------------------------------------------------------ TrainArgs


def test_train_args_validation():
    tr.TrainArgs().validate()
    with pytest.raises(ValueError, match="Did you mean 'ppo'"):
        tr.TrainArgs(algo="ppp").validate()
    with pytest.raises(ValueError, match="unknown controller"):
        tr.TrainArgs(prior="st-smcc").validate()
    with pytest.raises(ValueError, match="unknown controller"):
        tr.TrainArgs(baselines=("nope",)).validate()
    with pytest.raises(ValueError, match="reserved for evaluation"):
        tr.TrainArgs(seed=10_000).validate()
    with pytest.raises(ValueError, match="reserved for evaluation"):
        tr.TrainArgs(seed=9_998, n_envs=4).validate()
    with pytest.raises(ValueError, match="residual_scale"):
        tr.TrainArgs(residual_scale=-0.1).validate()
    with pytest.raises(ValueError, match="total_timesteps"):
        tr.TrainArgs(total_timesteps=0).validate()
    with pytest.raises(ValueError, match=r"TrainArgs\.scenario"):
        tr.TrainArgs(env_kwargs={"scenario": "hover"}).validate()
    with pytest.raises(ValueError, match="eval_seeds"):
        tr.TrainArgs(eval_seeds=-1).validate()
    assert tr.TrainArgs(algo="SAC").validate().algo == "sac"
    assert tr.TrainArgs(algo="td3", prior="smc", seed=4).run_dir().name == "td3-smc-seed4"


def test_every_train_arg_has_a_docstring_and_a_cli_option():
    docs = tr.field_docs()
    names = [f.name for f in dataclasses.fields(tr.TrainArgs)]
    assert sorted(docs) == sorted(names)
    assert all(len(d) > 10 for d in docs.values())
    from agents.cli import build_parser

    ns = build_parser().parse_args(["train", "--algo", "td3", "--prior", "none", "--timesteps", "50",
                                    "--env-json", '{"wind_mean": 2.0}', "--episode-s", "2"])
    args = cli.train_args(ns)
    assert args.prior is None and args.total_timesteps == 50
    assert args.env_kwargs == {"wind_mean": 2.0, "episode_s": 2.0}
    assert {f.name for f in dataclasses.fields(args)} == set(names)


def test_agents_imports_stay_torch_free():
    code = ("import sys, agents.policies, agents.residual, agents.envs, agents.algos, agents.train, agents.cli;"
            "agents.cli.build_parser();"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('torch', 'stable_baselines3')];"
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_residual_policy_pickles_without_the_model(tmp_path):
    import pickle

    p = ResidualPolicy(tmp_path / "missing.zip", "st-smc", 0.2, {"episode_s": 0.5}, algo="sac")
    p.model = object()  # a loaded model is not part of the pickled state
    q = pickle.loads(pickle.dumps(p))
    assert q._model is None and q.prior_name == "st-smc" and q.name == "sac+st-smc"
