"""Fly one episode of a policy in an environment and log everything needed to recompute every metric."""

from __future__ import annotations

from typing import Any

import numpy as np

#: Per-step arrays every episode log carries (name -> where it comes from).
LOG_KEYS = ("t", "pos", "ref_pos", "euler", "euler_ref", "euler_ref_raw", "wrench", "action", "rotor_speeds", "wind",
            "disturbance", "sat_flags", "reward")


def rollout(env: Any, policy: Any, seed: int | None = None, options: dict[str, Any] | None = None,
            max_steps: int | None = None) -> dict[str, Any]:
    """Run one episode with ``policy.predict`` (SB3 protocol) and return its log.

    Args:
        env: A ``QuavWind-v0`` env (wrapped by ``gym.make``).
        policy: Anything with ``predict(obs, state, episode_start, deterministic)``.
        seed: Reset seed (fixes the wind, the sampled plant and the initial state).
        options: Reset options.
        max_steps: Optional cap on the number of steps.

    Returns:
        A dict of numpy arrays over the N + 1 samples (initial state included; the action, wrench and reward
        of sample k are the ones applied during step k, the last sample repeats zeros), plus ``"termination"``
        (str, "" if the episode was truncated or completed), ``"truncated"`` (bool), ``"params"`` (dict),
        ``"return"`` (float) and ``"steps"`` (int). ``"euler_ref"`` holds the controller's filtered attitude
        reference when the policy exposes it (ControllerPolicy), ``"euler_ref_raw"`` the unfiltered one (ERRATA
        G.27); for other policies both are the yaw reference with zero roll/pitch.
    """
    obs, info = env.reset(seed=seed, options=options)
    logs: dict[str, list[Any]] = {k: [] for k in LOG_KEYS}
    params = info.get("params", {})
    state = None
    episode_start = np.ones(1, dtype=bool)
    termination, truncated, total, steps = "", False, 0.0, 0

    def record(info: dict[str, Any], action: np.ndarray, wrench: np.ndarray, sat: int, rew: float,
               att_ref: tuple[np.ndarray, np.ndarray]) -> None:
        logs["t"].append(info["t"])
        logs["pos"].append(info["ref_pos"] + info["pos_error"])
        logs["ref_pos"].append(info["ref_pos"])
        logs["euler"].append(info["euler"])
        logs["euler_ref"].append(att_ref[0])
        logs["euler_ref_raw"].append(att_ref[1])
        logs["wrench"].append(wrench)
        logs["action"].append(action)
        logs["rotor_speeds"].append(info["rotor_speeds"])
        logs["wind"].append(info["wind"])
        logs["disturbance"].append(info["disturbance"])
        logs["sat_flags"].append(sat)
        logs["reward"].append(rew)

    prev_info = info
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        att_ref = _att_ref(policy, prev_info)
        obs, rew, terminated, trunc, info = env.step(action)
        # Row k: the state before step k and what was applied during it (action, wrench, saturation, reward).
        record(prev_info, np.asarray(action, dtype=np.float64), info["wrench"], info["sat_flags"], float(rew),
               att_ref)
        total += float(rew)
        steps += 1
        prev_info = info
        if terminated or trunc or (max_steps is not None and steps >= max_steps):
            termination = info.get("termination", "") if terminated else ""
            truncated = bool(trunc)
            break
    record(prev_info, np.zeros(4), np.zeros(4), 0, 0.0, _att_ref(None, prev_info))
    out: dict[str, Any] = {k: np.asarray(v, dtype=np.float64) for k, v in logs.items()}
    out.update(termination=termination, truncated=truncated, params=params, steps=steps)
    out["return"] = total
    return out


def _att_ref(policy: Any, info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(filtered, raw) attitude reference of the policy's controller, or (0, 0, psi_ref) twice."""
    fallback = np.array([0.0, 0.0, info.get("ref_yaw", 0.0)])
    diags = getattr(policy, "diagnostics", None)
    if diags:
        d = diags[0]
        filt = np.asarray(d["att_ref"], dtype=np.float64)[:3] if "att_ref" in d else fallback
        raw = np.asarray(d["att_ref_raw"], dtype=np.float64)[:3] if "att_ref_raw" in d else filt
        return filt, raw
    return fallback, fallback
