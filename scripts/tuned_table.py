"""Print the table of the committed tuned gain sets (docs/controllers.md#tuning) from their provenance.

``python -m scripts.tuned_table`` reads ``baselines/tuned/<id>.json`` for every registry id and prints one
Markdown row per id: study, seeds, trials, the objective J and its terms on the study's own seeds, and what a
refinement started from.
"""

from __future__ import annotations

import json
from pathlib import Path

import baselines
from agents.tune import parse_seeds
from baselines import gains


def seeds_cell(text: str) -> str:
    """A study's seed list as a table cell: itself when short, else its count and its first run."""
    if len(text) <= 24:
        return text
    return f"{len(parse_seeds(text))} seeds ({text.split(',')[0]}, ...)"


def main() -> None:
    """Print the table."""
    folder = gains.tuned_dir()
    print("| id | study | seeds | trials (complete + pruned) | J | RMSE [m] | crash rate | torque TV [N m/s] | "
          "tail peak [m] | note |")
    print("|---|---|---|---|---|---|---|---|---|---|")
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
        if "worst" in p["objective"]:  # the tail term is part of J (docs/controllers.md#tuning)
            note += ("; " if note else "") + "J has the tail term"
        tail = f"{t['tail_peak']:.2f}" if t.get("tail_peak") is not None else ""
        print(f"| `{cid}` | `{p['study']}` | {seeds_cell(str(p['seeds']))} | {p['trials']} + {p['pruned']} | "
              f"{p['best_value']:.4f} | {t['rmse']:.4f} | {t['crash_rate']:.4f} | {t['tv_torque']:.2f} | {tail} | "
              f"{note} |")


if __name__ == "__main__":
    main()
