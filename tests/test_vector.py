import gymnasium as gym
import numpy as np
import pytest

import quav_gym  # noqa: F401
from quav_gym.vector import QuavWindVectorEnv


def test_make_vec_entry_point():
    venv = gym.make_vec("QuavWind-v0", num_envs=3, vectorization_mode="vector_entry_point", diagnostics=True)
    assert isinstance(venv, QuavWindVectorEnv)
    obs, info = venv.reset(seed=0)
    assert obs.shape == (3, 50) and info["params"]["m"].shape == (3,)


def test_vector_matches_single_envs_bit_for_bit():
    n, steps = 3, 40
    venv = QuavWindVectorEnv(num_envs=n, diagnostics=True)
    obs_v, _ = venv.reset(seed=10)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.1, 0.1, (steps, n, 4)).astype(np.float32)
    singles = [gym.make("QuavWind-v0") for _ in range(n)]
    obs_s = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(obs_v, np.stack(obs_s))
    for k in range(steps):
        ov, rv, tv, _, iv = venv.step(actions[k])
        for i, e in enumerate(singles):
            o, r, t, _, info = e.step(actions[k, i])
            assert np.array_equal(ov[i], o) and rv[i] == r and tv[i] == t
            assert np.array_equal(iv["wind"][i], info["wind"])


def test_autoreset_next_step_and_truncation():
    venv = QuavWindVectorEnv(num_envs=2, scenario="helix", episode_s=0.03)
    venv.reset(seed=0)
    a = np.zeros((2, 4), np.float32)
    trunc = [venv.step(a)[3].tolist() for _ in range(3)]
    assert trunc == [[False, False], [False, False], [True, True]]
    obs, rew, term, tr, _ = venv.step(a)  # the autoreset step
    assert np.all(rew == 0) and not tr.any()
    single = gym.make("QuavWind-v0", scenario="helix", episode_s=0.03)
    single.reset(seed=0)
    single.reset()  # the second episode of sub-env 0's own generator
    assert np.array_equal(obs[0], single.unwrapped.engine.obs[0])


def test_bad_vector_args():
    with pytest.raises(ValueError):
        QuavWindVectorEnv(num_envs=0)
    venv = QuavWindVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError):
        venv.step(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((2, 4), np.nan))


@pytest.mark.parametrize("kwargs", [{"scenario": "ch4-s2"}, {"obs_noise": 0.01}, {"action_mode": "rotor_speeds"},
                                    {"scenario": "strong-wind"}])
