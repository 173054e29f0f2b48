"""Each registry controller on its own chapter's book scenario: position RMSE, max error, torque TV, crash.

``python scripts/book_scenarios.py [--seeds 1] [--jobs 2] [--out results/book_scenarios.md]``

Book scenarios run the ``book`` preset at ctrl_dt = sim_dt = 1 ms with the scenario's controller options
(``Scenario.controller_config``, e.g. the Ch. 4 gain sets of the comparators). In the Ch. 7 scenarios x and y are
free by design (the book controls z and attitude only), so read ``rmse_z`` there, not the 3-D RMSE.
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

from agents import evaluate as ev

#: Controller -> the book scenario of its chapter that exercises it.
OWN_SCENARIO = {
    "ismc": "ch3-s2", "st-pid-ismc": "ch3-s2", "nsmc": "ch3-s3", "mstftsmc": "ch3-s3", "st-smc": "ch3-s3",
    "b-itsmc": "ch4-s1", "smc": "ch4-s1", "b-smc": "ch4-s1", "agnsmc": "ch4-s2",
    "ab-abftsmc": "ch5-s2-plus", "smc2": "ch5-s2-plus", "ib-smc": "ch5-s2-plus",
    "ranftsmc": "ch6-s2", "nftsmc": "ch6-s2", "fl": "ch6-s2", "gtvsmc": "ch7-s1", "ragtvsmc": "ch7-s1",
    "fo-st-pid-smc": "ch8-s1", "nlimc": "ch8-s1", "fo-bsmc": "ch8-s1", "fogsmc": "ch9-s2", "afonftsmc": "ch10-s1",
}


def main() -> None:
    """Run every controller on its scenario and write the Markdown table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="results/book_scenarios.md")
    args = ap.parse_args()
    lines = ["# Each controller on its chapter's book scenario", "",
             f"book preset, 1 ms control, {args.seeds} evaluation seed(s) (first of EVAL_SEEDS); TV = total "
             "variation per second of the torques. Command: `python scripts/book_scenarios.py`.", "",
             "| controller | scenario | RMSE 3-D [m] | RMSE x / y / z [m] | max err [m] | TV u2 / u3 / u4 [N m/s] | "
             "crash |", "|---|---|---|---|---|---|---|"]
    by_scenario: dict[str, list[str]] = {}
    for cid, sc in OWN_SCENARIO.items():
        by_scenario.setdefault(sc, []).append(cid)
    results = {}
    for sc, cids in by_scenario.items():
        res = ev.evaluate(cids, ev.EvalConfig(scenario=sc, seeds=args.seeds, jobs=args.jobs, save_logs=False,
                                                progress=False, n_boot=10))
        for cid in cids:
            rows = [r for r in res.rows if r["policy"] == cid]
            results[cid] = (sc, {k: float(np.mean([r[k] for r in rows])) for k in
                                 ("rmse_3d", "rmse_x", "rmse_y", "rmse_z", "max_err_3d", "tv_u2", "tv_u3", "tv_u4",
                                  "crashed")})
        print(f"{sc} done", flush=True)
    for cid in OWN_SCENARIO:
        sc, m = results[cid]
        lines.append(f"| {cid} | {sc} | {m['rmse_3d']:.3f} | {m['rmse_x']:.3f} / {m['rmse_y']:.3f} / "
                     f"{m['rmse_z']:.3f} | {m['max_err_3d']:.2f} | {m['tv_u2']:.2f} / {m['tv_u3']:.2f} / "
                     f"{m['tv_u4']:.2f} | {m['crashed']:.0%} |")
    text = "\n".join(lines) + "\n"
    pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
