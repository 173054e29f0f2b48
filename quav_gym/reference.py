"""Reference trajectories: callables ``t -> RefPoint`` with analytic first and second derivatives.

Every trajectory is a small picklable object (no lambdas), so environments holding one can be pickled and
deep-copied. Book trajectories are assembled from the per-axis building blocks below (:class:`Const`,
:class:`Linear`, :class:`Sinusoid`, :class:`Exponential`, :class:`Sum`, :class:`Piecewise`) in the chapter
modules of :mod:`quav_gym.scenarios`; generic ones (hover, step, circle, helix, lemniscate, square) live here.
Piecewise references use the analytic derivative of the active piece; the jumps at the joints are intended
(the book's references are only C0 there) and no Dirac impulse is emitted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RefPoint:
    """The reference at one instant.

    Attributes:
        pos: Desired position (x_d, y_d, z_d) in the world frame [m].
        vel: Its first derivative [m/s].
        acc: Its second derivative [m/s^2].
        yaw: Desired yaw psi_d [rad].
        yaw_rate: Its first derivative [rad/s].
        yaw_acc: Its second derivative [rad/s^2].
        att: Direct roll/pitch references (phi_d, theta_d, phi_d', theta_d', phi_d'', theta_d'')
            [rad, rad/s, rad/s^2], only for the Ch. 7 scenarios that command attitude directly; else None.
    """

    pos: Array
    vel: Array
    acc: Array
    yaw: float | Array = 0.0
    yaw_rate: float | Array = 0.0
    yaw_acc: float | Array = 0.0
    att: Array | None = None


class AxisFunction(Protocol):
    """A scalar function of time with its first two derivatives."""

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return (f(t), f'(t), f''(t))."""
        ...


@dataclass(frozen=True)
class Const:
    """f(t) = value."""

    value: float

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return (value, 0, 0)."""
        return self.value, 0.0, 0.0


@dataclass(frozen=True)
class Linear:
    """f(t) = slope * t + offset."""

    slope: float
    offset: float = 0.0

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return (f, f', f'')."""
        return self.slope * t + self.offset, self.slope, 0.0


