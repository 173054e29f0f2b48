"""rl-zoo3 on the project's YAML: `python -m rl_zoo3.train` trains QuavWind-v0 and QuavWindResidual-v0 unmodified.

Also: the registered residual env (``agents.residual.make_residual_env``), the zero-action initialisation as a
zoo callback (``agents.callbacks.ZeroActionInit``) next to the project's own ``agents.algos.make_model``, and
the YAML keys being ones rl-zoo3 understands.
"""

import importlib.util
import os
import pathlib
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
import yaml

import agents
import quav_gym  # noqa: F401
from agents import algos, envs
from agents import train as tr
from agents.residual import ResidualWrapper

ROOT = pathlib.Path(__file__).resolve().parents[1]
HAS_ZOO = importlib.util.find_spec("rl_zoo3") is not None
needs_zoo = pytest.mark.skipif(not HAS_ZOO, reason="rl-zoo3 is not installed (the dev extra installs it: "
                                                   "pip install -e .[train,dev])")
SHORT = {"episode_s": 0.3}
#: Keys rl-zoo3's ExperimentManager consumes itself (everything else goes to the SB3 constructor).
ZOO_KEYS = {"n_timesteps", "n_envs", "normalize", "policy", "callback", "env_kwargs", "noise_type", "noise_std",
            "env_wrapper", "vec_env_wrapper", "frame_stack", "monitor_kwargs"}


def _zoo_env():
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1", MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    return env


# ------------------------------------------------------------------------------------------ zoo train


@needs_zoo
@pytest.mark.parametrize(("env_id", "packages"), [
    ("QuavWind-v0", ["quav_gym"]),
    ("QuavWindResidual-v0", ["quav_gym", "agents"]),
])
def test_zoo_train_runs_on_the_project_yaml(tmp_path, env_id, packages):
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id, "--gym-packages", *packages,
           "--conf-file", "agents/hyperparams/ppo.yaml", "-n", "2048", "--log-folder", str(tmp_path),
           "--seed", "0", "--num-threads", "1"]
    proc = subprocess.run(cmd, cwd=ROOT, env=_zoo_env(), capture_output=True, text=True, timeout=600)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert "ZeroActionInit: action layer zeroed" in out, out[-4000:]
    run = tmp_path / "ppo" / f"{env_id}_1"
    assert (run / f"{env_id}.zip").exists(), sorted(p.name for p in run.iterdir())
    assert (run / env_id / "vecnormalize.pkl").exists()
    config = (run / env_id / "config.yml").read_text()
    assert "agents.callbacks.ZeroActionInit" in config
    if env_id == "QuavWindResidual-v0":
        assert "env_kwargs={'prior': 'st-smc', 'level': 'wrench', 'scale': 0.2}" in out
    from stable_baselines3 import PPO

    model = PPO.load(run / f"{env_id}.zip", device="cpu")
    assert model.num_timesteps == 2048
    assert model.observation_space.shape == ((77,) if env_id == "QuavWindResidual-v0" else (50,))


@needs_zoo
def test_zoo_imports_the_callback_named_in_the_yaml():
    from rl_zoo3.utils import get_callback_list

    from agents.callbacks import ZeroActionInit

    for algo in algos.ALGOS:
        hp = yaml.safe_load(algos.hyperparams_path(algo).read_text())["QuavWind-v0"]
        (cb,) = get_callback_list(hp)
        assert isinstance(cb, ZeroActionInit)


# ------------------------------------------------------------------------------------------ YAML keys


@pytest.mark.parametrize("algo", sorted(algos.ALGOS))
def test_yaml_keys_are_zoo_keys_and_the_residual_entry_adds_only_env_kwargs(algo):
    data = yaml.safe_load(algos.hyperparams_path(algo).read_text())
    assert set(data) == {"QuavWind-v0", agents.RESIDUAL_ENV_ID}
    constructor = algos._constructor_keys(algo)
    for entry in data.values():
        assert set(entry) <= ZOO_KEYS | constructor, set(entry) - ZOO_KEYS - constructor
        assert "zero_action_init" not in entry and "action_noise" not in entry
        assert entry["callback"] == algos.ZERO_ACTION_INIT
        pk = entry["policy_kwargs"]
        assert isinstance(pk, dict) and "activation_fn" not in pk  # zoo would pass a name through unmapped
    residual = dict(data[agents.RESIDUAL_ENV_ID])
    assert residual.pop("env_kwargs") == {"prior": "st-smc", "level": "wrench", "scale": 0.2}
    assert residual == data["QuavWind-v0"]
    algos.read_hyperparams(algo, agents.RESIDUAL_ENV_ID)  # the project validates it too


