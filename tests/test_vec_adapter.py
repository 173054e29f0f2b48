"""SB3 on the batched vector env: the GymnasiumVecEnv adapter, VecResidual, make_vec_env (agents.vec, agents.envs)."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import quav_gym  # noqa: F401
from agents import envs
from agents.policies import ControllerPolicy
from agents.residual import ResidualWrapper
from agents.vec import AutoresetModeError, GymnasiumVecEnv, VecResidual, batched_env, is_same_step

pytestmark = pytest.mark.filterwarnings("ignore:.*falling back to gymnasium's SyncVectorEnv:RuntimeWarning")

SHORT = {"episode_s": 0.05}  # 5 control steps of 0.01 s
TILT = np.array([0.0, 1.0, 0.0, 0.0], np.float32)  # full roll torque: "tilt" termination after 10 steps


def sync(n=2, **kw):
    """The vector env of the lead's contract, built the way the tests of the brief ask for."""
    kwargs = {**SHORT, **kw}
    return SyncVectorEnv([lambda: gym.make("QuavWind-v0", **kwargs) for _ in range(n)],
                         autoreset_mode=AutoresetMode.SAME_STEP)


def adapter(n=2, seed=5, **kw):
    venv = GymnasiumVecEnv(sync(n, **kw))
    venv.seed(seed)
    return venv


def check_vecenv(venv, steps=12, actions=None):
    """SB3 VecEnv API checks (what DummyVecEnv guarantees), behind VecCheckNan(raise_exception=True)."""
    from stable_baselines3.common.vec_env import VecCheckNan
    from stable_baselines3.common.vec_env.util import obs_space_info

    n = venv.num_envs
    keys, shapes, dtypes = obs_space_info(venv.observation_space)
    assert keys == [None] and dtypes[None] == np.float32
    checked = VecCheckNan(venv, raise_exception=True)
    obs = checked.reset()
    assert isinstance(obs, np.ndarray) and obs.shape == (n, *shapes[None]) and obs.dtype == np.float32
    assert all(venv.observation_space.contains(o) for o in obs)
    assert len(venv.reset_infos) == n and all(isinstance(i, dict) for i in venv.reset_infos)
    venv.action_space.seed(0)
    ended = 0
    for _ in range(steps):
        act = np.stack([venv.action_space.sample() for _ in range(n)]) if actions is None else actions
        obs, rew, done, infos = checked.step(act)
        assert obs.shape == (n, *shapes[None]) and obs.dtype == np.float32
        assert rew.shape == (n,) and rew.dtype == np.float32
        assert done.shape == (n,) and done.dtype == np.bool_
        assert isinstance(infos, list) and len(infos) == n and all(isinstance(i, dict) for i in infos)
        for d, info in zip(done, infos, strict=True):
            assert isinstance(info["TimeLimit.truncated"], bool) and isinstance(info["termination"], str)
            assert ("terminal_observation" in info) == bool(d)
            if d:
                t = info["terminal_observation"]
                assert t.shape == shapes[None] and t.dtype == np.float32
                assert not np.shares_memory(t, obs)
        ended += int(done.sum())
    return ended


# ------------------------------------------------------------------------------------------ adapter


def test_adapter_passes_the_vecenv_checks():
    venv = adapter(3)
    assert check_vecenv(venv) >= 3  # 5-step episodes: every sub-env ended at least once
    assert venv.get_attr("render_mode") == [None] * 3 and venv.render_mode is None
    assert venv.get_attr("num_envs", indices=[0, 2]) == [3, 3]
    assert venv.has_attr("single_action_space") and not venv.has_attr("no_such_attribute")
    assert venv.env_is_wrapped(gym.wrappers.TimeLimit) == [True] * 3  # SyncVectorEnv: its sub-envs
    assert venv.env_is_wrapped(gym.wrappers.RecordEpisodeStatistics, indices=1) == [False]
    venv.set_attr("my_flag", 7)
    assert venv.get_attr("my_flag") == [7, 7, 7]
    with pytest.raises(ValueError, match="whole batched env"):
        venv.set_attr("my_flag", 1, indices=[0])
    assert venv.env_method("call", "max_episode_steps") == [(5, 5, 5)] * 3
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    venv.close()


