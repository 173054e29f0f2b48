"""How large are the shipped agents' corrections, in the catch-up and after it?

    python -m scripts.residual_magnitude [--configs ppo-acc-searched-10m ...] [--seeds 20]

The PPO residual agents improve the catch-up from rest by 2 % at most (results/ablation.md) although a fixed
correction of up to 2 m/s^2 shortens it by 22-30 % where it was fitted (results/catchup_feedforward.md). This script
measures what the agents actually add to the prior's virtual acceleration: each shipped acceleration-level agent
(``results/agents/<configuration>/``) flies validation seeds 9000.. of the default task (training range) on the
batched engine, and :attr:`agents.residual.ResidualPolicy.last_residual` is read after every step. Per axis:
mean |residual| over the first second, the largest |residual| of the first second (mean over seeds), and mean
|residual| from t = 2 s on, against the configuration's bound.

Writes ``results/residual_magnitude.md``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quav_gym.metrics import SETTLE_AFTER_S  # noqa: E402

#: The shipped acceleration-level agents on tuned NLIMC (PPO, and ARS for contrast), by default.
DEFAULT_CONFIGS = ("ppo-acc-searched", "ppo-acc-searched-10m", "ppo-acc-s2-5m", "ppo-acc-s2-noise-5m",
                   "ppo-acc-s2-sq-5m", "ppo-acc-s2-g995-5m", "ppo-acc-s2-lr3-5m", "ppo-acc-s2-lr3-ep5-5m",
                   "ars-acc", "ars-acc-clip3", "ars-acc-ff30", "ars-acc-ff30-fade", "ars-acc-ff30-fade-m40")
#: First validation seed (the training-range seeds that pick the shipped agents).
FIRST_SEED = 9000
#: The catch-up window [s].
START_S = 1.0


class Recorder:
    """A residual policy behind SB3's ``predict`` that keeps the residual of every call, (steps, n, 3)."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.residuals: list[npt.NDArray[np.float64]] = []

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:
        """The policy's actions; its applied residual is kept."""
        out = self.policy.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)
        self.residuals.append(self.policy.last_residual)  # a new array at every call
        return out


def magnitudes(run: Path, seeds: list[int]) -> dict[str, Any]:
    """Per-axis |residual| statistics [m/s^2] of one shipped agent over ``seeds`` (module docstring)."""
    from agents.evaluate import load_agent
    from agents.rollout import rollout_batch

    spec = load_agent(run)
    policy = spec.target
    if getattr(policy, "level", "wrench") != "acceleration":
        raise ValueError(f"{run} is not an acceleration-level residual agent")
    rec = Recorder(policy)
    logs = rollout_batch(rec, seeds, {})
    res = np.abs(np.stack(rec.residuals))  # (steps, n, 3)
    dt = float(np.diff(logs[0]["t"][:2])[0])  # control period [s]
    k_start, k_settle = round(START_S / dt), round(SETTLE_AFTER_S / dt)
    lengths = [len(log["t"]) for log in logs]
    start = np.stack([res[:k_start, i] for i in range(len(seeds))])  # (n, k_start, 3)
    settled = [res[k_settle:lengths[i], i] for i in range(len(seeds)) if lengths[i] > k_settle]
    return {"scale": float(policy.scale), "start_mean": start.mean(axis=(0, 1)), "start_max": start.max(axis=1).mean(0),
            "settled_mean": np.mean([s.mean(axis=0) for s in settled], axis=0) if settled else np.full(3, np.nan),
            "share_over_half": float(np.mean(start > 0.5 * float(policy.scale)))}


def main(argv: list[str] | None = None) -> None:
    """Measure every configuration and write the table."""
    from agents.report import markdown_head

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", nargs="+", default=list(DEFAULT_CONFIGS),
                    help="shipped acceleration-level agents under results/agents/")
    ap.add_argument("--seeds", type=int, default=20, help=f"validation seeds {FIRST_SEED}..{FIRST_SEED}+N-1")
    ap.add_argument("--out", default=str(ROOT / "results" / "residual_magnitude.md"))
    ns = ap.parse_args(argv)
    if not 1 <= ns.seeds <= 1000:
        ap.error(f"--seeds must lie in 1..1000, got {ns.seeds}")
    missing = [c for c in ns.configs if not (ROOT / "results" / "agents" / c / "config.yml").is_file()]
    if missing:
        ap.error(f"--configs: no shipped agent under results/agents/ for {', '.join(missing)}")
    t0 = time.perf_counter()
    seeds = list(range(FIRST_SEED, FIRST_SEED + ns.seeds))
    rows = {c: magnitudes(ROOT / "results" / "agents" / c, seeds) for c in ns.configs}

    def axes(v: npt.NDArray[np.float64]) -> str:
        return " / ".join(f"{x:.3f}" for x in v)

    cmd = f"python -m scripts.residual_magnitude --configs {' '.join(ns.configs)} --seeds {ns.seeds}"
    lines = [*markdown_head("What the residual agents add to NLIMC's virtual acceleration", cmd),
             f"{time.perf_counter() - t0:.0f} s wall. Each shipped agent (`results/agents/<configuration>/`, its "
             f"configuration's best seed on the validation seeds) flies validation seeds {seeds[0]}..{seeds[-1]} "
             "of the default task (training range). |residual| per axis x / y / z [m/s^2] as applied (the model's "
             f"output clipped to its box, times the bound): mean over the first {START_S:g} s (the catch-up from "
             f"rest), the largest in that second (mean over seeds), the share of first-second values above half "
             f"the bound (any axis), and the mean from t = {SETTLE_AFTER_S:g} s on. For comparison, the open-loop "
             "correction fitted on training seeds within 2 m/s^2 uses up to the whole bound "
             "(results/catchup_feedforward.md).", "",
             "| configuration | bound [m/s^2] | mean, first second | largest, first second | share above half the "
             f"bound | mean from {SETTLE_AFTER_S:g} s |", "|---|---|---|---|---|---|"]
    for c, r in rows.items():
        lines.append(f"| `{c}` | {r['scale']:.2g} | {axes(r['start_mean'])} | {axes(r['start_max'])} | "
                     f"{100 * r['share_over_half']:.1f} % | {axes(r['settled_mean'])} |")
    Path(ns.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
