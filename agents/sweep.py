"""Robustness sweep: RMSE and crash rate against mean wind, turbulence severity and mass/inertia perturbation.

One factor at a time around a base condition, for every policy, on the same evaluation seeds in every cell
(paired across policies *and* cells: a seed fixes the wind direction, the turbulence realisation and the initial
state). Per-episode overrides go through ``env.reset(options={"wind_mean": ..., "turbulence": ...,
"plant_factors": {...}})``. The seeds of one policy in one cell are flown together on the batched engine
(:func:`agents.evaluate.run_tasks`), with the same rows as flying them one by one.

Base condition: the default task (helix, 20 s) with the mean wind fixed at ``base_wind`` (4.5 m/s, the middle of
the task's 3-6 m/s), ``base_turbulence`` ("mil", the task's: MIL-F-8785C intensities of the episode's own mean
wind, docs/tasks.md#default-task-wind-statistics) and the **nominal plant**: the per-episode
+-30 % randomisation is switched off (``randomize=False``) so that a plant factor is exactly the perturbation
flown. Axes (defaults):

* ``wind``: mean wind speed 0, 2, 4, 6, 8, 10, 12 m/s (in distribution: 3-6 m/s);
* ``turbulence``: none, mil, light, moderate, severe (in distribution: mil);
* ``mass``: mass and the three inertias multiplied by 0.6, 0.8, 1.0, 1.2, 1.4, 1.5 (in distribution: the task's
  +-30 %, i.e. 0.7-1.3).

Out-of-distribution cells are flagged ``ood`` in the tables. Metrics of a crashed episode cover the part flown;
the crash rate is reported beside them. Outputs (folder ``out``): ``sweep.csv`` (one row per cell x policy x
seed), ``sweep_summary.csv``, ``sweep.md`` and ``sweep.png``.
"""

from __future__ import annotations

import io
import json
import math
import pathlib
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents import evaluate as ev
from agents.report import pyplot, save_figure
from agents.runio import fmt, json_default, write_csv
from agents.stats import describe
from quav_gym.wind import turbulence_setting

#: Turbulence settings in increasing order at the base wind ("none" switches the Dryden model off; "mil" at 4.5 m/s
#: is W20 = 4.5 m/s, below "light"'s 7.72 m/s).
TURBULENCE_LEVELS = ("none", "mil", "light", "moderate", "severe")
#: Plant fields a "mass" factor multiplies.
MASS_FIELDS = ("m", "ixx", "iyy", "izz")