def test_adapter_rejects_next_step_vector_envs_and_the_engine_is_used_once_it_has_same_step():
    from quav_gym.vector import QuavWindVectorEnv

    with pytest.raises(AutoresetModeError, match="SAME_STEP"):
        GymnasiumVecEnv(QuavWindVectorEnv(num_envs=2, **SHORT))
    with pytest.raises(AutoresetModeError, match="SAME_STEP"):
        GymnasiumVecEnv(SyncVectorEnv([lambda: gym.make("QuavWind-v0", **SHORT)]))
    assert is_same_step(AutoresetMode.SAME_STEP) and is_same_step("same_step") and not is_same_step("NextStep")
    with pytest.raises(ValueError, match="unknown vector backend"):
        batched_env("QuavWind-v0", 2, SHORT, backend="subproc")
    try:
        engine = batched_env("QuavWind-v0", 2, SHORT, backend="engine")
    except AutoresetModeError as exc:  # today's QuavWindVectorEnv: NEXT_STEP only
        assert "autoreset_mode" in str(exc)
        with pytest.warns(RuntimeWarning, match="falling back"):
            assert isinstance(batched_env("QuavWind-v0", 2, SHORT), SyncVectorEnv)
    else:  # the batched engine with SAME_STEP: it must pass the same checks
        venv = GymnasiumVecEnv(engine)
        venv.seed(5)
        assert check_vecenv(venv) >= 2
        venv.close()


def test_terminal_observation_and_reset_seeds_match_single_envs():
    n = 2
    venv = adapter(n, seed=5)
    obs = venv.reset()
    singles = [gym.make("QuavWind-v0", **SHORT) for _ in range(n)]
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=5 + i)
        assert np.array_equal(obs[i], o)
    zero = np.zeros((n, 4), np.float32)
    for step in range(5):
        obs, rew, done, infos = venv.step(zero)
        ref = [env.step(zero[i]) for i, env in enumerate(singles)]
        assert done.tolist() == [step == 4] * n
        for i, (o, r, te, tr, info) in enumerate(ref):
            assert rew[i] == np.float32(r) and infos[i]["termination"] == info["termination"] == ""
            if not (te or tr):
                assert np.array_equal(obs[i], o)
                continue
            assert np.array_equal(infos[i]["terminal_observation"], o) and infos[i]["TimeLimit.truncated"]
            o_next, info_next = singles[i].reset()  # autoreset continues the sub-env's own generator
            assert np.array_equal(obs[i], o_next) and not np.array_equal(obs[i], o)
            assert venv.reset_infos[i] == {"termination": info_next["termination"]}


def test_termination_reason_comes_from_the_terminal_step_and_reaches_vecmonitor(tmp_path):
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(adapter(2, seed=5, episode_s=1.0), filename=str(tmp_path / "monitor.csv"),
                      info_keywords=("termination",))
    venv.reset()
    first: dict[int, dict] = {}
    for step in range(1, 31):
        _, _, done, infos = venv.step(np.stack([TILT, TILT]))
        for i in np.flatnonzero(done):
            first.setdefault(int(i), {**infos[i], "step": step})
        for i in np.flatnonzero(~done):
            assert infos[i]["termination"] == ""
    venv.close()
    assert sorted(first) == [0, 1]
    for info in first.values():  # the reset info of the new episode says "", the terminal step "tilt"
        assert info["termination"] == "tilt" and not info["TimeLimit.truncated"]
        assert info["episode"]["l"] == info["step"] < 100 and info["episode"]["termination"] == "tilt"
    lines = (tmp_path / "monitor.csv").read_text().splitlines()
    assert lines[1] == "r,l,t,termination" and len(lines) >= 4 and lines[2].endswith(",tilt")


