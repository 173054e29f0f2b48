"""``QuavWindVectorEnv``: N copies of ``QuavWind-v0`` whose physics is integrated in one batched kernel call.

``gym.make_vec("QuavWind-v0", num_envs=N, vectorization_mode="vector_entry_point", **env_kwargs)``.

Each sub-environment is a :class:`~quav_gym.env.QuavWindEnv` (so observations, rewards, terminations and
``info`` are computed by exactly the single env's code), and the integration of all N vehicles is one call of
:func:`quav_gym.dynamics.step_batch`, the same compiled kernel the single env runs with N = 1. Sub-env i is
seeded with ``seed + i``, so sub-env i of a vector env reproduces a single env reset with ``seed + i`` bit for
bit. Autoreset follows Gymnasium's default ``NEXT_STEP`` mode: the step after an episode ends resets that
sub-env and returns its first observation with reward 0; episodes are truncated after ``episode_s``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from quav_gym.dynamics import step_batch
from quav_gym.env import QuavWindEnv


class QuavWindVectorEnv(VectorEnv):
    """Batched ``QuavWind-v0``.

    Args:
        num_envs: Number of sub-environments.
        max_episode_steps: Truncation length in steps (default: the scenario's ``episode_s`` / ``ctrl_dt``).
        **kwargs: Keyword arguments of :class:`~quav_gym.env.QuavWindEnv` (validated the same way).
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None, **kwargs: Any) -> None:
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if kwargs.get("render_mode") not in (None, "rgb_array"):
            raise ValueError("QuavWindVectorEnv supports render_mode=None or 'rgb_array' (of sub-env 0)")
        self.envs = [QuavWindEnv(**kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        self.render_mode = kwargs.get("render_mode")
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.max_episode_steps = int(max_episode_steps or first.max_episode_steps)
        self.sim_dt = first.config.sim_dt
        n_sub = first.config.n_sub
        self._x = np.zeros((num_envs, 17))
        self._u = np.zeros((num_envs, 4))
        self._winds = np.zeros((num_envs, n_sub, 3))
        self._dists = np.zeros((num_envs, 6))
        self._ps = np.zeros((num_envs, first.sim._plant_arr.size))
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        obs_shape = tuple(self.single_observation_space.shape or ())
        self._obs = np.zeros((num_envs, *obs_shape), np.float32)
        assert isinstance(self.single_action_space, spaces.Box)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
              ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        """Reset every sub-env (sub-env i with ``seed + i``, or ``seed[i]`` for a list)."""
        if isinstance(seed, int) or seed is None:
            seeds: list[int | None] = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            if len(seed) != self.num_envs:
                raise ValueError(f"reset(seed=list) needs {self.num_envs} seeds, got {len(seed)}")
            seeds = list(seed)
        infos: list[dict[str, Any]] = []
        for i, env in enumerate(self.envs):
            self._obs[i], info = env.reset(seed=seeds[i], options=options)
            infos.append(info)
        self._steps[:] = 0
        self._autoreset[:] = False
        return self._obs.copy(), _gather(infos)

    def step(self, actions: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float64],
                                                   npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        """Step every sub-env with its row of ``actions`` (num_envs, 4)."""
        acts = np.asarray(actions, dtype=np.float64)
        if acts.shape != (self.num_envs, 4):
            raise ValueError(f"actions must have shape ({self.num_envs}, 4), got {acts.shape}")
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = []
        active = [i for i in range(self.num_envs) if not self._autoreset[i]]
        checked = {i: self.envs[i]._check_action(acts[i]) for i in active}
        for i in active:
            env = self.envs[i]
            u, winds, dist, p = env._prepare(checked[i])
            self._x[i], self._u[i], self._winds[i], self._dists[i], self._ps[i] = env.sim.x, u, winds, dist, p
        idx = np.asarray(active, dtype=np.int64)
        if idx.size:
            xs = np.ascontiguousarray(self._x[idx])
            step_batch(xs, np.ascontiguousarray(self._u[idx]), np.ascontiguousarray(self._winds[idx]),
                       np.ascontiguousarray(self._dists[idx]), np.ascontiguousarray(self._ps[idx]), self.sim_dt)
            for j, i in enumerate(active):
                self.envs[i].sim.x[:] = xs[j]
        for i, env in enumerate(self.envs):
            if self._autoreset[i]:
                self._obs[i], info = env.reset()
                self._steps[i] = 0
            else:
                self._obs[i], rewards[i], terminated[i], _, info = env._complete(checked[i])
                self._steps[i] += 1
                truncated[i] = self._steps[i] >= self.max_episode_steps and not terminated[i]
            infos.append(info)
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, _gather(infos)

    def render(self) -> Any:
        """Frame of sub-env 0."""
        return self.envs[0].render() if self.render_mode == "rgb_array" else None

    def close_extras(self, **kwargs: Any) -> None:
        """Close every sub-env."""
        for env in self.envs:
            env.close()


def _gather(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Batch per-env info dicts the way ``VectorEnv._add_info`` does, in one pass.

    Values are stacked along a first axis of num_envs, with a boolean mask ``_key`` per key.
    """
    n = len(infos)
    first = infos[0] if n else {}
    if all(info.keys() == first.keys() for info in infos):
        # The common case (every sub-env reports the same keys): one array per key, all masks true.
        out: dict[str, Any] = {}
        mask = np.ones(n, dtype=bool)
        for key, v0 in first.items():
            values = [info[key] for info in infos]
            if isinstance(v0, dict):
                out[key] = _gather(values)
            elif isinstance(v0, (np.ndarray, int, float, bool, np.number)):
                out[key] = np.array(values)
            else:
                arr = np.empty(n, dtype=object)
                arr[:] = values
                out[key] = arr
            out[f"_{key}"] = mask
        return out
    keys: dict[str, None] = {}
    for info in infos:
        keys.update(dict.fromkeys(info))
    out = {}
    for key in keys:
        present = np.array([key in info for info in infos])
        values = [info.get(key) for info in infos]
        v0 = next(v for v in values if v is not None)
        if isinstance(v0, dict):
            out[key] = _gather([v if v is not None else {} for v in values])
        else:
            arr = np.empty(n, dtype=object)
            arr[:] = values
            out[key] = arr
        out[f"_{key}"] = present
    return out