@dataclass(frozen=True)
class SweepGrid:
    """The sweep's axes and base condition.

    Attributes:
        wind: Mean wind speeds [m/s].
        turbulence: Turbulence severities (names of ``quav_gym.wind`` or "none").
        mass: Factors on the mass and inertias [-].
        base_wind: Mean wind of the turbulence and mass axes [m/s].
        base_turbulence: Turbulence of the wind and mass axes.
        fields: Plant fields a mass factor multiplies.
        in_wind: In-distribution mean-wind interval of the default task [m/s].
        in_turbulence: In-distribution turbulence levels.
        in_mass: In-distribution factor interval (the task's +-30 %).
    """

    wind: tuple[float, ...] = (0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0)
    turbulence: tuple[str, ...] = TURBULENCE_LEVELS
    mass: tuple[float, ...] = (0.6, 0.8, 1.0, 1.2, 1.4, 1.5)
    base_wind: float = 4.5
    base_turbulence: str = "mil"
    fields: tuple[str, ...] = MASS_FIELDS
    in_wind: tuple[float, float] = (3.0, 6.0)
    in_turbulence: tuple[str, ...] = ("mil",)
    in_mass: tuple[float, float] = (0.7, 1.3)

    def __post_init__(self) -> None:
        for name in ("wind", "mass"):
            values = getattr(self, name)
            if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
                raise TypeError(f"{name} must be a list of numbers, got {values!r}")
            for v in values:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f"{name} values must be finite numbers, got {v!r}")
        if any(v < 0 for v in self.wind):
            raise ValueError(f"wind speeds must be >= 0 m/s, got {list(self.wind)}")
        if any(v <= 0 for v in self.mass):
            raise ValueError(f"mass factors must be > 0, got {list(self.mass)}")
        if not (isinstance(self.base_wind, (int, float)) and math.isfinite(self.base_wind) and self.base_wind >= 0):
            raise ValueError(f"base wind must be a finite speed >= 0 m/s, got {self.base_wind!r}")
        for lvl in (*self.turbulence, self.base_turbulence):
            _check_turbulence(lvl)
        if not (self.wind or self.turbulence or self.mass):
            raise ValueError("the sweep grid has no cells: give at least one wind, turbulence or mass value")

    def cells(self) -> list[dict[str, Any]]:
        """Every cell: axis, value, reset options and whether it is inside the default task's distribution."""
        out: list[dict[str, Any]] = []
        for v in self.wind:
            out.append({"axis": "wind", "value": float(v),
                        "options": {"wind_mean": float(v), "turbulence": self.base_turbulence},
                        "in_dist": self.in_wind[0] <= v <= self.in_wind[1]})
        for lvl in self.turbulence:
            out.append({"axis": "turbulence", "value": lvl,
                        "options": {"wind_mean": self.base_wind, "turbulence": lvl},
                        "in_dist": lvl in self.in_turbulence})
        for f in self.mass:
            out.append({"axis": "mass", "value": float(f),
                        "options": {"wind_mean": self.base_wind, "turbulence": self.base_turbulence,
                                    "plant_factors": dict.fromkeys(self.fields, float(f))},
                        "in_dist": self.in_mass[0] <= f <= self.in_mass[1]})
        return out


def _check_turbulence(level: Any) -> None:
    """ValueError (naming the accepted settings and the closest ones) unless the env accepts ``level``."""
    turbulence_setting(level)  # the env's own reading of a turbulence setting


#: Axis -> (label, unit) of the tables and plots.
AXES = {"wind": ("mean wind speed", "m/s"), "turbulence": ("turbulence severity", ""),
        "mass": ("mass and inertia factor", "-")}


@dataclass
class SweepResult:
    """The result of :func:`sweep`: per-episode rows, per-cell statistics, the Markdown table."""

    rows: list[dict[str, Any]]
    cells: list[dict[str, Any]]
    markdown: str
    out: pathlib.Path | None
    wall_s: float
    policies: list[str] = field(default_factory=list)


