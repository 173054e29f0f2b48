"""Residual levels: the acceleration hook of every controller, and the wrench / acceleration levels of the
residual wrapper and of VecResidual (a zero residual is the prior bit for bit; a residual acts as expected)."""

import copy
import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import baselines
import quav_gym  # noqa: F401
from agents import RESIDUAL_ENV_ID
from agents.policies import ControllerPolicy
from agents.residual import DEFAULT_SCALES, ResidualWrapper, fit_batch
from agents.vec import GymnasiumVecEnv, VecResidual, batched_env
from quav_gym import interface
from tests.helpers import CALM

UNSUPPORTED = {"gtvsmc", "ragtvsmc"}  # thrust from their own altitude law, not from the shared extraction


@pytest.mark.parametrize("name", baselines.names())
def test_zero_acceleration_residual_is_bit_identical_or_raises(name):
    n, steps = 3, 25
    venv = gym.make_vec("QuavWind-v0", num_envs=n, vectorization_mode="vector_entry_point", episode_s=1.0)
    plain = ControllerPolicy(name, venv).batch_controller
    plain.reset(venv.nominal, venv.dt, n)
    hooked = copy.deepcopy(plain)
    assert plain.supports_acceleration_residual is (name not in UNSUPPORTED)
    if name in UNSUPPORTED:
        with pytest.raises(ValueError, match=rf"residual level 'acceleration' is not supported by controller '{name}'"):
            hooked.set_acceleration_residual(np.zeros((n, 3)))
        return
    obs, _ = venv.reset(seed=[7, 8, 9])
    for k in range(steps):
        o = interface.decode_obs(obs)
        t = np.full(n, k * venv.dt)
        u = plain(t, o.state, o.ref)
        hooked.set_acceleration_residual(np.zeros((n, 3)))
        assert np.array_equal(hooked(t, o.state, o.ref), u)
        assert np.array_equal(hooked.internal_state(), plain.internal_state())
        obs, *_ = venv.step(interface.wrench_to_action(u, venv.nominal).astype(np.float32).clip(-1, 1))


