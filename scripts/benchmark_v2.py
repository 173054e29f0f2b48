"""Benchmark v2: every controller with the book's and the tuned gains on the default task, paired by seed.

``python -m scripts.benchmark_v2 [--seeds 100] [--controllers all] [--sets book tuned] [--jobs 2]
[--sweep-top 3] [--sweep-seeds 20] [--out results/benchmark_v2]``

1. **Evaluation** (:func:`agents.evaluate.evaluate`, batched on the engine): every controller x gain set
   (policies ``<id>@book``, ``<id>@tuned``, docs/controllers.md#tuning) on the same N evaluation seeds
   (default 100: 10000..10099) of the default task. Ids without a tuned file are flown with the other sets only
   and listed as such; nothing falls back silently.
2. **Tables** (statistics of :mod:`agents.stats`): per controller and set the 3-D position RMSE [m] (mean, IQM,
   95 % bootstrap CIs), the crash rate, the torque total variation per second [N m/s] (``tv_u2 + tv_u3 +
   tv_u4``, the chattering term of the tuning objective) and the rotor saturation fraction [-] (steps where the
   allocation limited a rotor, ``sat_frac``); the paired difference of each set against the first one
   (``tuned - book``) per controller, seed by seed, with its bootstrap CI.
3. **Figures** (:mod:`agents.report`): ``pareto.png`` (mean RMSE against mean torque TV/s, one marker per
   controller and set, the non-dominated front drawn) and ``rmse_box.png`` (RMSE per episode).
4. **Robustness sweep** (:func:`agents.sweep.sweep`) of the ``--sweep-top`` tuned controllers with the lowest
   benchmark mean RMSE (a reporting choice: the ranking uses the evaluation seeds, the gains never saw them):
   mean wind 0-12 m/s, turbulence none/mil/light/moderate/severe, mass and inertia factor 0.6-1.5, one factor
   at a time around 4.5 m/s with the task's "mil" turbulence on the nominal plant; folder ``sweep/``.

Outputs (``--out``): ``benchmark.md`` (command, headline, tables), ``controllers.csv`` (one row per controller
x set), ``paired.csv`` (one row per controller x metric), ``headline.json``, ``pareto.png``, ``rmse_box.png``,
``eval/`` (the evaluation's ``episodes.csv``, ``summary.md``...), ``sweep/`` (``sweep.md``, ``sweep.png``,
CSVs; ``sweep.md`` starts with the command too).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

import baselines
from agents.evaluate import BATCH_SIZE, EvalConfig, evaluate, parse_policy
from agents.report import markdown_head, plot_metric_box, pyplot, save_figure
from agents.runio import fmt, write_csv
from agents.stats import paired_difference, summary_stats
from agents.sweep import SweepGrid, sweep
from baselines import gains as gainsets

#: Per-episode metrics of the tables, with their units ("tv_torque" is added to the evaluation's rows here).
METRICS: dict[str, str] = {"rmse_3d": "m", "crashed": "-", "tv_torque": "N m/s", "sat_frac": "-"}
#: The sweep's grid: the default task's turbulence is "mil" (W20 = the mean wind), so it is the base condition
#: and the in-distribution level; the named severities and "none" bracket it.
SWEEP_GRID = SweepGrid(turbulence=("none", "mil", "light", "moderate", "severe"), base_turbulence="mil",
                       in_turbulence=("mil",))


def policy_name(controller: str, gain_set: str) -> str:
    """The policy label of one controller and gain set (the ``id@set`` spec of :func:`parse_policy`)."""
    return f"{controller}@{gain_set}"


def tuned_ids(controllers: Sequence[str]) -> list[str]:
    """The ids among ``controllers`` that have a tuned gain file (:func:`baselines.gains.tuned_path`)."""
    return [c for c in controllers if gainsets.tuned_path(c).is_file()]


def add_torque_tv(rows: Sequence[dict[str, Any]]) -> None:
    """Add ``tv_torque`` = tv_u2 + tv_u3 + tv_u4 [N m/s] to every row (NaN stays NaN: an episode that raised)."""
    for r in rows:
        r["tv_torque"] = float(r["tv_u2"]) + float(r["tv_u3"]) + float(r["tv_u4"])


def controller_table(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str], sets: Sequence[str],
                     n_boot: int, boot_seed: int) -> list[dict[str, Any]]:
    """One row per flown controller x set: mean, CI, IQM and its CI of every metric of :data:`METRICS`."""
    stats = summary_stats(rows, list(METRICS), None, n_boot, boot_seed)
    idx = {(s["policy"], s["metric"]): s for s in stats}
    out = []
    for c in controllers:
        for g in sets:
            p = policy_name(c, g)
            if (p, "rmse_3d") not in idx:
                continue  # not flown (no tuned file)
            entry: dict[str, Any] = {"controller": c, "gains": g, "n": int(idx[(p, "rmse_3d")]["n"])}
            for m in METRICS:
                s = idx[(p, m)]
                entry.update({f"{m}_{k}": s[k] for k in ("mean", "mean_lo", "mean_hi", "iqm", "iqm_lo", "iqm_hi")})
            out.append(entry)
    return out


def paired_table(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str], sets: Sequence[str],
                 n_boot: int, boot_seed: int) -> list[dict[str, Any]]:
    """Per controller, set (after the first) and metric: the paired difference ``set - sets[0]`` over seeds."""
    by: dict[str, dict[int, Mapping[str, Any]]] = {}
    for r in rows:
        by.setdefault(str(r["policy"]), {})[int(r["seed"])] = r
    out = []
    for c in controllers:
        ref = by.get(policy_name(c, sets[0]))
        for g in sets[1:]:
            other = by.get(policy_name(c, g))
            if ref is None or other is None:
                continue
            seeds = sorted(set(ref) & set(other))
            for m in METRICS:
                x = np.array([float(other[s][m]) for s in seeds])
                x0 = np.array([float(ref[s][m]) for s in seeds])
                d = paired_difference(x, x0, n_boot, boot_seed)
                out.append({"controller": c, "gains": g, "reference": sets[0], "metric": m, **d})
    return out


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the non-dominated points (both coordinates minimised), sorted by the first coordinate.

    A point is dominated when another is no worse in both and better in one; non-finite points are left out.
    """
    ok = [i for i, (x, y) in enumerate(points) if math.isfinite(x) and math.isfinite(y)]
    front = [i for i in ok if not any(points[j][0] <= points[i][0] and points[j][1] <= points[i][1]
                                      and points[j] != points[i] for j in ok)]
    return sorted(front, key=lambda i: points[i])


