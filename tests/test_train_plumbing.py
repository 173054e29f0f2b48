"""Training plumbing: levels, history, asymmetric critic, tqc/crossq, checkpoints, signals and resume."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest
import yaml

import quav_gym  # noqa: F401
from agents import algos, checkpoint, cli, envs
from agents import evaluate as ev
from agents import train as tr
from agents.rollout import rollout

ROOT = pathlib.Path(__file__).resolve().parents[1]
TINY_PPO = {"n_steps": 32, "batch_size": 32, "n_epochs": 1}
TINY_OFF = {"learning_starts": 50, "batch_size": 32, "buffer_size": 1000}


def _tiny(tmp_path, **kw):
    base = dict(algo="ppo", prior="st-smc", level="acceleration", history=3, asymmetric=True, total_timesteps=64,
                n_envs=2, seed=5, env_kwargs={"episode_s": 1.0}, hyperparams=TINY_PPO, eval_seeds=0, baselines=(),
                out=str(tmp_path / "run"), progress=False, save_eval_logs=False, checkpoint_every=0)
    return tr.TrainArgs(**{**base, **kw})


@pytest.fixture(scope="module")
def hist_run(tmp_path_factory):
    """A tiny residual PPO run at the acceleration level, history 3, asymmetric critic."""
    return tr.train(_tiny(tmp_path_factory.mktemp("hist"))).run_dir


class _Recorder:
    """Records the residuals the evaluation path's model view returns."""

    def __init__(self, view, out):
        self.view, self.out = view, out

    def __call__(self, inner):
        wrapped = self.view(inner)
        out = self.out

        class Rec:
            def predict(self, obs, state=None, episode_start=None, deterministic=True):
                a, s = wrapped.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
                out.append(np.array(a, copy=True))
                return a, s

        return Rec()


def test_config_records_level_history_asymmetric(hist_run):
    config = yaml.safe_load((hist_run / "config.yml").read_text())
    a = config["args"]
    assert (a["level"], a["history"], a["asymmetric"], a["residual_scale"]) == ("acceleration", 3, True, None)
    assert config["residual_scale"] == 2.0 and config["level"] == "acceleration"


