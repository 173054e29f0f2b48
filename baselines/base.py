"""The ``Controller`` protocol every baseline implements, and the base class that batches them.

A controller is a control law in physical units. It is told the **nominal** parameters (never the true,
randomised plant), the control period and the batch size ``n`` at :meth:`Controller.reset`, then called once
per control step with the time since each vehicle's episode start, the observed
:class:`~quav_gym.dynamics.State` and the :class:`~quav_gym.reference.RefPoint`, and returns the wrench
(u1 [N], u2, u3, u4 [N m]).

Batching: every field of the state and reference carries a leading batch
axis of ``n`` vehicles and the wrench is (n, 4). Single mode (``state.pos.ndim == 1``, only with n = 1) is
promoted to a batch of one here, in :meth:`ControllerBase.__call__` only, and returns (4,). Rows are
independent: :meth:`ControllerBase.reset_rows` restarts some of them (vehicles whose episode ended).

Residual hook (the ``acceleration`` level of ``agents.residual``): a controller whose cascade inverts a virtual
acceleration V = (V_x, V_y, V_z) [m/s^2] with :func:`baselines.common.extract` declares
``supports_acceleration_residual = True``; :meth:`ControllerBase.set_acceleration_residual` then stores an (n, 3)
offset that the next call adds to V inside ``extract`` (and forgets afterwards). Controllers that do not declare
it raise ``ValueError`` naming the level and the controller.

Whether the plant has real actuator limits is read from the nominal parameters: with
``params.ideal_actuators = False`` (the ``realistic`` preset) controllers apply the realistic virtual-control
limits of docs/controllers.md#common-6 and freeze their integrators when their own command, allocated with
the nominal parameters, saturates (docs/controllers.md#common-3, docs/controllers.md#common-5).
"""

from __future__ import annotations

import copy
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from baselines.common import _f64, row_mask
from quav_gym.dynamics import State
from quav_gym.params import QuadParams
from quav_gym.reference import RefPoint

Array = npt.NDArray[np.float64]

_STATE_FIELDS = ("pos", "vel", "euler", "euler_rate", "body_rate", "rotor_speeds")
_STATE_WIDTH = {"pos": 3, "vel": 3, "euler": 3, "euler_rate": 3, "body_rate": 3, "rotor_speeds": 4}
#: Attributes of a ControllerBase that reset_rows never touches (configuration and bookkeeping).
_NOT_STATE = frozenset({"config", "params", "dt", "n", "diagnostics", "_fresh", "_acc_residual"})


@runtime_checkable
class Controller(Protocol):
    """A feedback law u = k(t, state, ref) over a batch of n vehicles, with per-row internal state."""

    #: Stable registry id, e.g. ``"st-pid-ismc"``.
    name: str

    def reset(self, params: QuadParams, dt: float, n: int = 1) -> None:
        """Clear all internal state; set the nominal parameters, the control period ``dt`` [s], batch size n."""
        ...

    def reset_rows(self, rows: npt.ArrayLike) -> None:
        """Restart rows (bool mask (n,) or indices): they become exactly as after :meth:`reset`."""
        ...

    def __call__(self, t: float | Array, state: State, ref: RefPoint) -> Array:
        """Return the wrench(es) (u1 [N], u2, u3, u4 [N m]), (n, 4), or (4,) in single mode."""
        ...

    def internal_state(self) -> Array:
        """A fixed-size float array (n, k) of the controller's memory (for residual policies' observations)."""
        ...


def batch_state(state: State) -> State:
    """``state`` promoted to a batch of one (fields (1, 3) / (1, 4)) when it is a single state."""
    return State(**{f: _f64(getattr(state, f))[None] for f in _STATE_FIELDS})


def batch_ref(ref: RefPoint) -> RefPoint:
    """``ref`` promoted to a batch of one: pos, vel, acc (1, 3), yaw fields (1,), att (1, 6) or None."""
    return RefPoint(pos=_f64(ref.pos)[None], vel=_f64(ref.vel)[None], acc=_f64(ref.acc)[None],
                    yaw=np.asarray([ref.yaw], dtype=np.float64).reshape(1),
                    yaw_rate=np.asarray([ref.yaw_rate], dtype=np.float64).reshape(1),
                    yaw_acc=np.asarray([ref.yaw_acc], dtype=np.float64).reshape(1),
                    att=None if ref.att is None else _f64(ref.att)[None])


def internal_states(ctrl: Any) -> Array:
    """The (n, k) internal state of a controller (its ``internal_state()`` with the batch axis made explicit)."""
    out = np.asarray(ctrl.internal_state(), dtype=np.float64)
    return out.reshape(getattr(ctrl, "n", 1), -1)


