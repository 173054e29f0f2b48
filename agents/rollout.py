"""Fly episodes of a policy and log everything needed to recompute every metric: one, or many at once.

:func:`rollout_batch` flies one episode per seed on the batched engine (``QuavWindVectorEnv``, a few batches
of at most :data:`MAX_BATCH` sub-envs) with one ``policy.predict`` call per control step for the whole batch;
:func:`rollout` flies one episode in a given single env. Both run the same loop (:func:`_fly`): the single env
is driven as a batch of one, so the log of seed s is the same whichever of the two flew it (bit for bit for
the book controllers, whose batched arithmetic is row by row; a neural network run on a batch may differ from
a batch of one in the last bits of its output).

Log layout (one dict per episode): numpy arrays of :data:`LOG_KEYS` over N + 1 samples for N control steps.
Row k holds the state before step k (``t``, ``pos``, ``ref_pos``, ``euler``, ``rotor_speeds``, ``wind``,
``disturbance``) and what was applied during step k (``action`` as the policy returned it, ``wrench`` at the
end of the step, ``sat_flags``, ``reward``, and the policy's attitude reference ``euler_ref`` /
``euler_ref_raw`` of that step); the last row is the final state with zeros for what was applied and the yaw
reference with zero roll and pitch as attitude reference. Besides: ``termination`` (the reason, "" when the
episode was truncated or cut by ``max_steps``), ``truncated`` (the episode reached the time limit, as
Gymnasium's ``TimeLimit`` reports it, also on a termination at the last step), ``params`` (the sampled plant,
plain data), ``steps`` (N) and ``return`` (sum of the rewards).

Sub-envs of a batch whose episode ended are no longer logged: the vector env runs in ``next_step`` autoreset,
so such a sub-env starts a new episode that nobody reads, flown with zero actions (hover), while the others
finish theirs. The policy still sees every row at every step, so that its row i stays sub-env i; after an
autoreset its row gets ``episode_start`` True.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

#: Per-step arrays every episode log carries.
LOG_KEYS = ("t", "pos", "ref_pos", "euler", "euler_ref", "euler_ref_raw", "wrench", "action", "rotor_speeds", "wind",
            "disturbance", "sat_flags", "reward")
#: Width of each logged array per sample (0: a scalar per sample).
LOG_WIDTH = {"t": 0, "pos": 3, "ref_pos": 3, "euler": 3, "euler_ref": 3, "euler_ref_raw": 3, "wrench": 4, "action": 4,
             "rotor_speeds": 4, "wind": 3, "disturbance": 6, "sat_flags": 0, "reward": 0}
#: Keys of the state before a step (read from the info of the previous step or of the reset).
STATE_KEYS = ("t", "pos", "ref_pos", "euler", "rotor_speeds", "wind", "disturbance")
#: Keys of what a step applied (zero in the last row).
APPLIED_KEYS = ("euler_ref", "euler_ref_raw", "wrench", "action", "sat_flags", "reward")
#: Largest number of sub-envs :func:`rollout_batch` flies in one vector env (memory: about 40 floats per
#: sub-env and step are logged).
MAX_BATCH = 256
#: Array-valued info keys the log is built from (besides the scalars t, ref_yaw, sat_flags and termination).
_VECTOR_KEYS = ("ref_pos", "pos_error", "euler", "rotor_speeds", "wind", "disturbance", "wrench")

Info = dict[str, Any]


def rollout(env: Any, policy: Any, seed: int | None = None, options: dict[str, Any] | None = None,
            max_steps: int | None = None) -> dict[str, Any]:
    """Run one episode of ``policy`` in ``env`` and return its log (the batch of one of :func:`_fly`).

    The policy is called as SB3's ``predict(obs, state, episode_start, deterministic=True)`` with the single
    env's observation (obs_dim,) and ``episode_start`` of shape (1,).

    Args:
        env: A ``QuavWind-v0`` env (as ``gym.make`` returns it, or any wrapper of a QuavWindEnv).
        policy: Anything with SB3's ``predict``.
        seed: Reset seed (fixes the wind, the sampled plant and the initial state).
        options: Reset options.
        max_steps: Optional cap on the number of steps.

    Returns:
        The episode log (module docstring).
    """
    return _fly(_SingleEnv(env), policy, [seed], options, max_steps)[0]


def rollout_batch(policy: Any, seeds: Sequence[int | None], env_kwargs: Mapping[str, Any] | None = None,
                  options: dict[str, Any] | None = None, max_steps: int | None = None,
                  batch_size: int = MAX_BATCH) -> list[dict[str, Any]]:
    """Fly one episode per seed at once on the batched engine and return the logs in seed order.

    Sub-env i of a batch is reset with ``seeds[i]``, which gives it exactly the episode of a single env reset
    with that seed, so ``rollout_batch(p, seeds, kw)[i]`` equals ``rollout(gym.make("QuavWind-v0", **kw), p,
    seeds[i])`` for a policy whose rows do not interact (module docstring).

    Args:
        policy: Anything with SB3's ``predict`` that accepts a batch of observations (n, obs_dim) and
            ``episode_start`` (n,), returning actions (n, 4); one call per control step for all the batch.
        seeds: Reset seeds, one episode each.
        env_kwargs: ``QuavWind-v0`` keywords (``scenario``, ``episode_s``, ...).
        options: Reset options of every episode.
        max_steps: Optional cap on the number of steps of every episode.
        batch_size: Largest number of sub-envs flown together; more seeds are flown in consecutive batches.

    Returns:
        One log per seed (module docstring).

    Raises:
        ValueError: ``batch_size`` < 1, or the policy returns actions of another shape than (n, 4).
    """
    import gymnasium as gym

    import quav_gym  # noqa: F401  (registers QuavWind-v0)

    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    seeds = list(seeds)
    logs: list[dict[str, Any]] = []
    for start in range(0, len(seeds), batch_size):
        chunk = seeds[start:start + batch_size]
        venv = gym.make_vec("QuavWind-v0", num_envs=len(chunk), vectorization_mode="vector_entry_point",
                            diagnostics=True, autoreset_mode="next_step", **dict(env_kwargs or {}))
        try:
            logs.extend(_fly(_VectorEnv(venv), policy, chunk, options, max_steps))
        finally:
            venv.close()
    return logs


def _fly(source: Any, policy: Any, seeds: Sequence[int | None], options: dict[str, Any] | None = None,
        max_steps: int | None = None) -> list[dict[str, Any]]:
    """The loop of :func:`rollout` and :func:`rollout_batch`: fly ``len(seeds)`` episodes of ``source``.

    Args:
        source: A batch of envs as ``_SingleEnv`` (one env) or ``_VectorEnv`` (the vector env) present it:
            ``num_envs``, ``squeeze``, ``max_episode_steps``, ``reset(seeds, options)`` and ``step(actions)``
            with the vector env's diagnostics in the info.
        policy: Anything with SB3's ``predict``.
        seeds: One reset seed per sub-env.
        options: Reset options.
        max_steps: Optional cap on the number of steps.

    Returns:
        One log per sub-env.
    """
    n = source.num_envs
    if len(seeds) != n:
        raise ValueError(f"need one seed per sub-env: {n} sub-envs, {len(seeds)} seeds")
    obs, info = source.reset(list(seeds), options)
    params = [_row_params(info.get("params", {}), i) for i in range(n)]
    cap = source.max_episode_steps
    if max_steps is not None:
        cap = max_steps if cap is None else min(cap, max_steps)
    log = _Buffers(n, 1024 if cap is None else cap + 1)
    log.state(0, None, info)
    ref_yaw = np.asarray(info["ref_yaw"], dtype=np.float64)
    active = np.ones(n, dtype=bool)
    rows: npt.NDArray[np.int64] | None = None  # the sub-envs still logged (None: all of them)
    steps = np.zeros(n, dtype=np.int64)
    total = np.zeros(n)
    termination = [""] * n
    truncated = np.zeros(n, dtype=bool)
    state = None
    episode_start = np.ones(n, dtype=bool)
    autoreset = np.zeros(n, dtype=bool)
    k = 0
    while True:
        raw_action, state = policy.predict(obs[0] if source.squeeze else obs, state=state,
                                           episode_start=episode_start, deterministic=True)
        action = np.asarray(raw_action)
        if action.shape != (n, 4):
            if not (source.squeeze and action.shape == (4,)):
                raise ValueError(f"{type(policy).__name__}.predict returned actions of shape {np.shape(raw_action)} "
                                 f"for observations {obs.shape}; a batch of {n} needs ({n}, 4)")
            action = action[None]
        att = attitude_refs(policy, n, ref_yaw)
        step_action = action if rows is None else np.where(active[:, None], action, 0).astype(action.dtype)
        obs, rew, term, trunc, info = source.step(step_action)
        episode_start = autoreset  # the sub-envs the vector env reset in this step show a first observation
        autoreset = term | trunc
        log.applied(k, rows, att, action, info, rew)
        log.state(k + 1, rows, info)
        ref_yaw = info["ref_yaw"]
        if rows is None:
            total += rew
        else:
            total[rows] += rew[rows]
        k += 1
        ended = autoreset if rows is None else autoreset & active
        if max_steps is not None and k >= max_steps:
            ended = active.copy()
        if ended.any():
            idx = np.flatnonzero(ended)
            log.last(k, idx, ref_yaw)
            steps[idx] = k
            reasons = info["termination"]
            for i in idx.tolist():
                termination[i] = str(reasons[i]) if term[i] else ""
            truncated[idx] = trunc[idx]
            active &= ~ended
            if not active.any():
                break
            rows = np.flatnonzero(active)
        log.ensure(k + 2)
    out = []
    for i in range(n):
        ep: dict[str, Any] = log.episode(i, int(steps[i]))
        ep.update(termination=termination[i], truncated=bool(truncated[i]), params=params[i], steps=int(steps[i]))
        ep["return"] = float(total[i])
        out.append(ep)
    return out


def attitude_refs(policy: Any, n: int, ref_yaw: npt.ArrayLike) -> tuple[npt.NDArray[np.float64],
                                                                          npt.NDArray[np.float64]]:
    """(filtered, raw) attitude references (n, 3) of the policy's controller after its last ``predict``.

    The diagnostics are read in either form: a dict of batched values (``diagnostics["att_ref"][i]``), or a
    sequence of per-env dicts (``diagnostics[i]["att_ref"]``). A policy with a ``batch_controller`` (the batched
    :class:`~agents.policies.ControllerPolicy`) is read through that controller's own ``diagnostics``, a dict
    of (n, ...) arrays, which costs nothing per row; otherwise ``policy.diagnostics`` is read, through its batched
    dict when it is a per-row view of one (a residual policy's prior). Rows without
    ``att_ref`` get (0, 0, psi_ref); without ``att_ref_raw`` the raw reference is the filtered one. A policy
    without diagnostics gets (0, 0, psi_ref) for both.

    Args:
        policy: The policy (``diagnostics`` attribute optional).
        n: Batch size.
        ref_yaw: Yaw reference (n,) [rad] of the state the policy acted on.
    """
    fallback = np.zeros((n, 3))
    fallback[:, 2] = ref_yaw
    diags = _diagnostics(policy)
    if diags is None or len(diags) == 0:
        return fallback, fallback
    if isinstance(diags, Mapping):
        filt = _batched(diags.get("att_ref"), n, fallback)
        raw = _batched(diags.get("att_ref_raw"), n, filt)
        return filt, raw
    filt, raw = fallback.copy(), np.empty((n, 3))
    for i in range(n):
        d = diags[i]
        if "att_ref" in d:
            filt[i] = np.asarray(d["att_ref"], dtype=np.float64)[:3]
        raw[i] = np.asarray(d["att_ref_raw"], dtype=np.float64)[:3] if "att_ref_raw" in d else filt[i]
    return filt, raw


def has_attitude_ref(policy: Any) -> bool:
    """Whether the policy's diagnostics (either form of :func:`attitude_refs`) carry ``att_ref``."""
    diags = _diagnostics(policy)
    if diags is None or len(diags) == 0:
        return False
    if isinstance(diags, Mapping):
        return "att_ref" in diags
    return "att_ref" in diags[0]


def _diagnostics(policy: Any) -> Any:
    """The batched controller's dict of diagnostics when the policy has one, else ``policy.diagnostics``."""
    ctrl = getattr(policy, "batch_controller", None)
    diags = getattr(ctrl, "diagnostics", None) if ctrl is not None else None
    if isinstance(diags, Mapping):
        return diags
    diags = getattr(policy, "diagnostics", None)
    # A per-row view of one batched dict (a residual policy's prior): read the dict, not n dicts built per step.
    batched = getattr(diags, "batched", None)
    return batched if isinstance(batched, Mapping) else diags


def _batched(value: Any, n: int, default: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    if value is None:
        return default
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 1:  # one reference for the whole batch
        return np.broadcast_to(a[:3], (n, 3)).copy()
    return a.reshape(a.shape[0], -1)[:n, :3].copy()


def _row_params(params: Mapping[str, Any], i: int) -> dict[str, Any]:
    """Sub-env i's plant parameters as plain data (what the single env's reset info holds)."""
    return {k: np.asarray(v)[i].tolist() for k, v in params.items() if not k.startswith("_")}


class _Buffers:
    """Log arrays (n, capacity[, width]) of a batch, grown on demand; sub-env i's samples are contiguous."""

    def __init__(self, n: int, capacity: int) -> None:
        self.n = n
        self.arrays = {k: np.zeros((n, capacity) + ((w,) if w else ())) for k, w in LOG_WIDTH.items()}

    def ensure(self, rows: int) -> None:
        """Room for at least ``rows`` samples."""
        cap = self.arrays["t"].shape[1]
        if rows <= cap:
            return
        new = max(rows, 2 * cap)
        for k, a in self.arrays.items():
            grown = np.zeros((a.shape[0], new, *a.shape[2:]))
            grown[:, :cap] = a
            self.arrays[k] = grown

    def state(self, k: int, rows: npt.NDArray[np.int64] | None, info: Info) -> None:
        """Sample k's state part from an info (every sub-env, or ``rows``)."""
        a = self.arrays
        sel = slice(None) if rows is None else rows
        ref_pos = info["ref_pos"][sel]
        a["t"][sel, k] = info["t"][sel]
        a["pos"][sel, k] = ref_pos + info["pos_error"][sel]
        a["ref_pos"][sel, k] = ref_pos
        for key in ("euler", "rotor_speeds", "wind", "disturbance"):
            a[key][sel, k] = info[key][sel]

    def applied(self, k: int, rows: npt.NDArray[np.int64] | None,
                att: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]], action: npt.NDArray[Any], info: Info,
                reward: npt.NDArray[np.float64]) -> None:
        """Sample k's applied part: attitude references, action, and the step's wrench, flags and reward."""
        a = self.arrays
        sel = slice(None) if rows is None else rows
        a["euler_ref"][sel, k] = att[0][sel]
        a["euler_ref_raw"][sel, k] = att[1][sel]
        a["action"][sel, k] = action[sel]
        a["wrench"][sel, k] = info["wrench"][sel]
        a["sat_flags"][sel, k] = info["sat_flags"][sel]
        a["reward"][sel, k] = reward[sel]

    def last(self, k: int, rows: npt.NDArray[np.int64], ref_yaw: npt.NDArray[np.float64]) -> None:
        """Close the episodes of ``rows`` at sample k: nothing applied, attitude reference (0, 0, psi_ref)."""
        for key in APPLIED_KEYS:
            self.arrays[key][rows, k] = 0.0
        self.arrays["euler_ref"][rows, k, 2] = ref_yaw[rows]
        self.arrays["euler_ref_raw"][rows, k, 2] = ref_yaw[rows]

    def episode(self, i: int, steps: int) -> dict[str, Any]:
        """Sub-env i's log arrays over its steps + 1 samples (copies)."""
        return {k: self.arrays[k][i, :steps + 1].copy() for k in LOG_KEYS}