def test_eval_path_equals_training_vecenv_actions(hist_run):
    """Features -> history -> zero pad -> statistics -> model, as in training: same residuals step by step."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    spec = ev.load_agent(hist_run)
    policy = spec.target
    assert policy.level == "acceleration" and policy.model_view.history == 3 and policy.model_view.asymmetric
    seen: list[np.ndarray] = []
    policy.model_view = _Recorder(policy.model_view, seen)
    rollout(gym.make("QuavWind-v0", episode_s=1.0), policy, seed=7)

    venv = envs.make_vec_env(n_envs=1, seed=7, prior="st-smc", env_kwargs={"scenario": "default", "episode_s": 1.0},
                             level="acceleration", history=3, asymmetric=True)
    stats = VecNormalize.load(str(hist_run / "vecnormalize.pkl"), venv)
    stats.training, stats.norm_reward = False, False
    model = PPO.load(hist_run / "model.zip", device="cpu")
    obs = stats.reset()
    trained = []
    for _ in range(len(seen)):
        a, _ = model.predict(obs, deterministic=True)
        trained.append(a.copy())
        obs, _, done, _ = stats.step(a)
        if done[0]:
            break
    stats.close()
    assert len(trained) == len(seen) > 50
    assert np.array_equal(np.concatenate(seen), np.concatenate(trained))


def test_zero_agent_reproduces_its_prior_through_the_cli(hist_run, tmp_path, capsys):
    import shutil

    from stable_baselines3 import PPO

    run = tmp_path / "zero"
    shutil.copytree(hist_run, run)
    model = PPO.load(run / "model.zip", device="cpu")
    algos.zero_action_layer(model)
    model.save(run / "model.zip")
    out = tmp_path / "ev"
    rc = cli.main(["eval", "--policies", str(run), "st-smc", "--seeds", "2", "--episode-s", "1", "--out", str(out),
                   "--no-logs", "--no-progress"])
    assert rc == 0
    rows = [r for r in __import__("csv").DictReader(open(out / "episodes.csv"))]
    by = {(r["policy"], r["seed"]): r["rmse_3d"] for r in rows}
    seeds = sorted({r["seed"] for r in rows})
    assert [by[("ppo+st-smc", s)] for s in seeds] == [by[("st-smc", s)] for s in seeds]


def test_scratch_history_run_evaluates_through_its_view(tmp_path):
    res = tr.train(_tiny(tmp_path, prior=None, level="wrench", history=2, asymmetric=False, eval_seeds=1))
    spec = ev.load_agent(res.run_dir)
    assert spec.kind == "object" and spec.target.view.history == 2 and spec.target.view.obs_dim == 50
    assert res.headline["agent"] == "ppo"


@pytest.mark.parametrize("algo", ["tqc", "crossq"])
def test_contrib_algos_learn_on_the_engine_and_start_at_zero(algo):
    import torch

    torch.set_num_threads(1)
    hp = algos.read_hyperparams(algo, overrides={**TINY_OFF, "policy_kwargs": {"net_arch": [32, 32]}})
    venv = envs.make_vec_env(n_envs=1, seed=3, env_kwargs={"episode_s": 1.0}, normalize=hp["normalize"],
                             asymmetric=algo == "crossq")
    model = algos.make_model(algo, venv, hp, seed=3, asymmetric=algo == "crossq")
    obs = venv.reset()
    a, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(a, np.zeros_like(a))  # ZeroActionInit: the mean layer is zeroed
    model.learn(150)
    assert model.num_timesteps == 150
    if algo == "crossq":
        from agents.asymmetric import AsymmetricCrossQPolicy

        assert isinstance(model.policy, AsymmetricCrossQPolicy)


def test_contrib_model_loads_through_policies(tmp_path):
    from agents.policies import infer_sb3_algo, load_sb3

    hp = algos.read_hyperparams("tqc", overrides={**TINY_OFF, "policy_kwargs": {"net_arch": [16]}})
    venv = envs.make_vec_env(n_envs=1, seed=3, env_kwargs={"episode_s": 1.0})
    model = algos.make_model("tqc", venv, hp, seed=3)
    model.save(tmp_path / "m.zip")
    assert infer_sb3_algo(tmp_path / "m.zip") == "tqc"
    p = load_sb3(tmp_path / "m.zip")
    obs = venv.reset()
    assert np.array_equal(p.predict(obs)[0], model.predict(obs, deterministic=True)[0])


class _KillAt:
    """SB3 callback sending this process ``sig`` once num_timesteps reaches ``at``."""

    def __new__(cls, at, sig=signal.SIGINT):
        from stable_baselines3.common.callbacks import BaseCallback

        class Kill(BaseCallback):
            def _on_step(self):
                if self.num_timesteps == at:
                    os.kill(os.getpid(), sig)
                return True

        return Kill()


def test_sigint_checkpoints_then_resume_reaches_the_same_total(tmp_path, capsys):
    args = _tiny(tmp_path, prior=None, level="wrench", history=None, asymmetric=False, n_envs=4,
                 total_timesteps=512, checkpoint_every=128, eval_seeds=1)
    # 4 envs x 32 steps = 128 per PPO rollout; a signal seen at 256 (the last step of the 2nd rollout) stops it
    # there, so the resumed run's two rollouts end exactly at 512.
    res = tr.train(args, callbacks=[_KillAt(252)])
    run = res.run_dir
    assert res.stopped_by == "SIGINT" and res.evaluation is None and not (run / "model.zip").exists()
    index = checkpoint.read_checkpoint(run)
    assert index["num_timesteps"] == 256 < 512 and index["reason"] == "signal SIGINT"
    assert "--resume" in capsys.readouterr().out
    config = (run / "config.yml").read_text()
    with pytest.raises(ValueError, match=r"conflicts with the saved"):
        tr.resume_args(run, n_envs=2)
    rc = cli.main(["train", "--resume", str(run), "--algo", "ppo", "--quiet"])
    assert rc == 0
    from stable_baselines3 import PPO

    assert PPO.load(run / "model.zip", device="cpu").num_timesteps == 512
    assert (run / "config.yml").read_text() == config
    assert (run / "result.json").exists()
    assert checkpoint.read_checkpoint(run)["reason"] == "final"


def test_snapshots_are_written(tmp_path):
    res = tr.train(_tiny(tmp_path, prior=None, level="wrench", history=None, asymmetric=False,
                         total_timesteps=128, snapshot_every=64))
    assert [s for s, _ in checkpoint.snapshots(res.run_dir)] == [64, 128]


def test_sigterm_through_the_cli_checkpoints_and_exits_143(tmp_path):
    out = tmp_path / "term"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "train.py", "train", "--algo", "ppo", "--timesteps", "1000000", "--n-envs", "2",
         "--hyperparams-json", json.dumps(TINY_PPO), "--episode-s", "1", "--checkpoint-every", "64",
         "--eval-seeds", "0", "--out", str(out), "--quiet"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / "checkpoints" / "checkpoint.json").exists():
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr and "--resume" in stdout
    index = checkpoint.read_checkpoint(out)
    assert index["reason"] == "signal SIGTERM" and 0 < index["num_timesteps"] < 1_000_000


def test_off_policy_resume_restores_the_replay_buffer(tmp_path):
    """TQC with history and an asymmetric critic: the checkpoint carries the buffer; the resumed run ends at 200."""
    hp = {**TINY_OFF, "policy_kwargs": {"net_arch": [16]}}
    args = _tiny(tmp_path, algo="tqc", prior=None, level="wrench", history=2, asymmetric=True, n_envs=1,
                 total_timesteps=200, hyperparams=hp, checkpoint_every=100, save_replay_buffer=True)
    res = tr.train(args, callbacks=[_KillAt(120)])
    assert res.stopped_by == "SIGINT"
    index = checkpoint.read_checkpoint(res.run_dir)
    assert "replay_buffer.pkl" in index["files"] and index["num_timesteps"] == 121
    done = tr.train(tr.resume_args(res.run_dir))
    assert done.stopped_by is None and done.timing["train_steps"] == 200
    from sb3_contrib import TQC

    model = TQC.load(res.run_dir / "model.zip", device="cpu")
    assert model.num_timesteps == 200 and type(model.policy).__name__ == "AsymmetricTQCPolicy"
    assert ev.load_agent(res.run_dir).target.view.history == 2
