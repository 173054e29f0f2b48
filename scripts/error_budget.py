"""Where the tuned priors' tracking error comes from: the default task with its disturbances removed one by one.

``python -m scripts.error_budget`` flies the residual agents' priors (tuned NLIMC, the best baseline, and tuned
ST-SMC) on the same 100 evaluation seeds of the default task and of three variants: without turbulence (mean wind
and plant randomisation kept), in calm air (no wind at all), and in calm air on the nominal plant (no
randomisation). It then splits every episode at t = 2 s (before: the catch-up from rest onto a moving
reference; after: tracking in the wind) and profiles rotor saturation, tilt and error over the start. A residual
agent sees neither the wind nor the plant, so what it can win by compensating them is
at most about the RMSE these disturbances add to its prior; the rest is the prior's error on the reference itself.
Writes ``results/error_budget.md``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quav_gym.metrics import SETTLE_AFTER_S  # noqa: E402


def _flying_start() -> dict[str, Any]:
    """Reset options that start the vehicle at the default reference's velocity at t = 0 (no catch-up)."""
    from quav_gym import scenarios

    # Rounded so the table prints 0.0, not the 6e-17 of cos(pi/2).
    return {"init_vel": [round(float(v), 9) + 0.0 for v in scenarios.get("default").reference(0.0).vel]}


#: (label, gym.make keywords on top of the default task, reset options).
CONDITIONS: list[tuple[str, dict[str, Any], dict[str, Any]]] = [
    ("default task", {}, {}),
    ("no turbulence", {"turbulence": "none"}, {}),
    ("calm air", {"turbulence": "none", "wind_mean": 0.0}, {}),
    ("calm air, nominal plant", {"turbulence": "none", "wind_mean": 0.0, "randomize": False}, {}),
    ("flying start", {}, _flying_start()),
    ("flying start, calm air, nominal plant", {"turbulence": "none", "wind_mean": 0.0, "randomize": False},
     _flying_start()),
]
POLICIES = ["nlimc@tuned", "st-smc@tuned"]


