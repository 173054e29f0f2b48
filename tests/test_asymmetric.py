"""agents.asymmetric: privileged features from the engine, actors blind to them, critics not, save/load."""

import numpy as np
import pytest

from agents.asymmetric import (
    PRIVILEGED,
    PadPrivileged,
    VecPrivileged,
    asymmetric_policy,
    check_asymmetric,
    privileged_features,
)
from agents.envs import make_vec_env

ALGOS = {"ppo": ("stable_baselines3", "PPO", {"n_steps": 16, "batch_size": 16}),
         "sac": ("stable_baselines3", "SAC", {"learning_starts": 0}),
         "td3": ("stable_baselines3", "TD3", {"learning_starts": 0}),
         "tqc": ("sb3_contrib", "TQC", {"learning_starts": 0}),
         "crossq": ("sb3_contrib", "CrossQ", {"learning_starts": 0})}


@pytest.fixture(scope="module")
def venv():
    v = VecPrivileged(make_vec_env(n_envs=4, seed=0, env_kwargs={"episode_s": 1.0}))
    v.reset()
    return v


def test_features_are_the_engines_wind_and_plant(venv):
    f = privileged_features(venv.engine)
    assert f.shape == (4, len(PRIVILEGED)) and np.all(np.isfinite(f))
    np.testing.assert_allclose(f[:, :3], venv.engine.wind / 5.0, rtol=1e-6)
    assert np.all((f[:, 3:] >= np.log(0.69)) & (f[:, 3:] <= np.log(1.31)))  # the default task: factors 0.7..1.3
    assert np.ptp(f[:, 3]) > 0  # the four vehicles drew different masses


@pytest.mark.parametrize("algo", list(ALGOS))
def test_actor_ignores_privileged_entries_critic_does_not(algo, venv, tmp_path):
    import importlib

    mod, cls_name, kw = ALGOS[algo]
    cls = getattr(importlib.import_module(mod), cls_name)
    model = cls(asymmetric_policy(algo), venv, seed=0, device="cpu", policy_kwargs={"net_arch": [16, 16]}, **kw)
    obs = venv.reset()
    other = obs.copy()
    other[:, -len(PRIVILEGED):] += 3.0
    a1, _ = model.predict(obs, deterministic=True)
    a2, _ = model.predict(other, deterministic=True)
    np.testing.assert_array_equal(a1, a2)
    import torch as th

    with th.no_grad():
        o1, o2 = model.policy.obs_to_tensor(obs)[0], model.policy.obs_to_tensor(other)[0]
        if algo == "ppo":
            v1, v2 = model.policy.predict_values(o1), model.policy.predict_values(o2)
        else:
            act = th.as_tensor(a1)
            v1, v2 = model.critic(o1, act)[0], model.critic(o2, act)[0]
    assert not th.allclose(v1, v2)
    np.testing.assert_array_equal(PadPrivileged(model).predict(obs[:, :-len(PRIVILEGED)])[0], a1)
    model.save(tmp_path / "m.zip")
    loaded = cls.load(tmp_path / "m.zip", device="cpu")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], a1)


@pytest.mark.parametrize("algo", ["a2c", "recurrentppo", "dqn"])
def test_algorithms_that_cannot_use_it(algo):
    with pytest.raises(ValueError, match=f"asymmetric critic: algorithm '{algo}' cannot use one"):
        check_asymmetric(algo)


def test_needs_the_engine():
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    with pytest.raises(TypeError, match="not the project's batched engine"):
        VecPrivileged(DummyVecEnv([lambda: gym.make("Pendulum-v1")]))
