"""Throughput of ``QuavWind-v0`` and its batched engine: ``python -m quav_gym.bench [--seconds S] [--json PATH]``.

Measures, on the default task (helix, 3-6 m/s wind with Dryden turbulence, plant randomised), at the default
rates (ctrl_dt = 10 ms, sim_dt = 1 ms: 10 RK4 sub-steps per control step):

* the single env ``gym.make("QuavWind-v0")`` with random actions: steps/s of ``step`` alone and with the
  resets included (random actions crash after ~30 steps, so resets dominate the second figure), and the
  cost of ``reset``;
* the vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``) at N = 1, 64, 1024 and 4096:
  environment steps/s over all sub-envs, with random actions (resets every ~30 steps) and with zero actions
  (episodes of a few hundred steps);
* the share of a vehicle-step spent in each part of the engine at N = 1024: the RK4 physics (the integrator
  alone on the same batch), the Dryden turbulence (engine with turbulence minus without), the rest of the
  compiled step (mixer, mean wind and gusts, termination, reward, observation), and the vector env's Python
  around the engine;
* the memory of N = 4096 (arrays of the engine, and the peak resident size of a process that only builds and
  steps it).

Training throughput (SB3 PPO with a residual prior on the engine next to SB3 PPO on Pendulum-v1, and the cost
of the prior) needs ``agents`` and SB3, which ``quav_gym`` never imports: ``python train.py bench --training`` runs this
benchmark and those measurements together. Nothing here is a test: speed depends on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from typing import Any

import gymnasium as gym
import numba
import numpy as np

import quav_gym  # noqa: F401  (registers the env)
from quav_gym.dynamics import step_batch
from quav_gym.env import commands
from quav_gym.vector import QuavWindVectorEnv

#: Vector sizes measured.
SIZES = (1, 64, 1024, 4096)


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "nproc": os.cpu_count(), "numba_threads": numba.get_num_threads(),
            "load_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
            "python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def single(seconds: float, seed: int = 0) -> dict[str, float]:
    """Single env with uniformly random actions in [-1, 1]^4: step-only and reset-inclusive throughput."""
    env = gym.make("QuavWind-v0")
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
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


def vector(num_envs: int, seconds: float, random_actions: bool, seed: int = 0) -> dict[str, float]:
    """Environment steps/s of the vector env over all sub-envs (resets included)."""
    venv = gym.make_vec("QuavWind-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")
    t0 = time.perf_counter()
    venv.reset(seed=seed)
    reset_s = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    zero = np.zeros((num_envs, 4), np.float32)
    venv.step(zero)
    steps = episodes = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a = rng.uniform(-1.0, 1.0, (num_envs, 4)).astype(np.float32) if random_actions else zero
        _, _, term, trunc, _ = venv.step(a)
        steps += num_envs
        episodes += int(np.count_nonzero(term | trunc))
    dt = time.perf_counter() - t0
    return {"env_steps_per_s": steps / dt, "mean_episode_steps": steps / max(episodes, 1),
            "first_reset_ms_per_env": 1e3 * reset_s / num_envs}


def _per_vehicle_step(fn: Any, n: int, seconds: float) -> float:
    """Wall time of one call of ``fn`` divided by n [us], after a warm-up call."""
    fn()
    calls = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn()
        calls += 1
    return 1e6 * (time.perf_counter() - t0) / calls / n


def components(n: int = 1024, seconds: float = 2.0) -> dict[str, float]:
    """Time of one vehicle-step [us] in each part of the engine (zero actions, the default task), on one thread.

    Measured with numba limited to one thread so that the parts add up (the integrator alone is a serial
    loop); with more threads the compiled parts shrink by up to the thread count.
    """
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        a32 = np.zeros((n, 4), np.float32)
        a = np.zeros((n, 4))
        out: dict[str, float] = {}
        for label, turbulence in (("full", None), ("no_turbulence", "none")):
            venv = QuavWindVectorEnv(num_envs=n, turbulence=turbulence)
            venv.reset(seed=0)
            eng = venv.engine
            cmd = commands(a, eng.nominal, "wrench")
            out[f"engine_{label}"] = _per_vehicle_step(lambda eng=eng, cmd=cmd: eng.step(cmd, a), n, seconds)
            if label == "full":
                out["vector_env"] = _per_vehicle_step(lambda venv=venv: venv.step(a32), n, seconds)
                physics = _integrator_call(eng)
                out["physics"] = _per_vehicle_step(physics, n, seconds)
    finally:
        numba.set_num_threads(threads)
    out["turbulence"] = out["engine_full"] - out["engine_no_turbulence"]
    out["rest_of_step"] = out["engine_no_turbulence"] - out["physics"]
    out["python_around_engine"] = out["vector_env"] - out["engine_full"]
    return out


def _integrator_call(eng: Any) -> Any:
    """A call of the RK4 integrator alone over the engine's vehicles (held rotor commands and wind)."""
    xs = eng.x.copy()
    us = np.full((eng.n, 4), 200.0)  # rotor speed commands near hover [rad/s]
    winds = np.zeros((eng.n, eng.n_sub, 3))
    dists = np.zeros((eng.n, 6))
    ps = eng.p.copy()
    sim_dt = eng.config.sim_dt
    return lambda: step_batch(xs, us, winds, dists, ps, sim_dt)


