"""Catalogue of bad inputs: each raises a clear error naming the argument and what is accepted, at the boundary.

Every public entry point: make kwargs, reset options, step, vector env, controllers, policies, the evaluation
API (EvalConfig, evaluate, policy specs, saved models, seeds, sweep grids) and the command line (in-process
through ``agents.cli.main``: exit code 2 and one line on stderr; and in a subprocess: no traceback).
"""

import json
import subprocess
import sys
import zipfile

import gymnasium as gym
import numpy as np
import pytest

import baselines
import quav_gym  # noqa: F401
from agents import cli
from agents.evaluate import EvalConfig, as_spec, evaluate, load_agent, parse_policy
from agents.policies import ControllerPolicy, PolicySpec, check_model_file, infer_sb3_algo, load_sb3
from agents.seeds import check_train_seed, eval_seeds, parse_seed_spec
from agents.sweep import SweepGrid
from quav_gym.vector import QuavWindVectorEnv

MAKE = [
    ({"wind_mean": (6, 3)}, ValueError, r"wind_mean range must have low <= high"),
    ({"wind_mean": -1.0}, ValueError, r"wind_mean must be >= 0"),
    ({"wind_mean": "strong"}, ValueError, r"wind_mean must be a real number"),
    ({"wind_mean": (1, 2, 3)}, ValueError, r"wind_mean must be a speed >= 0 m/s or a \(low, high\) range"),
    ({"wind_mean": float("nan")}, ValueError, r"wind_mean must be finite"),
    ({"wind_dir": "north"}, ValueError, r"wind_dir must be a real number"),
    ({"wind_dir": float("inf")}, ValueError, r"wind_dir must be finite"),
    ({"turbulence": "moderat"}, ValueError, r"Did you mean 'moderate'"),
    ({"turbulence": -1.0}, ValueError, r"turbulence \(W20\) must be >= 0"),
    ({"turbulence": True}, ValueError, r"turbulence must be one of 'mil', 'light', 'moderate', 'severe', 'none'"),
    ({"gusts": [{"t": 1}]}, ValueError, r"gusts must be a list of dicts with t_start, duration, amplitude"),
    ({"gusts": "big"}, ValueError, r"gusts must be a list of dicts"),
    ({"randomize": "no"}, ValueError, r"randomize must be True or False"),
    ({"randomize": 1}, ValueError, r"randomize must be True or False"),
    ({"randomize_ranges": {"mass": 0.1}}, ValueError, r"cannot randomize 'mass'"),
    ({"randomize_ranges": {"m": 2.0}}, ValueError, r"half-range of 'm' must be in \[0, 1\)"),
    ({"reward_weights": {"track": 1.0}}, ValueError, r"reward_weights: unknown terms \['track'\]"),
    ({"reward_weights": {"tracking": -1.0}}, ValueError, r"reward_weights\['tracking'\] must be a finite number >= 0"),
    ({"action_mode": "torque"}, ValueError, r"action_mode: unknown value 'torque'. Known: wrench, rotor_speeds"),
    ({"preset": "bok"}, ValueError, r"preset: unknown value 'bok'. Did you mean 'book'"),
    ({"render_mode": "video"}, ValueError, r"render_mode must be one of"),
    ({"episode_s": 0}, ValueError, r"episode_s must be > 0"),
    ({"episode_s": "long"}, ValueError, r"episode_s must be a real number"),
    ({"ctrl_dt": "0.01"}, ValueError, r"ctrl_dt must be a real number"),
    ({"ctrl_dt": 0.0015}, ValueError, r"ctrl_dt .* must be a positive integer multiple of sim_dt"),
    ({"sim_dt": float("nan")}, ValueError, r"sim_dt must be finite"),
    ({"obs_noise": "x"}, ValueError, r"obs_noise must be a real number"),
    ({"obs_noise": -0.1}, ValueError, r"obs_noise must be >= 0"),
    ({"scenario": "defualt"}, ValueError, r"Did you mean 'default'"),
    ({"scenario": 3}, TypeError, r"scenario must be a string id"),
    ({"wind": 3}, TypeError, r"unexpected keyword argument 'wind'"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), MAKE, ids=[str(k) for k, _, _ in MAKE])
def test_bad_make_kwargs(kwargs, error, match):
    with pytest.raises(error, match=match):
        gym.make("QuavWind-v0", **kwargs)


def test_numpy_scalars_are_numbers():
    env = gym.make("QuavWind-v0", wind_mean=np.float32(3.0), wind_dir=np.float64(1.0), ctrl_dt=np.float64(0.01),
                   sim_dt=0.001)
    env.reset(seed=0, options={"wind_mean": np.float32(4.0), "plant_factors": {"m": np.float32(1.1)}})


