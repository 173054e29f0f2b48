"""One ablation table of every residual-agent configuration that has been scored.

``python -m scripts.ablation_table`` reads the tables of every ``results/agents*.md`` report (each written by
``python scripts/agents_experiment.py report --configs ...``: 5 training seeds per configuration, 100 paired
evaluation seeds) and the configurations' settings in ``scripts/agents_experiment.CONFIGS``, and writes
``results/ablation.md``: one row per configuration with its axes (algorithm, level, history, critic, reward,
training episode length, hyperparameters, steps) beside its score. Nothing is flown here; each figure is copied
from the report named in its row, so the table is exactly as current as the reports.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.report import markdown_head  # noqa: E402
from agents.residual import DEFAULT_SCALES  # noqa: E402
from quav_gym import scenarios  # noqa: E402
from scripts.agents_experiment import ALGO_NAMES, CONFIGS, SEARCHED_FILES, SETTLED_HEAD  # noqa: E402


def report_rows(path: Path) -> dict[str, dict[str, str]]:
    """Configuration id -> {column header: cell} of the configuration table of one report."""
    lines = path.read_text().splitlines()
    out: dict[str, dict[str, str]] = {}
    header: list[str] | None = None
    for line in lines:
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if header is None:
            header = cells
            continue
        if set(line) <= set("|-: "):
            continue
        if header[0] != "configuration":
            continue
        hit = re.search(r"\(`([a-z0-9-]+)`\)", cells[0])
        if hit:
            out[hit.group(1)] = dict(zip(header, cells, strict=False))
    return out


def axes(name: str) -> dict[str, str]:
    """The ablation axes of one configuration, from its TrainArgs keywords."""
    kw: dict[str, Any] = CONFIGS[name][0]
    reward = "default"
    weights = (kw.get("env_kwargs") or {}).get("reward_weights")
    if weights:
        reward = "+ " + ", ".join(f"{k} {v:g}" for k, v in weights.items())
    hp = Path(kw.get("hyperparams_file", "agents/hyperparams/ppo-engine.yaml")).name
    if kw["algo"] == "ars":  # no YAML: the settings of agents.ars.ARSArgs that the configuration sets
        hp = "agents.ars defaults + " + ", ".join(f"{k} {v}" for k, v in kw["ars"].items())
    elif kw.get("hyperparams"):
        hp += " + " + ", ".join(f"{k}" for k in kw["hyperparams"])
    prior = "none" if "prior" in kw and kw["prior"] is None else kw.get("prior", "best tuned")
    searched = " (searched)" if any(f.name in hp for f in SEARCHED_FILES) else ""
    level = kw.get("level", "wrench")
    scale = kw.get("residual_scale", DEFAULT_SCALES[level])
    unit = " m/s^2" if level == "acceleration" else ""  # the wrench residual is a fraction of the action box
    critic = "asymmetric" if kw.get("asymmetric") else "none" if kw["algo"] == "ars" else "shared"
    episode = f"{(kw.get('env_kwargs') or {}).get('episode_s', scenarios.get('default').duration):g} s"
    if kw.get("clock_cap_s") is not None:
        episode += f", clock capped at {kw['clock_cap_s']:g} s"
    return {"algorithm": ALGO_NAMES[kw["algo"]], "scale": "-" if prior == "none" else f"{scale:.2g}{unit}",
            "prior": str(prior), "level": "-" if prior == "none" else level,
            "history": str(kw.get("history") or 1), "critic": critic,
            "reward": reward, "episode": episode, "hyperparameters": hp + searched}


def main() -> None:
    """Write results/ablation.md."""
    rows: dict[str, tuple[str, dict[str, str]]] = {}
    # Newer reports win over older ones for the same configuration (agents.md first, then the rest by name).
    reports = sorted((ROOT / "results").glob("agents*.md"), key=lambda p: (p.name != "agents.md", p.name))
    for path in reports:
        for name, row in report_rows(path).items():
            rows[name] = (path.name, row)
    out = [*markdown_head("Ablation: every residual-agent configuration scored so far",
                          "python -m scripts.ablation_table"),
           "Each row is copied from the report it names (`results/<report>`, made by "
           "`python scripts/agents_experiment.py train --configs NAME` then `report --configs NAME --out ...`): "
           "5 training seeds per configuration, each configuration's RMSE on an evaluation seed is the mean over "
           "its 5 agents, 100 paired evaluation seeds 10000..10099 of the default task, differences agent - prior "
           "with 95 % bootstrap CIs (negative = better). The prior is tuned `nlimc` (the best tuned baseline) "
           "unless the row names another. Residual scale: the bound of the residual (acceleration level: per axis "
           "of the virtual acceleration; wrench level: fraction of the action box). History 1 = the current "
           "observation only. Training episode: the length of the training episodes (every evaluation flies the "
           "task's 20 s). Hyperparameters: the file "
           "under `agents/hyperparams/` and the keys the configuration overrides. The settled column is the same "
           "paired difference over t >= 2 s only (docs/conventions.md#metrics); reports written before that "
           "metric existed say 'not measured'.", "",
           "| configuration | algorithm | prior | level | residual scale | history | critic | reward "
           "| training episode | hyperparameters "
           "| steps/seed "
           "| RMSE [m] [95 % CI] | agent - prior [m] [95 % CI] | relative | P(improve) | crash | torque TV [N m/s] "
           f"| {SETTLED_HEAD} | report |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    scored = [n for n in CONFIGS if n in rows]
    for name in scored:
        report, r = rows[name]
        a = axes(name)
        prior = r.get("prior", a["prior"] if a["prior"] != "best tuned" else "nlimc")
        out.append(f"| `{name}` | {a['algorithm']} | {prior} | {a['level']} | {a['scale']} | {a['history']} | "
                   f"{a['critic']} | "
                   f"{a['reward']} | {a['episode']} | {a['hyperparameters']} | {r['steps/seed']} | "
                   f"{r['RMSE mean [95 % CI]']} | "
                   f"{r['agent - prior [95 % CI]']} | {r['relative']} | {r['P(improve)']} | {r['crash']} | "
                   f"{r['torque TV [N m/s]']} | {r.get(SETTLED_HEAD, 'not measured')} | {report} |")
    missing = [n for n in CONFIGS if n not in rows]
    if missing:
        out += ["", "Declared but not yet scored: " + ", ".join(f"`{n}`" for n in missing) + "."]
    (ROOT / "results" / "ablation.md").write_text("\n".join(out) + "\n")
    print(f"wrote results/ablation.md: {len(scored)} configurations from {len(reports)} reports")


if __name__ == "__main__":
    main()