def memory(n: int = 4096) -> dict[str, float]:
    """Memory of a vector env of n vehicles: its engine's arrays and a fresh process's peak RSS [MiB]."""
    code = (
        "import resource, gymnasium as gym, numpy as np, quav_gym\n"
        f"v = gym.make_vec('QuavWind-v0', num_envs={n}, vectorization_mode='vector_entry_point')\n"
        "v.reset(seed=0)\n"
        f"for _ in range(20): v.step(np.zeros(({n}, 4), np.float32))\n"
        "e = v.engine\n"
        "nbytes = sum(a.nbytes for a in vars(e).values() if isinstance(a, np.ndarray))\n"
        "nbytes += e._turb.buf.nbytes + e._onoise.buf.nbytes\n"
        "print(nbytes / 2**20, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    arrays, rss = (float(v) for v in res.stdout.split())
    return {"num_envs": n, "engine_arrays_mib": arrays, "peak_rss_mib": rss}


def run(seconds: float = 3.0, sizes: tuple[int, ...] = SIZES) -> dict[str, Any]:
    """Every environment measurement, about ``seconds`` each."""
    single(0.3)  # warm-up: numba cache load, first allocations
    res: dict[str, Any] = {"machine": machine(), "single": single(seconds)}
    for n in sizes:
        res[f"vector_{n}_random"] = vector(n, seconds, random_actions=True)
        res[f"vector_{n}_zero"] = vector(n, seconds, random_actions=False)
    res["components_1024"] = components(1024, seconds)
    res["memory_4096"] = memory(4096)
    return res


def markdown(res: dict[str, Any]) -> str:
    """The measurements as a Markdown table."""
    m, s = res["machine"], res["single"]
    lines = [f"Machine: {m['cpu']}, {m['nproc']} cores, numba threads {m['numba_threads']}, 1-min load "
             f"{m['load_1min']:.1f}, {m['date']}", "", "| measurement | value |", "|---|---|",
             f"| single env, random actions: steps/s (step only) | {s['steps_per_s']:,.0f} |",
             f"| single env, random actions: steps/s incl. resets (episodes of {s['mean_episode_steps']:.0f} "
             f"steps) | {s['steps_per_s_with_resets']:,.0f} |",
             f"| single env reset [ms] | {s['reset_ms']:.3f} |"]
    for key in sorted((k for k in res if k.startswith("vector_")), key=lambda k: (int(k.split("_")[1]), k)):
        n, kind = key.split("_")[1:]
        v = res[key]
        lines.append(f"| vector env N = {n}, {kind} actions: env steps/s (episodes of {v['mean_episode_steps']:.0f} "
                     f"steps) | {v['env_steps_per_s']:,.0f} |")
    c = res.get("components_1024")
    if c:
        total = c["vector_env"]
        for part in ("physics", "turbulence", "rest_of_step", "python_around_engine"):
            lines.append(f"| N = 1024, one thread, {part.replace('_', ' ')}: us per vehicle-step (share) | "
                         f"{c[part]:.3f} ({100 * c[part] / total:.0f} %) |")
        lines.append(f"| N = 1024, one thread, vector env step: us per vehicle-step | {total:.3f} |")
    mem = res.get("memory_4096")
    if mem:
        lines.append(f"| N = 4096: engine arrays / peak RSS of the process [MiB] | {mem['engine_arrays_mib']:.0f} / "
                     f"{mem['peak_rss_mib']:.0f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command-line entry: print a Markdown table of the measurements (and write them as JSON)."""
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="duration of each measurement [s]")
    ap.add_argument("--json", type=str, default=None, help="also write the numbers to this JSON file")
    args = ap.parse_args(argv)
    res = run(args.seconds)
    print(markdown(res))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