class _VectorEnv:
    """``QuavWindVectorEnv`` (next_step autoreset, diagnostics on) as :func:`_fly` drives it."""

    squeeze = False

    def __init__(self, venv: Any) -> None:
        base = getattr(venv, "unwrapped", venv)
        if not getattr(base, "diagnostics", False):
            raise ValueError("rollout needs the vector env's diagnostics (diagnostics=True)")
        self.venv = venv
        self.num_envs = int(venv.num_envs)
        self.max_episode_steps = int(base.max_episode_steps)
        self.k = 0

    def reset(self, seeds: list[int | None], options: dict[str, Any] | None) -> tuple[np.ndarray, Info]:
        self.k = 0
        return self.venv.reset(seed=seeds, options=options)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Info]:
        obs, rew, term, trunc, info = self.venv.step(actions)
        self.k += 1
        # TimeLimit's convention (what a single env reports): an episode that reaches the time limit is truncated
        # even when it also terminates in that step. Every logged sub-env has flown k steps.
        if self.k >= self.max_episode_steps:
            trunc = trunc | term
        return obs, rew, term, trunc, info


class _SingleEnv:
    """One Gymnasium env as a batch of one, its info turned into the vector env's (1, ...) arrays."""

    squeeze = True
    num_envs = 1

    def __init__(self, env: Any) -> None:
        self.env = env
        limit = getattr(getattr(env, "unwrapped", env), "max_episode_steps", None)
        self.max_episode_steps: int | None = int(limit) if limit else None  # a capacity hint only

    def reset(self, seeds: list[int | None], options: dict[str, Any] | None) -> tuple[np.ndarray, Info]:
        obs, info = self.env.reset(seed=seeds[0], options=options)
        out = self._info(info)
        out["params"] = {k: [v] for k, v in info.get("params", {}).items()}
        return np.asarray(obs)[None], out

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Info]:
        obs, rew, term, trunc, info = self.env.step(actions[0])
        return (np.asarray(obs)[None], np.array([float(rew)]), np.array([bool(term)]), np.array([bool(trunc)]),
                self._info(info))

    @staticmethod
    def _info(info: Info) -> Info:
        out: Info = {k: np.asarray(info[k], dtype=np.float64)[None] for k in _VECTOR_KEYS}
        out["t"] = np.array([info["t"]], dtype=np.float64)
        out["ref_yaw"] = np.array([info["ref_yaw"]], dtype=np.float64)
        out["sat_flags"] = np.array([info["sat_flags"]], dtype=np.float64)
        out["termination"] = [info.get("termination", "")]
        return out
