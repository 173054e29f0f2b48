"""The ``Controller`` protocol every baseline implements, and the cascade base class most of them share.

A controller is a control law in physical units. It is told the **nominal** parameters (never the true,
randomised plant) and the control period at :meth:`Controller.reset`, then called once per control step with
the time since reset, the observed :class:`~quav_gym.dynamics.State` and the
:class:`~quav_gym.reference.RefPoint`, and returns the wrench (u1 [N], u2, u3, u4 [N m]).

Whether the plant has real actuator limits is read from the nominal parameters: with
``params.ideal_actuators = False`` (the ``realistic`` preset) controllers apply the realistic virtual-control
limits of ``model_ch2_ch3.md`` section 2.3 and freeze their integrators when their own command, allocated with
the nominal parameters, saturates (ERRATA B.8, F.26).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from quav_gym.dynamics import State
from quav_gym.params import QuadParams
from quav_gym.reference import RefPoint

Array = npt.NDArray[np.float64]


@runtime_checkable
class Controller(Protocol):
    """A feedback law u = k(t, state, ref) with internal state (integrators, adaptive gains, filters)."""

    #: Stable registry id, e.g. ``"st-pid-ismc"``.
    name: str

    def reset(self, params: QuadParams, dt: float) -> None:
        """Clear all internal state and set the nominal parameters and the control period ``dt`` [s]."""
        ...

    def __call__(self, t: float, state: State, ref: RefPoint) -> Array:
        """Return the wrench (u1 [N], u2, u3, u4 [N m]) for time ``t`` [s] since reset."""
        ...

    def internal_state(self) -> Array:
        """A fixed-size float vector of the controller's memory (for residual policies' observations)."""
        ...


class ControllerBase:
    """Common plumbing: stores the configuration, checks that ``reset`` was called, logs diagnostics.

    Subclasses implement :meth:`_reset` and :meth:`_compute`. After every call, :attr:`diagnostics` holds
    the quantities evaluation logs (raw and filtered attitude references, saturation flags, sliding
    variables), as floats or small arrays.
    """

    name: str = "controller"

    def __init__(self, **config: Any) -> None:
        self.config = dict(config)
        self.params: QuadParams | None = None
        self.dt: float = 0.0
        self.diagnostics: dict[str, Any] = {}

    def reset(self, params: QuadParams, dt: float) -> None:
        """Clear all internal state and set the nominal parameters and the control period ``dt`` [s]."""
        if not isinstance(params, QuadParams):
            raise TypeError(f"{self.name}: params must be a QuadParams, got {type(params).__name__}")
        if not (dt > 0 and np.isfinite(dt)):
            raise ValueError(f"{self.name}: dt must be a positive finite number of seconds, got {dt!r}")
        self.params = params
        self.dt = float(dt)
        self.diagnostics = {}
        self._reset()

    def __call__(self, t: float, state: State, ref: RefPoint) -> Array:
        """Return the wrench (u1 [N], u2, u3, u4 [N m]) for time ``t`` [s] since reset."""
        if self.params is None:
            raise RuntimeError(f"{self.name}: call reset(params, dt) before using the controller")
        u = np.asarray(self._compute(float(t), state, ref), dtype=np.float64)
        if u.shape != (4,):
            raise RuntimeError(f"{self.name}: control law returned shape {u.shape}, expected (4,)")
        return u

    def internal_state(self) -> Array:
        """A fixed-size float vector of the controller's memory."""
        return np.zeros(0)

    def _reset(self) -> None:
        raise NotImplementedError

    def _compute(self, t: float, state: State, ref: RefPoint) -> Array:
        raise NotImplementedError

    def __repr__(self) -> str:
        cfg = ", ".join(f"{k}={v!r}" for k, v in self.config.items())
        return f"{type(self).__name__}({cfg})"