OPTIONS = [
    ("wind", TypeError, r"reset\(options=...\) must be a dict or None, got str"),
    ({"wind": 3}, ValueError, r"unknown keys \['wind'\]; known: wind_mean, wind_dir"),
    ({"plant_factors": {"mass": 1.2}}, ValueError, r"plant_factors field: unknown value 'mass'"),
    ({"plant_factors": {"m": float("inf")}}, ValueError, r"plant_factors\['m'\] must be finite"),
    ({"plant_factors": {"k_trans": -1}}, ValueError, r"plant_factors\['k_trans'\] must be > 0"),
    ({"plant_factors": {"m": 0}}, ValueError, r"plant_factors\['m'\] must be > 0"),
    ({"plant_factors": {"m": "2"}}, ValueError, r"plant_factors\['m'\] must be a real number"),
    ({"plant_factors": {"m": True}}, ValueError, r"plant_factors\['m'\] must be a real number"),
    ({"plant_factors": 1.2}, TypeError, r"plant_factors must be a dict of field name -> factor"),
    ({"wind_mean": -1}, ValueError, r"reset option wind_mean must be >= 0"),
    ({"wind_mean": (5, 2)}, ValueError, r"reset option wind_mean range must have low <= high"),
    ({"wind_dir": float("inf")}, ValueError, r"reset option wind_dir must be finite"),
    ({"turbulence": "moderat"}, ValueError, r"Did you mean 'moderate'"),
    ({"init_pos": [1, 2]}, ValueError, r"reset option init_pos must be three finite numbers"),
    ({"init_euler": [0, float("nan"), 0]}, ValueError, r"reset option init_euler must be three finite numbers"),
    ({"init_pos": "origin"}, ValueError, r"reset option init_pos must be three finite numbers"),
    ({"init_vel": [0, 1]}, ValueError, r"reset option init_vel must be three finite numbers \[m/s\]"),
    ({"init_vel": [0, float("inf"), 0]}, ValueError, r"reset option init_vel must be three finite numbers"),
]


