"""Observation/action history for agents that must infer what they do not observe (the wind, the plant).

With history length ``k`` (>= 1) the agent sees, for each sub-env::

    [o_t, o_{t-1}, ..., o_{t-k+1}, a_{t-1}, ..., a_{t-k}]

(the newest first): ``k`` observations and the ``k`` actions the agent took before ``o_t``. At an episode start
the older observations repeat the first one and the actions are zero (the residual agent's "no correction"), so
the layout never changes length. ``k = 1`` is the current observation and the last action.

:class:`HistoryBuffer` is the one implementation (numpy, batched over sub-envs). :class:`VecHistory` applies it
to an SB3 VecEnv for training (also to ``infos[i]["terminal_observation"]``, which off-policy algorithms
bootstrap from), and :class:`HistoryPolicy` applies it in front of a trained model at evaluation time, so a
trained agent sees exactly the stacked observations it was trained on. The recurrent alternative is
sb3-contrib's RecurrentPPO (docs/tasks.md#what-the-agent-sees).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn, VecEnvWrapper

#: Largest history length accepted (a longer one is almost certainly a units mistake: steps, not seconds).
MAX_HISTORY = 64


def check_history(k: Any) -> int:
    """``k`` as an int if it is an integer in 1..MAX_HISTORY, else ValueError naming ``history``."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= int(k) <= MAX_HISTORY:
        raise ValueError(f"history must be an integer number of control steps in 1..{MAX_HISTORY}, got {k!r}")
    return int(k)


