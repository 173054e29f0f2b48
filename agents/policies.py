"""Controllers as policies: any registry controller acting in ``QuavWind-v0`` through the observation alone."""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

import baselines
from baselines.base import Controller
from quav_gym import interface
from quav_gym.motors import allocate


class ControllerPolicy:
    """SB3's ``PolicyPredictor`` protocol around a book controller, so it is scored like a learned model.

    The controller sees only what the observation carries (``interface.decode_obs``) and the **nominal**
    parameters of the env's scenario and preset, never the randomised plant (ERRATA F.24-25). Its time is
    the number of control steps since the episode started times ``ctrl_dt``. With a batch of observations
    (a VecEnv) one independent copy of the controller runs per env.

    Args:
        controller: A registry id (e.g. ``"st-pid-ismc"``) or a Controller instance (copied per env).
        env: The environment (any wrapper of a QuavWindEnv, or a VecEnv whose first env is one); only its
            nominal parameters, ``ctrl_dt``, preset and action mode are read.
        **config: Constructor options when ``controller`` is an id, on top of the scenario's
            ``controller_config`` for that id. ``gains`` defaults to ``"realistic"`` when the env runs the
            realistic preset (ERRATA B.11).
    """

    def __init__(self, controller: str | Controller, env: Any, **config: Any) -> None:
        base = _unwrap(env)
        self.nominal = base.nominal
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
            if config:
                raise TypeError("config keywords are only accepted with a controller id")
            self._proto = controller
            self.name = getattr(controller, "name", type(controller).__name__)
        self._ctrls: list[Controller] = []
        self._steps: list[int] = []
        self.diagnostics: list[dict[str, Any]] = []

    def _ensure(self, n: int) -> None:
        while len(self._ctrls) < n:
            c = copy.deepcopy(self._proto)
            c.reset(self.nominal, self.ctrl_dt)
            self._ctrls.append(c)
            self._steps.append(0)
            self.diagnostics.append({})

    def reset(self, index: int | None = None) -> None:
        """Reset one env's controller (or all) and its clock."""
        for i in range(len(self._ctrls)) if index is None else [index]:
            self._ctrls[i].reset(self.nominal, self.ctrl_dt)
            self._steps[i] = 0

    def act(self, obs: npt.ArrayLike, index: int = 0) -> npt.NDArray[np.float32]:
        """Normalised action for one observation of env ``index``; advances that controller's clock."""
        self._ensure(index + 1)
        o = interface.decode_obs(obs)
        ctrl = self._ctrls[index]
        u = ctrl(self._steps[index] * self.ctrl_dt, o.state, o.ref)
        self._steps[index] += 1
        self.diagnostics[index] = getattr(ctrl, "diagnostics", {})
        if self.action_mode == "wrench":
            a = interface.wrench_to_action(u, self.nominal)
        elif self.nominal.ideal_actuators:
            a = interface.rotor_speeds_to_action(_ideal_rotor_speeds(u, self.nominal), self.nominal)
        else:
            a = interface.rotor_speeds_to_action(allocate(u, self.nominal)[0], self.nominal)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    def predict(self, observation: npt.ArrayLike, state: tuple[np.ndarray, ...] | None = None,
                episode_start: npt.ArrayLike | None = None, deterministic: bool = True
                ) -> tuple[npt.NDArray[np.float32], tuple[np.ndarray, ...] | None]:
        """SB3 ``predict``: actions for one observation (obs_dim,) or a batch (n_envs, obs_dim).

        ``episode_start[i]`` True resets controller i before it acts (SB3's evaluate_policy passes it).
        """
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        self._ensure(batch.shape[0])
        if episode_start is not None:
            for i, start in enumerate(np.atleast_1d(np.asarray(episode_start, dtype=bool))):
                if start:
                    self.reset(i)
        actions = np.stack([self.act(batch[i], i) for i in range(batch.shape[0])])
        return (actions[0] if single else actions), state

    @property
    def controller(self) -> Controller:
        """The controller of env 0."""
        self._ensure(1)
        return self._ctrls[0]


def _ideal_rotor_speeds(u: np.ndarray, p: Any) -> np.ndarray:
    from quav_gym.motors import ideal_rotor_speeds_1

    out = np.empty(4)
    ideal_rotor_speeds_1(np.ascontiguousarray(u, dtype=np.float64), p.to_array(), out)
    return out


def _unwrap(env: Any) -> Any:
    if hasattr(env, "envs"):  # SB3 VecEnv (DummyVecEnv)
        env = env.envs[0]
    base = env.unwrapped if isinstance(env, gym.Env) else env
    if not hasattr(base, "nominal"):
        raise TypeError(f"ControllerPolicy needs a QuavWind environment, got {type(base).__name__}")
    return base