def test_acceleration_residual_applies_to_one_call_and_is_checked():
    ctrl = ControllerPolicy("st-smc", gym.make("QuavWind-v0")).batch_controller
    with pytest.raises(ValueError, match=r"shape \(1, 3\)"):
        ctrl.set_acceleration_residual(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        ctrl.set_acceleration_residual([0.0, np.nan, 0.0])
    ctrl.set_acceleration_residual([0.0, 0.0, 1.0])
    assert ctrl._take_acceleration_residual() is not None
    env = gym.make("QuavWind-v0")
    obs, _ = env.reset(seed=0)
    o = interface.decode_obs(obs)
    ctrl(0.0, o.state, o.ref)
    assert ctrl._take_acceleration_residual() is None  # consumed by the call


def fly_wrapper(prior, level, action, seed=10_003, steps=None, prior_config=None, **kw):
    w = ResidualWrapper(gym.make("QuavWind-v0", **kw), prior, level=level, prior_config=prior_config)
    obs, info = w.reset(seed=seed)
    out = {"pos": [info["ref_pos"] + info["pos_error"]], "action": [], "obs": [obs], "prior": [info["prior_action"]]}
    while True:
        obs, _, te, tr, info = w.step(action)
        out["pos"].append(info["ref_pos"] + info["pos_error"])
        out["action"].append(info["action"])
        out["obs"].append(obs)
        out["prior"].append(info["prior_action"])
        if te or tr or (steps is not None and len(out["action"]) >= steps):
            return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("prior", ["st-smc", "fo-st-pid-smc", "ranftsmc"])
def test_zero_residual_through_the_wrapper_is_the_prior_at_both_levels(prior):
    kw = {"episode_s": 1.0}
    wrench = fly_wrapper(prior, "wrench", np.zeros(4, np.float32), **kw)
    acc = fly_wrapper(prior, "acceleration", np.zeros(3, np.float32), **kw)
    assert len(acc["action"]) == 100
    for key in ("pos", "action", "obs", "prior"):
        assert np.array_equal(acc[key], wrench[key]), key
    assert np.array_equal(acc["action"], acc["prior"][1:])  # applied == the prior action used in each step


def test_acceleration_residual_moves_the_vehicle_the_expected_way():
    # The thresholds depend on the prior's stiffness: pinned to the realistic set they were measured with (the
    # default on this preset is the tuned set once its file exists, docs/controllers.md#tuning).
    kw = {**CALM, "scenario": "hover", "episode_s": 1.0, "prior_config": {"gains": "realistic"}}
    base = fly_wrapper("st-smc", "acceleration", np.zeros(3, np.float32), seed=0, **kw)
    up = fly_wrapper("st-smc", "acceleration", np.array([0.0, 0.0, 1.0], np.float32), seed=0, **kw)
    east = fly_wrapper("st-smc", "acceleration", np.array([1.0, 0.0, 0.0], np.float32), seed=0, **kw)
    # +2 m/s^2 for 1 s against the prior's position loop, which holds the offset to a few cm.
    assert up["pos"][-1, 2] > base["pos"][-1, 2] + 0.03
    assert east["pos"][-1, 0] > base["pos"][-1, 0] + 0.03
    assert abs(up["pos"][-1, 0] - base["pos"][-1, 0]) < 0.005 and abs(east["pos"][-1, 2] - base["pos"][-1, 2]) < 0.005


def test_acceleration_level_spaces_scale_and_unsupported_priors():
    env = gym.make(RESIDUAL_ENV_ID, prior="st-smc", level="acceleration", episode_s=0.1)
    assert env.action_space.shape == (3,)
    assert env.get_wrapper_attr("scale") == DEFAULT_SCALES["acceleration"] == 2.0
    assert gym.make(RESIDUAL_ENV_ID, prior="st-smc", episode_s=0.1).get_wrapper_attr("scale") == 0.2
    with pytest.raises(ValueError, match=r"3 entries at level 'acceleration'"):
        env.reset(seed=0)
        env.step(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match=r"'acceleration' is not supported by controller 'gtvsmc'"):
        gym.make(RESIDUAL_ENV_ID, prior="gtvsmc", level="acceleration", episode_s=0.1)
    with pytest.raises(ValueError, match=r"level 'virtual_acceleration'\. Did you mean 'acceleration'"):
        gym.make(RESIDUAL_ENV_ID, prior="st-smc", level="virtual_acceleration")


@pytest.mark.parametrize("prior", ["st-smc", "nlimc"])
def test_zero_residual_through_vec_residual_is_the_prior_at_both_levels(prior):
    n, seed, steps, kw = 3, 5, 12, {"episode_s": 0.05}  # two episode ends of the 5-step episodes
    runs = {}
    for level, dim in (("wrench", 4), ("acceleration", 3)):
        single = gym.make("QuavWind-v0", **kw)
        venv = VecResidual(GymnasiumVecEnv(batched_env("QuavWind-v0", n, kw, backend="engine")), prior, single,
                           level=level)
        venv.seed(seed)
        assert venv.action_space.shape == (dim,)
        feats = [venv.reset()]
        applied, rews = [], []
        for _ in range(steps):
            f, r, done, infos = venv.step(np.zeros((n, dim), np.float32))
            feats.append(f)
            applied.append(venv.applied_actions.copy())
            rews.append(r)
        runs[level] = (np.array(feats), np.array(applied), np.array(rews))
    for a, b in zip(runs["wrench"], runs["acceleration"], strict=True):
        assert np.array_equal(a, b)
    # and the wrapper of sub-env 0 sees the same observations at the acceleration level
    w = ResidualWrapper(gym.make("QuavWind-v0", **kw), prior, level="acceleration")
    o, _ = w.reset(seed=seed)
    assert np.array_equal(o, runs["acceleration"][0][0, 0])


def test_vec_residual_acceleration_raises_altitude():
    n, kw = 2, {**CALM, "scenario": "hover", "episode_s": 1.0}
    z = {}
    for dz in (0.0, 1.0):
        venv = VecResidual(GymnasiumVecEnv(batched_env("QuavWind-v0", n, kw, backend="engine")), "st-smc",
                           gym.make("QuavWind-v0", **kw), level="acceleration")
        venv.seed(0)
        venv.reset()
        for _ in range(50):
            obs, *_ = venv.step(np.tile([0.0, 0.0, dz], (n, 1)).astype(np.float32))
        z[dz] = interface.decode_obs(obs[:, :interface.OBS_DIM]).state.pos[:, 2]
    assert np.all(z[1.0] > z[0.0] + 0.03)


def test_fit_batch_leaves_fresh_rows():
    env = gym.make("QuavWind-v0", episode_s=0.1)
    a, b = ControllerPolicy("st-smc", env), ControllerPolicy("st-smc", env)
    obs = np.stack([env.reset(seed=s)[0] for s in (1, 2)])
    fit_batch(b, obs)
    assert b.n == 2
    ua, _ = a.predict(obs, episode_start=np.ones(2, bool))
    ub, _ = b.predict(obs, episode_start=np.ones(2, bool))
    assert np.array_equal(ua, ub) and np.array_equal(a.internal_state(), b.internal_state())


def test_direct_attitude_reference_skips_the_extraction_and_refuses_the_residual():
    env = gym.make("QuavWind-v0")
    ctrl = ControllerPolicy("smc", env).batch_controller
    obs, _ = env.reset(seed=0)
    o = interface.decode_obs(obs[None])
    ref = dataclasses.replace(o.ref, att=np.zeros((1, 6)))
    ctrl(np.zeros(1), o.state, ref)  # fine without a residual
    ctrl.set_acceleration_residual(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="needs the extraction"):
        ctrl(np.zeros(1), o.state, ref)


class _ZeroModel:
    """Stands in for a saved SB3 model: a zero residual of ``dim`` entries per row."""

    def __init__(self, dim):
        self.dim = dim

    def predict(self, obs, deterministic=True):
        return np.zeros((np.asarray(obs).shape[0], self.dim), np.float32), None


@pytest.mark.parametrize(("level", "dim"), [("wrench", 4), ("acceleration", 3)])
def test_residual_policy_with_a_zero_residual_flies_the_prior(level, dim):
    from agents.residual import ResidualPolicy
    from agents.rollout import rollout_batch

    kw = {"episode_s": 0.3}
    rp = ResidualPolicy("unused.zip", "st-smc", None, kw, algo="sac", level=level)
    rp.model = _ZeroModel(dim)
    assert rp.scale == DEFAULT_SCALES[level]
    got = rollout_batch(rp, [3, 4], kw)
    want = rollout_batch(ControllerPolicy("st-smc", gym.make("QuavWind-v0", **kw)), [3, 4], kw)
    for g, w in zip(got, want, strict=True):
        assert np.array_equal(g["pos"], w["pos"]) and np.array_equal(g["action"], w["action"])


def test_sb3_check_env_at_the_acceleration_level():
    from stable_baselines3.common.env_checker import check_env

    check_env(ResidualWrapper(gym.make("QuavWind-v0", episode_s=0.2), "nlimc", level="acceleration"), warn=True)


class _ConstModel:
    """Stands in for a trained model: the same raw output (outside the box on the first axis) for every row."""

    def __init__(self, raw):
        self.raw = np.asarray(raw, np.float32)

    def predict(self, obs, deterministic=True):
        return np.tile(self.raw, (np.asarray(obs).shape[0], 1)), None


@pytest.mark.parametrize(("level", "raw"), [("wrench", [1.7, -0.5, 0.0, 0.25]), ("acceleration", [-3.0, 0.5, 0.1])])
def test_residual_policy_reports_the_residual_it_applied(level, raw):
    from agents.residual import ResidualPolicy

    kw = {"episode_s": 0.1}
    rp = ResidualPolicy("unused.zip", "st-smc", 0.5, kw, algo="sac", level=level)
    rp.model = _ConstModel(raw)
    assert rp.last_residual is None
    env = gym.make("QuavWind-v0", **kw)
    obs, _ = env.reset(seed=1)
    rp.predict(np.stack([obs, obs]), episode_start=np.ones(2, bool))
    want = 0.5 * np.clip(np.asarray(raw, np.float64), -1.0, 1.0)  # clipped to the box, times the scale
    assert rp.last_residual.shape == (2, len(raw)) and np.allclose(rp.last_residual, want)
