"""QuavWind-v0 API, determinism, pickling and input validation."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import quav_gym
from quav_gym import interface, scenarios
from quav_gym.env import QuavWindEnv


def rollout_arrays(env, seed, n=60, action_seed=0):
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    infos = [info["params"]["m"]]
    for _ in range(n):
        a = rng.uniform(-0.05, 0.05, 4).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        infos.append(r)
        infos.extend(info["wind"])
        if term or trunc:
            break
    return np.concatenate([np.ravel(o) for o in out]), np.array(infos)


def test_gymnasium_check_env():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning at all from the checker
        check_env(gym.make("QuavWind-v0").unwrapped)


def test_sb3_check_env():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(gym.make("QuavWind-v0"), warn=True)


def test_default_task_configuration():
    env = gym.make("QuavWind-v0")
    base = env.unwrapped
    assert base.config.preset == "realistic"
    assert base.config.ctrl_dt == 0.01 and base.config.sim_dt == 0.001 and base.config.n_sub == 10
    assert base.max_episode_steps == 2000
    obs, info = env.reset(seed=3)
    speed = np.linalg.norm(info["wind_mean"])
    assert 3.0 <= speed <= 6.0
    assert set(info) >= {"wind", "disturbance", "wrench", "rotor_speeds", "pos_error", "params", "termination",
                         "turbulence"}
    # MIL-F-8785C turbulence of the episode's own wind (docs/tasks.md#default-task-wind-statistics)
    turb = info["turbulence"]
    assert turb["setting"] == "mil" and turb["w20"] == pytest.approx(speed, rel=1e-15)
    assert turb["sigma"] == pytest.approx([0.1941 * speed] * 2 + [0.1 * speed], rel=1e-3)
    assert turb["length"] == pytest.approx([36.57, 36.57, 5.0], abs=0.005) and turb["airspeed"] == turb["w20"]
    o = interface.decode_obs(obs)
    # starts on the reference, at rest
    assert o.state.pos == pytest.approx(o.ref.pos, abs=1e-5)
    assert o.state.vel == pytest.approx(np.zeros(3))
    assert o.ref.pos == pytest.approx([1.0, 0.0, 5.0], abs=1e-5)
    obs, r, term, trunc, info = env.step(np.zeros(4, np.float32))
    assert set(info["reward_terms"]) == {"alive", "proximity", "tracking", "velocity", "attitude", "yaw", "effort",
                                         "smoothness", "crash", "tracking_sq"}
    assert r == pytest.approx(sum(info["reward_terms"].values()))


def test_truncation_by_time_limit():
    env = gym.make("QuavWind-v0", scenario="helix", episode_s=0.05)
    env.reset(seed=0)
    flags = [env.step(np.zeros(4, np.float32))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]


def test_same_seed_same_rollout_bit_for_bit():
    a1, i1 = rollout_arrays(gym.make("QuavWind-v0"), seed=123)
    a2, i2 = rollout_arrays(gym.make("QuavWind-v0"), seed=123)
    assert np.array_equal(a1, a2) and np.array_equal(i1, i2)
    # including the sensor-noise stream
    b1, _ = rollout_arrays(gym.make("QuavWind-v0", obs_noise=0.01), seed=5)
    b2, _ = rollout_arrays(gym.make("QuavWind-v0", obs_noise=0.01), seed=5)
    assert np.array_equal(b1, b2)


def test_different_seeds_differ_in_params_and_wind():
    env = gym.make("QuavWind-v0")
    _, i1 = env.reset(seed=1)
    _, i2 = env.reset(seed=2)
    assert i1["params"]["m"] != i2["params"]["m"]
    assert i1["params"]["ixx"] != i2["params"]["ixx"]
    assert not np.allclose(i1["wind_mean"], i2["wind_mean"])
    assert not np.allclose(i1["wind"], i2["wind"])
    for info in (i1, i2):
        assert 0.7 * 0.486 <= info["params"]["m"] <= 1.3 * 0.486


def test_randomize_switch_and_ranges():
    env = gym.make("QuavWind-v0", randomize=False)
    _, info = env.reset(seed=1)
    assert info["params"]["m"] == 0.486
    env = gym.make("QuavWind-v0", randomize_ranges={"m": 0.01})
    for s in range(5):
        _, info = env.reset(seed=s)
        assert abs(info["params"]["m"] / 0.486 - 1) <= 0.01
    with pytest.raises(ValueError, match="cannot randomize"):
        gym.make("QuavWind-v0", randomize_ranges={"wingspan": 0.1})


def test_zero_turbulence_gives_the_mean_wind():
    env = gym.make("QuavWind-v0", wind_mean=4.0, wind_dir=0.5, turbulence="none")
    env.reset(seed=0)
    for _ in range(20):
        info = env.step(np.zeros(4, np.float32))[4]
        assert info["wind"] == pytest.approx([4 * np.cos(0.5), 4 * np.sin(0.5), 0.0], abs=1e-12)


def test_pickle_roundtrip_continues_identically():
    env = gym.make("QuavWind-v0")
    env.reset(seed=7)
    for _ in range(5):
        env.step(np.zeros(4, np.float32))
    clone = pickle.loads(pickle.dumps(env))
    a = np.full(4, 0.02, np.float32)
    for _ in range(10):
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        assert np.array_equal(o1, o2) and r1 == r2


@pytest.mark.parametrize("name", scenarios.names())
def test_every_scenario_makes_and_steps(name):
    env = gym.make("QuavWind-v0", scenario=name)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for _ in range(3):
        obs, r, term, trunc, info = env.step(np.zeros(4, np.float32))
        assert np.isfinite(r) and np.all(np.isfinite(obs))
    assert env.unwrapped.config.scenario.name == name


def test_scenario_aliases():
    assert gym.make("QuavWind-v0", scenario="ch3-constant-steps").unwrapped.scenario.name == "ch3-s1"


def test_env_spec_kwargs_round_trip():
    env = gym.make("QuavWind-v0", scenario="hover", wind_mean=2.0, ctrl_dt=0.02)
    clone = env.spec.make()
    assert clone.unwrapped.config == env.unwrapped.config


def test_unknown_kwarg_raises_type_error():
    with pytest.raises(TypeError):
        gym.make("QuavWind-v0", wind_speed=3.0)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"scenario": "defualt"}, "Did you mean 'default'"),
    ({"ctrl_dt": 0.0105}, "multiple of sim_dt"),
    ({"sim_dt": -0.001}, "sim_dt"),
    ({"episode_s": 0.0}, "episode_s"),
    ({"wind_mean": -1.0}, "wind_mean"),
    ({"turbulence": "moderat"}, "moderate"),
    ({"action_mode": "torques"}, "action_mode"),
    ({"preset": "fast"}, "preset"),
    ({"obs_noise": float("nan")}, "obs_noise"),
    ({"reward_weights": {"speed": 1.0}}, "reward_weights"),
    ({"render_mode": "ascii"}, "render_mode"),
])
def test_bad_kwargs_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("QuavWind-v0", **kwargs)


def test_negative_mass_raises():
    from quav_gym.params import BOOK_QUAV

    with pytest.raises(ValueError, match="m must be"):
        BOOK_QUAV.replace(m=-1.0)


def test_non_finite_action_raises_and_box_clips():
    env = gym.make("QuavWind-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0, 0], np.float32))
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.step(np.zeros(3, np.float32))
    info = env.step(np.array([5.0, 0, 0, 0], np.float32))[4]
    assert info["action"][0] == 1.0


def test_unknown_reset_option_raises():
    env = gym.make("QuavWind-v0")
    with pytest.raises(ValueError, match="unknown keys"):
        env.reset(seed=0, options={"wind_speed": 3.0})
    _, info = env.reset(seed=0, options={"wind_mean": 7.0, "plant_factors": {"m": 1.2}})
    assert np.linalg.norm(info["wind_mean"]) == pytest.approx(7.0)
    assert info["params"]["m"] / info["nominal_params"]["m"] == pytest.approx(1.2, rel=0.31)


def test_init_vel_gives_a_flying_start():
    env = gym.make("QuavWind-v0")
    obs, _ = env.reset(seed=3)
    o = interface.decode_obs(obs)
    assert np.allclose(o.state.vel, 0.0)  # the default task starts at rest ...
    assert np.allclose(o.ref.vel, [0.0, 1.0, 0.1])  # ... on a reference that moves
    obs, _ = env.reset(seed=3, options={"init_vel": [0.0, 1.0, 0.1]})
    o = interface.decode_obs(obs)
    assert np.allclose(o.state.vel, [0.0, 1.0, 0.1], atol=1e-6)  # float32 observation
    assert np.allclose(o.state.pos, o.ref.pos, atol=1e-6)  # still on the reference
    # the same seed draws the same plant and wind whatever the start
    _, a = env.reset(seed=3)
    _, b = env.reset(seed=3, options={"init_vel": [0.0, 1.0, 0.1]})
    assert a["params"] == b["params"] and np.array_equal(a["wind_mean"], b["wind_mean"])


def test_crash_terminates_with_reason():
    env = gym.make("QuavWind-v0")
    env.reset(seed=0)
    for _ in range(500):
        _, r, term, trunc, info = env.step(np.array([-1.0, 0, 0, 0], np.float32))  # motors off
        if term:
            break
    assert term and info["termination"] in ("ground", "position_error")
    assert info["reward_terms"]["crash"] == -200.0 and info["reward_terms"]["proximity"] == 0.0
    env = gym.make("QuavWind-v0", scenario="ch3-s1")
    env.reset(seed=0)
    for _ in range(3000):
        _, r, term, trunc, info = env.step(np.array([0.0, 1.0, 0.0, 0.0], np.float32))  # full roll torque
        if term:
            break
    assert term and info["termination"] == "tilt"


def test_rotor_speed_action_mode():
    env = gym.make("QuavWind-v0", scenario="hover", action_mode="rotor_speeds", randomize=False,
                   turbulence="none", wind_mean=0.0)
    env.reset(seed=0)
    for _ in range(50):
        info = env.step(np.zeros(4, np.float32))[4]
    # a = 0 commands the nominal hover speed: the vehicle hovers where it started
    assert np.abs(info["pos_error"]).max() < 1e-9
    assert info["rotor_speeds"] == pytest.approx([199.852] * 4, abs=0.01)


def test_render_rgb_array():
    env = gym.make("QuavWind-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    env.close()


def test_registered_on_import():
    assert quav_gym.ENV_ID in gym.registry
    assert isinstance(gym.make("QuavWind-v0").unwrapped, QuavWindEnv)


def test_render_human_runs_headless(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")  # no display in CI: the human path still draws and pauses without error
    env = gym.make("QuavWind-v0", render_mode="human", episode_s=0.03)
    env.reset(seed=0)
    assert env.step(np.zeros(4, np.float32))[0].shape == (50,)
    env.close()
