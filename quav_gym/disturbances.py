"""The book's additive disturbance profiles d(t) (docs/model.md#additive-disturbances).

A disturbance returns six accelerations at time t: (d_x, d_y, d_z) [m/s^2] added to the translational
acceleration in the world frame, and (d_phi, d_theta, d_psi) [rad/s^2] added to the angular acceleration.
Deterministic profiles are built from the axis functions of :mod:`quav_gym.reference` (only their value is
used); random ones draw from the generator handed to :meth:`Disturbance.reset` (the env's disturbance
stream) and nothing else.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from quav_gym.reference import AxisFunction

Array = npt.NDArray[np.float64]

#: Channel order of every disturbance vector.
CHANNELS = ("x", "y", "z", "phi", "theta", "psi")


class Disturbance:
    """Base class: ``reset(rng)`` once per episode, then ``d(t)`` -> (6,) accelerations."""

    def reset(self, rng: np.random.Generator) -> None:
        """Draw whatever is random for a new episode from ``rng`` (deterministic profiles ignore it)."""

    def __call__(self, t: float) -> Array:
        """Accelerations (d_x, d_y, d_z [m/s^2], d_phi, d_theta, d_psi [rad/s^2]) at time t [s]."""
        raise NotImplementedError


@dataclass(frozen=True)
class NoDisturbance(Disturbance):
    """d(t) = 0."""

    def __call__(self, t: float) -> Array:
        """Zero accelerations."""
        return np.zeros(6)


@dataclass(frozen=True)
class Window:
    """``signal`` on [t_start, t_end], zero outside (the book's "t in [10, 30], else 0")."""

    signal: AxisFunction
    t_start: float = -math.inf
    t_end: float = math.inf

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return (value, 0, 0); derivatives of disturbances are never needed."""
        return (self.signal.eval(t)[0] if self.t_start <= t <= self.t_end else 0.0), 0.0, 0.0


@dataclass(frozen=True)
class GaussianPulse:
    """amp * exp(-0.5 ((t - t_center) / width)^2), e.g. the 12 m/s^2 load pulses of Ch. 8 Sim 3."""

    amp: float
    t_center: float
    width: float

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return (value, 0, 0)."""
        return self.amp * math.exp(-0.5 * ((t - self.t_center) / self.width) ** 2), 0.0, 0.0


@dataclass(frozen=True)
class ChannelDisturbance(Disturbance):
    """A deterministic profile: one axis function (or None for zero) per channel, in :data:`CHANNELS` order."""

    channels: tuple[AxisFunction | None, ...]

    def __post_init__(self) -> None:
        if len(self.channels) != 6:
            raise ValueError(f"ChannelDisturbance needs 6 channels {CHANNELS}, got {len(self.channels)}")

    def __call__(self, t: float) -> Array:
        """Accelerations at time t [s]."""
        return np.array([0.0 if f is None else f.eval(t)[0] for f in self.channels])


def channels(**signals: AxisFunction) -> ChannelDisturbance:
    """Build a :class:`ChannelDisturbance` by channel name, e.g. ``channels(x=..., phi=...)``."""
    unknown = set(signals) - set(CHANNELS)
    if unknown:
        raise ValueError(f"unknown disturbance channels {sorted(unknown)}; use {CHANNELS}")
    return ChannelDisturbance(tuple(signals.get(c) for c in CHANNELS))


@dataclass
class GaussianHold(Disturbance):
    """Gaussian random disturbance held for ``hold`` seconds (Simulink "Random Number" style).

    d_i(t) = mean_i + sigma_i xi_i[floor(t / hold)], xi ~ N(0, 1) i.i.d. per channel and hold interval, drawn
    lazily in blocks from the episode's generator so any duration works and the same seed repeats exactly.

    Attributes:
        sigma: Standard deviation per channel [m/s^2 or rad/s^2].
        hold: Hold interval [s].
        mean: Mean per channel.
    """

    sigma: Sequence[float]
    hold: float = 0.01
    mean: Sequence[float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    _block: int = 1024
    _rng: np.random.Generator | None = field(default=None, repr=False)
    _samples: Array = field(default_factory=lambda: np.zeros((0, 6)), repr=False)

    def __post_init__(self) -> None:
        if len(self.sigma) != 6 or len(self.mean) != 6:
            raise ValueError("GaussianHold needs six sigmas and six means")
        if not self.hold > 0:
            raise ValueError(f"GaussianHold.hold must be > 0 s, got {self.hold}")
        self._sigma = np.asarray(self.sigma, dtype=np.float64)
        self._mean = np.asarray(self.mean, dtype=np.float64)

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new random sequence from ``rng``."""
        self._rng = rng
        self._samples = np.zeros((0, 6))

    def __call__(self, t: float) -> Array:
        """Accelerations at time t [s]."""
        if self._rng is None:
            raise RuntimeError("GaussianHold: call reset(rng) before sampling")
        k = max(0, math.floor(t / self.hold + 1e-9))
        while k >= self._samples.shape[0]:
            self._samples = np.vstack([self._samples, self._rng.standard_normal((self._block, 6))])
        return self._mean + self._sigma * self._samples[k]


@dataclass(frozen=True)
class SumDisturbance(Disturbance):
    """Sum of disturbances (e.g. a deterministic profile plus Gaussian noise)."""

    parts: tuple[Disturbance, ...]

    def reset(self, rng: np.random.Generator) -> None:
        """Reset every part, each with its own generator spawned from ``rng``."""
        for part, sub in zip(self.parts, rng.spawn(len(self.parts)), strict=True):
            part.reset(sub)

    def __call__(self, t: float) -> Array:
        """Accelerations at time t [s]."""
        out = np.zeros(6)
        for part in self.parts:
            out += part(t)
        return out
