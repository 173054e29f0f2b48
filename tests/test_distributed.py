"""Ray for real: a local Ray (2 CPUs, no dashboard) runs evaluation batches and training seeds like the serial path.

Skipped without Ray (``pip install -e '.[distributed]'``). One Ray for the module, shut down at its end; the
whole file takes well under a minute on 2 cores.
"""

import dataclasses
import math

import numpy as np
import pytest

from agents import cli
from agents.evaluate import EvalConfig, evaluate
from agents.runio import read_csv
from agents.train import TrainArgs, train_seeds

ray = pytest.importorskip("ray")

POLICIES = ["st-smc", "b-smc"]


def _rows(rows):
    """Rows with NaN as a marker, so equal rows compare equal (0.3 s episodes have no rmse_settled: NaN)."""
    return [{k: "NaN" if isinstance(v, float) and math.isnan(v) else v for k, v in r.items()} for r in rows]


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_evaluation_on_ray_equals_serial(local_ray):
    cfg = EvalConfig(seeds=3, env_kwargs={"episode_s": 0.3}, progress=False, n_boot=50, batch_size=2)
    serial = evaluate(POLICIES, cfg)
    on_ray = evaluate(POLICIES, dataclasses.replace(cfg, backend="ray"))
    assert _rows(on_ray.rows) == _rows(serial.rows)  # 4 Ray tasks (2 policies x batches of 2 and 1 seeds), exact floats
    assert on_ray.markdown == serial.markdown


def test_cli_eval_backend_ray_writes_the_serial_csv(local_ray, tmp_path):
    common = ["eval", "--policies", *POLICIES, "--seeds", "2", "--episode-s", "0.2", "--n-boot", "20", "--no-logs",
              "--no-progress"]
    assert cli.main([*common, "--out", str(tmp_path / "serial")]) == 0
    assert cli.main([*common, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    assert read_csv(tmp_path / "ray" / "episodes.csv") == read_csv(tmp_path / "serial" / "episodes.csv")


def test_training_seeds_on_ray_equal_serial(local_ray, tmp_path):
    import stable_baselines3

    args = TrainArgs(algo="ppo", total_timesteps=256, n_envs=2, env_kwargs={"episode_s": 0.3},
                     hyperparams={"n_steps": 64, "batch_size": 64, "n_epochs": 1}, eval_seeds=2,
                     baselines=("st-smc",), save_eval_logs=False, progress=False, out=str(tmp_path / "serial"))
    serial = train_seeds(args, [0, 1], "serial")
    on_ray = train_seeds(dataclasses.replace(args, out=str(tmp_path / "ray")), [0, 1], "ray")
    assert [r.run_dir.name for r in on_ray] == [r.run_dir.name for r in serial] == ["ppo-scratch-seed0",
                                                                                    "ppo-scratch-seed1"]
    for a, b in zip(serial, on_ray, strict=True):
        assert a.run_dir.parent == tmp_path / "serial" and b.run_dir.parent == tmp_path / "ray"
        assert _rows(b.evaluation.rows) == _rows(a.evaluation.rows) and b.headline == a.headline
        pa = stable_baselines3.PPO.load(a.model_path, device="cpu").policy.state_dict()
        pb = stable_baselines3.PPO.load(b.model_path, device="cpu").policy.state_dict()
        assert all(np.array_equal(pa[k].numpy(), pb[k].numpy()) for k in pa)
    # Two seeds, two different agents.
    assert serial[0].evaluation.rows != serial[1].evaluation.rows
