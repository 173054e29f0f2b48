"""Reward of ``QuavWind-v0``: documented terms, each reported in ``info["reward_terms"]``.

Per control step (docs/tasks.md#reward), with e = p - p_ref:

=============  ==============================================  =================
term           value                                           default weight
=============  ==============================================  =================
alive          +w                                              0.0
proximity      +w * exp(-||e|| / TRACKING_SCALE), 0 on the     1.0
               terminating step (TRACKING_SCALE = 0.5 m)
tracking       -w * ||e||  [m]                                 0.0
velocity       -w * ||v - v_ref||  [m/s]                       0.05
attitude       -w * tilt of b_z from e_z [rad]                 0.05
yaw            -w * |wrap(psi - psi_ref)| [rad]                0.05
effort         -w * ||a||^2 (normalised action)                0.005
smoothness     -w * ||a - a_prev||^2 (chattering)              0.02
crash          -w on the step that terminates                  200.0
tracking_sq    -w * ||e||^2  [m^2]                             0.0
=============  ==============================================  =================

Why this default (docs/tasks.md#reward, with its measurement): the episode return should order policies as the
benchmark does, tracking error first. The bounded proximity term is the reward of a step flown, between 0 (far
away) and 1 (on the reference): it halves per 0.35 m of error, so a 0.05 m controller earns 0.90 per step and
a 0.3 m one 0.55 (0.95 and 0.70 under the old alive-minus-error reward), and it never turns negative, so
ending an episode early always forfeits reward (the old ``1 - ||e||`` went negative beyond 1 m, where crashing
became the better choice).
The crash penalty of 200 is twice the discounted value of flying perfectly for ever at the zoo's
gamma = 0.99 (1 / (1 - gamma) = 100), so avoiding a crash matters even where the proximity term has decayed.
The velocity, attitude and yaw terms are small shaping (a tilt is needed to hold position in wind); effort
and smoothness are the chattering terms, an order below tracking, so they only break ties.

The squared tracking term (off by default) is the one whose episode sum is the benchmark's squared error: the
proximity term is nearly linear in ||e|| near the reference, so it weighs the large errors of a transient (the
catch-up from rest) less than the RMSE does. It comes last so the indices of the older terms stay.

The weights of the earlier default (alive 1, tracking 1, velocity 0.1, attitude 0.2, yaw 0.1, effort 0.01,
smoothness 0.05, crash 100, proximity 0) are :data:`LEGACY_WEIGHTS`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

import numpy as np
import numpy.typing as npt
from numba import njit

Array = npt.NDArray[np.float64]

#: Error at which the proximity term has fallen to 1/e [m].
TRACKING_SCALE = 0.5


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (all >= 0); see the module docstring for each term and its unit."""

    alive: float = 0.0
    proximity: float = 1.0
    tracking: float = 0.0
    velocity: float = 0.05
    attitude: float = 0.05
    yaw: float = 0.05
    effort: float = 0.005
    smoothness: float = 0.02
    crash: float = 200.0
    tracking_sq: float = 0.0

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

    def to_dict(self) -> dict[str, float]:
        """The weights as plain data (what ``reward_weights=`` accepts)."""
        return asdict(self)


#: Reward terms in the order of :class:`RewardWeights` (and of the engine's (N, len(TERMS)) term arrays).
TERMS = tuple(f.name for f in fields(RewardWeights))

#: The default weights before the proximity term (``reward_weights=LEGACY_WEIGHTS`` flies the old reward).
LEGACY_WEIGHTS: dict[str, float] = {"alive": 1.0, "proximity": 0.0, "tracking": 1.0, "velocity": 0.1,
                                    "attitude": 0.2, "yaw": 0.1, "effort": 0.01, "smoothness": 0.05, "crash": 100.0}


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
    e = math.sqrt(e2)
    out[0] = w[0]
    # The terminating step earns no proximity: a non-finite state reports a zero error.
    out[1] = 0.0 if crashed else w[1] * math.exp(-e / TRACKING_SCALE)
    out[2] = -w[2] * e
    out[3] = -w[3] * math.sqrt(v2)
    out[4] = -w[4] * tilt
    out[5] = -w[5] * abs(yaw_err)
    out[6] = -w[6] * a2
    out[7] = -w[7] * d2
    out[8] = -w[8] if crashed else 0.0
    out[9] = -w[9] * e2
    total = 0.0
    for i in range(out.shape[0]):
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
    out = np.empty(len(TERMS))
    f64 = np.float64
    total = reward_terms_1(np.ascontiguousarray(pos_err, f64), np.ascontiguousarray(vel_err, f64), float(tilt),
                           float(yaw_err), np.ascontiguousarray(action, f64), np.ascontiguousarray(prev_action, f64),
                           bool(crashed), weight_vector(w), out)
    return float(total), dict(zip(TERMS, out.tolist(), strict=True))