class ControllerBase:
    """Common plumbing: configuration, the reset check, batch promotion, row resets and diagnostics.

    Subclasses implement :meth:`_reset` (allocate every internal-state array with leading axis :attr:`n`) and
    :meth:`_compute` (``t`` (n,) [s], batched state and reference -> (n, 4)), one implementation per law.
    After every call, :attr:`diagnostics` holds the quantities evaluation logs (raw and filtered attitude
    references, saturation flags, sliding variables) as arrays with leading axis n; after a single-mode call
    they are row 0 of those (0-d values as Python scalars).
    """

    name: str = "controller"
    #: Whether the cascade goes through :func:`baselines.common.extract`, so an ``acceleration`` residual applies.
    supports_acceleration_residual: ClassVar[bool] = False
    #: Why not, for the error message of controllers that do not support it.
    acceleration_residual_note: ClassVar[str] = "its cascade does not invert a virtual acceleration"

    def __init__(self, **config: Any) -> None:
        self.config = dict(config)
        self.params: QuadParams | None = None
        self.dt: float = 0.0
        self.n: int = 1
        self.diagnostics: dict[str, Any] = {}
        self._fresh: dict[str, Any] | None = None
        self._acc_residual: Array | None = None

    def set_acceleration_residual(self, delta: npt.ArrayLike | None) -> None:
        """Add ``delta`` to the virtual acceleration V of the next call only (the ``acceleration`` residual level).

        Args:
            delta: (n, 3) offsets (dV_x, dV_y, dV_z) [m/s^2] (a (3,) offset is accepted for n = 1), or None to
                clear a pending one. A zero offset reproduces the controller bit for bit.

        Raises:
            ValueError: The controller does not support the level (message names both), or ``delta`` has the
                wrong shape or a non-finite entry.
        """
        if delta is None:
            self._acc_residual = None
            return
        if not self.supports_acceleration_residual:
            raise ValueError(f"residual level 'acceleration' is not supported by controller {self.name!r}: "
                             f"{self.acceleration_residual_note}; use level='wrench'")
        d = np.array(delta, dtype=np.float64)
        if d.shape == (3,) and self.n == 1:
            d = d[None]
        if d.shape != (self.n, 3) or not np.all(np.isfinite(d)):
            raise ValueError(f"{self.name}: acceleration residual must be finite with shape ({self.n}, 3) [m/s^2], "
                             f"got shape {np.shape(delta)}")
        self._acc_residual = d

    def _take_acceleration_residual(self) -> Array | None:
        """The pending acceleration residual (n, 3) [m/s^2] or None, for the ``extract`` call of this step."""
        return getattr(self, "_acc_residual", None)

    # Protocol --------------------------------------------------------------------------------------------
    def reset(self, params: QuadParams, dt: float, n: int = 1) -> None:
        """Clear all internal state; set the nominal parameters, the control period ``dt`` [s], batch size n."""
        if not isinstance(params, QuadParams):
            raise TypeError(f"{self.name}: params must be a QuadParams, got {type(params).__name__}")
        if not (dt > 0 and np.isfinite(dt)):
            raise ValueError(f"{self.name}: dt must be a positive finite number of seconds, got {dt!r}")
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"{self.name}: batch size n must be a positive integer, got {n!r}")
        self.params = params
        self.dt = float(dt)
        self.n = int(n)
        self.diagnostics = {}
        self._fresh = None
        self._acc_residual = None
        self._reset()
        # Snapshot of the freshly reset memory, from which reset_rows restores rows.
        self._fresh = copy.deepcopy({k: v for k, v in vars(self).items() if k not in _NOT_STATE})

    def reset_rows(self, rows: npt.ArrayLike) -> None:
        """Restart rows (bool mask (n,) or int indices): they become exactly as after :meth:`reset`.

        The generic implementation copies the selected rows of a snapshot taken at :meth:`reset` into every
        ndarray attribute whose leading dimension is n, and calls ``reset_rows`` on helper objects (command
        filters, fractional operators) found in attributes, lists, tuples and dicts. Subclasses whose state
        is held otherwise override it.
        """
        self._require_reset()
        mask = row_mask(rows, self.n)
        if not mask.any():
            return
        assert self._fresh is not None
        for key, fresh in self._fresh.items():
            if key in vars(self):
                setattr(self, key, _reset_rows_in(getattr(self, key), fresh, mask, self.n))

    def __call__(self, t: float | Array, state: State, ref: RefPoint) -> Array:
        """Return the wrench (u1 [N], u2, u3, u4 [N m]): (4,) for a single state, (n, 4) for a batch.

        Args:
            t: Time since each vehicle's episode start [s]: a float or (n,).
            state: Observed state, fields (3,)/(4,) (single mode, n must be 1) or (n, 3)/(n, 4).
            ref: Reference, pos/vel/acc (3,) or (n, 3), yaw fields float or (n,), att (6,)/(n, 6) or None.
        """
        self._require_reset()
        single = np.ndim(state.pos) == 1
        if single and self.n != 1:
            raise ValueError(f"{self.name}: a single state was passed to a controller reset with n={self.n}")
        if single:
            state, ref = batch_state(state), batch_ref(ref)
        else:
            state, ref = self._as_batch(state, ref)
        # A fresh (n,) float64 copy of t, broadcast (and shape-checked) by the assignment.
        tb = np.empty(self.n)
        tb[...] = t
        try:
            u = self._compute(tb, state, ref)
        finally:
            self._acc_residual = None  # an acceleration residual applies to one call only
        if type(u) is not np.ndarray or u.dtype != np.float64:
            u = np.asarray(u, dtype=np.float64)
        u = self._check(u, (self.n, 4))
        if single:
            self.diagnostics = {k: _row0(v) for k, v in self.diagnostics.items()}
            return u[0]
        return u

    def internal_state(self) -> Array:
        """The controller's memory, (n, k) (k = 0 here)."""
        return np.zeros((self.n, 0))

    def read_only_parts(self) -> dict[int, Any]:
        """``copy.deepcopy`` memo entries under which a copy shares what no call changes in place.

        The configuration, the nominal parameters and the reset snapshot are only read by calls (a reset replaces
        them), and the last diagnostics are replaced key by key, so a shallow copy of them will do. A deepcopy
        with this memo is therefore a copy whose calls leave this controller as it is, at a fraction of the cost
        of a full one (the snapshot and the diagnostics are most of the controller's arrays).
        """
        memo: dict[int, Any] = {id(self.diagnostics): dict(self.diagnostics)}
        for part in (self.config, self.params, self._fresh):
            if part is not None:
                memo[id(part)] = part
        return memo

    # Subclass hooks --------------------------------------------------------------------------------------
    def _reset(self) -> None:
        raise NotImplementedError

    def _compute(self, t: Array, state: State, ref: RefPoint) -> Array:
        raise NotImplementedError

    # Internals -------------------------------------------------------------------------------------------
    def _require_reset(self) -> None:
        if self.params is None:
            raise RuntimeError(f"{self.name}: call reset(params, dt) before using the controller")

    def _check(self, u: Array, shape: tuple[int, ...]) -> Array:
        if u.shape != shape:
            raise RuntimeError(f"{self.name}: control law returned shape {u.shape}, expected {shape}")
        return u

    def _as_batch(self, state: State, ref: RefPoint) -> tuple[State, RefPoint]:
        """Check the batch shapes (n, ...) and broadcast the reference's yaw fields to (n,)."""
        n = self.n
        fields = {}
        for f in _STATE_FIELDS:
            a = _f64(getattr(state, f))
            if a.shape != (n, _STATE_WIDTH[f]):
                raise ValueError(f"{self.name}: state.{f} has shape {a.shape}, expected ({n}, {_STATE_WIDTH[f]})")
            fields[f] = a
        vecs = {}
        for f in ("pos", "vel", "acc"):
            a = _f64(getattr(ref, f))
            if a.shape != (n, 3):
                raise ValueError(f"{self.name}: ref.{f} has shape {a.shape}, expected ({n}, 3)")
            vecs[f] = a
        yaws = {}
        for f in ("yaw", "yaw_rate", "yaw_acc"):
            y = np.empty(n)  # a fresh copy, broadcast from a float or (n,)
            y[...] = getattr(ref, f)
            yaws[f] = y
        att = None if ref.att is None else _f64(ref.att).reshape(n, 6)
        return State(**fields), RefPoint(**vecs, **yaws, att=att)

    def __repr__(self) -> str:
        cfg = ", ".join(f"{k}={v!r}" for k, v in self.config.items())
        return f"{type(self).__name__}({cfg})"


