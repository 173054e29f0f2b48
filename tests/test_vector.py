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
