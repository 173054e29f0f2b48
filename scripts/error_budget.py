"""Where the tuned priors' tracking error comes from: the default task with its disturbances removed one by one.

``python -m scripts.error_budget`` flies the residual agents' priors (tuned NLIMC, the best baseline, and tuned
ST-SMC) on the same 100 evaluation seeds of the default task and of three variants: without turbulence (mean wind
and plant randomisation kept), in calm air (no wind at all), and in calm air on the nominal plant (no
randomisation). A residual agent sees neither the wind nor the plant, so what it can win by compensating them is
at most about the RMSE these disturbances add to its prior; the rest is the prior's error on the reference itself.
Writes ``results/error_budget.md``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: (label, gym.make keywords on top of the default task).
CONDITIONS: list[tuple[str, dict[str, Any]]] = [
    ("default task", {}),
    ("no turbulence", {"turbulence": "none"}),
    ("calm air", {"turbulence": "none", "wind_mean": 0.0}),
    ("calm air, nominal plant", {"turbulence": "none", "wind_mean": 0.0, "randomize": False}),
]
POLICIES = ["nlimc@tuned", "st-smc@tuned"]


def main(argv: list[str] | None = None) -> None:
    """Run the conditions and write the table."""
    from agents.evaluate import EvalConfig, evaluate
    from agents.stats import describe, paired_difference

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="evaluation seeds (the first N)")
    ap.add_argument("--out", default=str(ROOT / "results" / "error_budget.md"))
    ns = ap.parse_args(argv)
    t0 = time.perf_counter()
    rmse: dict[tuple[str, str], np.ndarray] = {}
    crash: dict[tuple[str, str], float] = {}
    for label, kw in CONDITIONS:
        ev = evaluate(POLICIES, EvalConfig(seeds=ns.seeds, env_kwargs=kw, save_logs=False, progress=False))
        for p in POLICIES:
            rows = sorted((r for r in ev.rows if r["policy"] == p), key=lambda r: r["seed"])
            rmse[(p, label)] = np.array([float(r["rmse_3d"]) for r in rows])
            crash[(p, label)] = float(np.mean([float(r["crashed"]) for r in rows]))
    wall = time.perf_counter() - t0
    lines = ["# Error budget of the residual agents' priors", "",
             "```", f"python -m scripts.error_budget --seeds {ns.seeds}", "```", "",
             f"{ns.seeds} paired evaluation seeds per cell; {wall:.0f} s wall. Each variant removes one more "
             "disturbance from the default task (same seeds: same reference, same draws of what is left). "
             "Difference = variant minus default task, paired, 95 % bootstrap CI.", "",
             "| prior | condition | gym.make keywords | RMSE [m] mean [95 % CI] | minus default [m] | share of the "
             "default RMSE | crash rate |", "|---|---|---|---|---|---|---|"]
    for p in POLICIES:
        base = rmse[(p, "default task")]
        for label, kw in CONDITIONS:
            r = rmse[(p, label)]
            d = describe(r)
            cell = f"{d['mean']:.4f} [{d['mean_lo']:.4f}, {d['mean_hi']:.4f}]"
            if label == "default task":
                diff, share = "", "100 %"
            else:
                pd = paired_difference(r, base)
                diff = f"{pd['diff_mean']:+.4f} [{pd['diff_lo']:+.4f}, {pd['diff_hi']:+.4f}]"
                share = f"{100 * float(np.mean(r)) / float(np.mean(base)):.0f} %"
            kws = ", ".join(f"{k}={v!r}" for k, v in kw.items()) or "(none)"
            lines.append(f"| `{p}` | {label} | {kws} | {cell} | {diff} | {share} | {crash[(p, label)]:.2f} |")
    lines += ["", "Reading: the share in calm air on the nominal plant is the part of the prior's RMSE that no "
              "compensation of wind or plant error can remove; a residual that cancelled every disturbance "
              "perfectly would at best bring the prior down to about that value (it could do better only by "
              "tracking the reference itself better than the prior does in calm air)."]
    Path(ns.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
