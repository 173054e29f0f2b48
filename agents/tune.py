"""Optuna studies of controller gains on training seeds, in resumable, shareable RDB storage.

:func:`tune` searches one controller's declared ``SEARCH_SPACE`` (:mod:`baselines.gains`) with a seeded TPE
sampler; :func:`write_tuned` turns the best trial into ``baselines/tuned/<id>.json`` with its provenance, which
``baselines.make(id, gains="tuned")`` loads (docs/controllers.md#tuning).

Objective (minimised), over the trial's training seeds, each flown for one episode of the task::

    J = mean_i RMSE_3d,i  +  crash_penalty * crash_rate  +  chatter_weight * mean_i TV_i
        +  tail_weight * CVaR_q(peak_i)

with RMSE_3d [m] the 3-D position RMSE of episode i over the steps it flew, crash_rate [-] the fraction of
episodes that terminated before the time limit, and TV_i [N m/s] the total variation per second of the three
torques u2..u4 of the applied wrench (docs/conventions.md#metrics). Defaults: crash_penalty = 10 m (one crash
in 32 seeds costs 0.31 m, more than the RMSE of any usable controller on the default task, so no gain set buys
accuracy with crashes) and chatter_weight = 0.01 m per N m/s (the 4.4 N m/s of ``st-smc`` on the default task
costs 4.4 cm, about 40 % of its RMSE: chattering is worth removing, but not at any price in tracking).

The optional tail term (``tail_weight`` [m per m], default 0: off) pays for near-crashes. peak_i [m] is the
largest 3-D position error of episode i (a crashed episode counts at the crash bound,
``quav_gym.engine.MAX_POS_ERROR`` = 5 m) and CVaR_q the mean of the worst ``ceil(q n)`` of the n episodes
(``tail_fraction`` q, default 0.05). A crash is a rare event: 600 seeds of a controller that crashes 5 times in
1,000 show about 3 crashes, and a set tuned to remove them stops crashing on those seeds, not elsewhere
(results/soak_holdout.md). The peak errors of the worst 5 % of episodes move with every trial and carry the
same information on all the seeds (docs/controllers.md#tuning).

Every trial flies all of its seeds in **one** :func:`agents.rollout.rollout_batch` call: the engine steps the
whole batch in compiled code, and the controller's numpy law costs nearly the same for 32 rows as for 8, so 32
seeds take about 1.4 s against 1.0 s for 8 (measured, docs/controllers.md#tuning). That is why pruning works
on the **episode horizon** and not on seed chunks (four chunks of 8 would cost about three times one batch of
32): a thin wrapper around the policy accumulates the objective's terms from what the batch shows it (the
observed position error, the commanded torques, the rows the env restarted) and reports a provisional J at
25 %, 50 % and 75 % of the horizon to a ``MedianPruner``; a pruned trial stops the flight right there. A trial
that is not pruned reports its exact J, computed from the logs, at the full horizon.

Studies live in an RDB storage (default ``sqlite:///runs/tune/<id>/tune.db``) under the name ``tune-<id>``,
created with ``load_if_exists=True``: a run that is stopped resumes where it stopped (``n_trials`` is the
study's total), and several processes or machines can share one study (``n_jobs`` worker processes here; a
PostgreSQL URL for many machines, docs/controllers.md#tuning).
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import json
import math
import multiprocessing
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

import baselines
import quav_gym  # noqa: F401  (registers QuavWind-v0)
from agents.evaluate import single_threaded
from agents.policies import ControllerPolicy
from agents.rollout import rollout_batch
from agents.seeds import TRAIN_SEED_RANGE, parse_seed_list
from baselines import gains as gainsets
from quav_gym import interface, metrics
from quav_gym.engine import MAX_POS_ERROR

#: Training seeds are 0 .. TRAIN_SEED_STOP - 1; 10 000 on are the evaluation seeds, never used to tune.
TRAIN_SEED_STOP = TRAIN_SEED_RANGE.stop
#: Default training seeds of a trial.
DEFAULT_SEEDS: tuple[int, ...] = tuple(range(32))
#: Fractions of the horizon at which a provisional objective is reported to the pruner.
RUNGS = (0.25, 0.5, 0.75)


@dataclass(frozen=True)
class TuneConfig:
    """One tuning study of one controller (plain data, picklable for worker processes).

    Attributes:
        controller: Registry id (``baselines.names()``).
        n_trials: Total number of finished (complete or pruned) trials the study should hold; a resumed study
            runs only the missing ones.
        seeds: Training seeds (0 .. 9 999) of every trial, one episode each.
        env_kwargs: ``QuavWind-v0`` keywords of the task (default: the default task).
        run_dir: Run folder (default ``runs/tune/<id>``); holds the default SQLite storage.
        storage: Optuna RDB URL (default ``sqlite:///<run_dir>/tune.db``), e.g.
            ``postgresql://user:password@host:5432/quav`` to share a study between machines.
        study_name: Study name (default ``tune-<id>``).
        sampler_seed: Seed of the TPE sampler (worker k uses ``sampler_seed + k``).
        timeout: Wall-time budget of each worker [s] (None: no limit).
        chatter_weight: Weight of the torque total variation [m per N m/s] (module docstring).
        crash_penalty: Weight of the crash rate [m] (module docstring).
        tail_weight: Weight of the CVaR of the per-episode peak position error [m per m] (0: no tail term).
        tail_fraction: Fraction q of the episodes in that CVaR, in (0, 1] (the worst ``ceil(q n)``).
        n_jobs: Worker processes sharing the study (1: run in this process).
        pruning: Prune on the provisional objective at 25/50/75 % of the horizon.
        base: Gain set the search starts from and whose switching functions, widths and options the tuned gains
            keep (``"book"`` or ``"realistic"``; None: ``"realistic"`` when the task runs the realistic
            preset, as :class:`~agents.policies.ControllerPolicy` chooses, else ``"book"``).
        max_steps: Cap on the episode length in control steps (None: the task's horizon; for quick looks).
        warm_start: Also start from the controller's committed tuned gains (:func:`baselines.gains.load_tuned`),
            enqueued after the base set: a refinement on other seeds (more of them, say) then never ends worse
            on its own objective than the set it refines. Recorded in the provenance.
        refine_factor: With ``warm_start``, search a neighbourhood of the committed tuned gains instead of the
            declared space: ``[v / f, v * f]`` for a log-uniform gain ``v``, ``v +- (high - low) / (2 f)`` for a
            uniform one, each cut to the declared range (:func:`refined_space`). The base set, usually outside
            that neighbourhood, is then not enqueued. None (default): the declared space.
    """

    controller: str
    n_trials: int = 200
    seeds: tuple[int, ...] = DEFAULT_SEEDS
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    run_dir: str | None = None
    storage: str | None = None
    study_name: str | None = None
    sampler_seed: int = 0
    timeout: float | None = None
    chatter_weight: float = 0.01
    crash_penalty: float = 10.0
    tail_weight: float = 0.0
    tail_fraction: float = 0.05
    n_jobs: int = 1
    pruning: bool = True
    base: str | None = None
    max_steps: int | None = None
    warm_start: bool = False
    refine_factor: float | None = None

    def resolved_run_dir(self) -> Path:
        """The run folder, ``runs/tune/<id>`` unless set."""
        return Path(self.run_dir) if self.run_dir is not None else Path("runs") / "tune" / self.controller

    def resolved_storage(self) -> str:
        """The storage URL, ``sqlite:///<run folder>/tune.db`` unless set."""
        return self.storage if self.storage is not None else f"sqlite:///{self.resolved_run_dir() / 'tune.db'}"

    def resolved_study_name(self) -> str:
        """The study name, ``tune-<id>`` unless set."""
        return self.study_name if self.study_name is not None else f"tune-{self.controller}"


# ------------------------------------------------------------------------------------------ checks


def check_train_seeds(seeds: Iterable[Any], name: str = "seeds") -> tuple[int, ...]:
    """The seeds as a tuple of ints, each a training seed (0 .. 9 999).

    Raises:
        ValueError: Empty, a non-integer, a negative seed, or an evaluation seed (>= 10 000), by name.
    """
    out = []
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)):
            raise ValueError(f"{name}: seeds must be integers in 0..{TRAIN_SEED_STOP - 1}, got {s!r}")
        if not 0 <= int(s) < TRAIN_SEED_STOP:
            what = "an evaluation seed (10000 on are kept for evaluation)" if s >= TRAIN_SEED_STOP else "negative"
            raise ValueError(f"{name}: {int(s)} is {what}; accepted: training seeds 0..{TRAIN_SEED_STOP - 1}")
        out.append(int(s))
    if not out:
        raise ValueError(f"{name}: need at least one training seed (0..{TRAIN_SEED_STOP - 1})")
    return tuple(out)