def test_seed_lists_and_options_reach_the_vector_env():
    venv = adapter(2)
    venv._seeds = [7, 3]  # not consecutive: passed as a list
    obs = venv.reset()
    assert np.array_equal(obs[0], gym.make("QuavWind-v0", **SHORT).reset(seed=7)[0])
    assert np.array_equal(obs[1], gym.make("QuavWind-v0", **SHORT).reset(seed=3)[0])
    venv.seed(5)
    venv.set_options({"init_pos": [1.0, 2.0, 3.0]})
    obs = venv.reset()
    o, _ = gym.make("QuavWind-v0", **SHORT).reset(seed=6, options={"init_pos": [1.0, 2.0, 3.0]})
    assert np.array_equal(obs[1], o)
    venv.set_options([{"init_pos": [1.0, 2.0, 3.0]}, {}])
    with pytest.raises(ValueError, match="one options dict"):
        venv.reset()


def test_render_tiles_the_sub_env_frames_and_infos_accept_both_layouts():
    from agents.vec import _entry

    venv = adapter(2, render_mode="rgb_array")
    venv.reset()
    frame = venv.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert venv.spec.id == "QuavWind-v0"
    venv.close()
    batched = {"termination": np.array(["", "tilt"], dtype=object), "_termination": np.array([False, True])}
    assert _entry(batched, "termination", 0) == (False, None) and _entry(batched, "termination", 1) == (True, "tilt")
    listed = [{}, {"termination": "ground"}]
    assert _entry(listed, "termination", 0) == (False, None) and _entry(listed, "termination", 1) == (True, "ground")
    row = np.arange(6.0).reshape(2, 3)
    present, value = _entry({"wind": row}, "wind", 1)
    assert present and np.array_equal(value, row[1]) and not np.shares_memory(value, row)


# ------------------------------------------------------------------------------------------ residual


def residual(prior="st-smc", n=2, seed=5, observe_prior=True, **kw):
    single = gym.make("QuavWind-v0", **{**SHORT, **kw})
    return VecResidual(adapter(n, seed, **kw), prior, single, scale=0.2, observe_prior=observe_prior)


def test_residual_passes_the_vecenv_checks():
    venv = residual()
    assert venv.observation_space.shape == (50 + 4 + venv.n_internal + 1,)
    assert check_vecenv(venv) >= 2
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((2, 4), np.nan, np.float32))
    with pytest.raises(ValueError, match="action_mode='wrench'"):
        VecResidual(adapter(2, action_mode="rotor_speeds"), "st-smc", gym.make("QuavWind-v0",
                                                                               action_mode="rotor_speeds"))


@pytest.mark.parametrize("prior", ["st-smc", "fo-st-pid-smc"])
def test_zero_residual_is_the_prior_bit_for_bit(prior):
    n, seed, steps = 3, 5, 12  # two episode ends of the 5-step episodes
    venv = residual(prior, n, seed)
    plain = adapter(n, seed)
    policy = ControllerPolicy(prior, gym.make("QuavWind-v0", **SHORT))
    feats = venv.reset()
    obs = plain.reset()
    start = np.ones(n, dtype=bool)
    # The single-env wrapper of sub-env i (reset with seed + i) sees the same augmented observations.
    wrappers = [ResidualWrapper(gym.make("QuavWind-v0", **SHORT), prior, scale=0.2) for _ in range(n)]
    w_obs = [w.reset(seed=seed + i)[0] for i, w in enumerate(wrappers)]
    assert np.array_equal(feats, np.stack(w_obs))
    assert np.array_equal(feats[:, :50], obs)
    for _ in range(steps):
        expected, _ = policy.predict(obs, episode_start=start)
        assert np.array_equal(venv.prior_actions, expected)
        feats, rew, done, infos = venv.step(np.zeros((n, 4), np.float32))
        assert np.array_equal(venv.applied_actions, expected)
        obs, rew_p, done_p, infos_p = plain.step(expected)
        assert np.array_equal(feats[:, :50], obs) and np.array_equal(rew, rew_p) and np.array_equal(done, done_p)
        start = done
        for i, w in enumerate(wrappers):
            o, r, te, tr, _ = w.step(np.zeros(4, np.float32))
            assert np.float32(r) == rew[i]
            if te or tr:
                assert np.array_equal(infos[i]["terminal_observation"], o)
                assert np.array_equal(infos_p[i]["terminal_observation"], o[:50])
                o, _ = w.reset()
            assert np.array_equal(feats[i], o)


