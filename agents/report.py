"""Figures and tables of evaluated episodes (matplotlib, imported lazily, Agg backend: no display needed)."""

from __future__ import annotations

import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.evaluate import EvalConfig, evaluate
from agents.policies import PolicySpec
from agents.runio import fmt, load_log, log_path, read_csv, safe_name


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (imported on first use: no display needed, no import cost before)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | pathlib.Path) -> pathlib.Path:
    """Write ``fig`` as a PNG (creating the folder), close it, and return the path."""
    out = pathlib.Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    pyplot().close(fig)
    return out


def plot_episode(log: Mapping[str, Any], path: str | pathlib.Path, title: str = "") -> pathlib.Path:
    """Draw one figure of an episode log and return the written PNG path.

    The log is that of :func:`agents.rollout.rollout`: 3-D path vs reference, per-axis errors, attitude, wrench,
    rotor speeds and wind over time.
    """
    plt = pyplot()
    t, pos, ref = log["t"], log["pos"], log["ref_pos"]
    n = int(log.get("steps", len(t) - 1))
    fig = plt.figure(figsize=(13, 9))
    ax = fig.add_subplot(2, 3, 1, projection="3d")
    ax.plot(*ref[: n + 1].T, "k--", lw=1, label="reference")
    ax.plot(*pos[: n + 1].T, "C0", lw=1.2, label="flown")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=8)
    err = pos - ref
    a = fig.add_subplot(2, 3, 2)
    for i, name in enumerate("xyz"):
        a.plot(t[: n + 1], err[: n + 1, i], label=f"e_{name}")
    a.set_xlabel("t [s]")
    a.set_ylabel("position error [m]")
    a.legend(fontsize=8)
    a = fig.add_subplot(2, 3, 3)
    for i, name in enumerate(("phi", "theta", "psi")):
        line = a.plot(t[: n + 1], log["euler"][: n + 1, i], label=name)[0]
        if "euler_ref" in log:
            a.plot(t[: n + 1], log["euler_ref"][: n + 1, i], "--", color=line.get_color(), lw=0.8)
    a.set_xlabel("t [s]")
    a.set_ylabel("attitude [rad] (dashed: reference)")
    a.legend(fontsize=8)
    a = fig.add_subplot(2, 3, 4)
    w = log["wrench"][:n]
    a.plot(t[:n], w[:, 0], label="u1 [N]")
    a2 = a.twinx()
    for i in range(1, 4):
        a2.plot(t[:n], w[:, i], lw=0.8, color=f"C{i}", label=f"u{i + 1} [N m]")
    a.set_xlabel("t [s]")
    a.set_ylabel("thrust [N]")
    a2.set_ylabel("torques [N m]")
    a.legend(loc="upper left", fontsize=8)
    a2.legend(loc="upper right", fontsize=8)
    a = fig.add_subplot(2, 3, 5)
    a.plot(t[: n + 1], log["rotor_speeds"][: n + 1])
    a.set_xlabel("t [s]")
    a.set_ylabel("rotor speeds [rad/s]")
    a = fig.add_subplot(2, 3, 6)
    for i, name in enumerate("xyz"):
        a.plot(t[: n + 1], log["wind"][: n + 1, i], label=f"wind {name}")
    a.set_xlabel("t [s]")
    a.set_ylabel("wind at the vehicle [m/s]")
    a.legend(fontsize=8)
    end = log.get("termination") or ("truncated" if log.get("truncated") else "completed")
    fig.suptitle(f"{title}  ({n} steps, {end})")
    fig.tight_layout()
    return save_figure(fig, path)


def markdown_head(title: str, *commands: str) -> list[str]:
    """The first lines of a results file: its title and the command(s) that wrote it, in one code block."""
    return [f"# {title}", "", "```", *commands, "```", ""]


