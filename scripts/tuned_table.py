"""Print the table of the committed tuned gain sets (docs/controllers.md#tuning) from their provenance.

``python -m scripts.tuned_table`` reads ``baselines/tuned/<id>.json`` for every registry id and prints one
Markdown row per id: study, seeds, trials, the objective J and its terms on the study's own seeds, and what a
refinement started from.
"""

from __future__ import annotations

import json
from pathlib import Path

import baselines
from baselines import gains


def main() -> None:
    """Print the table."""
    folder = gains.tuned_dir()
    print("| id | study | seeds | trials (complete + pruned) | J | RMSE [m] | crash rate | torque TV [N m/s] | note |")
    print("|---|---|---|---|---|---|---|---|---|")
    for cid in baselines.names():
        p = json.loads((Path(folder) / f"{cid}.json").read_text())["provenance"]
        t = p["best_terms"]
        note = ""
        if p.get("warm_start"):
            w = p["warm_start"]
            note = f"refines `{w['study']}` (seeds {w['seeds']}, J {w['best_value']:.4f})"
            if p.get("refine_factor"):
                note += f", neighbourhood x{p['refine_factor']:g}"
            if p["best_trial"] == 0 and p.get("refine_factor"):
                note += "; kept (best = warm start)"
        print(f"| `{cid}` | `{p['study']}` | {p['seeds']} | {p['trials']} + {p['pruned']} | {p['best_value']:.4f} | "
              f"{t['rmse']:.4f} | {t['crash_rate']:.4f} | {t['tv_torque']:.2f} | {note} |")


if __name__ == "__main__":
    main()