def plot_pareto(table: Sequence[Mapping[str, Any]], path: str | pathlib.Path, title: str = "") -> pathlib.Path:
    """The Pareto figure: mean RMSE [m] (x) against mean torque TV [N m/s] (y), both on log axes.

    Markers: o = book, ^ = tuned (other sets: s); one colour per controller, a grey line joining a controller's
    sets, the Pareto front (:func:`pareto_front`) dashed in black.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 7.5))
    cmap = plt.get_cmap("tab20")
    controllers = list(dict.fromkeys(str(r["controller"]) for r in table))
    markers = {"book": "o", "tuned": "^"}
    pts = [(float(r["rmse_3d_mean"]), float(r["tv_torque_mean"])) for r in table]
    for k, c in enumerate(controllers):
        color = cmap(k % 20) if k < 20 else ("k" if k == 20 else "0.5")
        mine = [(i, r) for i, r in enumerate(table) if r["controller"] == c]
        if len(mine) > 1:
            ax.plot([pts[i][0] for i, _ in mine], [pts[i][1] for i, _ in mine], "-", color="0.75", lw=0.8, zorder=1)
        for i, r in mine:
            ax.plot(*pts[i], markers.get(str(r["gains"]), "s"), color=color, ms=7, zorder=3,
                    label=c if i == mine[0][0] else None)
            if r["gains"] == "tuned" or len(mine) == 1:
                ax.annotate(c, pts[i], fontsize=6.5, xytext=(3, 3), textcoords="offset points")
    front = pareto_front(pts)
    if front:
        ax.step([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", where="post", lw=1.2, zorder=2,
                label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("RMSE 3-D [m], mean over seeds (log)")
    ax.set_ylabel("torque TV [N m/s], mean over seeds (log)")
    ax.set_title(title or "Accuracy against chattering (o: book gains, ^: tuned gains)")
    ax.legend(fontsize=6.5, ncol=2, loc="upper right")
    fig.tight_layout()
    return save_figure(fig, path)


def headline(table: Sequence[Mapping[str, Any]], paired: Sequence[Mapping[str, Any]], controllers: Sequence[str],
             untuned: Sequence[str], seeds: Sequence[int]) -> dict[str, Any]:
    """The numbers README can quote: never-crash count (tuned), best tuned mean RMSE with CI, tuned - book."""
    tuned = [r for r in table if r["gains"] == "tuned"]
    never = sorted(str(r["controller"]) for r in tuned if r["crashed_mean"] == 0.0)
    best = min(tuned, key=lambda r: r["rmse_3d_mean"]) if tuned else None
    diffs = {str(p["controller"]): {k: p[k] for k in ("diff_mean", "diff_lo", "diff_hi", "wins", "n")}
             for p in paired if p["metric"] == "rmse_3d" and p["gains"] == "tuned" and p["reference"] == "book"}
    return {"controllers": len(controllers), "tuned": len(tuned), "untuned": list(untuned), "seeds": len(seeds),
            "never_crash_tuned": never,
            "best_tuned": None if best is None else {
                "controller": best["controller"], "rmse_mean": best["rmse_3d_mean"],
                "rmse_lo": best["rmse_3d_mean_lo"], "rmse_hi": best["rmse_3d_mean_hi"]},
            "rmse_tuned_minus_book": diffs}


def benchmark_markdown(command: str, table: Sequence[Mapping[str, Any]], paired: Sequence[Mapping[str, Any]],
                       head: Mapping[str, Any], seeds: Sequence[int], sets: Sequence[str], wall_s: float,
                       sweep_md: str | None, sweep_policies: Sequence[str]) -> str:
    """The text of ``benchmark.md``."""
    lines = markdown_head("Benchmark v2: book vs tuned gains on the default task", command)
    lines += [f"Default task (`QuavWind-v0`, scenario `default`: helix, 3-6 m/s wind with its MIL-F-8785C "
              f"turbulence, plant randomised by +-30 %), {len(seeds)} evaluation seeds {seeds[0]}..{seeds[-1]}, "
              f"the same for every policy (paired). Gain sets: {', '.join(sets)} (docs/controllers.md#tuning). "
              "CIs: 95 % percentile bootstrap over seeds. RMSE of a crashed episode covers the part flown. "
              f"Wall time {wall_s:.0f} s.", ""]
    n, nt = head["controllers"], head["tuned"]
    lines += ["## Headline", ""]
    lines.append(f"* **{len(head['never_crash_tuned'])} of {n}** controllers never crash with tuned gains on the "
                 f"{len(seeds)} seeds" + (f" ({nt} have tuned gains)" if nt != n else "") + ": "
                 + (", ".join(head["never_crash_tuned"]) or "none") + ".")
    b = head["best_tuned"]
    if b is not None:
        lines.append(f"* Best tuned mean RMSE: **{b['controller']} {fmt(b['rmse_mean'])} m** "
                     f"[{fmt(b['rmse_lo'])}, {fmt(b['rmse_hi'])}].")
    if head["untuned"]:
        lines.append(f"* No tuned gains (book only): {', '.join(head['untuned'])}.")
    d = head["rmse_tuned_minus_book"]
    if d:
        better = sorted(c for c, v in d.items() if v["diff_hi"] < 0)
        worse = sorted(c for c, v in d.items() if v["diff_lo"] > 0)
        lines.append(f"* Tuned - book RMSE, CI below zero for {len(better)} of {len(d)}"
                     + (f"; above zero for {', '.join(worse)}" if worse else "") + ":")
        lines.append("  " + "; ".join(f"{c} {fmt(v['diff_mean'], 3)} [{fmt(v['diff_lo'], 3)}, "
                                      f"{fmt(v['diff_hi'], 3)}] m" for c, v in sorted(d.items())) + ".")
    lines += ["", "![pareto](pareto.png)", "", "## Per controller and gain set", "",
              "| controller | gains | RMSE [m] mean [95 % CI] | RMSE IQM [95 % CI] | crash rate [95 % CI] | "
              "torque TV [N m/s] mean [95 % CI] | rotor sat. frac. mean [95 % CI] | n |",
              "|---|---|---|---|---|---|---|---|"]

    def ci(r: Mapping[str, Any], m: str, digits: int = 4) -> str:
        return f"{fmt(r[m + '_mean'], digits)} [{fmt(r[m + '_mean_lo'], digits)}, {fmt(r[m + '_mean_hi'], digits)}]"

    for r in sorted(table, key=lambda r: (r["gains"] != "tuned", r["crashed_mean"], r["rmse_3d_mean"])):
        lines.append(f"| {r['controller']} | {r['gains']} | {ci(r, 'rmse_3d')} | {fmt(r['rmse_3d_iqm'])} "
                     f"[{fmt(r['rmse_3d_iqm_lo'])}, {fmt(r['rmse_3d_iqm_hi'])}] | {ci(r, 'crashed', 2)} | "
                     f"{ci(r, 'tv_torque', 3)} | {ci(r, 'sat_frac', 3)} | {r['n']} |")
    lines += ["", "Sorted: tuned first, then by crash rate and mean RMSE.", ""]
    if paired:
        ref = paired[0]["reference"]
        lines += [f"## Paired differences against `{ref}` (per seed, set - {ref})", "",
                  "Negative is lower (better for every metric here). `wins` = seeds where the set's RMSE is lower.",
                  "", "| controller | gains | " + " | ".join(f"Δ {m} [{u}] [95 % CI]" for m, u in METRICS.items())
                  + " | wins (RMSE) |", "|---" * (len(METRICS) + 3) + "|"]
        keys = list(dict.fromkeys((p["controller"], p["gains"]) for p in paired))
        idx = {(p["controller"], p["gains"], p["metric"]): p for p in paired}
        for c, g in keys:
            cells = [f"{fmt(idx[(c, g, m)]['diff_mean'], 3)} [{fmt(idx[(c, g, m)]['diff_lo'], 3)}, "
                     f"{fmt(idx[(c, g, m)]['diff_hi'], 3)}]" for m in METRICS]
            r = idx[(c, g, "rmse_3d")]
            lines.append(f"| {c} | {g} | " + " | ".join(cells) + f" | {int(r['wins'])}/{int(r['n'])} |")
        lines.append("")
    lines += ["![rmse](rmse_box.png)", ""]
    if sweep_md is not None:
        lines += [f"## Robustness sweep of the best {len(sweep_policies)} tuned controllers", "",
                  f"{', '.join(sweep_policies)} (lowest benchmark mean RMSE with tuned gains); folder `sweep/`.", "",
                  "![sweep](sweep/sweep.png)", "", sweep_md.replace("# Robustness sweep", "### Tables", 1)]
    return "\n".join(lines) + "\n"


def run(controllers: Sequence[str] | None = None, sets: Sequence[str] = ("book", "tuned"), seeds: int = 100,
        jobs: int = 2, out: str | pathlib.Path = "results/benchmark_v2", sweep_top: int = 3, sweep_seeds: int = 20,
        env_kwargs: Mapping[str, Any] | None = None, n_boot: int = 2000, batch_size: int = BATCH_SIZE,
        save_logs: bool = False, progress: bool = True, command: str | None = None) -> dict[str, Any]:
    """Run benchmark v2 and write its folder (module docstring).

    Args:
        controllers: Registry ids (None: all 22).
        sets: Gain sets; the paired differences are taken against the first (default: tuned - book).
        seeds: Number of evaluation seeds (the first ``seeds`` of :data:`agents.seeds.EVAL_SEEDS`).
        jobs: Worker processes of the evaluation and the sweep (results do not depend on it).
        out: Output folder.
        sweep_top: How many of the best tuned controllers the sweep flies (0: no sweep).
        sweep_seeds: Evaluation seeds per sweep cell.
        env_kwargs: Further ``gym.make`` keywords (tests shorten ``episode_s``; the benchmark uses none).
        n_boot: Bootstrap resamples.
        batch_size: Episodes of one policy flown together.
        save_logs: Keep every episode's ``.npz`` under ``out/eval/episodes`` (large; needed by ``recompute``).
        progress: Progress bars.
        command: The command line printed at the top of the markdown files (default: this process's).

    Returns:
        The headline dict (also ``headline.json``) with ``wall_s`` (evaluation), ``sweep_wall_s`` and
        ``episodes`` added.

    Raises:
        ValueError: An unknown id or gain set, or no tuned file for any id while ``tuned`` is asked for.
    """
    t0 = time.perf_counter()
    ids = list(baselines.names() if controllers is None else controllers)
    for c in ids:
        baselines.make(c)  # unknown id: ValueError with the closest ones, before anything flies
    sets = list(sets)
    if not sets or len(set(sets)) != len(sets):
        raise ValueError(f"sets must be distinct gain sets, got {sets}")
    have = tuned_ids(ids)
    untuned = [c for c in ids if c not in have] if "tuned" in sets else []
    if "tuned" in sets and not have:
        raise ValueError(f"no tuned gains for any of {ids} in {gainsets.tuned_dir()}; tune first "
                         "(docs/controllers.md#tuning) or pass --sets book realistic")
    specs = [parse_policy(policy_name(c, g)) for c in ids for g in sets if not (g == "tuned" and c in untuned)]
    root = pathlib.Path(out)
    cmd = command if command is not None else shlex.join(["python", "-m", "scripts.benchmark_v2", *sys.argv[1:]])
    cfg = EvalConfig(seeds=seeds, env_kwargs=dict(env_kwargs or {}), jobs=jobs, out=root / "eval",
                     save_logs=save_logs, progress=progress, n_boot=n_boot, batch_size=batch_size,
                     title="Benchmark v2: evaluation of every controller x gain set")
    ev = evaluate(specs, cfg)
    rows = [dict(r) for r in ev.rows]
    add_torque_tv(rows)
    wrong = sorted({f"{r['policy']} flew {r['gains']}" for r in rows
                    if r["gains"] and not str(r["policy"]).endswith("@" + str(r["gains"]))})
    if wrong:  # an explicit set is always what flies; this guards the labels of every table below
        raise RuntimeError(f"gain set labels do not match what flew: {wrong}")
    table = controller_table(rows, ids, sets, n_boot, cfg.boot_seed)
    paired = paired_table(rows, ids, sets, n_boot, cfg.boot_seed)
    write_csv(root / "controllers.csv", table)
    write_csv(root / "paired.csv", paired, ["controller", "gains", "reference", "metric", "diff_mean", "diff_lo",
                                            "diff_hi", "diff_iqm", "wins", "n"])
    plot_pareto(table, root / "pareto.png")
    plot_metric_box(rows, root / "rmse_box.png", title=f"RMSE per episode, {len(ev.seeds)} seeds")
    wall = time.perf_counter() - t0
    head = headline(table, paired, ids, untuned, ev.seeds)
    sweep_md, sweep_policies, sweep_wall = None, [], 0.0
    if sweep_top > 0 and "tuned" in sets:
        ranked = sorted((r for r in table if r["gains"] == "tuned"), key=lambda r: r["rmse_3d_mean"])
        sweep_policies = [policy_name(str(r["controller"]), "tuned") for r in ranked[:sweep_top]]
        res = sweep(sweep_policies, SWEEP_GRID, EvalConfig(
            seeds=sweep_seeds, env_kwargs=dict(env_kwargs or {}), jobs=jobs, out=root / "sweep", save_logs=False,
            progress=progress, n_boot=n_boot, batch_size=batch_size))
        sweep_md, sweep_wall = res.markdown, res.wall_s
        (root / "sweep" / "sweep.md").write_text(f"```\n{cmd}\n```\n\n" + res.markdown)
    head.update(wall_s=wall, sweep_wall_s=sweep_wall, episodes=len(rows),
                sweep_episodes=len(sweep_policies) * len(SWEEP_GRID.cells()) * sweep_seeds if sweep_md else 0,
                sweep_policies=sweep_policies, command=cmd)
    (root / "headline.json").write_text(json.dumps(head, indent=2, default=float))
    (root / "benchmark.md").write_text(benchmark_markdown(cmd, table, paired, head, ev.seeds, sets, wall, sweep_md,
                                                          sweep_policies))
    return head


def main(argv: Sequence[str] | None = None) -> None:
    """Command line of :func:`run`."""
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--controllers", nargs="+", default=["all"], help="registry ids ('all': every one)")
    ap.add_argument("--sets", nargs="+", default=["book", "tuned"], help="gain sets; differences vs the first")
    ap.add_argument("--seeds", type=int, default=100, help="evaluation seeds (the first N from 10000)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--sweep-top", type=int, default=3, help="best tuned controllers swept (0: no sweep)")
    ap.add_argument("--sweep-seeds", type=int, default=20, help="evaluation seeds per sweep cell")
    ap.add_argument("--episode-s", type=float, default=None, help="episode length override [s] (tests only)")
    ap.add_argument("--n-boot", type=int, default=2000, help="bootstrap resamples")
    ap.add_argument("--logs", action="store_true", help="keep every episode's .npz under <out>/eval/episodes")
    ap.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bars")
    ap.add_argument("--out", default="results/benchmark_v2", help="output folder")
    a = ap.parse_args(argv)
    ids = None if a.controllers == ["all"] else a.controllers
    head = run(ids, a.sets, a.seeds, a.jobs, a.out, a.sweep_top, a.sweep_seeds,
               {"episode_s": a.episode_s} if a.episode_s is not None else None, a.n_boot, save_logs=a.logs,
               progress=a.progress)
    print(json.dumps(head, indent=2, default=float))
    print(f"wrote {a.out}/benchmark.md")


if __name__ == "__main__":
    main()
