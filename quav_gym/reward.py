"""Reward of ``QuavWind-v0``: documented terms, each reported in ``info["reward_terms"]``.

Per control step:

=============  ==============================================  =================
term           value                                           default weight
=============  ==============================================  =================
alive          +w                                              1.0
tracking       -w * ||p - p_ref||  [m]                         1.0
velocity       -w * ||v - v_ref||  [m/s]                       0.1
attitude       -w * tilt of b_z from e_z [rad]                 0.2
yaw            -w * |wrap(psi - psi_ref)| [rad]                0.1
effort         -w * ||a||^2 (normalised action)                0.01
smoothness     -w * ||a - a_prev||^2                           0.05
crash          -w on the step that terminates                  100.0
=============  ==============================================  =================

The alive bonus makes hovering within 1 m of the reference worth more than ending the episode, and the
crash penalty exceeds what any finite tail of steps can earn back, so neither a suicidal nor a
"drift away slowly" policy is optimal.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (all >= 0)."""

    alive: float = 1.0
    tracking: float = 1.0
    velocity: float = 0.1
    attitude: float = 0.2
    yaw: float = 0.1
    effort: float = 0.01
    smoothness: float = 0.05
    crash: float = 100.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"reward_weights[{f.name!r}] must be a finite number >= 0, got {v!r}")

    @classmethod
    def from_dict(cls, d: Mapping[str, float] | None) -> RewardWeights:
        """Weights with the given entries overridden; unknown names raise ValueError."""
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"reward_weights: unknown terms {sorted(unknown)}; known: {sorted(known)}")
        return cls(**{k: float(v) for k, v in d.items()})


def reward(pos_err: Array, vel_err: Array, tilt: float, yaw_err: float, action: Array, prev_action: Array,
           crashed: bool, w: RewardWeights) -> tuple[float, dict[str, float]]:
    """Reward of one control step and its terms (signed contributions that sum to the reward).

    Args:
        pos_err: Position error p - p_ref [m].
        vel_err: Velocity error v - v_ref [m/s].
        tilt: Tilt angle of the body z axis [rad].
        yaw_err: Wrapped yaw error [rad].
        action: Normalised action applied this step.
        prev_action: Normalised action of the previous step (zeros at the first step).
        crashed: Whether this step terminates the episode.
        w: Weights.

    Returns:
        (reward, terms).
    """
    da = action - prev_action
    terms = {
        "alive": w.alive,
        "tracking": -w.tracking * float(np.sqrt(pos_err @ pos_err)),
        "velocity": -w.velocity * float(np.sqrt(vel_err @ vel_err)),
        "attitude": -w.attitude * float(tilt),
        "yaw": -w.yaw * abs(float(yaw_err)),
        "effort": -w.effort * float(action @ action),
        "smoothness": -w.smoothness * float(da @ da),
        "crash": -w.crash if crashed else 0.0,
    }
    return float(sum(terms.values())), terms