def check_config(config: TuneConfig) -> TuneConfig:
    """Validate a configuration (everything but the storage's reachability) and return it normalised.

    Raises:
        ValueError: Unknown controller id (with close matches), non-positive ``n_trials`` or ``n_jobs``,
            seeds outside the training range, a non-positive timeout, negative or non-finite weights, a
            ``tail_fraction`` outside (0, 1], an unknown ``base`` or a non-positive ``max_steps``; each message
            names the field.
    """
    if not isinstance(config, TuneConfig):
        raise TypeError(f"config must be a TuneConfig, got {type(config).__name__}")
    cid = config.controller
    if not isinstance(cid, str) or cid not in baselines.REGISTRY:
        close = difflib.get_close_matches(str(cid), baselines.names(), n=3)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise ValueError(f"controller: unknown controller id {cid!r}.{hint} Known: {', '.join(baselines.names())}")
    for name in ("n_trials", "n_jobs"):
        v = getattr(config, name)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name}: must be a positive integer, got {v!r}")
    seeds = check_train_seeds(config.seeds)
    if config.timeout is not None and not (isinstance(config.timeout, (int, float)) and config.timeout > 0):
        raise ValueError(f"timeout: must be a positive number of seconds or None, got {config.timeout!r}")
    for name in ("chatter_weight", "crash_penalty", "tail_weight"):
        v = getattr(config, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
    q = config.tail_fraction
    if isinstance(q, bool) or not isinstance(q, (int, float)) or not (math.isfinite(q) and 0 < q <= 1):
        raise ValueError(f"tail_fraction: must be a fraction in (0, 1], got {q!r}")
    if config.base not in (None, "book", "realistic"):
        raise ValueError(f"base: must be 'book', 'realistic' or None, got {config.base!r}")
    if config.max_steps is not None and (isinstance(config.max_steps, bool) or int(config.max_steps) < 1):
        raise ValueError(f"max_steps: must be a positive integer or None, got {config.max_steps!r}")
    if not isinstance(config.warm_start, bool):
        raise ValueError(f"warm_start: must be True or False, got {config.warm_start!r}")
    if config.warm_start:
        try:
            gainsets.load_tuned(config.controller)
        except ValueError as exc:
            raise ValueError(f"warm_start: {exc}") from None
    f = config.refine_factor
    if f is not None:
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not (math.isfinite(f) and f > 1):
            raise ValueError(f"refine_factor: must be a finite number > 1 or None, got {f!r}")
        if not config.warm_start:
            raise ValueError("refine_factor: refines the committed tuned gains, so it needs warm_start=True")
    return dataclasses.replace(config, seeds=seeds, env_kwargs=dict(config.env_kwargs))


def open_storage(url: str) -> Any:
    """An ``optuna.storages.RDBStorage`` for ``url`` (the SQLite file's folder is created).

    Raises:
        ValueError: The URL is not an SQLAlchemy database URL, or the database cannot be opened.
    """
    import optuna

    accepted = "an SQLAlchemy URL such as sqlite:///runs/tune/st-smc/tune.db or postgresql://user:pw@host:5432/db"
    if not isinstance(url, str) or "://" not in url:
        raise ValueError(f"storage: {url!r} is not a database URL; accepted: {accepted}")
    try:
        if url.startswith("sqlite:///") and url != "sqlite:///:memory:":
            Path(url[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.RDBStorage(url)
    except Exception as exc:  # OSError for the folder; SQLAlchemy's ArgumentError, OperationalError, missing drivers
        first = (str(exc).splitlines() or [""])[0]  # SQLAlchemy appends the SQL and a help link on more lines
        raise ValueError(f"storage: cannot open {_redact(url)!r} ({type(exc).__name__}: {first}); "
                         f"accepted: {accepted}") from exc


# ------------------------------------------------------------------------------------------ objective


def base_set(config: TuneConfig, env: Any | None = None) -> str:
    """The gain set a study starts from (:attr:`TuneConfig.base`, resolved from the task's preset)."""
    if config.base is not None:
        return config.base
    made: Any = env if env is not None else gym.make("QuavWind-v0", **dict(config.env_kwargs))
    return "book" if made.unwrapped.nominal.ideal_actuators else "realistic"


def episode_terms(log: Mapping[str, Any]) -> tuple[float, float, bool, float]:
    """(RMSE_3d [m], torque TV [N m/s], crashed, peak position error [m]) of one rollout log.

    The log is one of :func:`~agents.rollout.rollout_batch`'s. The first ``steps`` rows are used, as
    :func:`quav_gym.metrics.summarize` does (its padding row is left out); an episode shorter than two steps
    has no TV (0). The peak is the largest 3-D position error over those rows, and the crash bound
    (``MAX_POS_ERROR``) for a crashed episode, whatever ended it: a tilt or divergence crash is as bad as
    leaving the 5 m tube.
    """
    n = max(int(log["steps"]), 1)
    rmse = metrics.rmse_3d(log["pos"][:n], log["ref_pos"][:n], allow_nan=True)
    tv = 0.0
    if n >= 2:
        tv = float(np.sum(metrics.total_variation_rate(log["t"][:n], log["wrench"][:n, 1:], allow_nan=True)))
    crashed = metrics.crashed(log["termination"])
    # NaN propagates (allow_nan): a non-finite flight makes J non-finite, hence inf.
    peak = MAX_POS_ERROR if crashed else float(metrics.max_error(
        np.asarray(log["pos"][:n], dtype=np.float64) - np.asarray(log["ref_pos"][:n], dtype=np.float64),
        allow_nan=True))
    return float(rmse), tv, crashed, peak


def tail_mean(peak: npt.ArrayLike, fraction: float) -> float:
    """CVaR: the mean of the largest ``ceil(fraction * n)`` of the n values (at least one) [their unit]."""
    x = np.sort(np.asarray(peak, dtype=np.float64).ravel())[::-1]
    if x.size == 0:
        return math.nan
    k = max(1, math.ceil(fraction * x.size - 1e-9))  # 1e-9: 0.05 * 600 is 30, not 30.000000000000004
    return float(np.mean(x[:k]))


def objective_value(rmse: npt.ArrayLike, tv: npt.ArrayLike, crashed: npt.ArrayLike, crash_penalty: float,
                    chatter_weight: float, peak: npt.ArrayLike | None = None, tail_weight: float = 0.0,
                    tail_fraction: float = 0.05) -> float:
    """J = mean RMSE + crash_penalty * crash rate + chatter_weight * mean TV + tail_weight * CVaR(peak).

    The terms are those of the module docstring; ``peak`` (per-episode peak position error [m]) is needed only
    when ``tail_weight`` > 0. Returns inf if J is not finite.
    """
    r, c, v = (np.asarray(x, dtype=np.float64) for x in (rmse, crashed, tv))
    j = float(np.mean(r) + crash_penalty * np.mean(c) + chatter_weight * np.mean(v))
    if tail_weight > 0:
        if peak is None:
            raise ValueError("peak: the per-episode peak position errors are needed when tail_weight > 0")
        j += tail_weight * tail_mean(peak, tail_fraction)
    return j if math.isfinite(j) else math.inf


def refined_space(controller: str, center: Mapping[str, float], factor: float) -> dict[str, gainsets.GainRange]:
    """The search space of a refinement: a neighbourhood of ``center`` inside the declared space.

    Args:
        controller: Registry id.
        center: Gain name -> value (the committed tuned gains), every name of the declared space.
        factor: Width (> 1): ``[v / factor, v * factor]`` for a log-uniform gain, ``v +- (high - low) /
            (2 factor)`` for a uniform one; each range is cut to the declared one, so every draw stays valid.

    Returns:
        Gain name -> range, in the declared space's order.
    """
    out = {}
    for name, r in gainsets.search_space(controller).items():
        v = min(max(float(center[name]), r.low), r.high)
        if r.log:
            lo, hi = max(r.low, v / factor), min(r.high, v * factor)
        else:
            w = (r.high - r.low) / (2.0 * factor)
            lo, hi = max(r.low, v - w), min(r.high, v + w)
        out[name] = gainsets.GainRange(lo, hi, log=r.log)
    return out


def study_space(config: TuneConfig) -> dict[str, gainsets.GainRange]:
    """The space a study samples: the declared one, or :func:`refined_space` around the committed set."""
    if config.refine_factor is None:
        return dict(gainsets.search_space(config.controller))
    return refined_space(config.controller, gainsets.load_tuned(config.controller).gains, config.refine_factor)


def evaluate_gains(config: TuneConfig, values: Mapping[str, float], trial: Any = None) -> dict[str, float]:
    """Fly ``config.seeds`` with gains ``values`` in one batched rollout and return J and its terms.

    Args:
        config: The study's configuration (checked).
        values: Gain name -> value (a subset of the search space; the rest keep the base set's values).
        trial: An Optuna trial to report the provisional objective to (pruning), or None.

    Returns:
        ``{"objective", "rmse" [m], "crash_rate" [-], "tv_torque" [N m/s], "tail_peak" [m]}`` (tail_peak: the
        CVaR of the per-episode peak position error, whatever ``tail_weight``).

    Raises:
        optuna.TrialPruned: The pruner stopped the trial at a rung.
        ValueError: A seed outside the training range (the objective never sees an evaluation seed).
    """
    seeds = check_train_seeds(config.seeds)
    env_kwargs = dict(config.env_kwargs)
    env: Any = gym.make("QuavWind-v0", **env_kwargs)
    base = base_set(config, env)
    policy: Any = ControllerPolicy(config.controller, env,
                                   **gainsets.gain_config(config.controller, values, base=base))
    horizon = int(env.unwrapped.max_episode_steps)
    if config.max_steps is not None:
        horizon = min(horizon, int(config.max_steps))
    if trial is not None and config.pruning:
        policy = _RungPolicy(policy, trial, horizon, env.unwrapped, config)
    # One flight for all the seeds (not rollout_batch's default chunks): the rung policy accumulates per row of
    # one batch, and the pruner compares provisional values of the whole seed set.
    logs = rollout_batch(policy, list(seeds), env_kwargs, max_steps=config.max_steps,
                         batch_size=max(len(seeds), 1))
    terms = np.array([episode_terms(log) for log in logs], dtype=np.float64)
    j = objective_value(terms[:, 0], terms[:, 1], terms[:, 2], config.crash_penalty, config.chatter_weight,
                        terms[:, 3], config.tail_weight, config.tail_fraction)
    return {"objective": j, "rmse": float(np.mean(terms[:, 0])), "crash_rate": float(np.mean(terms[:, 2])),
            "tv_torque": float(np.mean(terms[:, 1])), "tail_peak": tail_mean(terms[:, 3], config.tail_fraction)}


class _RungPolicy:
    """A batched policy that also accumulates the objective's terms and lets the pruner stop the flight.

    It sees what the policy sees: the observation (position error of every row), the actions it returns (the
    commanded torques, from the normalised wrench action) and ``episode_start`` (a row restarted before the
    horizon was terminated, i.e. crashed). The provisional J uses the commanded torques and counts the one
    terminal observation a crashed row shows, so it differs slightly from the exact J of the logs; the pruner
    compares provisional values at the same rung only, where every trial is measured alike. With rotor-speed
    actions the commanded torques are not at hand and the provisional J has no TV term.
    """

    def __init__(self, policy: ControllerPolicy, trial: Any, horizon: int, env: Any, config: TuneConfig) -> None:
        self.policy, self.trial, self.config = policy, trial, config
        self.nominal, self.dt, self.wrench_actions = env.nominal, float(env.dt), env.action_mode == "wrench"
        self.rungs = sorted({max(1, round(f * horizon)) for f in RUNGS if round(f * horizon) < horizon})
        self.k = 0
        self.alive: npt.NDArray[np.bool_] | None = None

    @property
    def batch_controller(self) -> Any:
        """The wrapped policy's controller (rollout reads its attitude references there)."""
        return self.policy.batch_controller

    @property
    def diagnostics(self) -> Any:
        """The wrapped policy's diagnostics."""
        return self.policy.diagnostics

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:
        """The wrapped policy's actions; accumulates the terms and reports at the rungs."""
        obs = np.asarray(observation, dtype=np.float32)
        obs = obs[None] if obs.ndim == 1 else obs
        n = obs.shape[0]
        if self.alive is None:
            self.alive, self.crashed = np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
            self.sq, self.count, self.tv, self.peak = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
            self.last_u: npt.NDArray[np.float64] | None = None
        if self.k > 0 and episode_start is not None:
            ended = np.asarray(episode_start, dtype=bool).reshape(n) & self.alive
            self.crashed |= ended  # restarted before the horizon: terminated (truncation only at the horizon)
            self.alive &= ~ended
        o = interface.decode_obs(obs)
        e = np.asarray(o.state.pos, dtype=np.float64) - np.asarray(o.ref.pos, dtype=np.float64)
        live = self.alive
        e2 = np.sum(e ** 2, axis=1)
        self.sq[live] += e2[live]
        self.peak[live] = np.maximum(self.peak[live], np.sqrt(e2[live]))
        self.count[live] += 1
        actions, state = self.policy.predict(observation, state=state, episode_start=episode_start,
                                             deterministic=deterministic)
        if self.wrench_actions:
            u = np.asarray(interface.action_to_wrench(np.asarray(actions).reshape(n, 4), self.nominal))
            if self.last_u is not None:
                self.tv[live] += np.sum(np.abs(u[live, 1:] - self.last_u[live, 1:]), axis=1)
            self.last_u = u
        self.k += 1
        if self.k in self.rungs:
            rmse = np.sqrt(self.sq / np.maximum(self.count, 1))
            tv = self.tv / (np.maximum(self.count, 1) * self.dt)
            peak = np.where(self.crashed, MAX_POS_ERROR, self.peak)
            value = objective_value(rmse, tv, self.crashed, self.config.crash_penalty, self.config.chatter_weight,
                                    peak, self.config.tail_weight, self.config.tail_fraction)
            self.trial.report(value, step=self.k)
            if self.trial.should_prune():
                import optuna

                raise optuna.TrialPruned(f"provisional objective {value:.4g} at step {self.k}")
        return actions, state


def _objective(config: TuneConfig, worker: int) -> Any:
    space = study_space(config)

    def objective(trial: Any) -> float:
        values = {name: trial.suggest_float(name, r.low, r.high, log=r.log) for name, r in space.items()}
        trial.set_user_attr("worker", f"{os.getpid()}:{worker}")
        out = evaluate_gains(config, values, trial)
        for k in ("rmse", "crash_rate", "tv_torque", "tail_peak"):
            trial.set_user_attr(k, out[k])
        return out["objective"]

    return objective


# ------------------------------------------------------------------------------------------ studies


def create_study(config: TuneConfig, worker: int = 0) -> Any:
    """Create or load the study of ``config`` (TPE seeded ``sampler_seed + worker``, median pruner).

    A new study records its configuration in its user attributes (read by :func:`write_tuned`) and gets the
    base gain set as its first trial, so the best trial is never worse than the base on the training seeds.
    """
    import optuna

    config = check_config(config)
    storage = open_storage(config.resolved_storage())
    sampler = optuna.samplers.TPESampler(seed=config.sampler_seed + worker)
    # 5 complete trials before anything is pruned; a trial is pruned when its provisional J at a rung is worse
    # than the median of the earlier trials at that rung.
    pruner = optuna.pruners.MedianPruner(n_startup_trials=5) if config.pruning else optuna.pruners.NopPruner()
    study = optuna.create_study(storage=storage, study_name=config.resolved_study_name(), direction="minimize",
                                sampler=sampler, pruner=pruner, load_if_exists=True)
    if "config" not in study.user_attrs:
        base = base_set(config)
        study.set_user_attr("config", {
            "controller": config.controller, "seeds": list(config.seeds), "env_kwargs": dict(config.env_kwargs),
            "base": base, "chatter_weight": config.chatter_weight, "crash_penalty": config.crash_penalty,
            "tail_weight": config.tail_weight, "tail_fraction": config.tail_fraction,
            "max_steps": config.max_steps, "pruning": config.pruning, "sampler_seed": config.sampler_seed,
            "objective": objective_text(config), "refine_factor": config.refine_factor})
        warm = gainsets.load_tuned(config.controller) if config.warm_start else None
        if warm is not None:
            study.set_user_attr("warm_start", {"path": Path(warm.path).name, "study": warm.provenance.get("study"),
                                               "seeds": warm.provenance.get("seeds"),
                                               "best_value": warm.provenance.get("best_value")})
        if not study.trials:
            if config.refine_factor is None:  # a refinement's neighbourhood rarely holds the base set
                study.enqueue_trial(gainsets.set_values(config.controller, base))
            if warm is not None:
                study.enqueue_trial(dict(warm.gains))
    else:
        saved = study.user_attrs["config"]
        if saved.get("controller") != config.controller or list(saved.get("seeds", [])) != list(config.seeds):
            raise ValueError(f"study_name: study {config.resolved_study_name()!r} in this storage tunes "
                             f"{saved.get('controller')!r} on {len(saved.get('seeds', []))} other seeds; "
                             f"use another study name to tune a different configuration")
    return study


def objective_text(config: TuneConfig) -> str:
    """The objective with its weights, as recorded in a study and a tuned file."""
    tail = ""
    if config.tail_weight > 0:
        tail = (f" + {config.tail_weight:g} * mean of the worst {config.tail_fraction:g} of the episode peak "
                f"position errors [m]")
    return (f"mean rmse_3d [m] + {config.crash_penalty:g} * crash_rate + {config.chatter_weight:g} * "
            f"mean torque TV [N m/s]{tail} (docs/controllers.md#tuning)")


def _finished(study: Any) -> int:
    import optuna

    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return len(study.get_trials(deepcopy=False, states=done))


def _run_worker(config: TuneConfig, worker: int) -> None:
    """One worker: optimise until the study holds ``n_trials`` finished trials or the timeout."""
    import optuna

    study = create_study(config, worker)
    remaining = config.n_trials - _finished(study)
    if remaining <= 0:
        return
    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    # Spawned workers (worker > 0) share the cores with each other: each runs the engine on one numba thread, as
    # numba's default of one thread per core in every process oversubscribes the machine (a parallel step then
    # waits for its slowest thread to be scheduled).
    with single_threaded() if worker > 0 else contextlib.nullcontext():
        # MaxTrialsCallback stops every worker once the shared study is full (a worker may overshoot by one trial).
        study.optimize(_objective(config, worker), n_trials=remaining, timeout=config.timeout,
                       callbacks=[optuna.study.MaxTrialsCallback(config.n_trials, states=done)],
                       gc_after_trial=False)


def tune(config: TuneConfig) -> Any:
    """Run (or resume) the study of ``config`` and return it.

    With ``n_jobs`` > 1 the trials run in that many spawned worker processes (numbered 1..n_jobs, sampler
    seeds ``sampler_seed + k``) that share the study through its storage (threads would serialise on the GIL
    around the controller's numpy law); the enqueued base-set trial runs in this process first.

    Returns:
        The ``optuna.Study`` (reloaded from the storage after the workers finished).

    Raises:
        ValueError: An invalid configuration (:func:`check_config`) or storage URL (:func:`open_storage`).
    """
    import optuna

    config = check_config(config)
    study = create_study(config)  # validates the storage and records the configuration before any worker starts
    if config.n_jobs == 1:
        _run_worker(config, 0)
    else:
        # The enqueued trials (the base set) run here first: SQLite has no row locks, so two workers could pop
        # the same waiting trial.
        waiting = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.WAITING,))
        if waiting:
            study.optimize(_objective(config, 0), n_trials=len(waiting), gc_after_trial=False)
        ctx = multiprocessing.get_context("spawn")
        procs = [ctx.Process(target=_run_worker, args=(config, k), name=f"tune-{config.controller}-{k}")
                 for k in range(1, config.n_jobs + 1)]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
        failed = [p.name for p in procs if p.exitcode != 0]
        if failed:
            raise RuntimeError(f"tuning workers {failed} failed (exit codes "
                               f"{[p.exitcode for p in procs if p.exitcode != 0]})")
    return optuna.load_study(study_name=config.resolved_study_name(), storage=open_storage(config.resolved_storage()))


def tune_all(ids: Sequence[str] | str, config: TuneConfig) -> dict[str, Any]:
    """Tune several controllers one after the other with the settings of ``config``.

    Args:
        ids: Registry ids, or ``"all"`` for ``baselines.names()``.
        config: Template; per id the controller is replaced, ``run_dir`` becomes ``<run_dir>/<id>`` when set, the
            study name ``<study_name>-<id>`` when set (one shared storage then holds every study).

    Returns:
        id -> study.
    """
    names = baselines.names() if ids == "all" else list(ids)
    for cid in names:  # every id checked before the first long study starts
        check_config(dataclasses.replace(config, controller=cid))
    out = {}
    for cid in names:
        out[cid] = tune(dataclasses.replace(
            config, controller=cid,
            run_dir=None if config.run_dir is None else str(Path(config.run_dir) / cid),
            study_name=None if config.study_name is None else f"{config.study_name}-{cid}"))
    return out


def write_tuned(study: Any, path: str | os.PathLike[str] | None = None, command: str | None = None) -> Path:
    """Write the study's best trial as a tuned gain file with provenance and check that it loads.

    Args:
        study: A study made by :func:`tune`.
        path: File, or directory to hold ``<id>.json`` (default :func:`baselines.gains.tuned_dir`).
        command: The command that ran the study (default: this process's command line).

    Returns:
        The file written.

    Raises:
        ValueError: The study has no complete trial or was not made by :func:`tune`.
    """
    import optuna

    cfg = study.user_attrs.get("config")
    if not cfg:
        raise ValueError(f"study {study.study_name!r} was not made by agents.tune (no 'config' attribute)")
    cid = cfg["controller"]
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        raise ValueError(f"study {study.study_name!r} has no complete trial to write")
    best = study.best_trial
    target = Path(path) if path is not None else gainsets.tuned_dir()
    if target.suffix != ".json":
        target = target / f"{cid}.json"
    pruned = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.PRUNED,))
    data = {
        "controller": cid,
        "base": cfg["base"],
        "gains": {k: float(v) for k, v in sorted(best.params.items())},
        "provenance": {
            "study": study.study_name,
            "trials": len(complete),
            "pruned": len(pruned),
            "best_trial": best.number,
            "best_value": float(best.value),
            "best_terms": {k: best.user_attrs.get(k) for k in ("rmse", "crash_rate", "tv_torque", "tail_peak")
                           if k in best.user_attrs},
            "seeds": format_seeds(cfg["seeds"]),
            "env_kwargs": cfg["env_kwargs"],
            "max_steps": cfg["max_steps"],
            "objective": cfg["objective"],
            "sampler": f"TPESampler(seed={cfg['sampler_seed']})",
            "pruner": "MedianPruner(n_startup_trials=5) at 25/50/75 % of the horizon" if cfg["pruning"] else "none",
            "warm_start": study.user_attrs.get("warm_start"),
            "refine_factor": cfg.get("refine_factor"),
            "optuna": optuna.__version__,
            "date": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "command": command if command is not None else " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        },
    }
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(data, indent=2) + "\n")
    gainsets.load_tuned(cid, target.parent)  # the file must load (names match the search space)
    return target


