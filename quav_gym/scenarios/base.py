"""The :class:`Scenario` record and the registry of named scenarios.

A scenario is everything that defines one simulation of the book or one task (docs/tasks.md#scenario-ids): reference,
disturbances, nominal parameter set, plant perturbation, wind, sensor noise, initial state, duration, preset,
control and simulation periods, and the controllers the book compares on it. Scenarios are registered as
**factories** so every environment gets fresh objects (random disturbances hold per-episode state).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from quav_gym.disturbances import Disturbance, NoDisturbance
from quav_gym.params import BOOK_QUAV, Preset, QuadParams, apply_preset
from quav_gym.randomize import ParamSchedule, RandomizationSpec
from quav_gym.reference import Trajectory


@dataclass(frozen=True)
class WindSpec:
    """Wind of a scenario (see :mod:`quav_gym.wind`).

    Attributes:
        mean: Mean wind speed [m/s], or a (low, high) range drawn uniformly per episode.
        direction: Direction the wind blows toward, from +x counter-clockwise [rad], a (low, high) range, or
            None for uniform in [0, 2 pi).
        turbulence: ``"mil"`` (W20 = the episode's mean wind at 20 ft, docs/model.md#mil-turbulence),
            a Dryden severity ``"light"``/``"moderate"``/``"severe"``, an explicit W20 [m/s], or None.
        altitude: Altitude at which the Dryden scales are evaluated, fixed per episode [m].
        gusts: 1-cosine gusts as dicts of :class:`quav_gym.wind.Gust` fields.
        shear_exponent: Power-law shear exponent (0: none), mean wind scaled by (z / shear_ref)^exponent.
        shear_ref: Reference height of the shear law [m].
    """

    mean: float | tuple[float, float] = 0.0
    direction: float | tuple[float, float] | None = 0.0
    turbulence: str | float | None = None
    altitude: float = 5.0
    gusts: tuple[Mapping[str, Any], ...] = ()
    shear_exponent: float = 0.0
    shear_ref: float = 5.0


@dataclass(frozen=True)
class InitialState:
    """Initial state of a scenario.

    Attributes:
        pos: Position [m]; None starts on the reference.
        euler: ZYX Euler angles [rad].
        vel: Velocity [m/s]; None with ``pos=None`` starts at rest.
        pos_spread: Half-width of a uniform random position offset per axis [m] (0: deterministic).
        euler_spread: Half-width of a uniform random attitude offset per angle [rad].
    """

    pos: tuple[float, float, float] | None = (0.0, 0.0, 0.0)
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pos_spread: float = 0.0
    euler_spread: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """One named simulation.

    Attributes:
        name: Canonical id, e.g. ``"ch3-s1"`` or ``"default"``.
        description: One line for listings.
        reference: The trajectory to track.
        duration: Episode length [s].
        preset: Plant preset, ``"book"`` (ideal actuators, Table A.1 drag, no wind) or ``"realistic"``.
        nominal: Chapter's nominal parameter set (what controllers are told), before the preset.
        disturbance: Additive disturbance accelerations.
        plant_factors: Fixed multiplicative factors of plant fields (e.g. ``{"m": 0.5}``), applied before
            randomisation.
        randomization: Per-episode random plant factors, or None.
        param_schedule: Time-varying plant parameters, or None.
        wind: Wind, or None.
        obs_noise: Standard deviation of the additive Gaussian sensor noise, SI units of each state.
        init: Initial state.
        ctrl_dt: Control period [s].
        sim_dt: Integration step [s].
        strict_termination: Also terminate on ground contact and position error (default task, wind tasks);
            book scenarios stop only on divergence (docs/tasks.md#termination).
        chapter: Book chapter (0 for tasks that are not from the book).
        controllers: Registry ids of the controllers the book compares on this scenario.
        controller_config: Per-id constructor options the book's comparison used on this scenario (e.g. the
            ``ch4`` gain set of ``b-smc`` in Ch. 4-5); ``agents.policies.ControllerPolicy`` applies them when it
            builds a controller by id for this scenario, under any options the caller passes.
    """

    name: str
    description: str
    reference: Trajectory
    duration: float
    preset: Preset = "book"
    nominal: QuadParams = BOOK_QUAV
    disturbance: Disturbance = field(default_factory=NoDisturbance)
    plant_factors: Mapping[str, float] = field(default_factory=dict)
    randomization: RandomizationSpec | None = None
    param_schedule: ParamSchedule | None = None
    wind: WindSpec | None = None
    obs_noise: float = 0.0
    init: InitialState = field(default_factory=InitialState)
    ctrl_dt: float = 0.001
    sim_dt: float = 0.001
    strict_termination: bool = False
    chapter: int = 0
    controllers: tuple[str, ...] = ()
    controller_config: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def plant_nominal(self, preset: Preset | None = None) -> QuadParams:
        """The plant before perturbation: the nominal set under ``preset`` (default: the scenario's)."""
        return apply_preset(self.nominal, preset or self.preset)

    def controller_params(self, preset: Preset | None = None) -> QuadParams:
        """What controllers are told: the preset's actuator model with the chapter's nominal set.

        Mass, inertia and the book drag k1..k3 stay nominal (docs/model.md#aerodynamics: the drag mismatch is part of
        the disturbance).
        """
        return self.plant_nominal(preset).replace(k_trans=self.nominal.k_trans)


_REGISTRY: dict[str, Callable[[], Scenario]] = {}
_ALIASES: dict[str, str] = {}


def register(name: str, factory: Callable[[], Scenario], aliases: tuple[str, ...] = ()) -> None:
    """Register a scenario factory under ``name`` (and aliases); names are unique."""
    if name in _REGISTRY or name in _ALIASES:
        raise ValueError(f"scenario {name!r} is already registered")
    _REGISTRY[name] = factory
    for a in aliases:
        _ALIASES[a] = name


def scenario(name: str, aliases: tuple[str, ...] = ()) -> Callable[[Callable[[], Scenario]], Callable[[], Scenario]]:
    """Decorator form of :func:`register`."""

    def deco(factory: Callable[[], Scenario]) -> Callable[[], Scenario]:
        register(name, factory, aliases)
        return factory

    return deco


def names() -> list[str]:
    """Canonical ids of every registered scenario, sorted."""
    return sorted(_REGISTRY)


def get(name: str) -> Scenario:
    """A fresh :class:`Scenario` by id or alias; an unknown name raises ValueError with close matches."""
    if not isinstance(name, str):
        raise TypeError(f"scenario must be a string id, got {type(name).__name__}")
    key = _ALIASES.get(name, name)
    if key not in _REGISTRY:
        close = difflib.get_close_matches(name, [*_REGISTRY, *_ALIASES], n=3)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise ValueError(f"scenario: unknown scenario {name!r}.{hint} Known: {', '.join(names())}")
    sc = _REGISTRY[key]()
    if sc.name != key:
        raise RuntimeError(f"scenario factory for {key!r} returned a scenario named {sc.name!r}")
    return sc
