"""Training seeds whose randomised vehicle is among the lightest: the corner where the tuned sets crash.

``python -m scripts.light_seeds [--quantile 0.1] [--below 5000] [--plus 500]`` prints, as a ``train.py tune
--seeds`` list, every training seed below ``--below`` whose vehicle mass is at or under the ``--quantile`` mass
quantile of all 10,000 training seeds, plus seeds ``0..plus-1`` (typical vehicles, so a study keeps its accuracy
on the whole distribution). Only the reset's plant draw is read (no flight, no outcome), so choosing seeds this way
selects nothing on results. Why: in ``results/soak.md`` 62-100 % of every tuned controller's crashes fall on the
lightest 10 % of vehicles (docs/controllers.md#tuning).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import quav_gym  # noqa: F401  (registers QuavWind-v0)
from agents.tune import TRAIN_SEED_STOP, format_seeds


def masses(n: int = TRAIN_SEED_STOP) -> np.ndarray:
    """Vehicle mass [kg] of the default task's reset with each seed 0..n-1."""
    env = gym.make("QuavWind-v0")
    return np.array([env.reset(seed=s)[1]["params"]["m"] for s in range(n)])


def light_seeds(quantile: float = 0.1, below: int = 5000, plus: int = 500,
                n: int = TRAIN_SEED_STOP) -> tuple[list[int], float]:
    """The seed list (sorted) and the mass threshold [kg] (the ``quantile`` of the masses of seeds 0..n-1).

    Raises:
        ValueError: ``quantile`` outside (0, 1), or ``below``/``plus`` outside 0..n.
    """
    if not 0 < quantile < 1:
        raise ValueError(f"quantile: must lie in (0, 1), got {quantile!r}")
    if not (0 <= below <= n and 0 <= plus <= n):
        raise ValueError(f"below and plus: must lie in 0..{n}, got {below}, {plus}")
    m = masses(n)
    q = float(np.quantile(m, quantile))
    light = {s for s in range(below) if m[s] <= q}
    return sorted(light | set(range(plus))), q


def main() -> None:
    """Print the seed list, then a comment line saying what it holds."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quantile", type=float, default=0.1, help="mass quantile of the light vehicles, in (0, 1)")
    ap.add_argument("--below", type=int, default=5000, help="light seeds are taken from 0..below-1")
    ap.add_argument("--plus", type=int, default=500, help="also seeds 0..plus-1")
    a = ap.parse_args()
    try:
        seeds, q = light_seeds(a.quantile, a.below, a.plus)
    except ValueError as exc:
        ap.error(str(exc))
    print(format_seeds(seeds))
    print(f"# {len(seeds)} seeds: mass <= {q:.4f} kg in 0..{a.below - 1}, plus 0..{a.plus - 1}")


if __name__ == "__main__":
    main()
