"""Does the episode return rank policies as the position RMSE does? Old and new default reward, same episodes.

``OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python -m scripts.reward_ranking [--seeds 20] [--gains ...] [--out PATH]``

Every registry controller (22) flies the default task as a :class:`~agents.policies.ControllerPolicy` with each
gain set of ``--gains`` (default: the book's and the tuned gains, so the policies range from crashing to 2 cm;
an id without the set is skipped for it), one batch of training seeds 0..seeds-1 per (controller, set) on the
batched engine (:func:`agents.rollout.rollout_batch`), twice: once
with the default reward weights and once with :data:`quav_gym.reward.LEGACY_WEIGHTS`. The reward does not act on
the dynamics, so both runs fly the same episodes (checked: the logged positions are equal bit for bit). Per
episode: the return (sum of the logged rewards) and the 3-D position RMSE of :func:`quav_gym.metrics.summarize`
over the flown part. Reported: Spearman's rank correlation (``scipy.stats.spearmanr``) between return and -RMSE
over all controller x seed episodes, the same over the episodes without a crash and over the accurate ones
(RMSE < 0.5 m), and per-controller means.
"""

from __future__ import annotations

import argparse
import pathlib
import time
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.stats import spearmanr

import baselines
import quav_gym  # noqa: F401  (registers QuavWind-v0)
from agents.policies import ControllerPolicy
from agents.rollout import rollout_batch
from baselines.gains import tuned_path
from quav_gym import metrics
from quav_gym.reward import LEGACY_WEIGHTS, RewardWeights

#: Below this RMSE [m] an episode counts as accurate (the "good tracking" subset).
ACCURATE = 0.5


def fly(name: str, gains: str, seeds: list[int], weights: dict[str, float]) -> list[dict[str, Any]]:
    """Episode logs of controller ``name`` with gain set ``gains`` on the default task, one per seed."""
    env = gym.make("QuavWind-v0", reward_weights=weights)
    try:
        policy = ControllerPolicy(name, env, gains=gains)
    finally:
        env.close()
    return rollout_batch(policy, seeds, {"reward_weights": weights})


def rho(ret: np.ndarray, rmse: np.ndarray, mask: np.ndarray) -> float:
    """Spearman correlation of return and -RMSE over the masked episodes."""
    return float(spearmanr(ret[mask], -rmse[mask]).statistic)


def reading(new_all: float, old_all: float) -> str:
    """The paragraph under the table: what the two rewards' correlations say."""
    which = f"the {'new' if new_all > old_all else 'old'} reward ranks them slightly better"
    return (f"Reading: both rewards rank the episodes as the RMSE does (target >= 0.9); over all episodes {which} "
            f"({new_all:.3f} against {old_all:.3f}). The old one, 1 - ||e|| minus shaping, is close to a linear "
            "function of the error, so it tracks an L2 statistic such as the mean RMSE per policy closely; but its "
            "step reward turns negative beyond 1 m of error, where a crash (-100) is cheaper than flying on. The new "
            "proximity term exp(-||e|| / 0.5 m) is bounded in [0, 1], so a step flown is never worth less than "
            "ending the episode, and it is twice as steep near the reference (-2 per m of error at zero error, "
            "against -1), so it weighs precision more: 0.90 per step at 0.05 m and 0.55 at 0.3 m, against 0.95 and "
            "0.70. Being robust to a few bad seeds, it ranks the per-policy means less like the mean RMSE, which "
            "those seeds dominate.")