@pytest.mark.parametrize(("options", "error", "match"), OPTIONS, ids=[str(o) for o, _, _ in OPTIONS])
def test_bad_reset_options(options, error, match):
    env = gym.make("QuavWind-v0").unwrapped  # the env itself: the passive checker would wrap the message
    with pytest.raises(error, match=match):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize(("action", "match"), [
    (np.zeros((2, 2)), r"action must have shape \(4,\), got \(2, 2\)"),
    (np.zeros(3), r"action must have shape \(4,\), got \(3,\)"),
    (np.array([np.nan, 0, 0, 0]), r"action must be finite"),
    (np.array([0, np.inf, 0, 0]), r"action must be finite"),
])
def test_bad_actions(action, match):
    env = gym.make("QuavWind-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_step_after_termination_raises_until_reset():
    env = gym.make("QuavWind-v0").unwrapped
    env.reset(seed=0)
    for _ in range(3000):
        *_, terminated, _, _ = env.step(np.ones(4, np.float32))
        if terminated:
            break
    assert terminated
    with pytest.raises(RuntimeError, match=r"step\(\) called after the episode terminated; call reset\(\)"):
        env.step(np.zeros(4))
    env.reset(seed=1)
    env.step(np.zeros(4))


VECTOR = [
    ({"num_envs": 0}, r"num_envs must be a positive integer"),
    ({"num_envs": 2.0}, r"num_envs must be a positive integer"),
    ({"num_envs": "4"}, r"num_envs must be a positive integer"),
    ({"num_envs": 2, "autoreset_mode": "later"}, r"autoreset_mode must be 'next_step' or 'same_step'"),
    ({"num_envs": 2, "diagnostics": "yes"}, r"diagnostics must be True or False"),
    ({"num_envs": 2, "max_episode_steps": -1}, r"max_episode_steps must be a positive integer or None"),
    ({"num_envs": 2, "wind_mean": (6, 3)}, r"wind_mean range must have low <= high"),
]


@pytest.mark.parametrize(("kwargs", "match"), VECTOR, ids=[str(k) for k, _ in VECTOR])
def test_bad_vector_kwargs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        QuavWindVectorEnv(**kwargs)


CONTROLLERS = [
    (lambda: baselines.make(None), TypeError, r"controller id must be a string \(one of ab-abftsmc"),
    (lambda: baselines.make(42), TypeError, r"controller id must be a string"),
    (lambda: baselines.make("st-smcc"), ValueError, r"unknown controller 'st-smcc'. Did you mean 'st-smc'"),
    # "tuned" is a gain set now (baselines.make loads it; its missing-file errors are in tests/test_tune.py).
    (lambda: baselines.make("st-smc", gains="tunned"), ValueError, r"gains must be 'book' or 'realistic'"),
    (lambda: baselines.make("st-smc")(0.0, None, None), RuntimeError, r"call reset\(params, dt\) before"),
]


@pytest.mark.parametrize(("call", "error", "match"), CONTROLLERS)
def test_bad_controller_input(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_bad_controller_reset_arguments():
    nominal = gym.make("QuavWind-v0").unwrapped.nominal
    ctrl = baselines.make("st-smc")
    with pytest.raises(ValueError, match=r"dt must be a positive finite number of seconds"):
        ctrl.reset(nominal, -1.0)
    with pytest.raises(ValueError, match=r"batch size n must be a positive integer"):
        ctrl.reset(nominal, 0.01, 0)
    with pytest.raises(TypeError, match=r"params must be a QuadParams"):
        ctrl.reset({"m": 0.5}, 0.01)


def test_bad_policy_input():
    env = gym.make("QuavWind-v0")
    with pytest.raises(TypeError, match=r"controller must be a registry id .* or a Controller instance"):
        ControllerPolicy(42, env)
    with pytest.raises(TypeError, match=r"ControllerPolicy needs a QuavWind environment"):
        ControllerPolicy("st-smc", object())
    with pytest.raises(TypeError, match=r"config keywords are only accepted with a controller id"):
        ControllerPolicy(baselines.make("st-smc"), env, gains="book")
    policy = ControllerPolicy("st-smc", env)
    policy.reset(0)  # before the first predict: nothing to reset, no IndexError
    with pytest.raises(ValueError, match=r"decode_obs expects an observation \(50,\) or a batch \(n, 50\)"):
        policy.predict(np.zeros(3))


# ------------------------------------------------------------------------------------------- evaluation


EVAL_CONFIG = [
    ({"scenario": "defualt"}, ValueError, r"unknown scenario 'defualt'. Did you mean 'default'"),
    ({"scenario": 3}, TypeError, r"scenario must be a string id"),
    ({"seeds": 0}, ValueError, r"need n >= 1"),
    ({"seeds": 1001}, ValueError, r"only 1000 evaluation seeds exist"),
    ({"seeds": []}, ValueError, r"the seed list is empty"),
    ({"seeds": [10_000, 10_000]}, ValueError, r"the seed list has duplicates"),
    ({"seeds": [5]}, ValueError, r"seeds \[5\] lie in the training range 0..9999"),
    ({"seeds": True}, TypeError, r"seeds must be a count or a list of integer seeds"),
    ({"seeds": "10"}, TypeError, r"seeds must be a count or a list of integer seeds"),
    ({"seeds": [10_000.5]}, TypeError, r"seeds must be integers, got 10000.5"),
    ({"env_kwargs": [("episode_s", 1.0)]}, TypeError, r"env_kwargs must be a mapping of gym.make keywords"),
    ({"env_kwargs": {"scenario": "hover"}}, ValueError, r"give the scenario as EvalConfig.scenario"),
    ({"options": "wind"}, TypeError, r"options must be a mapping of reset options or None"),
    ({"reference": 1}, TypeError, r"reference must be a policy name or None"),
    ({"jobs": 0}, ValueError, r"jobs must be a positive integer, got 0"),
    ({"jobs": 1.5}, ValueError, r"jobs must be a positive integer, got 1.5"),
    ({"batch_size": 0}, ValueError, r"batch_size must be a positive integer"),
    ({"n_boot": -1}, ValueError, r"n_boot must be a positive integer"),
    ({"boot_seed": -1}, ValueError, r"boot_seed must be an integer >= 0"),
    ({"backend": "dask"}, ValueError, r"unknown backend 'dask'; known: local, serial, process, ray"),
    ({"backend": "rey"}, ValueError, r"Did you mean 'ray'"),
    ({"backend": object()}, TypeError, r"backend must be one of local, serial, process, ray or an object with run"),
    ({"ray_address": 6379}, TypeError, r"ray_address must be a string like 'HOST:6379'"),
    ({"att_ref_key": "raw"}, ValueError, r"att_ref_key must be one of euler_ref, euler_ref_raw"),
    ({"out": 3}, TypeError, r"out must be a folder path or None"),
    ({"progress": "yes"}, TypeError, r"progress must be True or False"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), EVAL_CONFIG, ids=[str(k) for k, _, _ in EVAL_CONFIG])
def test_bad_eval_config(kwargs, error, match):
    with pytest.raises(error, match=match):
        EvalConfig(**kwargs)


def _corrupt_model(tmp_path):
    path = tmp_path / "model.zip"
    path.write_text("not a zip")
    return str(path)


def _zip_without_data(tmp_path):
    path = tmp_path / "model.zip"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("policy.pth", b"")
    return str(path)


def _zip_with_bad_data(tmp_path):
    path = tmp_path / "model.zip"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("data", b"\xff\xfe not json")
    return str(path)


SHORT = EvalConfig(seeds=1, env_kwargs={"episode_s": 0.05}, progress=False, n_boot=10)

EVALUATE = [
    (lambda tmp: evaluate("st-smc", SHORT), TypeError, r"policies must be a list"),
    (lambda tmp: evaluate([], SHORT), ValueError, r"no policies to evaluate"),
    (lambda tmp: evaluate(["st-smc", "st-smc"], SHORT), ValueError, r"policy names must be unique, repeated"),
    (lambda tmp: evaluate(["st-smc"], EvalConfig(reference="b-smc")), ValueError,
     r"reference 'b-smc' is not among the policies \['st-smc'\]"),
    (lambda tmp: evaluate(["st-smc"], {"seeds": 2}), TypeError, r"config must be an EvalConfig, got dict"),
    (lambda tmp: evaluate([42], SHORT), TypeError, r"cannot evaluate 42: give a registry id"),
    (lambda tmp: evaluate(["sac:/missing/model.zip"], SHORT), FileNotFoundError, r"no model at /missing/model.zip"),
    (lambda tmp: evaluate([f"sac:{_corrupt_model(tmp)}"], SHORT), ValueError, r"is not a saved SB3 model"),
    (lambda tmp: evaluate([PolicySpec("x", "controller", "st-smcc")], SHORT), ValueError,
     r"unknown controller 'st-smcc'. Did you mean 'st-smc'"),
]


@pytest.mark.parametrize(("call", "error", "match"), EVALUATE, ids=[m for _, _, m in EVALUATE])
def test_bad_evaluate_call(call, error, match, tmp_path):
    with pytest.raises(error, match=match):
        call(tmp_path)


SPECS = [
    (lambda tmp: parse_policy(3), TypeError, r"a policy is written as a string, got 3"),
    (lambda tmp: parse_policy("=st-smc"), ValueError, r"empty label in policy '=st-smc'"),
    (lambda tmp: parse_policy("st-smcc"), ValueError, r"unknown policy 'st-smcc'.*Did you mean 'st-smc'"),
    (lambda tmp: parse_policy("xgb:runs/a"), ValueError, r"unknown algorithm 'xgb' in policy 'xgb:runs/a'"),
    (lambda tmp: as_spec(3.0), TypeError, r"cannot evaluate 3.0"),
    (lambda tmp: PolicySpec("", "controller", "st-smc"), ValueError, r"a policy name must be a non-empty string"),
    (lambda tmp: PolicySpec("a", "model", "x"), ValueError, r"unknown policy kind 'model'; known: controller, sb3"),
    (lambda tmp: PolicySpec("a", "object", object()), TypeError, r"an 'object' target needs predict\(\)"),
    (lambda tmp: PolicySpec("a", "sb3", 3), TypeError, r"a 'sb3' target is a registry id or a path, got 3"),
    (lambda tmp: PolicySpec("a", "sb3", "m.zip", algo="xgb"), ValueError, r"unknown SB3 algorithm 'xgb'"),
    (lambda tmp: PolicySpec("a", "controller", "st-smc", config=[1]), TypeError, r"config must be a mapping"),
    (lambda tmp: load_agent(tmp), FileNotFoundError, r"is not a training run folder: .*config.yml is missing"),
    # id@set: the gain set after "@" must be one of book, realistic, tuned (docs/controllers.md#tuning)
    (lambda tmp: parse_policy("st-smc@tunned"), ValueError,
     r"unknown gain set 'tunned' in policy 'st-smc@tunned'; accepted: book, realistic, tuned. Did you mean 'tuned'"),
    (lambda tmp: parse_policy("st-smc@"), ValueError, r"unknown gain set '' in policy 'st-smc@'; accepted: book"),
    (lambda tmp: parse_policy("st-smcc@book"), ValueError, r"unknown policy 'st-smcc@book'.*Did you mean 'st-smc'"),
    (lambda tmp: evaluate([PolicySpec("x", "controller", "st-smc", config={"gains": "tunned"})], SHORT), ValueError,
     r"policy 'x': unknown gain set 'tunned'; accepted: book, realistic, tuned"),
]


@pytest.mark.parametrize(("call", "error", "match"), SPECS, ids=[m for _, _, m in SPECS])
def test_bad_policy_spec(call, error, match, tmp_path):
    with pytest.raises(error, match=match):
        call(tmp_path)


MODELS = [
    (lambda tmp: load_sb3("/missing/model.zip"), FileNotFoundError, r"no model at /missing/model.zip"),
    (lambda tmp: load_sb3(_corrupt_model(tmp)), ValueError, r"is not a saved SB3 model \(expected the .zip"),
    (lambda tmp: load_sb3(_zip_without_data(tmp)), ValueError, r"is not a saved SB3 model"),
    (lambda tmp: infer_sb3_algo(_zip_with_bad_data(tmp)), ValueError, r"its 'data' member is not JSON"),
    (lambda tmp: check_model_file(tmp), FileNotFoundError, r"no model at"),
]


@pytest.mark.parametrize(("call", "error", "match"), MODELS, ids=[m for _, _, m in MODELS])
def test_bad_saved_model(call, error, match, tmp_path):
    with pytest.raises(error, match=match):
        call(tmp_path)


SEEDS = [
    (lambda: eval_seeds(0), ValueError, r"need n >= 1 and offset >= 0"),
    (lambda: eval_seeds(10, offset=995), ValueError,
     r"only 1000 evaluation seeds exist; asked for 10 after offset 995"),
    (lambda: check_train_seed(10_000), ValueError, r"training seeds 10000..10000 must lie in 0..9999"),
    (lambda: check_train_seed(9_998, n_envs=4), ValueError, r"10000.. is reserved for evaluation"),
    (lambda: check_train_seed(1.5), TypeError, r"a training seed must be an integer, got 1.5"),
    (lambda: check_train_seed(-1), ValueError, r"training seeds -1..-1 must lie in 0..9999"),
    (lambda: parse_seed_spec("4-0"), ValueError, r"reversed seed range '4-0': write it low-high, e.g. 0-4"),
    (lambda: parse_seed_spec("0"), ValueError, r"a seed count must be >= 1, got 0"),
    (lambda: parse_seed_spec("a-b"), ValueError, r"expected a count N, a range A-B or a list A,B,C of seeds"),
    (lambda: parse_seed_spec("1,1"), ValueError, r"the seed list '1,1' repeats a seed"),
    (lambda: parse_seed_spec("0-3,2"), ValueError, r"the seed list '0-3,2' repeats a seed"),
    (lambda: parse_seed_spec("0-3,x"), ValueError, r"expected a count N, a range A-B or a list A,B,C of seeds"),
]


@pytest.mark.parametrize(("call", "error", "match"), SEEDS, ids=[m for _, _, m in SEEDS])
def test_bad_seeds(call, error, match):
    with pytest.raises(error, match=match):
        call()


GRIDS = [
    ({"wind": (-5.0,)}, ValueError, r"wind speeds must be >= 0 m/s, got \[-5.0\]"),
    ({"wind": "fast"}, TypeError, r"wind must be a list of numbers"),
    ({"mass": (0.0,)}, ValueError, r"mass factors must be > 0"),
    ({"turbulence": ("moderat",)}, ValueError, r"turbulence: unknown setting 'moderat'. Did you mean 'moderate'"),
    ({"base_wind": float("nan")}, ValueError, r"base wind must be a finite speed >= 0 m/s"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), GRIDS, ids=[str(k) for k, _, _ in GRIDS])
def test_bad_sweep_grid(kwargs, error, match):
    with pytest.raises(error, match=match):
        SweepGrid(**kwargs)


# ------------------------------------------------------------------------------------------ command line

EVAL = ["eval", "--policies", "st-smc"]
TRAIN = ["train", "--algo", "ppo"]
SWEEP = ["sweep", "--policies", "st-smc"]

CLI = [
    (["eval", "--policies", "sac:/missing/model.zip"], r"error: --policies: no model at /missing/model.zip"),
    (["eval", "--policies", "st-smcc"], r"error: --policies: unknown policy 'st-smcc'.*Did you mean 'st-smc'"),
    ([*SWEEP, "--wind", "-5"], r"error: --wind: wind speeds must be >= 0 m/s, got \[-5.0\]"),
    ([*SWEEP, "--mass", "0"], r"error: --mass: mass factors must be > 0"),
    ([*SWEEP, "--turbulence", "moderat"], r"error: --turbulence: unknown setting 'moderat'. Did you mean 'moderate'"),
    ([*TRAIN, "--prior", "st-smcc"], r"error: --prior: unknown controller 'st-smcc'. Did you mean 'st-smc'"),
    ([*TRAIN, "--baselines", "nope"], r"error: --baselines: unknown controller 'nope'. Known: ab-abftsmc"),
    (["fly", "--controllers", "ismcc"], r"error: --controllers: unknown controller 'ismcc'. Did you mean 'ismc'"),
    ([*TRAIN, "--seeds", "4-0"], r"error: argument --seeds: reversed seed range '4-0': write it low-high"),
    ([*TRAIN, "--seeds", "10000-10001"], r"error: --seeds: training seeds 10000..10001 must lie in 0..9999"),
    ([*TRAIN, "--seed", "9999", "--n-envs", "4"], r"error: --seed: training seeds 9999..10002 must lie in"),
    ([*TRAIN, "--seed", "3", "--seeds", "2"], r"error: --seeds: give either --seed or --seeds, not both"),
    ([*EVAL, "--seeds", "1-3"], r"error: --seeds: seeds \[1, 2, 3\] lie in the training range 0..9999"),
    ([*EVAL, "--seeds", "0"], r"error: argument --seeds: a seed count must be >= 1, got 0"),
    ([*TRAIN, "--timesteps", "0"], r"error: argument --timesteps/--total-timesteps: must be a positive integer"),
    ([*TRAIN, "--n-envs", "-1"], r"error: argument --n-envs: must be a positive integer, got -1"),
    ([*TRAIN, "--eval-jobs", "0"], r"error: argument --eval-jobs: must be a positive integer, got 0"),
    ([*TRAIN, "--residual-scale", "0"], r"error: argument --residual-scale: must be a positive finite number"),
    ([*EVAL, "--batch-size", "0"], r"error: argument --batch-size: must be a positive integer, got 0"),
    ([*EVAL, "--jobs", "0"], r"error: argument --jobs: must be a positive integer, got 0"),
    ([*SWEEP, "--jobs", "two"], r"error: argument --jobs: expected a positive integer, got 'two'"),
    (["train", "--algo", "ppp"], r"error: argument --algo: invalid choice: 'ppp' "
                                 r"\(choose from 'crossq', 'ppo', 'sac', 'td3', 'tqc'\)"),
    ([*EVAL, "--scenario", "defualt"], r"error: --scenario: unknown scenario 'defualt'. Did you mean 'default'"),
    ([*TRAIN, "--scenario", "hovr"], r"error: --scenario: unknown scenario 'hovr'. Did you mean 'hover'"),
    ([*EVAL, "--backend", "dask"], r"error: argument --backend: invalid choice: 'dask' \(choose from 'local'"),
    ([*TRAIN, "--backend", "process"], r"error: argument --backend: invalid choice: 'process' \(choose from 'serial'"),
    ([*EVAL, "--ray-address", "head:6379"], r"error: --ray-address: is only used with --backend ray"),
    ([*EVAL, "--env-json", "[1]"], r"error: argument --env-json: expected a JSON object"),
    ([*EVAL, "--env-json", '{"episode_s": 0}'], r"error: --env-json / --episode-s / --ctrl-dt / --preset: "
                                                r".*episode_s must be > 0"),
    ([*EVAL, "--env-json", '{"scenario": "hover"}'], r"error: --env-json: give the scenario with --scenario"),
    ([*EVAL, "--options-json", "{bad"], r"error: argument --options-json: not valid JSON"),
    ([*EVAL, "--reference", "b-smc"], r"error: --reference: 'b-smc' is not among the policies \['st-smc'\]"),
    ([*TRAIN, "--hyperparams-json", json.dumps({"learning_rat": 1e-3})], r"error: --hyperparams-json / "
                                                                         r"--hyperparams-file: .*learning_rat"),
    (["report"], r"error: report: give an evaluation folder, or --book"),
    (["report", "/nonexistent/eval"], r"error: report: /nonexistent/eval is not an evaluation folder"),
    (["tune", "--controller", "fll"], r"error: --controller: unknown controller 'fll'. Did you mean 'fl'"),
    (["tune", "--controller", "fl", "--seeds", "10000-10001"], r"error: --seeds: 10000 is an evaluation seed"),
    (["tune", "--controller", "fl", "--storage", "nope"], r"error: --storage: 'nope' is not a database URL"),
    (["tune", "--controller", "fl", "--crash-penalty", "-1"], r"error: --crash-penalty: must be a finite number"),
    (["tune", "--controller", "fl", "--tail-fraction", "0"], r"error: --tail-fraction: must be a fraction in \(0, 1\]"),
    (["tune", "--controller", "fl", "--tail-weight", "-1"], r"error: --tail-weight: must be a finite number"),
    (["tune", "--controller", "fl", "--refine-factor", "2"], r"error: --refine-factor: .*needs warm_start=True"),
    (["tune", "--controller", "fl", "--warm-start", "--refine-factor", "1"],
     r"error: --refine-factor: must be a finite number > 1"),
    ([*TRAIN, "--level", "torque"], r"error: argument --level: invalid choice: 'torque' \(choose from 'wrench', "
                                    r"'acceleration'\)"),
    ([*TRAIN, "--level", "acceleration"], r"error: --level: acceleration needs --prior"),
    ([*TRAIN, "--level", "acceleration", "--prior", "gtvsmc"],
     r"error: --level: residual level 'acceleration' is not supported by controller 'gtvsmc'"),
    ([*TRAIN, "--level", "acceleration", "--prior", "ragtvsmc"],
     r"error: --level: residual level 'acceleration' is not supported by controller 'ragtvsmc'"),
    ([*TRAIN, "--history", "0"], r"error: --history: history must be an integer number of control steps in 1\.\.64, "
                                 r"got 0"),
    ([*TRAIN, "--history", "two"], r"error: argument --history: invalid int value: 'two'"),
    ([*TRAIN, "--checkpoint-every", "-5"], r"error: argument --checkpoint-every: must be an integer >= 0, got -5"),
    ([*TRAIN, "--snapshot-every", "x"], r"error: argument --snapshot-every: expected an integer >= 0, got 'x'"),
    ([*TRAIN, "--save-replay-buffer"], r"error: --save-replay-buffer: ppo is on-policy and has no replay buffer"),
    ([*TRAIN, "--resume", "/nonexistent/run"], r"error: --resume: /nonexistent/run/config.yml is missing"),
    ([*EVAL[:2], "/nonexistent/run/"], r"error: --policies: unknown policy '/nonexistent/run/'"),
    ([*EVAL[:2], "all@bok"], r"error: --policies: unknown gain set 'bok' in policy 'ab-abftsmc@bok'; accepted: "
                             r"book, realistic, tuned. Did you mean 'book'"),
    ([*EVAL[:2], "st-smc@tunned"], r"error: --policies: unknown gain set 'tunned'"),
    (["eval"], r"error: the following arguments are required: --policies"),
    (["launch"], r"error: argument command: invalid choice: 'launch'"),
]


@pytest.mark.parametrize(("argv", "match"), CLI, ids=[" ".join(a) for a, _ in CLI])
def test_bad_command_line(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written; if it were, it would land here
    with pytest.raises(SystemExit) as exc:
        cli.main(argv, prog="train.py")
    assert exc.value.code == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("train.py"), err
    assert __import__("re").search(match, lines[0]), lines[0]
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir()), "a rejected command wrote files"


def test_missing_tuned_gains_fail_before_any_episode(monkeypatch, tmp_path, capsys):
    import agents.evaluate

    def no_episode(*args, **kwargs):
        raise AssertionError("an episode ran")

    monkeypatch.setattr(agents.evaluate, "run_batch", no_episode)
    monkeypatch.setenv("QUAV_TUNED_DIR", str(tmp_path))  # an empty folder: no id has tuned gains
    with pytest.raises(SystemExit) as exc:
        cli.main(["eval", "--policies", "all@tuned", "--out", str(tmp_path / "ev")], prog="train.py")
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("train.py: error: --policies: ab-abftsmc: no tuned gains"), err
    assert not (tmp_path / "ev").exists()


def test_missing_model_fails_before_any_episode(monkeypatch, tmp_path, capsys):
    import agents.evaluate

    def no_episode(*args, **kwargs):
        raise AssertionError("an episode ran")

    monkeypatch.setattr(agents.evaluate, "run_batch", no_episode)
    with pytest.raises(SystemExit):
        cli.main(["eval", "--policies", "st-smc", "sac:/missing/model.zip", "--out", str(tmp_path / "ev")])
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize(("argv", "expected"), [
    (["eval", "--policies", "sac:/missing/model.zip"], "train.py: error: --policies: no model at /missing/model.zip"),
    (["sweep", "--policies", "st-smc", "--wind", "-5"], "train.py: error: --wind: wind speeds must be >= 0 m/s"),
])
def test_command_line_errors_have_no_traceback(argv, expected):
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "train.py", *argv], cwd=root, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith(expected), proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""


# ----------------------------------------------------------------------- training plumbing (API and run folders)

TRAIN_ARGS = [
    ({"level": "torque"}, ValueError, r"level must be one of wrench, acceleration, got 'torque'"),
    ({"level": "acceleration"}, ValueError, r"level 'acceleration' needs a prior"),
    ({"level": "acceleration", "prior": "gtvsmc"}, ValueError,
     r"residual level 'acceleration' is not supported by controller 'gtvsmc'"),
    ({"history": 0}, ValueError, r"history must be an integer number of control steps in 1\.\.64, got 0"),
    ({"history": 2.5}, ValueError, r"history must be an integer .* got 2\.5"),
    ({"history": True}, ValueError, r"history must be an integer"),
    ({"asymmetric": "yes"}, TypeError, r"asymmetric must be a bool, got 'yes'"),
    ({"residual_scale": 0.0}, ValueError, r"residual_scale must be a positive number \(or None"),
    ({"checkpoint_every": -1}, ValueError, r"checkpoint_every must be an integer number of env steps >= 0"),
    ({"snapshot_every": 1.5}, ValueError, r"snapshot_every must be an integer number of env steps >= 0"),
    ({"save_replay_buffer": True, "algo": "ppo"}, ValueError, r"save_replay_buffer: ppo is on-policy"),
    ({"save_replay_buffer": "no", "algo": "sac"}, TypeError, r"save_replay_buffer must be a bool"),
    ({"resume": "runs/x", "out": "runs/y"}, ValueError, r"resume: the run continues in its own folder runs/x"),
    ({"algo": "tqcc"}, ValueError, r"unknown algorithm 'tqcc'. Did you mean 'tqc'"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), TRAIN_ARGS, ids=[str(k) for k, _, _ in TRAIN_ARGS])
def test_bad_train_args(kwargs, error, match):
    from agents.train import TrainArgs

    with pytest.raises(error, match=match):
        TrainArgs(**kwargs).validate()


def test_bad_asymmetric_algorithm():
    from agents.asymmetric import check_asymmetric

    with pytest.raises(ValueError, match=r"asymmetric critic: algorithm 'recurrentppo' cannot use one"):
        check_asymmetric("recurrentppo")


def _fake_run(tmp_path, normalize=True, model=True, checkpoint=False):
    """A run folder with a config.yml (and optionally a model, checkpoint) without training anything."""
    import dataclasses

    import yaml

    from agents.train import TrainArgs

    run = tmp_path / "run"
    run.mkdir()
    config = {"args": dataclasses.asdict(TrainArgs(algo="ppo", baselines=())), "env_kwargs": {"scenario": "default"},
              "hyperparams": {"normalize": normalize}}
    config["args"]["baselines"] = []
    (run / "config.yml").write_text(yaml.safe_dump(config))
    if model:
        with zipfile.ZipFile(run / "model.zip", "w") as zf:
            zf.writestr("data", "{}")
    if checkpoint:
        (run / "checkpoints").mkdir()
        (run / "checkpoints" / "checkpoint.json").write_text(json.dumps({"num_timesteps": 8, "files": []}))
    return run


def test_run_folder_missing_files_fail_clearly(tmp_path):
    run = _fake_run(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"normalised its observations in training but .*vecnormalize.pkl "
                                                r"is missing"):
        load_agent(run)
    (run / "model.zip").unlink()
    with pytest.raises(FileNotFoundError, match=r"has no trained model: .*model.zip is missing"):
        parse_policy(str(run))
    bare = tmp_path / "bare"
    bare.mkdir()
    with zipfile.ZipFile(bare / "model.zip", "w") as zf:
        zf.writestr("data", "{}")
    with pytest.raises(FileNotFoundError, match=r"is not a training run folder: .*bare/config.yml is missing"):
        parse_policy(str(bare))


@pytest.mark.parametrize(("make", "extra", "match"), [
    (lambda tmp: _fake_run(tmp), [], r"--policies: .*normalised its observations in training but "
                                     r".*vecnormalize.pkl is missing"),
    (lambda tmp: _fake_run(tmp, model=False), [], r"--policies: .* has no trained model: .*model.zip is missing"),
    (lambda tmp: (_fake_run(tmp) / "config.yml").unlink() or tmp / "run", [],
     r"--policies: .*is not a training run folder: .*config.yml is missing"),
], ids=["no-vecnormalize", "no-model", "no-config"])
def test_eval_of_a_broken_run_folder_is_one_line(make, extra, match, tmp_path, capsys, monkeypatch):
    import agents.evaluate

    run = make(tmp_path)
    monkeypatch.setattr(agents.evaluate, "run_batch", lambda *a, **k: pytest.fail("an episode ran"))
    with pytest.raises(SystemExit) as exc:
        cli.main(["eval", "--policies", str(run), *extra, "--out", str(tmp_path / "ev")], prog="train.py")
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and __import__("re").search(match, err[0]), err
    assert not (tmp_path / "ev").exists()


@pytest.mark.parametrize(("extra", "match"), [
    (["--algo", "td3"], r"error: --algo: 'td3' conflicts with the resumed run's algo = 'ppo'"),
    (["--history", "3"], r"error: --history: 3 conflicts with the resumed run's history = None"),
    (["--episode-s", "2"], r"error: --episode-s: \{'episode_s': 2.0\} conflicts with the resumed run's env_kwargs"),
    (["--seeds", "2"], r"error: --seeds: cannot be combined with --resume"),
    ([], r"error: --resume: .* has no checkpoint \(.*checkpoint.json is missing\)"),
], ids=["algo", "history", "env", "seeds", "no-checkpoint"])
def test_bad_resume_command_line(extra, match, tmp_path, capsys):
    run = _fake_run(tmp_path, checkpoint=bool(extra))
    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "--resume", str(run), *extra], prog="train.py")
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and __import__("re").search(match, err[0]), err


def test_bad_resume_api(tmp_path):
    from agents.train import resume_args, train

    run = _fake_run(tmp_path, checkpoint=True)
    with pytest.raises(ValueError, match=r"resume: n_envs = 2 conflicts with the saved run's None"):
        resume_args(run, n_envs=2)
    with pytest.raises(ValueError, match=r"resume: unknown TrainArgs field 'n_env'"):
        resume_args(run, n_env=2)
    with pytest.raises(FileNotFoundError, match=r"config.yml is missing"):
        resume_args(tmp_path / "nothing")
    (run / "checkpoints" / "checkpoint.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"has no checkpoint"):
        train(resume_args(run))
