"""Per-episode domain randomisation and time-varying plant parameters, as pure functions of a generator.

:func:`sample_params` draws one plant per episode (the book's +-30 % mass/inertia uncertainty scenarios and
the default task). A :class:`ParamSchedule` varies the plant inside an episode
(docs/model.md#time-varying-plant-parameters); the env evaluates it once per control step and holds the result over the
sub-steps. Controllers always keep the nominal parameters: the difference is part of the disturbance they must reject.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from quav_gym.params import QuadParams

#: Default relative half-ranges of the default task (docs/model.md#randomisation): uniform factor in [1 - r, 1 + r].
DEFAULT_RANGES: dict[str, float] = {
    "m": 0.30,  # mass: the book's +-30 % uncertainty scenarios (Ch. 5 S2, Ch. 10 S3)
    "ixx": 0.30,  # roll inertia, drawn independently of the others
    "iyy": 0.30,  # pitch inertia
    "izz": 0.30,  # yaw inertia
    "k_trans": 0.30,  # each translational drag coefficient (k1, k2, k3) independently
    "k_rot": 0.30,  # each rotational drag coefficient (k4, k5, k6) independently
    "cda": 0.30,  # parasitic drag area (no effect while it is 0)
    "kp": 0.05,  # thrust coefficient: propeller-to-propeller spread of a few percent
    "cd": 0.10,  # drag-torque coefficient: less well known than kp
    "tau_m": 0.30,  # motor time constant
}

_VECTOR_FIELDS = ("k_trans", "k_rot")


@dataclass(frozen=True)
class RandomizationSpec:
    """Relative half-ranges r of uniform factors U[1 - r, 1 + r] per parameter (0 or absent: not varied).

    Attributes:
        ranges: Field name of :class:`~quav_gym.params.QuadParams` -> half-range (0 <= r < 1).
    """

    ranges: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_RANGES))

    def __post_init__(self) -> None:
        allowed = set(QuadParams.__dataclass_fields__) - {"g", "ideal_actuators", "rot_drag_book"}
        for name, r in self.ranges.items():
            if name not in allowed:
                raise ValueError(f"cannot randomize {name!r}; choose from {sorted(allowed)}")
            if not (0.0 <= float(r) < 1.0):
                raise ValueError(f"randomization half-range of {name!r} must be in [0, 1), got {r!r}")

    @classmethod
    def from_overrides(cls, overrides: Mapping[str, float] | None) -> RandomizationSpec:
        """The default ranges updated with ``overrides`` (e.g. ``{"m": 0.1, "kp": 0.0}``)."""
        ranges = dict(DEFAULT_RANGES)
        ranges.update(overrides or {})
        return cls(ranges)


def sample_params(nominal: QuadParams, spec: RandomizationSpec, rng: np.random.Generator) -> QuadParams:
    """Draw one plant: every listed field multiplied by its own uniform factor (vector fields per axis).

    Fields are drawn in the sorted order of their names so that adding a field to a spec never changes the
    draws of the fields before it.
    """
    changes: dict[str, object] = {}
    for name in sorted(spec.ranges):
        r = float(spec.ranges[name])
        value = getattr(nominal, name)
        if name in _VECTOR_FIELDS:
            f = rng.uniform(1.0 - r, 1.0 + r, size=3)
            changes[name] = tuple(float(v * fi) for v, fi in zip(value, f, strict=True))
        else:
            changes[name] = float(value * rng.uniform(1.0 - r, 1.0 + r))
    return nominal.replace(**changes)


class ParamSchedule:
    """Plant parameters that vary during an episode (docs/model.md#time-varying-plant-parameters).

    ``reset(plant, rng)`` receives the episode's plant and the disturbance stream; ``schedule(t)`` returns the
    plant at time t [s]. Subclasses hold their random draws, so one instance serves one env.
    """

    def reset(self, plant: QuadParams, rng: np.random.Generator) -> None:
        """Start a new episode around ``plant``."""
        self.plant = plant

    def __call__(self, t: float) -> QuadParams:
        """The plant parameters at time t [s]."""
        raise NotImplementedError