def test_vector_matches_single_envs_in_other_settings(kwargs):
    """Disturbance tables, sensor noise, rotor-speed actions and gusts: sub-env i == single env seed + i."""
    n, steps = 2, 25
    venv = QuavWindVectorEnv(num_envs=n, **kwargs)
    obs_v, _ = venv.reset(seed=3)
    singles = [gym.make("QuavWind-v0", **kwargs) for _ in range(n)]
    obs_s = [e.reset(seed=3 + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(obs_v, np.stack(obs_s))
    rng = np.random.default_rng(1)
    for _ in range(steps):
        a = rng.uniform(-0.05, 0.05, (n, 4)).astype(np.float32)
        ov, rv, tv, _, _ = venv.step(a)
        for i, e in enumerate(singles):
            o, r, t, _, _ = e.step(a[i])
            assert np.array_equal(ov[i], o) and rv[i] == r and tv[i] == t


def test_same_step_autoreset_reports_final_obs_and_continues_like_a_single_env():
    venv = QuavWindVectorEnv(num_envs=2, scenario="helix", episode_s=0.03, autoreset_mode="same_step")
    assert venv.metadata["autoreset_mode"].name == "SAME_STEP"
    venv.reset(seed=0)
    single = gym.make("QuavWind-v0", scenario="helix", episode_s=0.03)
    single.reset(seed=0)
    a = np.zeros((2, 4), np.float32)
    for _ in range(2):
        venv.step(a)
        single.step(a[0])
    obs, _, term, trunc, info = venv.step(a)
    last, *_ = single.step(a[0])
    assert trunc.all() and not term.any()
    assert info["_final_obs"].all() and np.array_equal(info["final_obs"][0], last)
    assert list(info["final_info"]["termination"]) == ["", ""]
    first, _ = single.reset()  # sub-env 0's second episode comes from its own generator
    assert np.array_equal(obs[0], first)


def test_vector_info_is_cheap_by_default_and_full_with_diagnostics():
    venv = QuavWindVectorEnv(num_envs=3)
    venv.reset(seed=0)
    _, _, _, _, info = venv.step(np.zeros((3, 4), np.float32))
    assert set(info) == {"termination", "_termination"} and info["termination"].shape == (3,)
    venv = QuavWindVectorEnv(num_envs=3, diagnostics=True)
    venv.reset(seed=0)
    _, _, _, _, info = venv.step(np.zeros((3, 4), np.float32))
    for key in ("wind", "wrench", "pos_error", "euler", "sat_flags", "action"):
        assert info[key].shape[0] == 3 and info[f"_{key}"].all()
    assert info["reward_terms"]["tracking"].shape == (3,)


def test_vector_public_seams():
    venv = QuavWindVectorEnv(num_envs=2, scenario="ch4-s1")
    single = gym.make("QuavWind-v0", scenario="ch4-s1").unwrapped
    assert venv.dt == single.dt == 0.001
    assert venv.nominal == single.nominal
    assert venv.controller_config == single.controller_config


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"num_envs": 0}, "num_envs must be a positive integer"),
    ({"num_envs": 2.0}, "num_envs must be a positive integer"),
    ({"num_envs": True}, "num_envs must be a positive integer"),
    ({"num_envs": 2, "autoreset_mode": "later"}, "autoreset_mode must be 'next_step' or 'same_step'"),
    ({"num_envs": 2, "diagnostics": "yes"}, "diagnostics must be True or False"),
    ({"num_envs": 2, "render_mode": "human"}, "render_mode must be None or 'rgb_array'"),
    ({"num_envs": 2, "max_episode_steps": 0}, "max_episode_steps must be a positive integer"),
    ({"num_envs": 2, "ctrl_dt": 0.0015}, "integer multiple of sim_dt"),
    ({"num_envs": 2, "scenario": "defualt"}, "Did you mean 'default'"),
])
def test_bad_vector_constructor_args(kwargs, match):
    with pytest.raises(ValueError, match=match):
        QuavWindVectorEnv(**kwargs)


def test_bad_vector_step_and_reset_args():
    venv = QuavWindVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 4\), got \(4,\)"):
        venv.step(np.zeros(4))
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 4\), got \(2, 2, 2\)"):
        venv.step(np.zeros((2, 2, 2)))
    bad = np.zeros((2, 4))
    bad[1, 2] = np.inf
    with pytest.raises(ValueError, match="sub-env 1"):
        venv.step(bad)
    with pytest.raises(ValueError, match="needs 2 seeds"):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="seed must be None, an integer or a list"):
        venv.reset(seed="0")
    with pytest.raises(ValueError, match="unknown keys"):
        venv.reset(options={"wind": 3})


def test_parallel_kernel_equals_serial_kernel():
    """N >= PARALLEL_MIN runs the threaded kernel; its rows still equal single envs (the serial kernel)."""
    from quav_gym.engine import PARALLEL_MIN

    n = PARALLEL_MIN
    venv = QuavWindVectorEnv(num_envs=n)
    venv.reset(seed=100)
    rows = [0, n // 2, n - 1]
    singles = {i: gym.make("QuavWind-v0") for i in rows}
    for i, e in singles.items():
        e.reset(seed=100 + i)
    rng = np.random.default_rng(2)
    for _ in range(10):
        a = rng.uniform(-0.05, 0.05, (n, 4)).astype(np.float32)
        ov, rv, *_ = venv.step(a)
        for i, e in singles.items():
            o, r, *_ = e.step(a[i])
            assert np.array_equal(ov[i], o) and rv[i] == r
