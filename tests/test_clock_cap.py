"""The capped clock of a residual agent's observation (``clock_cap_s``): one value in the wrapper, the batched
residual and the evaluation policy, and the errors of a bad cap."""

import gymnasium as gym
import numpy as np
import pytest

import quav_gym  # noqa: F401
from agents import cli
from agents import evaluate as ev
from agents import train as tr
from agents.residual import CLOCK_SCALE, ResidualPolicy, ResidualWrapper, check_clock_cap, prior_features
from agents.rollout import rollout_batch
from agents.vec import GymnasiumVecEnv, VecResidual, batched_env

KW = {"episode_s": 0.1}  # 10 control steps of 0.01 s
CAP = 0.035  # s: the clock stops between the 3rd and the 4th step


class _Recorder:
    """Stands in for a trained model: a zero residual, and every observation it was asked about."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def predict(self, obs, deterministic=True):
        self.seen.append(np.array(obs))
        return np.zeros((np.asarray(obs).shape[0], 3), np.float32), None


def _expected_clock(steps):
    return np.float32(min(steps * 0.01, CAP) / CLOCK_SCALE)


def test_prior_features_cap_the_clock_and_leave_the_rest():
    obs, act, internal = np.zeros((2, 50)), np.zeros((2, 4)), np.ones((2, 3))
    clock = np.array([0.02, 7.0])
    capped = prior_features(obs, act, internal, clock, 5.0)
    free = prior_features(obs, act, internal, clock)
    assert capped[:, -1].tolist() == [np.float32(0.002), np.float32(0.5)]
    assert free[:, -1].tolist() == [np.float32(0.002), np.float32(0.7)]
    assert np.array_equal(capped[:, :-1], free[:, :-1])


def test_wrapper_vec_and_policy_see_the_same_capped_clock():
    n, seed = 2, 7
    wrappers = [ResidualWrapper(gym.make("QuavWind-v0", **KW), "nlimc", level="acceleration", clock_cap_s=CAP)
                for _ in range(n)]
    w_obs = [w.reset(seed=seed + i)[0] for i, w in enumerate(wrappers)]
    venv = VecResidual(GymnasiumVecEnv(batched_env("QuavWind-v0", n, KW)), "nlimc", gym.make("QuavWind-v0", **KW),
                       level="acceleration", clock_cap_s=CAP)
    venv.seed(seed)
    feats = venv.reset()
    rp = ResidualPolicy("unused.zip", "nlimc", None, KW, algo="ppo", level="acceleration", clock_cap_s=CAP)
    rec = _Recorder()
    rp.model = rec
    rollout_batch(rp, [seed + i for i in range(n)], KW)
    for k in range(9):  # the policy is asked on steps 1..10; the 10th observation of the wrapper ends the episode
        assert np.array_equal(feats, np.stack(w_obs)) and np.array_equal(feats, rec.seen[k])
        assert feats[:, -1].tolist() == [_expected_clock(k + 1)] * n
        feats, _, _, _ = venv.step(np.zeros((n, 3), np.float32))
        w_obs = [w.step(np.zeros(3, np.float32))[0] for w in wrappers]


def test_a_capped_run_records_and_reloads_its_cap(tmp_path):
    args = tr.TrainArgs(algo="ppo", prior="nlimc", level="acceleration", clock_cap_s=0.05, total_timesteps=64,
                        n_envs=2, env_kwargs={"episode_s": 0.1}, hyperparams={"n_steps": 32, "batch_size": 32,
                                                                              "n_epochs": 1},
                        eval_seeds=0, out=str(tmp_path / "run"), progress=False, checkpoint_every=0)
    res = tr.train(args)
    spec = ev.load_agent(res.run_dir)
    assert spec.config["clock_cap_s"] == 0.05 and spec.target._prior.clock_cap_s == 0.05
    uncapped = tr.TrainArgs(algo="ppo", prior="nlimc", level="acceleration").validate()
    assert uncapped.clock_cap_s is None


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"prior": "nlimc", "clock_cap_s": 0.0}, "clock_cap_s must be a positive number of seconds"),
    ({"prior": "nlimc", "clock_cap_s": float("nan")}, "clock_cap_s must be a positive number of seconds"),
    ({"prior": "nlimc", "clock_cap_s": "5"}, "clock_cap_s must be a positive number of seconds"),
    ({"prior": "nlimc", "clock_cap_s": True}, "clock_cap_s must be a positive number of seconds"),
    ({"prior": None, "clock_cap_s": 5.0}, "clock_cap_s caps the prior's clock .* it needs a prior"),
    ({"prior": "nlimc", "clock_cap_s": 5.0, "observe_prior": False}, "it needs observe_prior=True"),
])
def test_bad_clock_caps_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        tr.TrainArgs(algo="ppo", **kwargs).validate()


def test_check_clock_cap_accepts_numbers_and_none():
    assert check_clock_cap(None) is None and check_clock_cap(5) == 5.0 and check_clock_cap(np.float32(2.5)) == 2.5


@pytest.mark.parametrize(("argv", "match"), [
    (["train", "--algo", "ppo", "--clock-cap", "5"], "--clock-cap"),
    (["train", "--algo", "ppo", "--prior", "nlimc", "--clock-cap", "5", "--no-observe-prior"], "--clock-cap"),
    (["train", "--algo", "ppo", "--prior", "nlimc", "--clock-cap", "-1"], "--clock-cap"),
])
def test_cli_rejects_a_bad_clock_cap_in_one_line(argv, match, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert match in err[-1] and "Traceback" not in "\n".join(err)