# ------------------------------------------------------------------------------------------ CLI entry


def parse_seeds(text: str, name: str = "seeds") -> tuple[int, ...]:
    """Seeds from ``"A-B"`` (inclusive), ``"a,b,c"`` or a mix (``"0-15,100"``), checked as training seeds.

    Raises:
        ValueError: Not a seed list, or a seed outside the training range; the message starts with ``name``.
    """
    try:
        out = parse_seed_list(text)
    except ValueError as exc:
        raise ValueError(f"{name}: {text!r} is not a seed list ({exc}); accepted: 'A-B' (inclusive), 'a,b,c' or "
                         f"both, within 0..{TRAIN_SEED_STOP - 1}") from None
    return check_train_seeds(out, name)


def config_from_args(args: Any) -> TuneConfig:
    """The :class:`TuneConfig` of ``train.py tune``'s options (not yet checked: :func:`check_config`).

    Args:
        args: A namespace (or mapping) with ``controller`` (an id or ``"all"``, which gives the template
            :func:`tune_all` copies per id), ``trials``, ``seeds`` (``"A-B"``), and optionally ``storage``,
            ``study``, ``jobs``, ``timeout``, ``out`` (run folder), ``sampler_seed``, ``chatter_weight``,
            ``crash_penalty``, ``tail_weight``, ``tail_fraction``, ``no_pruning``, ``max_steps``, ``warm_start``
            (bool), ``refine_factor``, ``env`` (a mapping of ``QuavWind-v0`` keywords).

    Raises:
        ValueError: ``seeds`` is not a list of training seeds (:func:`parse_seeds`).
    """
    a = dict(args) if isinstance(args, Mapping) else vars(args)
    defaults: dict[str, Any] = {fd.name: fd.default for fd in dataclasses.fields(TuneConfig)}

    def given(name: str) -> Any:
        return a[name] if a.get(name) is not None else defaults[name]

    return TuneConfig(
        controller="st-smc" if a["controller"] == "all" else a["controller"],
        n_trials=int(a.get("trials") or defaults["n_trials"]),
        seeds=parse_seeds(a["seeds"]) if a.get("seeds") else DEFAULT_SEEDS,
        env_kwargs=dict(a.get("env") or {}),
        run_dir=a.get("out"),
        storage=a.get("storage"),
        study_name=a.get("study"),
        sampler_seed=int(a.get("sampler_seed") or 0),
        timeout=a.get("timeout"),
        chatter_weight=given("chatter_weight"),
        crash_penalty=given("crash_penalty"),
        tail_weight=given("tail_weight"),
        tail_fraction=given("tail_fraction"),
        n_jobs=int(a.get("jobs") or 1),
        pruning=not a.get("no_pruning", False),
        max_steps=a.get("max_steps"),
        warm_start=bool(a.get("warm_start", False)),
        refine_factor=a.get("refine_factor"),
    )


