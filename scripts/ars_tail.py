"""Where the ARS agents lose: the rare episodes that decide their mean RMSE.

    python -m scripts.ars_tail [--configs ars-acc ars-acc-clip3 ...] [--train-seeds 9050-9249] [--eval-seeds 100]

Each configuration's 5 agents (``runs/agents/<configuration>/seed<k>/``, trained by
``python scripts/agents_experiment.py train --configs ...``) and tuned NLIMC fly 200 training seeds 9050..9249 and,
for the record only, the evaluation seeds of the reports. ARS draws its training episodes from 0..8999 and the
reports pick the shipped agent on 9000..9049, so no agent has flown either block. Nothing is selected on the
evaluation seeds. Per agent: mean, median and IQM of the RMSE, its mean relative to NLIMC's, the share of seeds it
flies better, and its blow-ups: episodes with an RMSE above twice NLIMC's plus 1 cm, with both RMSEs.

Writes ``results/ars_tail.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scripts.agents_experiment import CONFIGS, RUNS, agent_folders, rows_by  # noqa: E402

PRIOR = "nlimc@tuned"


def blow_ups(rmse: np.ndarray, prior: np.ndarray, seeds: list[int]) -> list[str]:
    """``"seed (RMSE, prior's RMSE)"`` [m] of each episode whose RMSE is above twice the prior's plus 1 cm."""
    return [f"{seeds[j]} ({rmse[j]:.3f}, {prior[j]:.3f})" for j in np.flatnonzero(rmse > 2 * prior + 0.01)]


def table(configs: list[str], seeds: Sequence[int], jobs: int, allow_train: bool) -> list[str]:
    """One row per agent (and NLIMC) on ``seeds``."""
    from agents.evaluate import EvalConfig, evaluate, load_agent
    from agents.stats import describe

    specs = []
    for name in configs:
        for run, folder in agent_folders(name):
            specs.append(dataclasses.replace(load_agent(folder), name=f"{name}/{run.name}"))
    ev = evaluate([*specs, PRIOR], EvalConfig(seeds=seeds, allow_train_seeds=allow_train, jobs=jobs,
                                              save_logs=False, progress=False))
    prior, order = rows_by(ev, PRIOR, "rmse_3d"), sorted(seeds)
    p = describe(prior)
    lines = ["| policy | RMSE mean [m] | median [m] | IQM [m] | mean vs NLIMC | better than NLIMC on | crash rate "
             "| blow-ups: seed (RMSE, NLIMC's RMSE) [m] |", "|---|---|---|---|---|---|---|---|",
             f"| `{PRIOR}` | {p['mean']:.4f} | {np.median(prior):.4f} | {p['iqm']:.4f} | | | "
             f"{rows_by(ev, PRIOR, 'crashed').mean():.2f} | |"]
    for s in specs:
        a = rows_by(ev, s.name, "rmse_3d")
        d = describe(a)
        bad = blow_ups(a, prior, order)
        lines.append(f"| `{s.name}` | {d['mean']:.4f} | {np.median(a):.4f} | {d['iqm']:.4f} | "
                     f"{100 * (d['mean'] / p['mean'] - 1):+.1f} % | {np.mean(a < prior):.2f} | "
                     f"{rows_by(ev, s.name, 'crashed').mean():.2f} | {', '.join(bad) or 'none'} |")
    heavy = [f"{order[j]} ({prior[j]:.3f})" for j in np.argsort(-prior)[:3]]
    return [*lines, "", f"NLIMC's three largest RMSEs on these seeds: {', '.join(heavy)} m."]


def main(argv: list[str] | None = None) -> None:
    """Fly the agents and write results/ars_tail.md."""
    from agents.report import markdown_head
    from agents.seeds import eval_seeds
    from agents.tune import parse_seeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # Every ARS configuration of the experiment by default, so a new one needs no edit here.
    ap.add_argument("--configs", nargs="+", default=[n for n, (kw, _) in CONFIGS.items() if kw["algo"] == "ars"])
    ap.add_argument("--train-seeds", default="9050-9249", help="training seeds never flown by the agents")
    ap.add_argument("--eval-seeds", type=int, default=100, help="the first N evaluation seeds (for the record)")
    ap.add_argument("--jobs", type=int, default=2)
    ns = ap.parse_args(argv)
    t0 = time.perf_counter()
    train = parse_seeds(ns.train_seeds, "train_seeds")
    configs = [c for c in ns.configs if (RUNS / c).is_dir()]
    out = [*markdown_head("Where the ARS agents lose: the rare episodes that decide their mean",
                          " ".join(["python -m scripts.ars_tail", *(sys.argv[1:] if argv is None else argv)])),
           (__doc__ or "").split("\n\n", 2)[2].rsplit("\n\n", 1)[0].replace("\n", " "), "",
           f"## Training seeds {train[0]}..{train[-1]} ({len(train)} seeds)", "",
           *table(configs, train, ns.jobs, allow_train=True), "",
           f"## Evaluation seeds {eval_seeds(ns.eval_seeds)[0]}..{eval_seeds(ns.eval_seeds)[-1]} (for the record)",
           "", *table(configs, eval_seeds(ns.eval_seeds), ns.jobs, allow_train=False), "",
           f"Wall time {time.perf_counter() - t0:.0f} s."]
    (ROOT / "results" / "ars_tail.md").write_text("\n".join(out) + "\n")
    print("wrote results/ars_tail.md")


if __name__ == "__main__":
    main()