@pytest.mark.parametrize(("algo", "activation"), [("ppo", "tanh"), ("sac", "relu"), ("td3", "relu")])
def test_yaml_without_activation_builds_the_same_model_as_with_it(algo, activation):
    """The YAML leaves activation_fn at SB3's default, which is the activation the files used to name."""
    hp = algos.read_hyperparams(algo, overrides={} if algo == "ppo" else {"buffer_size": 1000})
    named = {**hp, "policy_kwargs": {**hp["policy_kwargs"], "activation_fn": activation}}
    states = []
    for h in (hp, named):
        venv = envs.make_vec_env(n_envs=1, seed=0, env_kwargs=SHORT, normalize=h["normalize"])
        model = algos.make_model(algo, venv, h, seed=4)
        states.append(model.policy.state_dict())
        venv.close()
    assert states[0].keys() == states[1].keys()
    assert all(np.array_equal(states[0][k].numpy(), states[1][k].numpy()) for k in states[0])


def test_project_reads_zoo_noise_callback_and_refuses_what_it_cannot_apply():
    kw = algos.model_kwargs("td3", algos.read_hyperparams("td3"))
    assert type(kw["action_noise"]).__name__ == "NormalActionNoise"
    assert np.allclose(kw["action_noise"]._sigma, 0.1) and "noise_type" not in kw and "callback" not in kw
    ou = {"action_noise": {"type": "ornstein-uhlenbeck", "sigma": 0.2}}  # the older form replaces the file's noise
    kw = algos.model_kwargs("td3", algos.read_hyperparams("td3", overrides=ou))
    assert type(kw["action_noise"]).__name__ == "OrnsteinUhlenbeckActionNoise"
    assert "action_noise" not in algos.model_kwargs("td3", algos.read_hyperparams("td3", overrides={
        "action_noise": None}))
    with pytest.raises(ValueError, match="noise_type and noise_std go together"):
        algos.read_hyperparams("td3", overrides={"noise_std": None})
    with pytest.raises(ValueError, match="PPO takes no action noise"):
        algos.read_hyperparams("ppo", overrides={"noise_type": "normal", "noise_std": 0.1})
    with pytest.raises(ValueError, match="noise_type must be one of"):
        algos.read_hyperparams("td3", overrides={"noise_type": "pink"})
    assert algos.zero_action_init(algos.read_hyperparams("sac"))
    assert not algos.zero_action_init(algos.read_hyperparams("sac", overrides={"callback": None}))
    assert algos.zero_action_init({"callback": [{algos.ZERO_ACTION_INIT: {"verbose": 0}}]})
    with pytest.raises(ValueError, match="not supported by the project's training"):
        algos.read_hyperparams("sac", overrides={"callback": "stable_baselines3.common.callbacks.CheckpointCallback"})
    with pytest.raises(ValueError, match=r"callback: agents\.callbacks\.ZeroActionInit"):
        algos.read_hyperparams("ppo", overrides={"zero_action_init": True})
    with pytest.raises(ValueError, match="read by rl-zoo3 only"):
        tr.train(tr.TrainArgs(algo="ppo", hyperparams={"env_kwargs": {"episode_s": 1.0}}, progress=False))


# --------------------------------------------------------------------------- zero-action initialisation


