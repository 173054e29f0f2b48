"""``QuavWindVectorEnv``: ``QuavWind-v0`` for N vehicles, the batched engine at N.

``gym.make_vec("QuavWind-v0", num_envs=N, vectorization_mode="vector_entry_point", **env_kwargs)``.

The vector env is :class:`quav_gym.engine.Engine` with N vehicles: one compiled call steps every sub-env
(physics, wind, disturbances, reward, termination, observation), so nothing per sub-env runs in Python on a
step except the resets of the sub-envs whose episodes ended. The keyword arguments are the single env's,
validated by the same function (:func:`quav_gym.env.settings_from_kwargs`). Sub-env i is seeded with
``seed + i`` (or ``seed[i]``) and owns its generator, so sub-env i reproduces a single env reset with
``seed + i`` bit for bit, whatever N is.

Autoreset (``autoreset_mode``):

* ``"next_step"`` (Gymnasium's default): the step after an episode ends resets that sub-env and returns its
  first observation with reward 0 and both flags False.
* ``"same_step"``: the step that ends an episode resets the sub-env at once and returns the new episode's first
  observation; the terminal observation and info are in ``info["final_obs"]`` / ``info["final_info"]`` with
  masks ``info["_final_obs"]`` / ``info["_final_info"]`` (what SB3's VecEnv adapter in ``agents`` consumes).

Episodes are truncated after ``episode_s`` (``max_episode_steps`` control steps).

Info (Gymnasium 1.x conventions: a dict of arrays with a ``_key`` boolean mask per key): by default only
``"termination"`` (the reason string per sub-env, "" while flying), which costs nothing. With
``diagnostics=True`` every per-step quantity of the single env's info is added as an (N, ...) array: ``t``,
``wind``, ``disturbance``, ``wrench``, ``rotor_speeds``, ``pos_error``, ``ref_pos``, ``ref_yaw``, ``euler``,
``sat_flags``, ``action`` and ``reward_terms`` (a dict of (N,) arrays), and the reset info ``params``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quav_gym import interface
from quav_gym.engine import REASONS, Engine
from quav_gym.env import OBS_BOUND, EngineSeams, check_actions, commands, settings_from_kwargs
from quav_gym.reward import TERMS

_REASON_ARRAY = np.array(REASONS, dtype=object)
_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}


def _autoreset_mode(value: Any) -> AutoresetMode:
    if isinstance(value, AutoresetMode) and value in _MODES.values():
        return value
    if isinstance(value, str) and value.lower() in _MODES:
        return _MODES[value.lower()]
    raise ValueError(f"autoreset_mode must be 'next_step' or 'same_step', got {value!r}")


class QuavWindVectorEnv(EngineSeams, VectorEnv):
    """Batched ``QuavWind-v0`` on one engine of ``num_envs`` vehicles.

    Args:
        num_envs: Number of sub-environments, a positive integer.
        max_episode_steps: Truncation length in control steps (default: ``episode_s`` / ``ctrl_dt``).
        autoreset_mode: ``"next_step"`` (default) or ``"same_step"`` (or the ``AutoresetMode`` member).
        diagnostics: Add every per-step diagnostic of the single env to ``info`` as arrays (default off).
        render_mode: None or ``"rgb_array"`` (a frame of sub-env 0).
        **kwargs: Keyword arguments of :class:`~quav_gym.env.QuavWindEnv` (validated the same way).
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 autoreset_mode: str | AutoresetMode = "next_step", diagnostics: bool = False,
                 render_mode: str | None = None, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array' (a frame of sub-env 0), got {render_mode!r}")
        if not isinstance(diagnostics, (bool, np.bool_)):
            raise ValueError(f"diagnostics must be True or False, got {diagnostics!r}")
        mode = _autoreset_mode(autoreset_mode)
        st = settings_from_kwargs(**kwargs)
        self.settings = st
        self.config = st.config
        self.scenario = st.config.scenario
        self.action_mode = st.action_mode
        self.num_envs = int(num_envs)
        self.engine = Engine(st.config, self.num_envs, st.reward_weights)
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.diagnostics = bool(diagnostics)
        self.render_mode = render_mode
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool) or
                                              not isinstance(max_episode_steps, (int, np.integer)) or
                                              max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be a positive integer or None, got {max_episode_steps!r}")
        self.max_episode_steps = int(max_episode_steps or st.config.max_episode_steps)
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (interface.OBS_DIM,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._all = np.arange(self.num_envs, dtype=np.int64)
        self._ones = np.ones(self.num_envs, dtype=bool)
        self._renderer: Any = None

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
              ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-env (sub-env i with ``seed + i``, or ``seed[i]`` for a list)."""
        if seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
            seeds: list[int | None] = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        elif isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"reset(seed=list) needs {self.num_envs} seeds, got {len(seed)}")
            seeds = list(seed)
        else:
            raise ValueError(f"seed must be None, an integer or a list of {self.num_envs} integers, got {seed!r}")
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(s)
        self._reset_rows(self._all, options)
        self._autoreset[:] = False
        info = self._info(self._ones, step=False)
        if self.diagnostics:
            info["params"] = self._params(self._all)
            info["_params"] = self._ones.copy()
        return self.engine.obs.copy(), info

    def step(self, actions: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float64],
                                                   npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        """Step every sub-env with its row of ``actions`` (num_envs, 4)."""
        acts = check_actions(actions, (self.num_envs, 4), "actions")
        e = self.engine
        pending = self._autoreset
        if pending.any():  # NEXT_STEP: the sub-envs that ended last step start over now, without stepping
            self._reset_rows(self._all[pending], None)
        active = ~pending
        rows = self._all if not pending.any() else self._all[active]
        e.step(commands(acts, e.nominal, self.action_mode), acts, self.action_mode == "wrench", rows)
        terminated = active & (e.code != 0)
        truncated = active & ~terminated & (e.k >= self.max_episode_steps)
        rewards = np.where(active, e.reward, 0.0)
        done = terminated | truncated
        info = self._info(active, step=True, actions=acts)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            self._autoreset = np.zeros(self.num_envs, dtype=bool)
            if done.any():
                final_obs = np.empty(self.num_envs, dtype=object)
                for i in np.flatnonzero(done).tolist():
                    final_obs[i] = e.obs[i].copy()
                final_info = {k: v for k, v in info.items()}
                info = {"final_obs": final_obs, "_final_obs": done.copy(), "final_info": final_info,
                        "_final_info": done.copy()}
                self._reset_rows(self._all[done], None)
                info.update(self._info(self._ones, step=False))
        else:
            self._autoreset = done
        return e.obs.copy(), rewards, terminated, truncated, info

    def render(self) -> Any:
        """Frame of sub-env 0 (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        from quav_gym.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer("rgb_array")
        return self._renderer.draw(self.engine, 0, self.engine.x[0:1, 0:3])

    def close_extras(self, **kwargs: Any) -> None:
        """Release the renderer, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -------------------------------------------------------------- helpers
    def _reset_rows(self, rows: npt.NDArray[np.int64], options: dict[str, Any] | None) -> None:
        rngs = []
        for i in rows.tolist():
            rng = self._rngs[i]
            if rng is None:
                rng, _ = seeding.np_random(None)
                self._rngs[i] = rng
            rngs.append(rng)
        self.engine.reset(rows, rngs, options)

    def _info(self, mask: npt.NDArray[np.bool_], step: bool, actions: Any = None) -> dict[str, Any]:
        e = self.engine
        reasons = _REASON_ARRAY[np.where(mask, e.code, 0)]
        info: dict[str, Any] = {"termination": reasons, "_termination": mask.copy()}
        if not self.diagnostics:
            return info
        ref_pos = e.ref_pos()
        values: dict[str, Any] = {
            "t": e.t.copy(), "wind": e.wind.copy(), "disturbance": e.disturbance.copy(), "wrench": e.wrench.copy(),
            "rotor_speeds": e.x[:, 13:17].copy(), "pos_error": e.x[:, 0:3] - ref_pos, "ref_pos": ref_pos.copy(),
            "ref_yaw": e.ref_yaw().copy(), "euler": e.euler.copy(), "sat_flags": e.sat.copy(),
        }
        if step:
            values["action"] = actions.copy()
            values["reward_terms"] = {name: e.terms[:, j].copy() for j, name in enumerate(TERMS)}
            values["reward_terms"].update({f"_{name}": mask.copy() for name in TERMS})
        for key, value in values.items():
            info[key] = value
            info[f"_{key}"] = mask.copy()
        return info

    def _params(self, rows: npt.NDArray[np.int64]) -> dict[str, Any]:
        dicts = [self.engine.plants[i].to_dict() for i in rows.tolist()]
        out: dict[str, Any] = {}
        for key in dicts[0]:
            out[key] = np.array([d[key] for d in dicts])
            out[f"_{key}"] = np.ones(len(dicts), dtype=bool)
        return out