def main(argv: list[str] | None = None) -> None:
    """Run the conditions and write the table."""
    from agents.evaluate import EvalConfig, evaluate
    from agents.report import markdown_head
    from agents.stats import describe, diff_cell, mean_cell, paired_difference

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="evaluation seeds (the first N)")
    ap.add_argument("--out", default=str(ROOT / "results" / "error_budget.md"))
    ns = ap.parse_args(argv)
    t0 = time.perf_counter()
    rmse: dict[tuple[str, str], np.ndarray] = {}
    split: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    crash: dict[tuple[str, str], float] = {}
    for label, kw, opts in CONDITIONS:
        ev = evaluate(POLICIES, EvalConfig(seeds=ns.seeds, env_kwargs=kw, options=opts or None, save_logs=False,
                                           progress=False))
        for p in POLICIES:
            rows = sorted((r for r in ev.rows if r["policy"] == p), key=lambda r: r["seed"])
            rmse[(p, label)] = np.array([float(r["rmse_3d"]) for r in rows])
            split[(p, label)] = {k: np.array([float(r[k]) for r in rows]) for k in
                                 ("rmse_start", "rmse_settled", "duration")}
            crash[(p, label)] = float(np.mean([float(r["crashed"]) for r in rows]))
    wall = time.perf_counter() - t0
    lines = [*markdown_head("Error budget of the residual agents' priors",
                            f"python -m scripts.error_budget --seeds {ns.seeds}"),
             f"{ns.seeds} paired evaluation seeds per cell; {wall:.0f} s wall. The first variants remove one more "
             "disturbance from the default task each (same seeds: same reference, same draws of what is left); "
             "the flying starts begin at the reference's velocity instead of at rest (reset option `init_vel`), "
             "with everything else as in the default task, resp. in calm air on the nominal plant. "
             "Difference = variant minus default task, paired, 95 % bootstrap CI.", "",
             "| prior | condition | gym.make keywords and reset options | RMSE [m] mean [95 % CI] | "
             "minus default [m] | share of the default RMSE | crash rate |", "|---|---|---|---|---|---|---|"]
    for p in POLICIES:
        base = rmse[(p, "default task")]
        for label, kw, opts in CONDITIONS:
            r = rmse[(p, label)]
            d = describe(r)
            cell = mean_cell(d)
            if label == "default task":
                diff, share = "", "100 %"
            else:
                pd = paired_difference(r, base)
                diff = diff_cell(pd)
                share = f"{100 * float(np.mean(r)) / float(np.mean(base)):.0f} %"
            kws = ", ".join([*(f"{k}={v!r}" for k, v in kw.items()),
                             *(f"reset option {k}={v!r}" for k, v in opts.items())]) or "(none)"
            lines.append(f"| `{p}` | {label} | {kws} | {cell} | {diff} | {share} | {crash[(p, label)]:.2f} |")
    lines += ["", "Reading: the share in calm air on the nominal plant is the part of the prior's RMSE that no "
              "compensation of wind or plant error can remove; a residual that cancelled every disturbance "
              "perfectly would at best bring the prior down to about that value (it could do better only by "
              "tracking the reference itself better than the prior does in calm air). The flying starts show how "
              "much of that is the start from rest: begun at the reference's velocity, the priors lose about half "
              "(NLIMC) to three quarters (ST-SMC) of their default-task RMSE, and the wind and plant error become "
              "the larger part of what is left."]
    lines += ["", f"## When: before and after t = {SETTLE_AFTER_S:g} s", "",
              f"The same episodes split at t = {SETTLE_AFTER_S:g} s (`rmse_start`, `rmse_settled`, "
              "docs/conventions.md#metrics). Every task starts the vehicle at rest on a reference that already moves "
              "(here at 1 m/s), so the first second is a catch-up transient. Share = the start's part of the "
              "episode's squared error, n_start rmse_start^2 / (n rmse_3d^2), mean over the seeds; crashed "
              "episodes left out.", "",
              f"| prior | condition | RMSE before {SETTLE_AFTER_S:g} s [m] | RMSE from {SETTLE_AFTER_S:g} s on [m] "
              "| share of the squared error before it |", "|---|---|---|---|---|"]
    for p in POLICIES:
        for label, _, _ in CONDITIONS:
            sp, r = split[(p, label)], rmse[(p, label)]
            ok = ~np.isnan(sp["rmse_settled"])
            # Every step is ctrl_dt long, so sample counts are proportional to durations.
            n_start = np.minimum(sp["duration"], SETTLE_AFTER_S)
            share = n_start * sp["rmse_start"] ** 2 / (sp["duration"] * r ** 2)
            cells = [describe(sp[k][ok]) for k in ("rmse_start", "rmse_settled")]
            lines.append(f"| `{p}` | {label} | " + " | ".join(mean_cell(c) for c in cells)
                         + f" | {100 * float(np.mean(share[ok])):.0f} % |")
    lines += start_profile(POLICIES, ns.seeds)
    lines += ["", "Reading: most of every prior's squared error is made before the split, in the catch-up from rest, "
              "where the wind has barely acted and NLIMC already drives a rotor to its limit on about a third of "
              "the steps (ST-SMC saturates throughout); the wind and the plant error show in the "
              "settled column, the difference between the default task and calm air on the nominal plant. A "
              "residual agent that only compensated the disturbances would move the settled RMSE, and the total "
              "RMSE by a small fraction of that."]
    Path(ns.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


#: Windows of the start profile [s].
WINDOWS = [(0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, None)]


def start_profile(policies: list[str], n_seeds: int) -> list[str]:
    """Rotor saturation, tilt and error per time window of the default task (episode logs of the same seeds)."""
    from agents.policies import PolicySpec, build_policy
    from agents.rollout import rollout_batch
    from agents.seeds import eval_seeds
    from quav_gym import metrics
    from quav_gym.env import QuavWindEnv

    lines = ["", "### Rotors during the start", "",
             "The same seeds of the default task flown again with their logs: per window, the fraction of control "
             "steps with a rotor at a speed limit, the largest tilt and the peak position error (means over the "
             "seeds; crashed episodes count up to their end).", "",
             "| prior | window [s] | rotor saturation | peak tilt [deg] | peak error [m] |", "|---|---|---|---|---|"]
    env = QuavWindEnv()
    for p in policies:
        name, _, gains = p.partition("@")
        logs = rollout_batch(build_policy(PolicySpec(p, "controller", name, config={"gains": gains}), env),
                             eval_seeds(n_seeds))
        for a, b in WINDOWS:
            sat, tilt, err = [], [], []
            for log in logs:
                n = log["steps"]  # the rows of the flown steps (the log pads one more, agents.rollout)
                t = np.asarray(log["t"])[:n]
                m = (t >= a) & (t < (b if b is not None else np.inf))
                if not m.any():
                    continue
                sat.append(metrics.saturation_fraction(np.asarray(log["sat_flags"])[:n][m], kind="flags"))
                tilt.append(np.degrees(np.max(np.abs(np.asarray(log["euler"])[:n][m, :2]))))
                e = np.asarray(log["pos"])[:n] - np.asarray(log["ref_pos"])[:n]
                err.append(metrics.max_error(e[m]))
            span = f"{a:g}-{b:g}" if b is not None else f"{a:g}-end"
            lines.append(f"| `{p}` | {span} | {np.mean(sat):.2f} | {np.mean(tilt):.0f} | {np.mean(err):.3f} |")
    return lines


if __name__ == "__main__":
    main()
