"""Largest control period at which each registry controller still holds the default task.

``python scripts/max_ctrl_dt.py [--seeds 3] [--jobs 2] [--out results/ctrl_dt.md]``

"Holds" = no termination in any of the seeds' 20 s episodes (the default task: helix in 3-6 m/s wind with moderate
Dryden, plant randomised +-30 %); the mean 3-D RMSE is reported beside it. sim_dt stays 1 ms. The controllers run
with ControllerPolicy's choice of gains on the realistic preset (``gains="realistic"``).
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

import baselines
from agents import evaluate as ev

CTRL_DTS = (0.001, 0.002, 0.005, 0.01, 0.02)


def main() -> None:
    """Measure every controller at every period and write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="results/ctrl_dt.md")
    args = ap.parse_args()
    names = baselines.names()
    holds: dict[str, dict[float, tuple[bool, float]]] = {n: {} for n in names}
    for dt in CTRL_DTS:
        res = ev.evaluate(names, ev.EvalConfig(seeds=args.seeds, env_kwargs={"ctrl_dt": dt}, jobs=args.jobs,
                                                 save_logs=False, progress=False, n_boot=10))
        for n in names:
            rows = [r for r in res.rows if r["policy"] == n]
            ok = all(not r["crashed"] for r in rows)
            holds[n][dt] = (ok, float(np.mean([r["rmse_3d"] for r in rows])))
        print(f"ctrl_dt = {dt * 1e3:g} ms done", flush=True)
    head = " | ".join(f"{dt * 1e3:g} ms" for dt in CTRL_DTS)
    lines = ["# Largest ctrl_dt holding the default task", "",
             f"{args.seeds} seeds (first of EVAL_SEEDS), 20 s each, sim_dt = 1 ms; cell = mean 3-D RMSE [m], "
             "`x` = at least one episode terminated. Command: `python scripts/max_ctrl_dt.py`.", "",
             f"| controller | largest holding ctrl_dt | {head} |", "|---" * (len(CTRL_DTS) + 2) + "|"]
    for n in names:
        ok_dts = [dt for dt in CTRL_DTS if holds[n][dt][0]]
        best = f"{max(ok_dts) * 1e3:g} ms" if ok_dts else "none"
        cells = " | ".join(f"{holds[n][dt][1]:.3f}" + ("" if holds[n][dt][0] else " x") for dt in CTRL_DTS)
        lines.append(f"| {n} | {best} | {cells} |")
    text = "\n".join(lines) + "\n"
    pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