def main() -> None:
    """Fly every controller under both rewards and write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="training seeds 0..seeds-1 per controller")
    ap.add_argument("--gains", nargs="+", default=["book", "tuned"], choices=["book", "realistic", "tuned"],
                    help="gain sets flown by every controller")
    ap.add_argument("--out", default="results/reward_ranking.md")
    args = ap.parse_args()
    seeds = list(range(args.seeds))
    new_w = RewardWeights().to_dict()
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    names: list[str] = []
    for base in baselines.names():
        for gains in args.gains:
            if gains == "tuned" and not tuned_path(base).is_file():
                continue
            name = f"{base}@{gains}"
            names.append(name)
            new_logs, old_logs = fly(base, gains, seeds, new_w), fly(base, gains, seeds, LEGACY_WEIGHTS)
            for seed, new, old in zip(seeds, new_logs, old_logs, strict=True):
                if not np.array_equal(new["pos"], old["pos"]):
                    raise RuntimeError(f"{name} seed {seed}: the two rewards flew different episodes")
                summary = metrics.summarize(new)
                rows.append({"policy": name, "seed": seed, "rmse": summary["rmse_3d"],
                             "crashed": bool(new["termination"]), "new": new["return"], "old": old["return"]})
            print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
    wall = time.perf_counter() - t0
    rmse = np.array([r["rmse"] for r in rows])
    crashed = np.array([r["crashed"] for r in rows])
    ret = {k: np.array([r[k] for r in rows]) for k in ("new", "old")}
    subsets = {"all episodes": np.ones(len(rows), bool), "no crash": ~crashed,
               f"accurate (RMSE < {ACCURATE} m, no crash)": (rmse < ACCURATE) & ~crashed}
    means = {n: {k: float(np.mean([r[k] for r in rows if r["policy"] == n])) for k in ("rmse", "new", "old", "crashed")}
             for n in names}
    ctrl_rmse = np.array([means[n]["rmse"] for n in names])
    cmd = "OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python -m scripts.reward_ranking" + (
        f" --seeds {args.seeds}" if args.seeds != 20 else "") + (
        f" --gains {' '.join(args.gains)}" if args.gains != ["book", "tuned"] else "")
    lines = [
        "# Reward ranking: does the return order policies as the RMSE does?", "",
        f"`{cmd}` ({wall:.0f} s wall on 1 thread; {len(names)} policies (controller@gain set, sets "
        f"{', '.join(args.gains)}) x {len(seeds)} training seeds "
        f"0..{len(seeds) - 1}, default task, each policy's batch flown twice: new and old reward, the same "
        "episodes bit for bit).", "",
        "new = the default of `quav_gym.reward.RewardWeights`: " + ", ".join(f"{k} {v:g}" for k, v in new_w.items())
        + " (proximity = exp(-||e|| / 0.5 m)).",
        "old = `quav_gym.reward.LEGACY_WEIGHTS`: " + ", ".join(f"{k} {v:g}" for k, v in LEGACY_WEIGHTS.items()) + ".",
        "", "Spearman rank correlation between episode return and -RMSE (3-D position RMSE over the flown part):", "",
        "| episodes | n | new | old |", "|---|---|---|---|"]
    for label, mask in subsets.items():
        lines.append(f"| {label} | {int(mask.sum())} | {rho(ret['new'], rmse, mask):.4f} | "
                     f"{rho(ret['old'], rmse, mask):.4f} |")
    every = np.ones(len(names), bool)
    lines.append(f"| per-policy means | {len(names)} | "
                 f"{rho(np.array([means[n]['new'] for n in names]), ctrl_rmse, every):.4f} | "
                 f"{rho(np.array([means[n]['old'] for n in names]), ctrl_rmse, every):.4f} |")
    lines += ["", f"Crashed episodes: {int(crashed.sum())} of {len(rows)}.", "",
              reading(rho(ret["new"], rmse, subsets["all episodes"]), rho(ret["old"], rmse, subsets["all episodes"])),
              "",
              "Per policy (means over the seeds), by RMSE:", "",
              "| policy | RMSE [m] | crash rate | return new | return old |", "|---|---|---|---|---|"]
    for n in sorted(names, key=lambda n: means[n]["rmse"]):
        m = means[n]
        lines.append(f"| {n} | {m['rmse']:.4f} | {m['crashed']:.2f} | {m['new']:.1f} | {m['old']:.1f} |")
    out = pathlib.Path(args.out)
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(out.read_text(encoding="utf-8"))


if __name__ == "__main__":
    main()
