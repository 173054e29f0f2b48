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
from numba import njit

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


#: Reward terms in the order of :class:`RewardWeights` (and of the engine's (N, 8) term arrays).
TERMS = ("alive", "tracking", "velocity", "attitude", "yaw", "effort", "smoothness", "crash")


def weight_vector(w: RewardWeights) -> Array:
    """The weights as a float vector in :data:`TERMS` order (what the compiled engine reads)."""
    return np.array([getattr(w, name) for name in TERMS], dtype=np.float64)


@njit(cache=True)
def reward_terms_1(pos_err: Array, vel_err: Array, tilt: float, yaw_err: float, action: Array,
                   prev_action: Array, crashed: bool, w: Array, out: Array) -> float:
    """Write the signed reward terms (TERMS order) of one control step into ``out``; return their sum.

    The one implementation of the reward: :func:`reward` and the batched engine call it.
    """
    e2 = pos_err[0] * pos_err[0] + pos_err[1] * pos_err[1] + pos_err[2] * pos_err[2]
    v2 = vel_err[0] * vel_err[0] + vel_err[1] * vel_err[1] + vel_err[2] * vel_err[2]
    a2 = 0.0
    d2 = 0.0
    for i in range(4):
        a2 += action[i] * action[i]
        d = action[i] - prev_action[i]
        d2 += d * d
    out[0] = w[0]
    out[1] = -w[1] * math.sqrt(e2)
    out[2] = -w[2] * math.sqrt(v2)
    out[3] = -w[3] * tilt
    out[4] = -w[4] * abs(yaw_err)
    out[5] = -w[5] * a2
    out[6] = -w[6] * d2
    out[7] = -w[7] if crashed else 0.0
    total = 0.0
    for i in range(8):
        total += out[i]
    return total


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
    out = np.empty(8)
    f64 = np.float64
    total = reward_terms_1(np.ascontiguousarray(pos_err, f64), np.ascontiguousarray(vel_err, f64), float(tilt),
                           float(yaw_err), np.ascontiguousarray(action, f64), np.ascontiguousarray(prev_action, f64),
                           bool(crashed), weight_vector(w), out)
    return float(total), dict(zip(TERMS, out.tolist(), strict=True))
