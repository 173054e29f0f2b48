"""The reward of QuavWind-v0: closed-form values of every term, the legacy weights, and the engine's use of the
one compiled implementation (info["reward_terms"] sums to the reward)."""

import math

import gymnasium as gym
import numpy as np
import pytest

import quav_gym  # noqa: F401
from quav_gym.reward import LEGACY_WEIGHTS, TERMS, TRACKING_SCALE, RewardWeights, reward

Z3 = np.zeros(3)
Z4 = np.zeros(4)


def test_default_weights_and_terms():
    w = RewardWeights()
    assert TERMS == ("alive", "proximity", "tracking", "velocity", "attitude", "yaw", "effort", "smoothness", "crash",
                     "tracking_sq")
    assert w.to_dict() == {"alive": 0.0, "proximity": 1.0, "tracking": 0.0, "velocity": 0.05, "attitude": 0.05,
                           "yaw": 0.05, "effort": 0.005, "smoothness": 0.02, "crash": 200.0, "tracking_sq": 0.0}
    assert TRACKING_SCALE == 0.5


def test_every_term_has_its_closed_form():
    e, v = np.array([0.3, 0.0, 0.4]), np.array([0.0, 1.0, 0.0])
    a, a_prev = np.array([0.5, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 0.5])
    total, t = reward(e, v, 0.2, -0.1, a, a_prev, False, RewardWeights())
    assert t["alive"] == 0.0 and t["tracking"] == 0.0 and t["crash"] == 0.0 and t["tracking_sq"] == 0.0
    assert t["proximity"] == pytest.approx(math.exp(-0.5 / 0.5))
    assert t["velocity"] == pytest.approx(-0.05 * 1.0)
    assert t["attitude"] == pytest.approx(-0.05 * 0.2)
    assert t["yaw"] == pytest.approx(-0.05 * 0.1)
    assert t["effort"] == pytest.approx(-0.005 * 0.25)
    assert t["smoothness"] == pytest.approx(-0.02 * 0.5)
    assert total == pytest.approx(sum(t.values()), rel=1e-15)
    # Off by default; with a weight its episode sum is w times the squared error (||e|| = 0.5 m here).
    total_sq, t_sq = reward(e, v, 0.2, -0.1, a, a_prev, False, RewardWeights.from_dict({"tracking_sq": 20.0}))
    assert t_sq["tracking_sq"] == pytest.approx(-20.0 * 0.25)
    assert total_sq == pytest.approx(total - 5.0, rel=1e-14)


def test_proximity_is_bounded_and_the_crash_step_earns_none():
    _, on = reward(Z3, Z3, 0.0, 0.0, Z4, Z4, False, RewardWeights())
    _, far = reward(np.array([5.0, 0, 0]), Z3, 0.0, 0.0, Z4, Z4, False, RewardWeights())
    _, crash = reward(Z3, Z3, math.pi, 0.0, Z4, Z4, True, RewardWeights())
    assert on["proximity"] == 1.0 and 0.0 < far["proximity"] < 1e-4
    assert crash["proximity"] == 0.0 and crash["crash"] == -200.0


def test_a_step_flown_is_never_worth_less_than_zero_in_tracking():
    # The old reward's tracking part 1 - ||e|| turned negative beyond 1 m (crashing then paid); the new one does not.
    for err in (0.0, 0.5, 1.0, 3.0, 4.99):
        e = np.array([err, 0.0, 0.0])
        _, new = reward(e, Z3, 0.0, 0.0, Z4, Z4, False, RewardWeights())
        _, old = reward(e, Z3, 0.0, 0.0, Z4, Z4, False, RewardWeights.from_dict(LEGACY_WEIGHTS))
        assert new["proximity"] + new["tracking"] + new["alive"] > 0.0
        assert (old["alive"] + old["tracking"] < 0.0) == (err > 1.0)


def test_legacy_weights_reproduce_the_old_reward():
    e, v = np.array([0.3, -0.2, 0.1]), np.array([0.5, 0.0, -0.1])
    a, a_prev = np.array([0.1, -0.2, 0.3, 0.0]), np.array([0.0, 0.1, 0.3, 0.2])
    total, t = reward(e, v, 0.15, 0.05, a, a_prev, False, RewardWeights.from_dict(LEGACY_WEIGHTS))
    old = (1.0 - np.linalg.norm(e) - 0.1 * np.linalg.norm(v) - 0.2 * 0.15 - 0.1 * 0.05 - 0.01 * a @ a
           - 0.05 * (a - a_prev) @ (a - a_prev))
    assert t["proximity"] == 0.0
    assert total == pytest.approx(old, rel=1e-14)


def test_weights_are_configurable_and_checked():
    env = gym.make("QuavWind-v0", reward_weights={"proximity": 0.0, "alive": 2.0}, episode_s=0.1)
    env.reset(seed=0)
    _, r, *_, info = env.step(np.zeros(4, np.float32))
    assert info["reward_terms"]["alive"] == 2.0 and info["reward_terms"]["proximity"] == 0.0
    assert r == pytest.approx(sum(info["reward_terms"].values()))
    with pytest.raises(ValueError, match="unknown terms"):
        RewardWeights.from_dict({"precision": 1.0})
    with pytest.raises(ValueError, match=">= 0"):
        RewardWeights.from_dict({"crash": -1.0})


@pytest.mark.parametrize("weights", [{}, {"tracking": 1.0, "tracking_sq": 100.0, "alive": 0.5}])
def test_engine_terms_equal_the_python_reward(weights):
    # With weights off the default too: numba's on-disk cache of the engine kernel does not notice an edit of
    # reward.py (a callee in another file), and a stale kernel would ignore a new term's weight.
    env = gym.make("QuavWind-v0", episode_s=0.2, reward_weights=weights)
    env.reset(seed=4)
    prev = np.zeros(4)
    for k in range(20):
        a = np.array([0.05, 0.02 * (-1) ** k, 0.0, 0.0])
        _, r, term, _, info = env.step(a.astype(np.float32))
        base = env.unwrapped.engine
        x, ref = base.x[0], base._ref_tab[base.k[0]]
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x[7] ** 2 + x[8] ** 2))))
        yaw = (info["euler"][2] - info["ref_yaw"] + math.pi) % (2 * math.pi) - math.pi
        expected, terms = reward(info["pos_error"], x[3:6] - ref[3:6], tilt, yaw, info["action"], prev, term,
                                 RewardWeights.from_dict(weights))
        assert r == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert info["reward_terms"] == pytest.approx(terms, rel=1e-12, abs=1e-12)
        prev = info["action"]