def sweep(policies: Sequence[Any], grid: SweepGrid | None = None, config: ev.EvalConfig | None = None
          ) -> SweepResult:
    """Fly every policy in every cell of ``grid`` on the same seeds; tabulate RMSE and crash rate.

    Args:
        policies: As in :func:`agents.evaluate.evaluate`.
        grid: The axes (default :class:`SweepGrid`).
        config: The seeds, scenario, env keywords, backend, bootstrap and outputs, as for
            :func:`agents.evaluate.evaluate` (default ``EvalConfig(seeds=5, save_logs=False)``). ``randomize``
            defaults to False in its env keywords (nominal plant, see module docstring); its ``options`` must be
            None (each cell sets the reset options) and ``save_logs`` writes every episode's ``.npz`` (large).
    """
    t0 = time.perf_counter()
    g = grid or SweepGrid()
    cfg = config if config is not None else ev.EvalConfig(seeds=5, save_logs=False)
    if not isinstance(g, SweepGrid):
        raise TypeError(f"grid must be a SweepGrid, got {type(g).__name__}")
    if not isinstance(cfg, ev.EvalConfig):
        raise TypeError(f"config must be an EvalConfig, got {type(cfg).__name__}")
    if cfg.options is not None:
        raise ValueError("a sweep sets the reset options of each cell; leave EvalConfig.options None")
    specs = [ev.as_spec(p) for p in policies]
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ValueError(f"policy names must be unique: {names}")
    ev.check_specs(specs)
    seed_list = cfg.seed_list()
    kwargs = {"scenario": cfg.scenario, "randomize": False, **dict(cfg.env_kwargs)}
    out_dir = cfg.out_dir()
    save_logs = cfg.save_logs and out_dir is not None
    cells = g.cells()
    tasks: list[ev.EpisodeTask] = []
    for c in cells:
        for spec in specs:
            for s in seed_list:
                tasks.append(ev.EpisodeTask(index=len(tasks), policy=spec, seed=s, env_kwargs=kwargs,
                                            options=c["options"], labels={"axis": c["axis"], "value": c["value"]},
                                            keep_log=save_logs))
    on_result = ev.log_writer(out_dir, tasks) if (out_dir is not None and save_logs) else None
    try:
        rows = ev.run_tasks(tasks, cfg.make_backend(), cfg.progress, desc="sweep", on_result=on_result,
                            batch_size=cfg.batch_size)
    finally:
        if on_result is not None:
            on_result.close()
    for r, t in zip(rows, tasks, strict=True):
        r["in_dist"] = next(c["in_dist"] for c in cells if c["axis"] == t.labels["axis"]
                            and c["value"] == t.labels["value"])
    stats = cell_stats(rows, cells, names, cfg.n_boot, cfg.boot_seed)
    md = sweep_markdown(stats, cells, names, seed_list, kwargs, g)
    wall = time.perf_counter() - t0
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_csv(out_dir / "sweep.csv", rows, ["axis", "value", "in_dist", "policy", "seed", *ev.RESULT_KEYS])
        write_csv(out_dir / "sweep_summary.csv", stats)
        (out_dir / "sweep.md").write_text(md)
        plot_sweep(stats, names, g, out_dir / "sweep.png")
        record = {"scenario": cfg.scenario, "env_kwargs": kwargs, "seeds": seed_list, "grid": g.__dict__,
                  "policies": [s.describe() for s in specs], "n_boot": cfg.n_boot, "boot_seed": cfg.boot_seed,
                  "wall_s": wall, "jobs": cfg.jobs}
        (out_dir / "config.json").write_text(json.dumps(record, indent=2, default=json_default))
    return SweepResult(rows, stats, md, out_dir, wall, names)


def cell_stats(rows: Sequence[Mapping[str, Any]], cells: Sequence[Mapping[str, Any]], policies: Sequence[str],
               n_boot: int = 2000, boot_seed: int = 0) -> list[dict[str, Any]]:
    """Per cell and policy: RMSE mean, its bootstrap CI and IQM, RMSE of completed episodes, crash rate."""
    out = []
    for c in cells:
        for p in policies:
            sel = [r for r in rows if r["axis"] == c["axis"] and r["value"] == c["value"] and r["policy"] == p]
            rmse = np.array([float(r["rmse_3d"]) for r in sel])
            crashed = np.array([float(r["crashed"]) for r in sel])
            d = describe(rmse, n_boot, boot_seed)
            ok = rmse[(crashed == 0) & ~np.isnan(rmse)]
            out.append({"axis": c["axis"], "value": c["value"], "in_dist": c["in_dist"], "policy": p,
                        "n": len(sel), "rmse_mean": d["mean"], "rmse_lo": d["mean_lo"], "rmse_hi": d["mean_hi"],
                        "rmse_iqm": d["iqm"], "rmse_completed": float(np.mean(ok)) if ok.size else math.nan,
                        "crash_rate": float(np.mean(crashed)) if crashed.size else math.nan,
                        "max_err": float(np.nanmean([float(r["max_err_3d"]) for r in sel])) if sel else math.nan})
    return out