@pytest.mark.parametrize("algo", sorted(algos.ALGOS))
def test_zoo_callback_gives_the_model_the_project_builds(algo):
    """ZeroActionInit (what rl-zoo3 runs) and make_model (what `quav train` runs) give the same parameters."""
    import torch

    from agents.callbacks import ZeroActionInit

    hp = algos.read_hyperparams(algo, overrides={} if algo == "ppo" else {"buffer_size": 1000})
    venv = envs.make_vec_env(n_envs=1, seed=0, prior="st-smc", env_kwargs=SHORT, normalize=hp["normalize"])
    project = algos.make_model(algo, venv, hp, seed=5)
    cls = algos.algo_class(algo)
    zoo = cls(env=venv, seed=5, device="cpu", **algos.model_kwargs(algo, hp))
    before = {k: v.clone() for k, v in zoo.policy.state_dict().items()}
    cb = ZeroActionInit(verbose=0)
    cb.init_callback(zoo)
    a, b = project.policy.state_dict(), zoo.policy.state_dict()
    assert a.keys() == b.keys() and all(np.array_equal(a[k].numpy(), b[k].numpy()) for k in a)
    assert any(not np.array_equal(before[k].numpy(), b[k].numpy()) for k in b)  # something was zeroed
    obs = venv.reset()
    act, _ = zoo.predict(obs, deterministic=True)
    assert np.all(act == 0.0)  # initial mean action 0: the prior itself
    # A model that has been trained is left alone (rl-zoo3's --trained-agent resumes through the same callback).
    zoo._n_updates = 1
    with torch.no_grad():
        for p in zoo.policy.parameters():
            p.add_(1.0)
    snapshot = {k: v.clone() for k, v in zoo.policy.state_dict().items()}
    ZeroActionInit(verbose=0).init_callback(zoo)
    assert all(np.array_equal(snapshot[k].numpy(), v.numpy()) for k, v in zoo.policy.state_dict().items())
    venv.close()


# ------------------------------------------------------------------------------------- residual env


def test_residual_env_is_registered_on_import_agents_and_passes_check_env():
    from gymnasium.utils.env_checker import check_env

    assert agents.RESIDUAL_ENV_ID in gym.registry
    env = gym.make(agents.RESIDUAL_ENV_ID, prior="st-smc", level="wrench", scale=0.2, **SHORT)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    others = [str(w.message) for w in caught if "different from the unwrapped version" not in str(w.message)]
    assert not others, others
    assert env.observation_space.shape == (77,) and env.action_space.shape == (4,)
    inner = env.env
    while not isinstance(inner, gym.wrappers.TimeLimit):
        inner = inner.env
    assert isinstance(inner.env, ResidualWrapper) and type(inner.env.env).__name__ == "QuavWindEnv"
    assert gym.make(agents.RESIDUAL_ENV_ID).unwrapped.settings.config.episode_s == 20.0  # QuavWind-v0's default


def test_residual_env_flies_like_the_wrapper_on_quavwind():
    kw = {"scenario": "default", "wind_mean": 3.0, "episode_s": 0.2}
    a = gym.make(agents.RESIDUAL_ENV_ID, prior="st-smc", scale=0.3, **kw)
    b = ResidualWrapper(gym.make("QuavWind-v0", **kw), "st-smc", scale=0.3)
    oa, _ = a.reset(seed=12)
    ob, _ = b.reset(seed=12)
    assert np.array_equal(oa, ob)
    rng = np.random.default_rng(0)
    steps = 0
    while steps < 100:
        act = rng.uniform(-1, 1, 4).astype(np.float32)
        ra, rb = a.step(act), b.step(act)
        steps += 1
        assert np.array_equal(ra[0], rb[0]) and ra[1:4] == rb[1:4]
        if ra[2] or ra[3]:
            break
    assert ra[3] and not ra[2] and steps == 20  # truncated after episode_s / ctrl_dt = 20 steps, like QuavWind-v0


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"prior": "st-smk"}, ValueError, r"unknown controller 'st-smk'\. Did you mean 'st-smc'"),
    ({"prior": 3}, TypeError, "prior must be a controller id"),
    ({"level": "torque"}, ValueError, "unknown residual level 'torque'"),
    ({"level": "virtual_acceleration"}, ValueError, "unknown residual level 'virtual_acceleration'. Did you mean"),
    ({"prior": "ragtvsmc", "level": "acceleration"}, ValueError, "'acceleration' is not supported by controller"),
    ({"scale": 0.0}, ValueError, "scale must be a positive finite number"),
    ({"scale": -0.1}, ValueError, "scale must be a positive finite number"),
    ({"scale": float("nan")}, ValueError, "scale must be a positive finite number"),
    ({"scale": "big"}, ValueError, "scale must be a positive finite number"),
    ({"scale": True}, ValueError, "scale must be a positive finite number"),
    ({"episode": 1.0}, TypeError, r"unknown keyword 'episode'\. Did you mean 'episode_s'"),
    ({"action_mode": "rotor_speeds"}, ValueError, "needs the env's action_mode='wrench'"),
    ({"scenario": "nope"}, ValueError, "unknown scenario 'nope'"),
])
def test_residual_env_rejects_bad_kwargs_clearly(kwargs, error, match):
    with pytest.raises(error, match=match):
        gym.make(agents.RESIDUAL_ENV_ID, **kwargs)
