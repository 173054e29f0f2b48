"""Training-side throughput: ``python train.py bench --training [--seconds S] [--ppo-steps N] [--json PATH] [--quick]``.

Runs the environment benchmark of :mod:`quav_gym.bench` and adds, in the same process and run:

* the cost of a prior: one ``ControllerPolicy("st-smc").predict`` over a batch of N observations [us per
  vehicle-step], N = 64 and 1024;
* residual PPO training throughput: SB3 PPO with ``agents/hyperparams/ppo.yaml`` and 64 envs on the batched
  engine with the ``st-smc`` prior (``agents.envs.make_vec_env``), env-steps/s of ``model.learn``;
* SB3 PPO with the same hyperparameters (64 envs, the same VecNormalize settings) on ``Pendulum-v1`` in SB3's
  ``DummyVecEnv``, as the anchor that makes the figure comparable across machines: the ratio of the two is
  what the targets are stated in.

torch runs on one thread. Nothing here is a test.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np

from agents.algos import model_kwargs, read_hyperparams
from agents.envs import make_vec_env, normalize_options
from agents.policies import ControllerPolicy
from quav_gym import bench as env_bench

#: Envs of the training measurements (the issue's setting).
N_ENVS = 64


def prior_cost(prior: str = "st-smc", sizes: tuple[int, ...] = (64, 1024), seconds: float = 2.0
               ) -> dict[str, float]:
    """Microseconds per vehicle-step of one batched ``predict`` of ``prior`` on real observations."""
    out: dict[str, float] = {}
    for n in sizes:
        venv = gym.make_vec("QuavWind-v0", num_envs=n, vectorization_mode="vector_entry_point")
        obs, _ = venv.reset(seed=0)
        policy = ControllerPolicy(prior, venv)
        start = np.ones(n, dtype=bool)
        policy.predict(obs, episode_start=start)
        calls = 0
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            policy.predict(obs, episode_start=None)
            calls += 1
        out[f"us_per_vehicle_step_{n}"] = 1e6 * (time.perf_counter() - t0) / calls / n
    return out


def _learn_rate(model: Any, steps: int) -> float:
    model.learn(total_timesteps=steps // 4)  # warm-up: compilation, first rollout buffers
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def ppo_throughput(steps: int, prior: str = "st-smc", n_envs: int = N_ENVS) -> dict[str, float]:
    """Env-steps/s of residual PPO on the engine and of SB3 PPO on Pendulum-v1, same hyperparameters."""
    import stable_baselines3
    import torch
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    hp = read_hyperparams("ppo")
    kwargs = model_kwargs("ppo", hp, 4)
    normalize = hp.get("normalize", False)
    quav = make_vec_env(n_envs=n_envs, seed=0, prior=prior, normalize=normalize, gamma=hp.get("gamma", 0.99))
    model = stable_baselines3.PPO(env=quav, seed=0, device="cpu", **kwargs)
    residual = _learn_rate(model, steps)
    pend: Any = sb3_make_vec_env("Pendulum-v1", n_envs=n_envs, seed=0)
    if normalize:
        pend = VecNormalize(pend, gamma=hp.get("gamma", 0.99), **normalize_options(normalize))
    model = stable_baselines3.PPO(env=pend, seed=0, device="cpu", **model_kwargs("ppo", hp, 1))
    pendulum = _learn_rate(model, steps)
    return {"n_envs": n_envs, "steps": steps, "residual_ppo_env_steps_per_s": residual,
            "pendulum_ppo_env_steps_per_s": pendulum, "ratio": residual / pendulum}


def run(seconds: float = 3.0, ppo_steps: int = 2 * 512 * N_ENVS, quick: bool = False) -> dict[str, Any]:
    """The environment benchmark of :mod:`quav_gym.bench` plus the prior's cost and the PPO throughput.

    Args:
        seconds: Duration of each environment measurement [s].
        ppo_steps: Timed PPO env-steps per run.
        quick: Only N = 1 and 64 for the vector env.
    """
    sizes = (1, 64) if quick else env_bench.SIZES
    res: dict[str, Any] = env_bench.run(seconds, sizes=sizes)
    res["prior_st_smc"] = prior_cost(seconds=seconds)
    res["ppo"] = ppo_throughput(ppo_steps)
    return res


def markdown(res: dict[str, Any]) -> str:
    """The Markdown table of :func:`run`'s numbers."""
    p, ppo = res["prior_st_smc"], res["ppo"]
    lines = [env_bench.markdown(res).rstrip("\n")]
    for key, value in p.items():
        n = key.rsplit("_", 1)[1]
        lines.append(f"| prior st-smc, batched predict, N = {n}: us per vehicle-step | {value:.2f} |")
    lines.append(f"| residual PPO (st-smc prior, {ppo['n_envs']} envs, engine): env steps/s | "
                 f"{ppo['residual_ppo_env_steps_per_s']:,.0f} |")
    lines.append(f"| SB3 PPO, same hyperparameters, Pendulum-v1 ({ppo['n_envs']} envs): env steps/s | "
                 f"{ppo['pendulum_ppo_env_steps_per_s']:,.0f} |")
    lines.append(f"| ratio residual PPO / Pendulum PPO | {ppo['ratio']:.2f} |")
    return "\n".join(lines) + "\n"
