"""How far could a correction that knows its episode shorten the catch-up? A clairvoyant bound for the residuals.

    python -m scripts.catchup_oracle [--seeds 9250-9269] [--evals 800] [--bound 2] [--agent RUN] [--jobs 1]

The best ARS agents shorten tuned NLIMC's catch-up from rest by about 16 % and the whole episode by about 14 %, and
a correction in time that is the same for every episode, learned alone, shortens the catch-up by 13.5 %
(docs/tasks.md#random-search-ars). How much more is there for a residual that adapts to its episode? This script
fits :mod:`scripts.catchup_feedforward`'s correction (knots every 0.1 s over the first second on the three axes of
NLIMC's virtual acceleration, within +-``--bound`` m/s^2, the agents' box) to **each episode on its own**, by
Powell's method on the squared position error over [0, 2 s), knowing that episode's plant, wind and turbulence,
and flies the whole 20-s episode with it. No policy can know this much, so what it gains is about as much as any
residual of that form and bound on NLIMC can gain on that episode (Powell's method finds a good fit, not
necessarily the best).

``--knows plant`` fits each seed's episode in calm air instead (the same plant: the env draws plant, wind and
turbulence from separate streams) and ``--knows wind`` on the nominal plant (the same wind and turbulence); either
fit is then flown on the real episode. What each gains splits the clairvoyant bound between adapting to the plant
and adapting to the wind.

The seeds are training seeds, 9250..9269 by default: ARS draws its episodes from 0..8999, the agents are chosen on
9000..9049 and their tails are read on 9050..9249, so no agent has flown these. With ``--agent`` the agent flies
them too, for comparison. Per seed and on average (paired, 95 % bootstrap CI): NLIMC's RMSE
before t = 2 s and over the whole episode, the clairvoyant fit's, and the agent's.

Writes ``--out`` (default ``results/catchup_oracle.md``).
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

from scripts.catchup_feedforward import fly_many, knots_times, optimise  # noqa: E402

PRIOR = "nlimc@tuned"
#: What a fit knows of its episode: gym.make keywords of the episodes it is fitted on (``--knows``).
KNOWS: dict[str, dict[str, Any]] = {"all": {}, "plant": {"turbulence": "none", "wind_mean": 0.0},
                                    "wind": {"randomize": False}}


def clairvoyant(seed: int, evals: int, bound: float, knows: str = "all") -> dict[str, Any]:
    """The fit to one episode (knowing what ``knows`` says) and the scores of the whole episode without and with it."""
    knots, before, after = optimise(evals, [seed], bound=bound, fit_kwargs=KNOWS[knows])
    base, fitted = (fly_many(x, {}, [seed], bound)[0] for x in (np.zeros_like(knots), knots))
    return {"seed": seed, "knots": knots, "fit_before": before, "fit_after": after, "nlimc": base, "fit": fitted}


def agent_scores(run: Path, seeds: list[int], jobs: int) -> dict[int, dict[str, float]]:
    """The agent's RMSE over the episode and before t = 2 s on each seed."""
    from agents.evaluate import EvalConfig, evaluate, load_agent

    spec = dataclasses.replace(load_agent(run), name="agent")
    ev = evaluate([spec], EvalConfig(seeds=seeds, allow_train_seeds=True, jobs=jobs, save_logs=False,
                                     progress=False))
    return {int(r["seed"]): {"rmse": float(r["rmse_3d"]), "start": float(r["rmse_start"]),
                             "crashed": float(r["crashed"])} for r in ev.rows}


