"""Crash rates of the tuned sets on the seeds they were tuned on against the other training seeds.

``python -m scripts.soak_holdout`` reads the crashed seeds of ``results/soak.md`` (10,000 default-task episodes
per controller on training seeds 0..9999, ``python -m scripts.soak``) and each tuned file's provenance seeds,
and writes ``results/soak_holdout.md``: a set that was refined to stop crashing on its tuning seeds but still
crashes elsewhere has learned those seeds, not robustness.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import baselines
from agents.report import markdown_head
from agents.tune import parse_seeds
from baselines import gains
from scripts.tuned_table import seeds_cell

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    """Write the table."""
    soak = (ROOT / "results" / "soak.md").read_text()
    m = re.search(r"(\d+) episodes per controller on training seeds 0\.\.(\d+)", soak)
    if m is None:
        raise SystemExit("results/soak.md does not say how many episodes it flew")
    n = int(m.group(1))
    crashed: dict[str, list[int]] = {}
    for line in soak.splitlines():
        hit = re.match(r"\* ([a-z0-9-]+): ([0-9, ]+)$", line)
        if hit:
            crashed[hit.group(1)] = [int(x) for x in hit.group(2).split(", ")]
    lines = [*markdown_head("Tuned sets: crashes on their tuning seeds and on the other training seeds",
                            "python -m scripts.soak_holdout"),
             f"From `results/soak.md` ({n} episodes per controller on training seeds 0..{n - 1}) and the seeds in "
             "each tuned file's provenance (docs/controllers.md#tuning).", "",
             "A long seed list is shown as its count and first run; `python -m scripts.light_seeds` prints the 939 "
             "seeds of the pass-4 studies (the lightest vehicles below seed 5000, plus 0-499), so for those sets "
             "the other seeds are every seed from 5000 on and the heavier vehicles below it.", "",
             "| controller | tuned on seeds | crashes on them | per 1000 | crashes on the other seeds | per 1000 |",
             "|---|---|---|---|---|---|"]
    for cid in baselines.names():
        prov = json.loads((Path(gains.tuned_dir()) / f"{cid}.json").read_text())["provenance"]
        tuned = {s for s in parse_seeds(str(prov["seeds"])) if s < n}
        c = crashed.get(cid, [])
        a = sum(1 for s in c if s in tuned)
        b = len(c) - a
        rest = n - len(tuned)
        lines.append(f"| {cid} | {seeds_cell(str(prov['seeds']))} | {a} / {len(tuned)} | "
                     f"{1000 * a / max(len(tuned), 1):.1f} | {b} / {rest} | {1000 * b / max(rest, 1):.1f} |")
    out = ROOT / "results" / "soak_holdout.md"
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