def metrics_markdown(rows: Mapping[str, Mapping[str, float]], keys: list[str]) -> str:
    """A Markdown table: one row per name, one column per metric key."""
    lines = ["| policy | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for name, m in rows.items():
        lines.append(f"| {name} | " + " | ".join(_fmt(m.get(k, np.nan)) for k in keys) + " |")
    return "\n".join(lines) + "\n"


def _fmt(v: float) -> str:
    if isinstance(v, (int, np.integer)):
        return str(v)
    if not np.isfinite(v):
        return str(v)
    return f"{v:.4g}"


# =========================================================================================== evaluation report


def _load_eval(folder: str | pathlib.Path) -> tuple[dict[str, Any], list[dict[str, str]]]:
    import json

    root = pathlib.Path(folder)
    if not (root / "episodes.csv").exists():
        raise FileNotFoundError(f"{root} is not an evaluation folder (no episodes.csv); run `quav eval` first")
    config = json.loads((root / "config.json").read_text()) if (root / "config.json").exists() else {}
    return config, read_csv(root / "episodes.csv")


def first_seed_logs(folder: str | pathlib.Path, policies: list[str] | None = None) -> dict[str, dict[str, Any]]:
    """The saved log of the first evaluation seed of every policy (policies without a log are left out)."""
    _, rows = _load_eval(folder)
    names = policies or list(dict.fromkeys(r["policy"] for r in rows))
    out: dict[str, dict[str, Any]] = {}
    for name in names:
        seeds = [int(r["seed"]) for r in rows if r["policy"] == name]
        if not seeds:
            continue
        p = log_path(folder, name, seeds[0])
        if p.exists():
            log, _ = load_log(p)
            if log is not None:
                log["seed"] = seeds[0]
                out[name] = log
    return out


def plot_comparison(logs: Mapping[str, Mapping[str, Any]], path: str | pathlib.Path, title: str = "") -> pathlib.Path:
    """All policies on one figure (one episode each): 3-D paths vs the reference and the error norm over time."""
    plt = pyplot()
    fig = plt.figure(figsize=(13, 5.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    a = fig.add_subplot(1, 2, 2)
    for i, (name, log) in enumerate(logs.items()):
        n = int(log.get("steps", len(log["t"]) - 1))
        if i == 0:
            ax.plot(*log["ref_pos"][: n + 1].T, "k--", lw=1.2, label="reference")
        color = f"C{i % 10}"
        style = "-" if i < 10 else ":"
        ax.plot(*log["pos"][: n + 1].T, style, color=color, lw=0.9, label=name)
        err = np.linalg.norm(log["pos"][: n + 1] - log["ref_pos"][: n + 1], axis=1)
        a.plot(log["t"][: n + 1], err, style, color=color, lw=0.9, label=name)
        if log.get("termination"):
            a.plot(log["t"][n], err[n], "x", color=color, ms=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    a.set_xlabel("t [s]")
    a.set_ylabel("|pos - ref| [m] (x: crash)")
    a.set_yscale("log")
    a.legend(fontsize=7, ncol=2, loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_metric_box(rows: Sequence[Mapping[str, Any]], path: str | pathlib.Path, metric: str = "rmse_3d",
                    unit: str = "m", title: str = "") -> pathlib.Path:
    """Box plot of one metric across policies (one point per seed; red x: the episode crashed)."""
    plt = pyplot()
    names = list(dict.fromkeys(str(r["policy"]) for r in rows))
    data = {n: [(float(r[metric]), float(r["crashed"]) > 0) for r in rows if r["policy"] == n] for n in names}
    order = sorted(names, key=lambda n: np.nanmedian([v for v, _ in data[n]]) if data[n] else np.inf)
    fig, ax = plt.subplots(figsize=(9, 0.38 * len(order) + 1.6))
    vals = [[v for v, _ in data[n] if np.isfinite(v)] or [np.nan] for n in order]
    import matplotlib

    new_api = tuple(int(v) for v in matplotlib.__version__.split(".")[:2]) >= (3, 10)
    horizontal: dict[str, Any] = {"orientation": "horizontal"} if new_api else {"vert": False}
    ax.boxplot(vals, showfliers=False, widths=0.6, **horizontal)
    ax.set_yticks(np.arange(1, len(order) + 1), order)
    for i, n in enumerate(order):
        pts = data[n]
        # Deterministic spread of the points over the box height (no RNG in plots).
        offs = np.linspace(-0.18, 0.18, len(pts)) if len(pts) > 1 else np.zeros(1)
        for (v, crash), dy in zip(pts, offs, strict=True):
            ax.plot(v, i + 1 + dy, "x" if crash else "o", color="C3" if crash else "C0", ms=4 if not crash else 6,
                    alpha=0.8)
    ax.set_xscale("log")
    ax.set_xlabel(f"{metric} [{unit}] per episode (o: completed, x: crashed; log scale)")
    ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def report(folder: str | pathlib.Path, out: str | pathlib.Path | None = None) -> pathlib.Path:
    """Figures and ``report.md`` of an evaluation folder written by :func:`agents.evaluate.evaluate`.

    Writes, into ``out`` (default: the folder itself): ``figures/<policy>.png`` (first seed: 3-D path vs the
    reference, per-axis errors, attitude, wrench, rotor speeds, wind), ``figures/comparison.png`` (every policy's
    first-seed path and error norm), ``figures/rmse_box.png`` (RMSE per episode across policies) and
    ``report.md`` (the figures and the evaluation's ``summary.md``).

    Returns:
        The path of ``report.md``.
    """
    root = pathlib.Path(folder)
    dest = pathlib.Path(out) if out is not None else root
    config, rows = _load_eval(root)
    scenario = config.get("scenario", "?")
    figs = dest / "figures"
    logs = first_seed_logs(root)
    lines = [f"# Report: `{scenario}` ({root})", ""]
    if logs:
        plot_comparison(logs, figs / "comparison.png", title=f"{scenario}: first seed of every policy")
        lines += ["![comparison](figures/comparison.png)", ""]
    plot_metric_box(rows, figs / "rmse_box.png", title=f"{scenario}: RMSE over {len(config.get('seeds', []))} seeds")
    lines += ["![rmse](figures/rmse_box.png)", ""]
    for name, log in logs.items():
        f = f"figures/{safe_name(name)}.png"
        plot_episode(log, dest / f, title=f"{name} on {scenario} (seed {log['seed']})")
        lines += [f"### {name}", "", f"![{name}]({f})", ""]
    missing = [n for n in dict.fromkeys(r["policy"] for r in rows) if n not in logs]
    if missing:
        lines += [f"No saved log (run without logs, or the episode raised) for: {', '.join(missing)}.", ""]
    summary = root / "summary.md"
    body = summary.read_text() if summary.exists() else ""
    text = "\n".join(lines) + "\n" + body.replace("\n# ", "\n## ", 1)
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "report.md").write_text(text)
    return dest / "report.md"


# ====================================================================================== book-reproduction tables

#: State order of every book table: x, y, z [m] and phi, theta, psi [rad].
BOOK_STATES = ("x", "y", "z", "phi", "theta", "psi")


@dataclass(frozen=True)
class BookTable:
    """One table of the book and how to recompute it.

    Attributes:
        key: Short id (``"3.2"``, ``"6.1"``, ``"6.2"``, ``"8.3/1"``...).
        title: Caption.
        scenario: Scenario id that reproduces the table's simulation.
        metric: ``"iae"`` or ``"ise"`` (per state, over the whole run from t = 0, docs/conventions.md#metrics).
        att_ref_key: Attitude reference the table is compared against (``"euler_ref"`` filtered or
            ``"euler_ref_raw"``; docs/conventions.md#attitude-reference-of-the-metrics); the other one is shown beside
            it.
        values: Controller id -> book values (x, y, z, phi, theta, psi).
        labels: Controller id -> the book's name for it.
        source: Where the numbers come from.
        config: Controller id -> constructor options (default: none, i.e. the book gains).
    """

    key: str
    title: str
    scenario: str
    metric: str
    att_ref_key: str
    values: Mapping[str, tuple[float, ...]]
    labels: Mapping[str, str]
    source: str
    config: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


#: The book's numeric tables (Labbadi, Boukal & Cherkaoui, *Advanced Robust Nonlinear Control Approaches for
#: Quadrotor UAV*, Springer 2022), as transcribed from the damaged text; the row/column reading of Tables 6.1 and 8.3 is
#: reconstructed (docs/conventions.md#book-tables).
BOOK_TABLES: dict[str, BookTable] = {
    "3.2": BookTable(
        key="3.2", title="Table 3.2: IAE, Ch. 3 scenario 3 (sec. 3.8)", scenario="ch3-s3", metric="iae",
        # docs/conventions.md#attitude-reference-of-the-metrics: the book's attitude IAEs match the raw (unfiltered)
        # phi_d, theta_d.
        att_ref_key="euler_ref_raw",
        values={"st-smc": (0.94, 4.41, 11.09, 0.35, 0.60, 0.04),
                "mstftsmc": (0.90, 4.42, 9.58, 0.31, 0.53, 0.35)},
        labels={"st-smc": "ST-SMC", "mstftsmc": "STMFTSMC (= MSTFTSMC)"},
        source="book Table 3.2; docs/conventions.md#book-tables"),
    "6.1": BookTable(
        key="6.1", title="Table 6.1: ISE, Ch. 6 scenario 2 (Remark 6.12)", scenario="ch6-s2", metric="ise",
        att_ref_key="euler_ref",  # docs/conventions.md#attitude-reference-of-the-metrics: ch6 measures against the
        # filtered reference
        values={"fl": (0.2995, 0.0255, 0.2239, 0.0064, 0.0079, 0.0572),
                "b-smc": (0.2525, 0.0175, 0.0002, 0.0034, 0.0030, 0.0438),
                "ranftsmc": (0.1295, 1.322e-05, 5.782e-07, 0.0019, 0.0015, 0.1485)},
        labels={"fl": "FL", "b-smc": "B-SMC", "ranftsmc": "RANFTSMC (repro)"},
        source="book Table 6.1; docs/conventions.md#book-tables (column assignment RECON)",
        # docs/controllers.md#ranftsmc-2: "repro" is the book-results preset (sharp tanh, larger position gains).
        config={"ranftsmc": {"preset": "repro"}}),
    "6.2": BookTable(
        key="6.2", title="Table 6.2: ISE, Ch. 6 scenario 5", scenario="ch6-s5", metric="ise",
        att_ref_key="euler_ref",
        values={"ranftsmc": (0.1551, 0.1253, 0.0193, 0.0093, 0.0090, 0.1495),
                "ib-smc": (0.1851, 0.1665, 0.00245, 4.638, 4.699, 8.969)},
        labels={"ranftsmc": "RANFTSMC (repro)", "ib-smc": "IB-SMC"},
        source="book Table 6.2; docs/conventions.md#book-tables",
        config={"ranftsmc": {"preset": "repro"}}),
    **{f"8.3/{k}": BookTable(
        key=f"8.3/{k}", title=f"Table 8.3: IAE, Ch. 8 simulation {k}", scenario=f"ch8-s{k}", metric="iae",
        # The book names no reference for Ch. 8; our reference Ch. 8 numbers use the
        # filtered one, so that is the primary column; the raw one is shown beside it.
        att_ref_key="euler_ref",
        values=vals, labels={"fo-st-pid-smc": "FOSTPIDSMC", "fo-bsmc": "FOBSMC", "nlimc": "NLMIM (= NLIMC)"},
        source="book Table 8.3; docs/conventions.md#book-tables (row/column reading RECON)")
        for k, vals in (
            (1, {"fo-st-pid-smc": (0.6388, 0.6433, 0.6286, 0.1802, 0.1155, 0.0027),
                 "fo-bsmc": (1.109, 1.121, 1.407, 0.1043, 0.1068, 0.0428),
                 "nlimc": (1.116, 1.116, 1.7338, 1.092, 1.5, 0.0088)}),
            (2, {"fo-st-pid-smc": (0.2911, 0.1777, 0.3302, 0.0335, 0.0325, 0.0233),
                 "fo-bsmc": (2.4332, 2.258, 1.892, 0.1024, 0.1166, 0.0315),
                 "nlimc": (0.2507, 0.1827, 0.5599, 0.4421, 0.6105, 0.0235)}),
            (3, {"fo-st-pid-smc": (0.290, 0.2826, 0.3156, 0.8718, 0.1644, 0.0244),
                 "fo-bsmc": (0.7364, 1.101, 1.271, 0.2129, 0.1995, 0.0357),
                 "nlimc": (1.1685, 1.4654, 0.5387, 1.376, 1.013, 0.0631)}),
        )},
}


def book_table_keys(selection: list[str] | None = None) -> list[str]:
    """Expand a selection (``"8.3"`` means its three simulations; None means every table)."""
    if not selection:
        return list(BOOK_TABLES)
    keys: list[str] = []
    for s in selection:
        found = [k for k in BOOK_TABLES if k == s or k.startswith(f"{s}/")]
        if not found:
            raise ValueError(f"unknown book table {s!r}; known: {', '.join(BOOK_TABLES)} (8.3 = all three)")
        keys.extend(k for k in found if k not in keys)
    return keys


def book_metrics(log: Mapping[str, Any], metric: str) -> dict[str, tuple[float, ...]]:
    """Per-state IAE or ISE of one log against the filtered and the raw attitude reference.

    Returns:
        ``{"euler_ref": (x, y, z, phi, theta, psi), "euler_ref_raw": (...)}``; the position entries are the same.
    """
    from quav_gym import metrics

    out = {}
    for key in ("euler_ref", "euler_ref_raw"):
        m = metrics.summarize(log, att_ref_key=key, allow_nan=True)
        out[key] = tuple(float(m[f"{metric}_{s}"]) for s in BOOK_STATES)
    return out


def rel_diff(ours: float, book: float) -> float:
    """Relative difference ``(ours - book) / |book|`` (NaN when the book's value is 0)."""
    return (ours - book) / abs(book) if book != 0 else float("nan")


def book_report(out: str | pathlib.Path, tables: list[str] | None = None, seeds: int = 1,
                episode_s: float | None = None, jobs: int = 1, backend: Any = None, progress: bool = True
                ) -> pathlib.Path:
    """Run every selected book table's scenario x controllers and write ``book.md`` next to the book's numbers.

    Each table is an :func:`agents.evaluate.evaluate` run (folder ``out/table_<key>``) on the first ``seeds``
    evaluation seeds (the book scenarios are deterministic except the random drag of Ch. 8, so one seed is the
    default; with more the mean is shown). The relative difference is ``(ours - book) / |book|`` against the
    table's attitude reference (docs/conventions.md#attitude-reference-of-the-metrics); the attitude values against the
    other reference are shown too.

    Args:
        out: Output folder.
        tables: Table keys (:data:`BOOK_TABLES`; ``"8.3"`` = its three simulations); None: all.
        seeds: Number of evaluation seeds per table.
        episode_s: Episode length override [s] (None: the book's; shorter runs are for tests only).
        jobs: Worker processes.
        backend: As in :func:`agents.evaluate.evaluate`.
        progress: Show progress bars.

    Returns:
        The path of ``book.md``.
    """
    import json

    root = pathlib.Path(out)
    root.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, Any]] = {}
    for key in book_table_keys(tables):
        tab = BOOK_TABLES[key]
        specs = [PolicySpec(name=c, kind="controller", target=c, config=dict(tab.config.get(c, {})))
                 for c in tab.values]
        folder = root / f"table_{key.replace('/', '-')}"
        ev = evaluate(specs, EvalConfig(
            scenario=tab.scenario, seeds=seeds, env_kwargs={"episode_s": episode_s} if episode_s is not None else {},
            out=folder, jobs=jobs, backend=backend if backend is not None else "local", progress=progress,
            att_ref_key=tab.att_ref_key, title=tab.title))
        per: dict[str, Any] = {}
        for c in tab.values:
            vals: dict[str, list[tuple[float, ...]]] = {"euler_ref": [], "euler_ref_raw": []}
            ends = []
            for s in ev.seeds:
                log, meta = load_log(log_path(folder, c, s))
                if log is None:
                    ends.append(f"error: {meta.get('error', '')}")
                    continue
                ends.append(log["termination"] or "completed")
                for k, v in book_metrics(log, tab.metric).items():
                    vals[k].append(v)
            per[c] = {k: tuple(np.mean(np.array(v), axis=0)) if v else (np.nan,) * 6 for k, v in vals.items()}
            per[c]["end"] = ", ".join(sorted(set(ends)))
            per[c]["no_att_ref"] = "no_att_ref" in ev.notes.get(c, set())
            per[c]["duration"] = float(ev.stat(c, "duration")["mean"])
        results[key] = {"table": tab, "ours": per, "seeds": ev.seeds, "wall_s": ev.wall_s}
    text = book_markdown(results, episode_s)
    (root / "book.md").write_text(text)
    dump = {k: {"scenario": r["table"].scenario, "metric": r["table"].metric, "seeds": r["seeds"],
                "wall_s": r["wall_s"], "att_ref_key": r["table"].att_ref_key,
                "book": {c: list(v) for c, v in r["table"].values.items()},
                "ours": {c: {kk: (list(vv) if isinstance(vv, tuple) else vv) for kk, vv in d.items()}
                         for c, d in r["ours"].items()}}
            for k, r in results.items()}
    (root / "book.json").write_text(json.dumps(dump, indent=2, default=float))
    return root / "book.md"


def book_markdown(results: Mapping[str, Mapping[str, Any]], episode_s: float | None = None) -> str:
    """The ``book.md`` text of :func:`book_report`'s results."""
    names = {"euler_ref": "filtered", "euler_ref_raw": "raw"}
    lines = ["# Book tables: ours next to the book's", ""]
    if episode_s is not None:
        lines += [f"**Shortened runs (episode_s = {episode_s} s): NOT comparable with the book.**", ""]
    lines += ["Relative difference = (ours - book) / |book|, against the table's attitude reference "
              "(docs/conventions.md#attitude-reference-of-the-metrics); position rows do not depend on it. The last "
              "column is the attitude value against the other reference. Book values are transcribed from the "
              "damaged text (docs/conventions.md#book-tables).", ""]
    for r in results.values():
        tab: BookTable = r["table"]
        ours = r["ours"]
        other = "euler_ref_raw" if tab.att_ref_key == "euler_ref" else "euler_ref"
        lines += [f"## {tab.title}", "",
                  f"Scenario `{tab.scenario}`, metric {tab.metric.upper()} over the whole run from t = 0, "
                  f"attitude against the **{names[tab.att_ref_key]}** reference; seeds {r['seeds']}; "
                  f"{r['wall_s']:.0f} s wall. Source: {tab.source}.", ""]
        unit = "m·s / rad·s" if tab.metric == "iae" else "m²·s / rad²·s"
        lines += [f"| state | controller | book | ours | rel. diff | ours ({names[other]} ref) |",
                  "|---|---|---|---|---|---|"]
        for i, s in enumerate(BOOK_STATES):
            for c, book in tab.values.items():
                mine = ours[c][tab.att_ref_key][i]
                alt = fmt(ours[c][other][i]) if i >= 3 else ""
                lines.append(f"| {s} | {tab.labels[c]} | {fmt(book[i])} | {fmt(mine)} | "
                             f"{fmt(100 * rel_diff(mine, book[i]), 3)} % | {alt} |")
        lines += ["", f"Units: {unit}. Episode end: "
                  + "; ".join(f"{tab.labels[c]} {ours[c]['end']} ({ours[c]['duration']:.4g} s)" for c in tab.values),
                  ""]
        blind = [tab.labels[c] for c in tab.values if ours[c].get("no_att_ref")]
        if blind:
            lines += [f"**phi/theta rows not comparable for {', '.join(blind)}**: the controller exposes no "
                      "`att_ref` in its diagnostics, so its attitude error is measured against (0, 0, psi_d).", ""]
        if len(tab.values) > 1:
            lines += ["| state | best in the book | best here | same? |", "|---|---|---|---|"]
            for i, s in enumerate(BOOK_STATES):
                book_col = {c: float(v[i]) for c, v in tab.values.items()}
                our_col = {c: _nan_inf(ours[c][tab.att_ref_key][i]) for c in tab.values}
                b = min(book_col, key=book_col.__getitem__)
                o = min(our_col, key=our_col.__getitem__)
                lines.append(f"| {s} | {tab.labels[b]} | {tab.labels[o]} | {'yes' if b == o else '**no**'} |")
            lines.append("")
    return "\n".join(lines) + "\n"


def _nan_inf(v: float) -> float:
    return float("inf") if not np.isfinite(v) else v
