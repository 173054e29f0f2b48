"""Score pilot runs against tuned NLIMC on training seeds: how configurations are chosen before their 5 seeds.

    python -m scripts.pilot_score RUN [RUN ...] [--seeds 9000-9249] [--snapshots] [--out FILE] [--jobs 2]

A pilot is one training seed of a candidate configuration (``python train.py ars --seed 0 ...``). Each run folder
given (with ``--snapshots``, each of its snapshots too, at the env steps it was taken) and tuned NLIMC fly the same
training seeds, 9000..9249 by default: ARS draws its training episodes from 0..8999, so no run has flown them. Only
training seeds are accepted: a configuration is never chosen on the evaluation seeds. Per run: mean RMSE, the paired
difference against NLIMC with its 95 % bootstrap CI, the median of the per-seed relative difference (a mean on these
seeds is decided by a few blow-ups, a median is not), the catch-up before t = 2 s and the rest, the crash rate and
the blow-ups (RMSE above twice NLIMC's plus 1 cm).

Writes ``--out`` (default ``results/pilots.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scripts.agents_experiment import rows_by, snapshot_spec  # noqa: E402
from scripts.ars_tail import blow_ups  # noqa: E402

PRIOR = "nlimc@tuned"


def specs_of(runs: list[Path], with_snapshots: bool) -> list[Any]:
    """Agent specs named ``<run>`` (and ``<run>@<env steps>`` for each snapshot)."""
    from agents.checkpoint import snapshots
    from agents.evaluate import load_agent

    specs = []
    for run in runs:
        if with_snapshots:
            specs += [snapshot_spec(run, steps, folder) for steps, folder in snapshots(run)]
        specs.append(dataclasses.replace(load_agent(run), name=run.name))
    return specs


def table(specs: list[Any], seeds: list[int], jobs: int) -> list[str]:
    """One markdown row per spec (and NLIMC's) on ``seeds``."""
    from agents.evaluate import EvalConfig, evaluate
    from agents.stats import paired_difference

    ev = evaluate([PRIOR, *specs], EvalConfig(seeds=seeds, allow_train_seeds=True, jobs=jobs, save_logs=False,
                                              progress=False))
    order = sorted(seeds)
    prior = {k: rows_by(ev, PRIOR, k) for k in ("rmse_3d", "rmse_start", "rmse_settled", "crashed")}
    lines = ["| run | RMSE mean [m] | - NLIMC [95 % CI] | relative | median relative | before 2 s | from 2 s on "
             "| crash | blow-ups: seed (RMSE, NLIMC's) [m] |", "|---|---|---|---|---|---|---|---|---|",
             f"| `{PRIOR}` | {prior['rmse_3d'].mean():.4f} | | | | | | {prior['crashed'].mean():.2f} | |"]
    for s in specs:
        a = {k: rows_by(ev, s.name, k) for k in prior}
        d = paired_difference(a["rmse_3d"], prior["rmse_3d"])
        rel = {k: 100 * (np.nanmean(a[k]) / np.nanmean(prior[k]) - 1) for k in ("rmse_3d", "rmse_start",
                                                                                "rmse_settled")}
        bad = blow_ups(a["rmse_3d"], prior["rmse_3d"], order)
        lines.append(f"| `{s.name}` | {a['rmse_3d'].mean():.4f} | {d['diff_mean']:+.4f} [{d['diff_lo']:+.4f}, "
                     f"{d['diff_hi']:+.4f}] | {rel['rmse_3d']:+.1f} % | "
                     f"{100 * np.median(a['rmse_3d'] / prior['rmse_3d'] - 1):+.1f} % | {rel['rmse_start']:+.1f} % | "
                     f"{rel['rmse_settled']:+.1f} % | {a['crashed'].mean():.2f} | {', '.join(bad) or 'none'} |")
    return lines


def main(argv: list[str] | None = None) -> None:
    """Fly the pilots and write the table."""
    from agents.report import markdown_head
    from agents.tune import parse_seeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders (each with config.yml and model.zip)")
    ap.add_argument("--seeds", default="9000-9249", help="training seeds to score on (0..9999 only)")
    ap.add_argument("--snapshots", action="store_true", help="also score every snapshot of each run")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "pilots.md", help="markdown file to write")
    ap.add_argument("--jobs", type=int, default=2)
    ns = ap.parse_args(argv)
    try:
        seeds = list(parse_seeds(ns.seeds, "seeds"))  # training seeds only: never choose on evaluation seeds
    except ValueError as exc:
        ap.error(f"--{exc}")
    for run in ns.runs:
        if not (run / "config.yml").is_file() or not (run / "model.zip").is_file():
            ap.error(f"runs: {run} is not a finished run folder (config.yml and model.zip)")
    t0 = time.perf_counter()
    rows = table(specs_of(ns.runs, ns.snapshots), seeds, ns.jobs)
    commands = [f"- `{run.name}`: `{_command(run)}`" for run in ns.runs]
    out = [*markdown_head(f"Pilots against tuned NLIMC on training seeds {seeds[0]}..{seeds[-1]}",
                          " ".join(["python -m scripts.pilot_score", *(sys.argv[1:] if argv is None else argv)])),
           (__doc__ or "").split("\n\n", 2)[2].rsplit("\n\n", 1)[0].replace("\n", " "), "",
           *rows, "", "Runs:", *commands, "", f"Wall time {time.perf_counter() - t0:.0f} s ({len(seeds)} seeds)."]
    ns.out.write_text("\n".join(out) + "\n")
    print(f"wrote {ns.out}")


def _command(run: Path) -> str:
    """The training command recorded in the run's config.yml."""
    import yaml

    config = yaml.safe_load((run / "config.yml").read_text())
    return "`, then `".join([str(config.get("command", "?")), *config.get("extended_by", [])])


if __name__ == "__main__":
    main()