def main_from_args(args: Any) -> int:
    """Run what ``train.py tune`` asks for (the argparse definition lives in agents.cli).

    Args:
        args: The options of :func:`config_from_args`, and optionally ``write`` (bool: write the tuned file) and
            ``tuned_dir``.

    Returns:
        The process exit code (0).
    """
    a = dict(args) if isinstance(args, Mapping) else vars(args)
    config = config_from_args(a)
    command = " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])
    studies = tune_all("all", config) if a["controller"] == "all" else {config.controller: tune(config)}
    for cid, study in studies.items():
        line = f"{cid}: {len(study.trials)} trials, best {study.best_value:.4g} (trial {study.best_trial.number})"
        if a.get("write"):
            line += f" -> {write_tuned(study, a.get('tuned_dir'), command=command)}"
        print(line)
    return 0


def format_seeds(seeds: Sequence[int]) -> str:
    """The seeds as :func:`parse_seeds` reads them, runs of consecutive seeds as ``A-B``: ``"0-599,1234"``."""
    parts: list[str] = []
    s = list(seeds)
    i = 0
    while i < len(s):
        j = i
        while j + 1 < len(s) and s[j + 1] == s[j] + 1:
            j += 1
        parts.append(f"{s[i]}-{s[j]}" if j > i else str(s[i]))
        i = j + 1
    return ",".join(parts)


def _redact(url: str) -> str:
    """The URL with any password replaced (storage URLs go into messages)."""
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        cred, host = rest.rsplit("@", 1)
        return f"{scheme}://{cred.split(':', 1)[0]}:***@{host}"
    return url


__all__ = ["DEFAULT_SEEDS", "RUNGS", "TRAIN_SEED_STOP", "TuneConfig", "check_config", "check_train_seeds",
           "config_from_args", "create_study", "episode_terms", "evaluate_gains", "format_seeds", "main_from_args",
           "objective_value", "open_storage", "parse_seeds", "refined_space", "study_space", "tail_mean", "tune",
           "tune_all", "write_tuned"]