def main(argv: list[str] | None = None) -> None:
    """Fit each episode, fly it, write the table."""
    from agents.report import markdown_head
    from agents.stats import paired_difference
    from agents.tune import parse_seeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="9250-9269", help="training seeds, each fitted on its own (0..9999 only)")
    ap.add_argument("--evals", type=int, default=800, help="Powell's budget of 2-s episodes per seed")
    ap.add_argument("--bound", type=float, default=2.0, help="bound of the correction per axis [m/s^2]")
    ap.add_argument("--agent", type=Path, default=None, help="a run folder to fly on the same seeds")
    ap.add_argument("--knows", choices=list(KNOWS), default="all",
                    help="what each fit knows of its episode: all, its plant (fitted in calm air) or its wind "
                         "(fitted on the nominal plant)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "catchup_oracle.md")
    ns = ap.parse_args(argv)
    try:
        seeds = list(parse_seeds(ns.seeds, "seeds"))
    except ValueError as exc:
        ap.error(f"--{exc}")
    if not 0.0 < ns.bound <= 6.0:
        ap.error(f"--bound must lie in (0, 6] m/s^2, got {ns.bound!r}")
    if ns.evals < 1:
        ap.error(f"--evals must be a positive number of episodes, got {ns.evals}")
    if ns.agent is not None and not (ns.agent / "model.zip").is_file():
        ap.error(f"--agent: {ns.agent} is not a finished run folder (config.yml and model.zip)")
    t0 = time.perf_counter()
    fits = [clairvoyant(s, ns.evals, ns.bound, ns.knows) for s in seeds]
    agent = agent_scores(ns.agent, seeds, ns.jobs) if ns.agent is not None else {}
    wall = time.perf_counter() - t0
    keys = ("rmse", "start", "crashed")
    cols = {"NLIMC": {k: np.array([f["nlimc"][k] for f in fits], float) for k in keys},
            "clairvoyant fit": {k: np.array([f["fit"][k] for f in fits], float) for k in keys}}
    if agent:
        cols[f"agent `{ns.agent.name}`"] = {k: np.array([agent[s][k] for s in seeds]) for k in keys}
    cmd = " ".join(["python -m scripts.catchup_oracle", *(sys.argv[1:] if argv is None else argv)])
    lines = [*markdown_head("A clairvoyant correction of the catch-up: what a residual could gain per episode", cmd),
             (__doc__ or "").split("\n\n", 2)[2].rsplit("\n\n", 1)[0].replace("\n", " "), "",
             f"{len(seeds)} seeds, {3 * knots_times().size} knots within +-{ns.bound:g} m/s^2, at most {ns.evals} "
             f"episodes per fit, each fit knowing {'its whole episode' if ns.knows == 'all' else 'its ' + ns.knows}; "
             f"{wall:.0f} s wall.", "",
             "| policy | RMSE before 2 s [m] | vs NLIMC [95 % CI] | relative | RMSE, whole episode [m] | vs NLIMC "
             "[95 % CI] | relative | crash |", "|---|---|---|---|---|---|---|---|"]
    base = cols["NLIMC"]
    for name, c in cols.items():
        cells = []
        for k in ("start", "rmse"):
            d = paired_difference(c[k], base[k])
            cells += [f"{c[k].mean():.4f}", "" if name == "NLIMC" else
                      f"{d['diff_mean']:+.4f} [{d['diff_lo']:+.4f}, {d['diff_hi']:+.4f}]",
                      "" if name == "NLIMC" else f"{100 * (c[k].mean() / base[k].mean() - 1):+.1f} %"]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {c['crashed'].mean():.2f} |")
    lines += ["", "Per seed (RMSE before 2 s, then over the whole episode) [m]:", "",
              "| seed | NLIMC | clairvoyant | " + ("agent | " if agent else "") + "NLIMC, whole | clairvoyant, whole |"
              + (" agent, whole |" if agent else ""),
              "|---|---|---|" + ("---|" if agent else "") + "---|---|" + ("---|" if agent else "")]
    for f in fits:
        s = f["seed"]
        a = agent.get(s)
        lines.append(f"| {s} | {f['nlimc']['start']:.4f} | {f['fit']['start']:.4f} | "
                     + (f"{a['start']:.4f} | " if a else "") + f"{f['nlimc']['rmse']:.4f} | {f['fit']['rmse']:.4f} |"
                     + (f" {a['rmse']:.4f} |" if a else ""))
    ns.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {ns.out}")


if __name__ == "__main__":
    main()
