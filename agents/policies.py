"""Controllers as policies: any registry controller acting in ``QuavWind-v0`` through the observation alone."""

from __future__ import annotations

import copy
from collections.abc import Iterator, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

import baselines
from baselines.base import Controller, internal_states
from quav_gym import interface
from quav_gym.motors import allocate_many, ideal_rotor_speeds_batch
from quav_gym.params import QuadParams


class ControllerPolicy:
    """SB3's ``PolicyPredictor`` protocol around a book controller, so it is scored like a learned model.

    The controller sees only what the observation carries (``interface.decode_obs``) and the **nominal**
    parameters of the env's scenario and preset, never the randomised plant (docs/controllers.md#controller-interface,
    docs/model.md#action). One controller instance runs the whole batch of observations (a VecEnv's n envs, or one env)
    with batch size n; it is reset again with the new n whenever the batch size changes. Each row has its own clock, the
    number of control steps since that env's episode started times ``ctrl_dt``; ``episode_start[i]`` restarts row i
    (``reset_rows``) and its clock.

    Args:
        controller: A registry id (e.g. ``"st-pid-ismc"``) or a Controller instance (copied, then reset).
        env: The environment (any wrapper of a QuavWindEnv, or a VecEnv whose first env is one); only its
            nominal parameters, ``ctrl_dt``, preset and action mode are read.
        **config: Constructor options when ``controller`` is an id, on top of the scenario's
            ``controller_config`` for that id. ``gains`` defaults to ``"realistic"`` when the env runs the
            realistic preset (docs/controllers.md#common-7).

    Attributes:
        diagnostics: Per-row view of the controller's last diagnostics: ``diagnostics[i]`` is a dict of env
            i's values (``len`` is the batch size).
    """

    def __init__(self, controller: str | Controller, env: Any, **config: Any) -> None:
        base = _unwrap(env)
        self.nominal: QuadParams = base.nominal
        self.ctrl_dt = float(base.dt)
        self.action_mode = base.action_mode
        if isinstance(controller, str):
            # The scenario's per-controller options (the book's gain set for that chapter), then the caller's.
            config = {**base.controller_config.get(controller, {}), **config}
            if not self.nominal.ideal_actuators:
                config.setdefault("gains", "realistic")
            self._proto: Controller = baselines.make(controller, **config)
            self.name = controller
        else:
            if not isinstance(controller, Controller):
                raise TypeError(f"controller must be a registry id (one of {', '.join(baselines.names())}) or a "
                                f"Controller instance, got {controller!r}")
            if config:
                raise TypeError("config keywords are only accepted with a controller id")
            self._proto = controller
            self.name = getattr(controller, "name", type(controller).__name__)
        self._ctrl: Controller | None = None
        self.n = 0
        self._steps = np.zeros(0, dtype=np.int64)

    # Batch management ------------------------------------------------------------------------------------
    def _ensure(self, n: int) -> Controller:
        """The controller, (re)built and reset with batch size ``n`` if it does not have it yet."""
        if self._ctrl is None or self.n != n:
            ctrl = copy.deepcopy(self._proto)
            ctrl.reset(self.nominal, self.ctrl_dt, n)
            self._ctrl, self.n = ctrl, n
            self._steps = np.zeros(n, dtype=np.int64)
        return self._ctrl

    def reset(self, index: int | None = None) -> None:
        """Restart one env's row (or every row) of the controller and its clock."""
        ctrl = self._ensure(max(self.n, 1))
        mask = np.ones(self.n, dtype=bool) if index is None else _mask(self.n, [index])
        ctrl.reset_rows(mask)
        self._steps[mask] = 0

    @property
    def batch_controller(self) -> Controller:
        """The one controller instance running every row (built with batch 1 if no batch was seen yet)."""
        return self._ensure(max(self.n, 1))

    @property
    def controller(self) -> _RowView:
        """Env 0's view of the controller: ``internal_state()`` (k,), ``diagnostics`` of row 0, the rest delegated."""
        return _RowView(self.batch_controller, 0)

    def internal_state(self) -> npt.NDArray[np.float64]:
        """The controller's memory, (n, k)."""
        return internal_states(self.batch_controller)

    @property
    def diagnostics(self) -> _RowDiagnostics:
        """Per-row diagnostics of the last call (``diagnostics[i]`` is a dict)."""
        d = getattr(self._ctrl, "diagnostics", None) or {}
        return _RowDiagnostics(d, self.n)

    # Acting ----------------------------------------------------------------------------------------------
    def _act(self, batch: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Normalised actions (n, 4) for a batch of observations (n, obs_dim); advances every row's clock."""
        ctrl = self._ensure(batch.shape[0])
        o = interface.decode_obs(batch)
        t = np.asarray(self._steps * self.ctrl_dt, dtype=np.float64)
        u = ctrl(t, o.state, o.ref)
        if type(u) is not np.ndarray or u.dtype != np.float64 or u.shape != (self.n, 4):
            u = np.asarray(u, dtype=np.float64).reshape(self.n, 4)
        self._steps += 1
        if self.action_mode == "wrench":
            a = interface.wrench_to_action(u, self.nominal)
        elif self.nominal.ideal_actuators:
            om = np.empty_like(u)
            ideal_rotor_speeds_batch(np.ascontiguousarray(u), self.nominal.to_array(), om)
            a = interface.rotor_speeds_to_action(om, self.nominal)
        else:
            a = interface.rotor_speeds_to_action(allocate_many(u, self.nominal)[0], self.nominal)
        # minimum(maximum(.)) is np.clip's elementwise rule (NaN kept), without its Python wrappers.
        return np.minimum(np.maximum(a, -1.0), 1.0).astype(np.float32)

    def act(self, obs: npt.ArrayLike, index: int = 0) -> npt.NDArray[np.float32]:
        """Normalised action (4,) for the one observation of a single env (batch 1); advances its clock.

        Kept for :mod:`agents.residual`, which flies one env; ``index`` must be 0.
        """
        if index != 0:
            raise ValueError("act() drives a single env (index 0); use predict() for a batch")
        return self._act(np.asarray(obs, dtype=np.float32).reshape(1, -1))[0]

    def predict(self, observation: npt.ArrayLike, state: tuple[np.ndarray, ...] | None = None,
                episode_start: npt.ArrayLike | None = None, deterministic: bool = True
                ) -> tuple[npt.NDArray[np.float32], tuple[np.ndarray, ...] | None]:
        """SB3 ``predict``: actions for one observation (obs_dim,) or a batch (n_envs, obs_dim).

        ``episode_start[i]`` True restarts row i before it acts (SB3's evaluate_policy passes it).
        """
        obs = observation if type(observation) is np.ndarray and observation.dtype == np.float32 \
            else np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        ctrl = self._ensure(batch.shape[0])
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool)
            if starts.shape != (self.n,):
                starts = np.broadcast_to(np.atleast_1d(starts), (self.n,))
            if starts.any():
                ctrl.reset_rows(starts.copy())
                self._steps[starts] = 0
        actions = self._act(batch)
        return (actions[0] if single else actions), state