def _row0(v: Any) -> Any:
    """Row 0 of a batched diagnostic (0-d results as Python scalars), for single-mode calls."""
    a = v if type(v) is np.ndarray else np.asarray(v)
    if a.ndim == 0:
        return v
    r = a[0]
    return r.item() if r.ndim == 0 else r


def _reset_rows_in(cur: Any, fresh: Any, mask: npt.NDArray[np.bool_], n: int) -> Any:
    """``cur`` with the masked rows restored from its reset-time snapshot ``fresh``; returns the new value."""
    if hasattr(cur, "reset_rows") and not isinstance(cur, type):
        cur.reset_rows(mask)
        return cur
    if isinstance(cur, np.ndarray):
        if cur.ndim >= 1 and cur.shape[0] == n and isinstance(fresh, np.ndarray) and fresh.shape == cur.shape:
            if not cur.flags.writeable:
                cur = cur.copy()
            cur[mask] = fresh[mask]
        return cur
    if isinstance(cur, list) and isinstance(fresh, list) and len(cur) == len(fresh):
        for i, (c, f) in enumerate(zip(cur, fresh, strict=True)):
            cur[i] = _reset_rows_in(c, f, mask, n)
        return cur
    if isinstance(cur, tuple) and isinstance(fresh, tuple) and len(cur) == len(fresh):
        return type(cur)(_reset_rows_in(c, f, mask, n) for c, f in zip(cur, fresh, strict=True)) \
            if not hasattr(cur, "_fields") else cur
    if isinstance(cur, dict) and isinstance(fresh, dict):
        for k in cur:
            if k in fresh:
                cur[k] = _reset_rows_in(cur[k], fresh[k], mask, n)
        return cur
    if type(cur).__module__.startswith("baselines") and hasattr(cur, "__dict__") and type(cur) is type(fresh):
        for k, v in vars(cur).items():
            if k in vars(fresh):
                object.__setattr__(cur, k, _reset_rows_in(v, vars(fresh)[k], mask, n))
    return cur