class HistoryBuffer:
    """The last ``k`` observations and actions of ``n`` sub-envs.

    Args:
        n: Number of sub-envs.
        obs_dim: Length of one observation.
        act_dim: Length of one action.
        k: History length (:func:`check_history`).
    """

    def __init__(self, n: int, obs_dim: int, act_dim: int, k: int) -> None:
        self.k = check_history(k)
        self.n, self.obs_dim, self.act_dim = int(n), int(obs_dim), int(act_dim)
        self.obs = np.zeros((self.n, self.k, self.obs_dim), np.float32)  # [:, 0] newest
        self.act = np.zeros((self.n, self.k, self.act_dim), np.float32)

    @property
    def dim(self) -> int:
        """Length of the stacked observation."""
        return self.k * (self.obs_dim + self.act_dim)

    def start(self, rows: npt.ArrayLike, obs: npt.ArrayLike) -> None:
        """Begin new episodes in ``rows`` (bool mask or indices) with first observations ``obs`` (rows, obs_dim)."""
        idx = _rows(rows, self.n)
        if idx.size:
            first = np.asarray(obs, np.float32).reshape(idx.size, self.obs_dim)
            self.obs[idx] = first[:, None, :]
            self.act[idx] = 0.0

    def push(self, obs: npt.ArrayLike, actions: npt.ArrayLike) -> None:
        """Advance every sub-env: ``actions`` (n, act_dim) were taken, ``obs`` (n, obs_dim) came back."""
        self.obs = np.roll(self.obs, 1, axis=1)
        self.act = np.roll(self.act, 1, axis=1)
        self.obs[:, 0] = np.asarray(obs, np.float32).reshape(self.n, self.obs_dim)
        self.act[:, 0] = np.asarray(actions, np.float32).reshape(self.n, self.act_dim)

    def stacked(self) -> npt.NDArray[np.float32]:
        """(n, dim) the agent's observations."""
        return np.concatenate([self.obs.reshape(self.n, -1), self.act.reshape(self.n, -1)], axis=1)

    def stacked_after(self, row: int, obs: npt.ArrayLike, action: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """The stacked observation of sub-env ``row`` had it received ``obs`` after ``action`` (no state change)."""
        o = np.concatenate([np.asarray(obs, np.float32).reshape(1, self.obs_dim), self.obs[row, :-1]], axis=0)
        a = np.concatenate([np.asarray(action, np.float32).reshape(1, self.act_dim), self.act[row, :-1]], axis=0)
        return np.concatenate([o.ravel(), a.ravel()])


def _rows(rows: npt.ArrayLike, n: int) -> npt.NDArray[np.intp]:
    r = np.asarray(rows)
    if r.dtype == bool:
        if r.shape != (n,):
            raise ValueError(f"a row mask must have shape ({n},), got {r.shape}")
        return np.flatnonzero(r)
    return r.astype(np.intp).reshape(-1)


def stacked_space(base: spaces.Space[Any], act_space: spaces.Space[Any], k: int) -> spaces.Box:
    """The Box of the stacked observations of ``base`` (a flat Box) and ``act_space`` (a flat Box)."""
    if not (isinstance(base, spaces.Box) and len(base.shape) == 1):
        raise TypeError(f"history needs a flat Box observation space, got {base}")
    if not (isinstance(act_space, spaces.Box) and len(act_space.shape) == 1):
        raise TypeError(f"history needs a flat Box action space, got {act_space}")
    k = check_history(k)
    low = np.concatenate([np.tile(base.low, k), np.tile(act_space.low, k)]).astype(np.float32)
    high = np.concatenate([np.tile(base.high, k), np.tile(act_space.high, k)]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


class VecHistory(VecEnvWrapper):
    """A VecEnv whose observations are :class:`HistoryBuffer` stacks of the wrapped one's (module docstring).

    Args:
        venv: The VecEnv (flat Box observations and actions).
        k: History length.
    """

    def __init__(self, venv: VecEnv, k: int) -> None:
        self.k = check_history(k)
        obs_space = stacked_space(venv.observation_space, venv.action_space, self.k)
        super().__init__(venv, observation_space=obs_space)
        base_dim = int(venv.observation_space.shape[0])  # type: ignore[index]
        act_dim = int(venv.action_space.shape[0])  # type: ignore[index]
        self.buffer = HistoryBuffer(venv.num_envs, base_dim, act_dim, self.k)
        self._actions = np.zeros((venv.num_envs, act_dim), np.float32)

    def reset(self) -> npt.NDArray[np.float32]:
        """Reset the wrapped VecEnv; every history starts from its first observation."""
        obs = np.asarray(self.venv.reset())  # a flat Box space (checked in __init__): an array
        self.buffer.start(np.ones(self.num_envs, bool), obs)
        return self.buffer.stacked()

    def step_async(self, actions: np.ndarray) -> None:
        """Remember the actions (they enter the history) and pass them on."""
        self._actions = np.asarray(actions, np.float32).reshape(self.num_envs, -1)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step, stack (terminal observations included), and restart the histories of finished sub-envs."""
        vobs, rewards, dones, infos = self.venv.step_wait()
        obs = np.asarray(vobs)
        for i in np.flatnonzero(dones):
            term = infos[i].get("terminal_observation")
            if term is not None:
                infos[i]["terminal_observation"] = self.buffer.stacked_after(int(i), term, self._actions[i])
        self.buffer.push(obs, self._actions)
        self.buffer.start(dones, obs[np.asarray(dones, bool)])
        return self.buffer.stacked(), rewards, dones, infos


class HistoryPolicy:
    """A trained model's ``predict`` behind the same history as :class:`VecHistory` (for evaluation).

    Args:
        inner: Anything with SB3's ``predict`` on stacked observations (e.g. the loaded model).
        obs_dim: Length of one (unstacked) observation.
        act_dim: Length of one action.
        k: History length (as trained).
    """

    def __init__(self, inner: Any, obs_dim: int, act_dim: int, k: int) -> None:
        self.inner, self.obs_dim, self.act_dim, self.k = inner, int(obs_dim), int(act_dim), check_history(k)
        self.buffer: HistoryBuffer | None = None
        self._last = np.zeros((0, self.act_dim), np.float32)

    def predict(self, observation: npt.ArrayLike, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Stack ``observation`` (n, obs_dim) into the history and ask the inner policy.

        Rows restart where ``episode_start`` is true; a new batch size restarts every row.
        """
        obs = np.asarray(observation, np.float32)
        single = obs.ndim == 1
        obs = obs.reshape(-1, self.obs_dim)
        n = obs.shape[0]
        start = np.ones(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(n)
        if self.buffer is None or self.buffer.n != n:
            self.buffer = HistoryBuffer(n, self.obs_dim, self.act_dim, self.k)
            self._last = np.zeros((n, self.act_dim), np.float32)
            start = np.ones(n, bool)
        self.buffer.push(obs, self._last)
        self.buffer.start(start, obs[start])
        actions, state = self.inner.predict(self.buffer.stacked(), state=state, episode_start=episode_start,
                                            deterministic=deterministic)
        actions = np.asarray(actions, np.float32).reshape(n, self.act_dim)
        self._last = actions.copy()
        return (actions[0] if single else actions), state