class _RowDiagnostics(Sequence[dict[str, Any]]):
    """Read-only per-row view of a batched diagnostics dict (values with leading axis n)."""

    def __init__(self, diag: dict[str, Any], n: int) -> None:
        self._diag, self._n = diag, n

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i: int) -> dict[str, Any]:  # type: ignore[override]
        if not -self._n <= i < self._n:
            raise IndexError(i)
        return {k: _row(v, i) for k, v in self._diag.items()}

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return (self[i] for i in range(self._n))


class _RowView:
    """One row of a batched controller seen as a single-vehicle controller's memory and diagnostics."""

    def __init__(self, ctrl: Controller, row: int) -> None:
        self._ctrl, self._row = ctrl, row

    def internal_state(self) -> npt.NDArray[np.float64]:
        """This row's memory (k,)."""
        return internal_states(self._ctrl)[self._row]

    @property
    def diagnostics(self) -> dict[str, Any]:
        """This row's diagnostics of the last call."""
        d = getattr(self._ctrl, "diagnostics", None) or {}
        return {k: _row(v, self._row) for k, v in d.items()}

    def __getattr__(self, name: str) -> Any:
        if name in ("_ctrl", "_row"):  # not yet set (copy / unpickling)
            raise AttributeError(name)
        return getattr(self._ctrl, name)

    def __repr__(self) -> str:
        return f"row {self._row} of {self._ctrl!r}"


def _row(v: Any, i: int) -> Any:
    a = v if type(v) is np.ndarray else np.asarray(v)
    if a.ndim == 0:
        return v
    r = a[i]
    return r.item() if r.ndim == 0 else r


def _mask(n: int, rows: list[int]) -> npt.NDArray[np.bool_]:
    m = np.zeros(n, dtype=bool)
    m[rows] = True
    return m


def _unwrap(env: Any) -> Any:
    if hasattr(env, "envs"):  # SB3 VecEnv (DummyVecEnv)
        env = env.envs[0]
    base = env.unwrapped if isinstance(env, gym.Env) else env
    if not hasattr(base, "nominal"):
        raise TypeError(f"ControllerPolicy needs a QuavWind environment, got {type(base).__name__}")
    return base