def sweep_markdown(stats: Sequence[Mapping[str, Any]], cells: Sequence[Mapping[str, Any]], policies: Sequence[str],
                   seeds: Sequence[int], env_kwargs: Mapping[str, Any], grid: SweepGrid) -> str:
    """One table per axis: rows = values, one column per policy with 'RMSE mean [CI] / crash %'."""
    idx = {(s["axis"], s["value"], s["policy"]): s for s in stats}
    buf = io.StringIO()
    w = buf.write
    w("# Robustness sweep\n\n")
    w(f"{len(policies)} policies x {len(cells)} cells x {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}), the same "
      f"seeds everywhere. Env `{json.dumps(dict(env_kwargs))}`; base condition: mean wind {grid.base_wind} m/s, "
      f"{grid.base_turbulence} turbulence, nominal plant (randomisation off). Each cell: RMSE 3-D [m] mean "
      "[95 % bootstrap CI] / crash rate. `ood` = outside the default task's distribution (wind 3-6 m/s, "
      f"{', '.join(grid.in_turbulence)} turbulence, +-30 % plant). RMSE of a crashed episode covers the part "
      "flown.\n\n")
    for axis, (label, unit) in AXES.items():
        vals = [c["value"] for c in cells if c["axis"] == axis]
        if not vals:
            continue
        w(f"## {label}{f' [{unit}]' if unit and unit != '-' else ''}\n\n")
        w("| value | | " + " | ".join(policies) + " |\n" + "|---" * (len(policies) + 2) + "|\n")
        for v in vals:
            first = idx[(axis, v, policies[0])]
            tag = "" if first["in_dist"] else "ood"
            cells_txt = []
            for p in policies:
                s = idx[(axis, v, p)]
                cells_txt.append(f"{fmt(s['rmse_mean'], 3)} [{fmt(s['rmse_lo'], 3)}, {fmt(s['rmse_hi'], 3)}] / "
                                 f"{100 * s['crash_rate']:.0f} %")
            w(f"| {v} | {tag} | " + " | ".join(cells_txt) + " |\n")
        w("\n")
    return buf.getvalue()


def plot_sweep(stats: Sequence[Mapping[str, Any]], policies: Sequence[str], grid: SweepGrid,
               path: str | pathlib.Path) -> pathlib.Path:
    """RMSE (mean with its CI) and crash rate against each axis, one line per policy; grey band: in distribution."""
    plt = pyplot()
    axes_present = [a for a in AXES if any(s["axis"] == a for s in stats)]
    fig, ax = plt.subplots(2, len(axes_present), figsize=(4.6 * len(axes_present), 7), squeeze=False)
    for j, axis in enumerate(axes_present):
        label, unit = AXES[axis]
        values = list(dict.fromkeys(s["value"] for s in stats if s["axis"] == axis))
        xs = np.arange(len(values)) if axis == "turbulence" else np.array(values, dtype=float)
        for i, p in enumerate(policies):
            sel = [next(s for s in stats if s["axis"] == axis and s["value"] == v and s["policy"] == p)
                   for v in values]
            m = np.array([s["rmse_mean"] for s in sel])
            lo = np.array([s["rmse_lo"] for s in sel])
            hi = np.array([s["rmse_hi"] for s in sel])
            color = f"C{i % 10}"
            ax[0, j].plot(xs, m, "o-", color=color, label=p)
            ax[0, j].fill_between(xs, lo, hi, color=color, alpha=0.15)
            ax[1, j].plot(xs, [100 * s["crash_rate"] for s in sel], "o-", color=color, label=p)
        for row in (0, 1):
            a = ax[row, j]
            if axis == "turbulence":
                a.set_xticks(xs, [str(v) for v in values])
                for k, v in enumerate(values):
                    if v in grid.in_turbulence:
                        a.axvspan(k - 0.3, k + 0.3, color="0.85", zorder=0)
            else:
                lo_in, hi_in = grid.in_wind if axis == "wind" else grid.in_mass
                a.axvspan(lo_in, hi_in, color="0.88", zorder=0)
            a.set_xlabel(f"{label}{f' [{unit}]' if unit and unit != '-' else ''}")
        ax[0, j].set_ylabel("RMSE 3-D [m] (mean, 95 % CI)")
        ax[0, j].set_yscale("log")
        ax[1, j].set_ylabel("crash rate [%]")
        ax[1, j].set_ylim(-5, 105)
    ax[0, 0].legend(fontsize=8)
    fig.suptitle("Robustness sweep (grey: inside the default task's distribution)")
    fig.tight_layout()
    return save_figure(fig, path)


# --------------------------------------------------------------------------------------------------- CLI






