"""Throughput benchmark of ``QuavWind-v0``: ``python -m quav_gym.bench [--seconds S] [--json PATH]``.

Measures, at the default rates (ctrl_dt = 10 ms, sim_dt = 1 ms, i.e. 10 RK4 sub-steps per step):

* single-env ``env.step`` with random actions, Dryden on and off: steps/s with the reset cost excluded
  (timed step by step) and included (Gymnasium's ``benchmark_step`` convention: resets happen when episodes
  end, and with random actions they end quickly);
* ``env.reset`` cost [ms];
* the vector env (``make_vec``, N = 8 and 32): environment steps/s over all sub-envs;
* the compiled kernel alone: one control step (10 RK4 sub-steps) [us].

The numbers go to stdout as a Markdown table (and to ``--json``). Nothing here is a test: speed depends on
the machine.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import gymnasium as gym
import numpy as np

import quav_gym  # noqa: F401  (registers the env)
from quav_gym.dynamics import initial_state, step_batch
from quav_gym.params import REALISTIC_QUAV, hover_rotor_speed


def _single(turbulence: str, seconds: float, seed: int = 0) -> dict[str, float]:
    env = gym.make("QuavWind-v0", turbulence=turbulence)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    step_time = reset_time = 0.0
    steps = resets = 0
    t_end = time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        a = rng.uniform(-1.0, 1.0, 4).astype(np.float32)
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        t1 = time.perf_counter()
        step_time += t1 - t0
        steps += 1
        if term or trunc:
            env.reset()
            reset_time += time.perf_counter() - t1
            resets += 1
    return {"steps_per_s": steps / step_time, "steps_per_s_with_resets": steps / (step_time + reset_time),
            "reset_ms": 1e3 * reset_time / max(resets, 1), "mean_episode_steps": steps / max(resets, 1)}


def _hover_episodes(seconds: float) -> dict[str, float]:
    """Full 20 s episodes of the default task with a = 0 (which survives): episodes/s end to end."""
    env = gym.make("QuavWind-v0", turbulence="none", wind_mean=0.0, randomize=False, scenario="hover")
    zero = np.zeros(4, np.float32)
    episodes, steps = 0, 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.reset(seed=episodes)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(zero)
            done = term or trunc
            steps += 1
        episodes += 1
    dt = time.perf_counter() - t0
    return {"episodes_per_s": episodes / dt, "steps_per_s": steps / dt}


def _vector(num_envs: int, seconds: float, seed: int = 0) -> dict[str, float]:
    venv = gym.make_vec("QuavWind-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    steps = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        venv.step(rng.uniform(-0.2, 0.2, (num_envs, 4)).astype(np.float32))
        steps += num_envs
    return {"env_steps_per_s": steps / (time.perf_counter() - t0)}


def _kernel(n: int = 20000) -> dict[str, float]:
    p = REALISTIC_QUAV
    wh = hover_rotor_speed(p)
    xs = initial_state(pos=(0, 0, 5), rotor_speeds=[wh] * 4)[None].copy()
    us, winds, dists, ps = np.full((1, 4), wh), np.zeros((1, 10, 3)), np.zeros((1, 6)), p.to_array()[None]
    step_batch(xs, us, winds, dists, ps, 1e-3)
    t0 = time.perf_counter()
    for _ in range(n):
        step_batch(xs, us, winds, dists, ps, 1e-3)
    return {"us_per_control_step": 1e6 * (time.perf_counter() - t0) / n}


def run(seconds: float = 5.0) -> dict[str, Any]:
    """Run every measurement for about ``seconds`` each and return the numbers."""
    _single("none", 0.5)  # warm-up: numba cache load, first allocations
    return {
        "single_dryden_on": _single("moderate", seconds),
        "single_dryden_off": _single("none", seconds),
        "hover_episodes": _hover_episodes(seconds),
        "vector_8": _vector(8, seconds),
        "vector_32": _vector(32, seconds),
        "kernel": _kernel(),
    }


def main(argv: list[str] | None = None) -> None:
    """Command-line entry: print a Markdown table of the measurements."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="duration of each measurement [s]")
    ap.add_argument("--json", type=str, default=None, help="also write the numbers to this JSON file")
    args = ap.parse_args(argv)
    res = run(args.seconds)
    on, off = res["single_dryden_on"], res["single_dryden_off"]
    print("| measurement | value |\n|---|---|")
    print(f"| single env, random actions, Dryden on: steps/s (step only) | {on['steps_per_s']:,.0f} |")
    print(f"| single env, random actions, Dryden off: steps/s (step only) | {off['steps_per_s']:,.0f} |")
    print(f"| single env, Dryden on: steps/s incl. resets (mean episode {on['mean_episode_steps']:.0f} steps) "
          f"| {on['steps_per_s_with_resets']:,.0f} |")
    print(f"| reset, Dryden on / off [ms] | {on['reset_ms']:.2f} / {off['reset_ms']:.2f} |")
    ep = res["hover_episodes"]
    print(f"| full 20 s episodes (2000 steps), calm hover: episodes/s | {ep['episodes_per_s']:.2f} |")
    print(f"| vector env N=8: env steps/s | {res['vector_8']['env_steps_per_s']:,.0f} |")
    print(f"| vector env N=32: env steps/s | {res['vector_32']['env_steps_per_s']:,.0f} |")
    print(f"| kernel: one control step (10 RK4 sub-steps) [us] | {res['kernel']['us_per_control_step']:.2f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
