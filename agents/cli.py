"""``quav`` / ``python train.py``: the project's command line.

Subcommands:

* ``fly``: fly registry controllers in a scenario, write per-episode metrics (JSON + Markdown), the episode
  logs (``.npz``) and a figure per controller.
* ``scenarios``: list the scenario ids.
* ``bench``: the throughput benchmark of :mod:`quav_gym.bench`.
* ``eval``: paired evaluation of policies on the fixed evaluation seeds (:mod:`agents.evaluate`).
* ``report``: figures and report of an evaluation folder, or ``--book``: the book-reproduction tables
  (:mod:`agents.report`).
* ``sweep``: robustness sweep over wind, turbulence and mass/inertia (:mod:`agents.sweep`).
* ``train``: train an SB3 agent from scratch or as a residual on a controller, save a run folder and evaluate
  it against its prior and baselines (:mod:`agents.train`).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
from typing import Any

import numpy as np

#: Metrics shown in the ``fly`` table.
FLY_KEYS = ["rmse_3d", "max_err_3d", "rmse_x", "rmse_y", "rmse_z", "att_rmse", "tv_u2", "tv_u3", "tv_u4",
            "sat_frac", "crashed", "duration"]


def _fly(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import quav_gym  # noqa: F401
    from agents.policies import ControllerPolicy
    from agents.report import metrics_markdown, plot_episode
    from agents.rollout import rollout
    from quav_gym import metrics

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env_kwargs: dict[str, Any] = {"scenario": args.scenario}
    if args.episode_s is not None:
        env_kwargs["episode_s"] = args.episode_s
    if args.ctrl_dt is not None:
        env_kwargs["ctrl_dt"] = args.ctrl_dt
    rows: dict[str, dict[str, float]] = {}
    for name in args.controllers:
        env = gym.make("QuavWind-v0", **env_kwargs)
        policy = ControllerPolicy(name, env)
        t0 = time.perf_counter()
        log = rollout(env, policy, seed=args.seed)
        wall = time.perf_counter() - t0
        m = metrics.summarize(log)
        rows[name] = m
        arrays = {k: v for k, v in log.items() if isinstance(v, np.ndarray)}
        arrays["termination"] = np.array(log["termination"])
        np.savez_compressed(out / f"{name}.npz", **arrays)  # type: ignore[arg-type]
        plot_episode(log, out / f"{name}.png", title=f"{name} on {args.scenario} (seed {args.seed})")
        print(f"{name:>14s}: rmse_3d = {m['rmse_3d']:.4f} m, max = {m['max_err_3d']:.3f} m, "
              f"termination = {log['termination'] or '-'}, {log['steps']} steps in {wall:.1f} s", flush=True)
    (out / "metrics.json").write_text(json.dumps(rows, indent=2))
    md = f"# {args.scenario}, seed {args.seed}\n\n" + metrics_markdown(rows, FLY_KEYS)
    (out / "metrics.md").write_text(md)
    print(md)
    print(f"wrote {out}/metrics.md, metrics.json, <controller>.png, <controller>.npz")
    return 0


def _scenarios(args: argparse.Namespace) -> int:
    from quav_gym import scenarios

    for name in scenarios.names():
        sc = scenarios.get(name)
        print(f"{name:16s} {sc.description}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from quav_gym import bench

    bench.main(["--seconds", str(args.seconds)])
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    ap = argparse.ArgumentParser(prog="quav", description="QuavWind: SMC baselines and RL agents in wind.")
    sub = ap.add_subparsers(dest="command", required=True)
    fly = sub.add_parser("fly", help="fly controllers in a scenario; write metrics, logs and figures")
    fly.add_argument("--scenario", default="default", help="scenario id (see `quav scenarios`)")
    fly.add_argument("--controllers", nargs="+", default=["st-pid-ismc"], help="registry ids")
    fly.add_argument("--seed", type=int, default=1000, help="reset seed (fixes wind, plant and initial state)")
    fly.add_argument("--episode-s", type=float, default=None, help="episode length override [s]")
    fly.add_argument("--ctrl-dt", type=float, default=None, help="control period override [s]")
    fly.add_argument("--out", default="runs/fly", help="output folder")
    fly.set_defaults(func=_fly)
    sc = sub.add_parser("scenarios", help="list scenario ids")
    sc.set_defaults(func=_scenarios)
    b = sub.add_parser("bench", help="throughput benchmark")
    b.add_argument("--seconds", type=float, default=3.0)
    b.set_defaults(func=_bench)
    from agents import evaluate, report, sweep, train  # light imports: numpy only until a command runs

    # Each of these modules owns its options (add_arguments) and its entry point (main).
    for name, module, text in (
        ("eval", evaluate, "paired evaluation of policies on the evaluation seeds"),
        ("report", report, "figures and report of an evaluation folder, or --book tables"),
        ("sweep", sweep, "robustness sweep over wind, turbulence and mass/inertia"),
        ("train", train, "train an SB3 agent (optionally residual on a controller) and evaluate it"),
    ):
        p = sub.add_parser(name, help=text)
        module.add_arguments(p)
        p.set_defaults(func=module.main)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the command line."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    return int(args.func(args))