@dataclass(frozen=True)
class Sinusoid:
    """f(t) = amp * sin(omega * (t - t0) + phase) + offset (use phase = pi/2 for a cosine)."""

    amp: float
    omega: float
    phase: float = 0.0
    offset: float = 0.0
    t0: float = 0.0

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return (f, f', f'')."""
        arg = self.omega * (t - self.t0) + self.phase
        s, c = math.sin(arg), math.cos(arg)
        return (self.amp * s + self.offset, self.amp * self.omega * c, -self.amp * self.omega**2 * s)


def cosine(amp: float, omega: float, phase: float = 0.0, offset: float = 0.0, t0: float = 0.0) -> Sinusoid:
    """f(t) = amp * cos(omega * (t - t0) + phase) + offset."""
    return Sinusoid(amp, omega, phase + 0.5 * math.pi, offset, t0)


@dataclass(frozen=True)
class Exponential:
    """f(t) = amp * exp(rate * t + shift) + offset."""

    amp: float
    rate: float
    shift: float = 0.0
    offset: float = 0.0

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return (f, f', f'')."""
        e = self.amp * math.exp(self.rate * t + self.shift)
        return e + self.offset, self.rate * e, self.rate**2 * e


@dataclass(frozen=True)
class Sum:
    """Sum of axis functions."""

    terms: tuple[AxisFunction, ...]

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return (f, f', f'')."""
        v = d = dd = 0.0
        for term in self.terms:
            a, b, c = term.eval(t)
            v, d, dd = v + a, d + b, dd + c
        return v, d, dd


@dataclass(frozen=True)
class Piecewise:
    """Piece ``pieces[i]`` is active on [breaks[i-1], breaks[i]) (first from -inf, last to +inf).

    Attributes:
        breaks: Increasing switching times [s], one fewer than pieces.
        pieces: The axis function of each interval.
    """

    breaks: tuple[float, ...]
    pieces: tuple[AxisFunction, ...]

    def __post_init__(self) -> None:
        if len(self.pieces) != len(self.breaks) + 1:
            raise ValueError("Piecewise needs exactly one more piece than breaks")
        if any(b2 <= b1 for b1, b2 in zip(self.breaks, self.breaks[1:], strict=False)):
            raise ValueError(f"Piecewise breaks must increase, got {self.breaks}")

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return (f, f', f'') of the active piece."""
        i = 0
        for b in self.breaks:
            if t < b:
                break
            i += 1
        return self.pieces[i].eval(t)


def steps(times: Sequence[float], values: Sequence[float]) -> Piecewise:
    """Step function: ``values[i]`` from ``times[i]`` on (times[0] is the start and is ignored)."""
    return Piecewise(tuple(float(t) for t in times[1:]), tuple(Const(float(v)) for v in values))


class Trajectory:
    """Base class of references: ``traj(t)`` returns the :class:`RefPoint` at time t [s]."""

    def __call__(self, t: float) -> RefPoint:
        """Evaluate the reference at time t [s]."""
        raise NotImplementedError

    def position(self, t: float) -> tuple[float, float, float]:
        """Only the desired position at time t [s] (the observation's preview needs no derivatives)."""
        p = self(t).pos
        return float(p[0]), float(p[1]), float(p[2])


@dataclass(frozen=True)
class AxesTrajectory(Trajectory):
    """A reference given axis by axis: x, y, z [m], yaw [rad] and optional direct roll/pitch [rad]."""

    x: AxisFunction
    y: AxisFunction
    z: AxisFunction
    yaw: AxisFunction = field(default_factory=lambda: Const(0.0))
    roll: AxisFunction | None = None
    pitch: AxisFunction | None = None

    def __call__(self, t: float) -> RefPoint:
        """Evaluate the reference at time t [s]."""
        x, y, z = self.x.eval(t), self.y.eval(t), self.z.eval(t)
        yaw = self.yaw.eval(t)
        att = None
        if self.roll is not None or self.pitch is not None:
            r = self.roll.eval(t) if self.roll is not None else (0.0, 0.0, 0.0)
            p = self.pitch.eval(t) if self.pitch is not None else (0.0, 0.0, 0.0)
            att = np.array([r[0], p[0], r[1], p[1], r[2], p[2]])
        return RefPoint(pos=np.array([x[0], y[0], z[0]]), vel=np.array([x[1], y[1], z[1]]),
                        acc=np.array([x[2], y[2], z[2]]), yaw=yaw[0], yaw_rate=yaw[1], yaw_acc=yaw[2], att=att)

    def position(self, t: float) -> tuple[float, float, float]:
        """Only the desired position at time t [s]."""
        return self.x.eval(t)[0], self.y.eval(t)[0], self.z.eval(t)[0]


def hover(pos: Sequence[float] = (0.0, 0.0, 5.0), yaw: float = 0.0) -> AxesTrajectory:
    """Hold a fixed point [m] and yaw [rad]."""
    return AxesTrajectory(Const(pos[0]), Const(pos[1]), Const(pos[2]), Const(yaw))


def step(start: Sequence[float], end: Sequence[float], t_step: float, yaw: float = 0.0) -> AxesTrajectory:
    """Position step from ``start`` to ``end`` [m] at ``t_step`` [s]."""
    axes = [steps((0.0, t_step), (start[i], end[i])) for i in range(3)]
    return AxesTrajectory(axes[0], axes[1], axes[2], Const(yaw))


def circle(center: Sequence[float] = (0.0, 0.0, 5.0), radius: float = 1.0, omega: float = 1.0,
           yaw: float = 0.0) -> AxesTrajectory:
    """Horizontal circle of ``radius`` [m] at angular rate ``omega`` [rad/s], starting at +x of the centre."""
    return AxesTrajectory(cosine(radius, omega, offset=center[0]), Sinusoid(radius, omega, offset=center[1]),
                          Const(center[2]), Const(yaw))


def helix(center: Sequence[float] = (0.0, 0.0, 5.0), radius: float = 1.0, omega: float = 1.0,
          climb: float = 0.1, yaw: float = 0.0) -> AxesTrajectory:
    """Circle of ``radius`` [m] at ``omega`` [rad/s] climbing at ``climb`` [m/s] from ``center``."""
    return AxesTrajectory(cosine(radius, omega, offset=center[0]), Sinusoid(radius, omega, offset=center[1]),
                          Linear(climb, center[2]), Const(yaw))


@dataclass(frozen=True)
class Lemniscate(Trajectory):
    """Figure-eight of Gerono: x = a sin(w t), y = a sin(w t) cos(w t), at height z [m]."""

    center: tuple[float, float, float] = (0.0, 0.0, 5.0)
    a: float = 1.5  # m, half width
    omega: float = 0.6  # rad/s
    yaw: float = 0.0  # rad

    def __call__(self, t: float) -> RefPoint:
        """Evaluate the reference at time t [s]."""
        w, a = self.omega, self.a
        s, c = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        pos = np.array([self.center[0] + a * s, self.center[1] + 0.5 * a * s2, self.center[2]])
        vel = np.array([a * w * c, a * w * c2, 0.0])
        acc = np.array([-a * w * w * s, -2.0 * a * w * w * s2, 0.0])
        return RefPoint(pos=pos, vel=vel, acc=acc, yaw=self.yaw)


@dataclass(frozen=True)
class Square(Trajectory):
    """Closed square path of side ``side`` [m] flown at constant ``speed`` [m/s] (C0 at the corners)."""

    center: tuple[float, float, float] = (0.0, 0.0, 5.0)
    side: float = 2.0
    speed: float = 0.5
    yaw: float = 0.0

    def __call__(self, t: float) -> RefPoint:
        """Evaluate the reference at time t [s]."""
        h = 0.5 * self.side
        corners = ((-h, -h), (h, -h), (h, h), (-h, h))
        leg_t = self.side / self.speed
        k = math.floor(t / leg_t) % 4 if t >= 0 else 0
        tau = min(max(t - math.floor(t / leg_t) * leg_t, 0.0), leg_t) if t >= 0 else 0.0
        (x0, y0), (x1, y1) = corners[k], corners[(k + 1) % 4]
        ux, uy = (x1 - x0) / self.side, (y1 - y0) / self.side
        pos = np.array([self.center[0] + x0 + ux * self.speed * tau,
                        self.center[1] + y0 + uy * self.speed * tau, self.center[2]])
        vel = np.array([ux * self.speed, uy * self.speed, 0.0]) if t >= 0 else np.zeros(3)
        return RefPoint(pos=pos, vel=vel, acc=np.zeros(3), yaw=self.yaw)
