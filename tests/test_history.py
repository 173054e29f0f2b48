"""agents.history: the stacked layout, training (VecHistory) = evaluation (HistoryPolicy), terminal observations."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.history import HistoryBuffer, HistoryPolicy, VecHistory, check_history


class Linear:
    """A deterministic policy of the stacked observation (so any difference in the stack shows in the actions)."""

    def __init__(self, dim, act_dim, seed=0):
        self.w = np.random.default_rng(seed).normal(size=(dim, act_dim)).astype(np.float32) * 0.3

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.clip(np.tanh(np.asarray(obs, np.float32) @ self.w), -1, 1) * 2.0, state


def venv(n=2):
    v = DummyVecEnv([lambda: gym.make("Pendulum-v1") for _ in range(n)])
    v.seed(3)
    return v


def test_layout_newest_first_and_episode_start_repeats_first_obs():
    b = HistoryBuffer(1, 2, 1, 3)
    b.start([True], [[1.0, 1.0]])
    np.testing.assert_array_equal(b.stacked(), [[1, 1, 1, 1, 1, 1, 0, 0, 0]])
    b.push([[2.0, 2.0]], [[0.5]])
    np.testing.assert_array_equal(b.stacked(), [[2, 2, 1, 1, 1, 1, 0.5, 0, 0]])
    b.push([[3.0, 3.0]], [[-0.5]])
    np.testing.assert_array_equal(b.stacked(), [[3, 3, 2, 2, 1, 1, -0.5, 0.5, 0]])
    np.testing.assert_array_equal(b.stacked_after(0, [4.0, 4.0], [0.25]), [4, 4, 3, 3, 2, 2, 0.25, -0.5, 0.5])


@pytest.mark.parametrize("k", [1, 4])
def test_training_stack_equals_evaluation_stack_across_episode_ends(k):
    """Pendulum truncates at 200 steps: 230 steps cross an episode end in both sub-envs."""
    train, plain = VecHistory(venv(), k), venv()
    assert train.observation_space.shape == (k * (3 + 1),)
    inner = Linear(k * 4, 1)
    evalp = HistoryPolicy(inner, 3, 1, k)
    obs_t, obs_p = train.reset(), plain.reset()
    start = np.ones(2, bool)
    for _ in range(230):
        a_t, _ = inner.predict(obs_t)
        a_p, _ = evalp.predict(obs_p, episode_start=start)
        np.testing.assert_array_equal(a_t, a_p)
        obs_t, _, done_t, infos = train.step(a_t)
        obs_p, _, done_p, _ = plain.step(a_p)
        start = done_p
        np.testing.assert_array_equal(done_t, done_p)
        if done_t.any():
            i = int(np.flatnonzero(done_t)[0])
            term = infos[i]["terminal_observation"]
            assert term.shape == (k * 4,)
            assert np.all(term[3 * k:3 * k + 1] == a_t[i])  # the last action is the newest action entry


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "3", 65, None])
def test_bad_history_length(bad):
    with pytest.raises(ValueError, match="history must be an integer"):
        check_history(bad)
