"""Figures and tables of evaluated episodes (matplotlib, imported lazily, Agg backend: no display needed)."""

from __future__ import annotations

import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_episode(log: Mapping[str, Any], path: str | pathlib.Path, title: str = "") -> pathlib.Path:
    """Draw one figure of an episode log and return the written PNG path.

    The log is that of :func:`agents.rollout.rollout`: 3-D path vs reference, per-axis errors, attitude, wrench,
    rotor speeds and wind over time.
    """
    plt = _plt()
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
    out = pathlib.Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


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
