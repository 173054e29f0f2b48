"""Catalogue of bad inputs: each raises a clear error naming the argument and what is accepted, at the boundary.

The catalogue grows toward every public entry point (make kwargs, reset options, step, vector env, controllers,
policies; evaluation and CLI cases are still to be added).
"""

import gymnasium as gym
import numpy as np
import pytest

import baselines
import quav_gym  # noqa: F401
from agents.policies import ControllerPolicy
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