def test_residual_without_observe_prior_keeps_the_env_observation():
    venv = residual(observe_prior=False)
    obs = venv.reset()
    assert venv.observation_space.shape == (50,) and obs.shape == (2, 50)
    for _ in range(5):
        obs, _, done, infos = venv.step(np.zeros((2, 4), np.float32))
    assert done.all() and infos[0]["terminal_observation"].shape == (50,)


# ------------------------------------------------------------------------------------------ make_vec_env, SB3


def test_make_vec_env_stack_seeds_and_normalisation(tmp_path):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    with pytest.raises(ValueError, match="reserved for evaluation"):
        envs.make_vec_env(n_envs=2, seed=9_999, env_kwargs=SHORT)
    venv = envs.make_vec_env(n_envs=2, seed=5, prior="st-smc", env_kwargs=SHORT, monitor_dir=tmp_path / "mon",
                             normalize=True)
    assert isinstance(venv, VecNormalize) and venv.norm_obs and not venv.norm_reward
    assert isinstance(venv.venv, VecMonitor) and isinstance(venv.venv.venv, VecResidual)
    assert isinstance(venv.unwrapped, GymnasiumVecEnv)
    obs = venv.reset()
    assert obs.shape == (2, 50 + 4 + venv.venv.venv.n_internal + 1) and np.all(np.abs(obs) <= 10.0)
    for _ in range(6):
        obs, _, done, infos = venv.step(np.zeros((2, 4), np.float32))
    assert venv.obs_rms.count > 6
    lines = (tmp_path / "mon" / "monitor.csv").read_text().splitlines()
    assert lines[1] == "r,l,t,termination" and len(lines) == 4
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    loaded = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"),
                               envs.make_vec_env(n_envs=2, seed=5, prior="st-smc", env_kwargs=SHORT))
    assert np.array_equal(loaded.obs_rms.mean, venv.obs_rms.mean)
    venv.close()
    loaded.close()
    raw = envs.make_vec_env(n_envs=2, seed=5, env_kwargs=SHORT, vector="sync")
    first = raw.reset()
    assert np.array_equal(first[1], gym.make("QuavWind-v0", **SHORT).reset(seed=6)[0])


def _rollout(seed, prior=None, steps=12):
    venv = envs.make_vec_env(n_envs=2, seed=seed, prior=prior, env_kwargs=SHORT)
    out = [venv.reset()]
    for _ in range(steps):
        act = np.stack([venv.action_space.sample() for _ in range(2)])
        obs, rew, done, infos = venv.step(act)
        out += [act, obs, rew, done] + [i["terminal_observation"] for i in infos if "terminal_observation" in i]
    return out


@pytest.mark.parametrize("prior", [None, "st-smc"])
def test_same_seed_same_rollout(prior):
    a, b, c = _rollout(5, prior), _rollout(5, prior), _rollout(7, prior)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=False))


TINY = {
    "ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
    "sac": {"learning_starts": 64, "batch_size": 32, "buffer_size": 1000, "train_freq": 4},
    "td3": {"learning_starts": 64, "batch_size": 32, "buffer_size": 1000, "train_freq": 4},
}


@pytest.mark.parametrize(("algo", "prior", "normalize"), [("ppo", None, True), ("sac", "st-smc", True),
                                                          ("td3", "st-smc", False)])
def test_sb3_algorithms_learn_on_the_adapter(algo, prior, normalize):
    import stable_baselines3 as sb3
    import torch

    torch.set_num_threads(1)
    venv = envs.make_vec_env(n_envs=4, seed=11, prior=prior, env_kwargs=SHORT, normalize=normalize)
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]
    model = cls("MlpPolicy", venv, seed=11, device="cpu", policy_kwargs={"net_arch": [16, 16]}, **TINY[algo])
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # e.g. SB3 complaining about the env
        model.learn(256)
    assert model.num_timesteps == 256
    assert len(model.ep_info_buffer) >= 4 * (256 // 4 // 5) - 4  # VecMonitor: 5-step episodes of 4 sub-envs
    assert {"r", "l", "t", "termination"} <= set(model.ep_info_buffer[0])
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (4, 4)
