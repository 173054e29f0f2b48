"""Paired evaluation of policies on a fixed list of seeds: what to fly, episodes in batches, backends, outputs.

Every policy (a registry controller through :class:`~agents.policies.ControllerPolicy`, a saved SB3 model, a
training run folder, or any object with SB3's ``predict``) flies the same episodes: one per evaluation seed,
where the seed fixes the wind realisation, the sampled plant and the initial state (``env.reset(seed=...)``).
Differences between two policies are therefore paired by seed, and their bootstrap resamples the seeds jointly
(:mod:`agents.stats`). The seeds come from :mod:`agents.seeds`; the files are written with :mod:`agents.runio`.

Batches
-------
The episodes of one policy in one condition are flown together, up to :data:`BATCH_SIZE` at a time, on the
batched engine (:func:`agents.rollout.rollout_batch`: one vector env, one ``predict`` call per control step
for the whole batch). Sub-env i of a batch flies exactly the episode of a single env reset with its seed, so
the rows, logs and tables are those of flying the seeds one by one (bit for bit for the book controllers). A
backend runs batches, not episodes; how the seeds are cut into batches depends on ``batch_size`` only, never on
``jobs`` or the backend. A batch that raises (a policy that refuses a batch of observations, or an episode
whose policy fails) is flown again one episode at a time, so a failing episode is reported on its own row.

A batch runs single-threaded (:func:`single_threaded`): the engine's compiled step on one numba thread and the
BLAS of numpy and scipy on one thread. The batch is the parallelism; more cores are used by ``jobs`` worker
processes or Ray tasks, and by the background thread that compresses the logs. (Several threads per process
only wait for each other when the cores are shared: a Dryden discretisation at reset then takes milliseconds
instead of tens of microseconds.) The numbers do not depend on it.

Backends
--------
``serial`` (this process), ``process`` (``jobs`` spawned worker processes), ``ray`` (one Ray task per batch, on
a local Ray or the cluster at ``ray_address`` / ``RAY_ADDRESS``; ``pip install -e '.[distributed]'``); ``local``
is serial for ``jobs = 1`` and processes otherwise. Every backend gives the same rows.

Outputs (folder ``out``)
------------------------
* ``episodes.csv``: one row per policy x seed: policy, seed, every :data:`quav_gym.metrics.SUMMARY_KEYS`
  entry, return, steps, termination, truncated, error, gains (floats written with ``repr``, so exact).
* ``summary.md`` (tables), ``summary.csv`` (every metric's statistics and paired differences), ``benchmark.md``.
* ``episodes/<policy>/seed<seed>.npz``: the episode logs; :func:`recompute` rebuilds ``episodes.csv`` from them.
* ``config.json``: everything needed to rerun the evaluation.

``python train.py eval`` / ``quav eval`` / ``python -m agents eval`` run it from the command line (:mod:`agents.cli`).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import difflib
import io
import json
import math
import os
import pathlib
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import yaml

import baselines
import quav_gym  # noqa: F401  (registers QuavWind-v0, also in a fresh worker process)
from agents.policies import GAIN_SETS, SB3_ALGOS, PolicySpec, build_policy, check_model_file, load_sb3, policy_gains
from agents.residual import ACTION_DIMS, ResidualPolicy
from agents.rollout import has_attitude_ref, rollout, rollout_batch
from agents.runio import (
    fmt,
    json_default,
    load_log,
    log_path,
    nan_last,
    progress_enabled,
    save_log,
    versions,
    write_csv,
)
from agents.seeds import resolve_seeds
from agents.stats import summary_stats
from quav_gym import interface
from quav_gym.metrics import SUMMARY_KEYS

#: Columns of ``episodes.csv`` besides the policy, the seed and any condition columns.
#: ``gains`` is the gain set the controller actually flew with (:attr:`agents.policies.ControllerPolicy.gains`; a
#: residual agent's prior's), "" for a learned model.
RESULT_KEYS: tuple[str, ...] = (*SUMMARY_KEYS, "return", "steps", "termination", "truncated", "error", "gains")

#: Metrics of the Markdown tables, with their units.
TABLE_METRICS: dict[str, str] = {
    "rmse_3d": "m",
    "rmse_start": "m",
    "rmse_settled": "m",
    "max_err_3d": "m",
    "att_rmse": "rad",
    "effort": "s",
    "tv_u1": "N/s",
    "tv_u2": "N m/s",
    "sat_frac": "-",
    "crashed": "crash rate",
    "return": "-",
}

#: Largest number of episodes of one policy flown together (one vector env of that many sub-envs).
BATCH_SIZE = 128
#: Backend names of :func:`make_backend`.
BACKENDS = ("local", "serial", "process", "ray")
#: Attitude references of the attitude metrics (docs/conventions.md#attitude-reference-of-the-metrics).
ATT_REF_KEYS = ("euler_ref", "euler_ref_raw")


# --------------------------------------------------------------------------------------------- policies


@dataclass(frozen=True)
class AgentView:
    """What a trained model saw beyond its features, rebuilt in front of it for evaluation (picklable).

    Training stacks the features (the env's observation, augmented by the residual's prior) with
    :class:`agents.history.VecHistory` and then appends the privileged entries with
    :class:`agents.asymmetric.VecPrivileged`, before VecNormalize. Called on the loaded model (an
    :class:`agents.policies.SB3Policy`, which applies the VecNormalize statistics), it returns the same order:
    features -> :class:`~agents.history.HistoryPolicy` stack -> :class:`~agents.asymmetric.PadPrivileged` zeros ->
    statistics -> model. Every call builds a fresh history, so each policy object has its own.

    Attributes:
        obs_dim: Length of one feature vector (before stacking).
        act_dim: Length of the model's action (the residual's at its level).
        history: History length k, or None.
        asymmetric: Whether the model has an asymmetric critic (its actor masks the padded entries).
    """

    obs_dim: int
    act_dim: int
    history: int | None = None
    asymmetric: bool = False

    @property
    def active(self) -> bool:
        """Whether the view changes anything."""
        return self.history is not None or self.asymmetric

    def __call__(self, inner: Any) -> Any:
        """``inner`` behind the privileged pad and then the history (see the class docstring)."""
        if self.asymmetric:
            from agents.asymmetric import PadPrivileged  # imports SB3 and sb3-contrib

            inner = PadPrivileged(inner)
        if self.history is not None:
            from agents.history import HistoryPolicy  # imports SB3

            inner = HistoryPolicy(inner, self.obs_dim, self.act_dim, self.history)
        return inner


class SB3Agent:
    """A saved SB3 model trained from scratch behind an :class:`AgentView` (history and/or asymmetric runs).

    The model is loaded lazily (through :func:`agents.policies.load_sb3`'s cache) and not pickled, like
    :class:`agents.residual.ResidualPolicy`; the view's history state belongs to this object.

    Args:
        model_path: The model's ``.zip``.
        algo: Its algorithm.
        vecnormalize: VecNormalize statistics, or None.
        view: What the model saw beyond the env's observation.
        name: Label in evaluation tables.
    """

    def __init__(self, model_path: str | pathlib.Path, algo: str | None, vecnormalize: str | None,
                 view: AgentView, name: str = "") -> None:
        self.model_path, self.algo, self.vecnormalize, self.view, self.name = (str(model_path), algo, vecnormalize,
                                                                               view, name)
        self._model: Any = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_model"] = None
        return state

    @property
    def model(self) -> Any:
        """The loaded model behind the view."""
        if self._model is None:
            self._model = self.view(load_sb3(self.model_path, self.algo, self.vecnormalize, self.name))
        return self._model

    def reset(self) -> None:
        """Restart the view's history (by rebuilding it)."""
        self._model = None

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:
        """SB3 ``predict`` of the env's observation(s), through the view."""
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)


def agent_spec(name: str, model_path: str | pathlib.Path, algo: str, prior: str | None = None,
               residual_scale: float | None = None, observe_prior: bool = True,
               prior_config: Mapping[str, Any] | None = None, env_kwargs: Mapping[str, Any] | None = None,
               vecnormalize: str | pathlib.Path | None = None, level: str = "wrench", history: int | None = None,
               asymmetric: bool = False, clock_cap_s: float | None = None) -> PolicySpec:
    """The evaluable spec of a trained agent: its saved model, wrapped by ResidualPolicy when it has a prior.

    A run with a history or an asymmetric critic gets its :class:`AgentView` in front of the model (after the
    residual's features, before the VecNormalize statistics), so it sees what it saw in training.

    Args:
        name: Label in the evaluation tables (``sac+st-smc``).
        model_path: The saved ``model.zip``.
        algo: The algorithm of the model.
        prior: Registry id of the residual's prior; None for an agent trained from scratch.
        residual_scale: The residual scale used in training (None: the level's default).
        observe_prior: As in training.
        prior_config: As in training.
        env_kwargs: ``gym.make`` keywords of the evaluation, scenario included (the prior's nominal plant).
        vecnormalize: The run's VecNormalize statistics, or None.
        level: The residual level used in training.
        history: The history length used in training, or None.
        asymmetric: Whether the model was trained with an asymmetric critic.
        clock_cap_s: Where the prior's clock in the observation stopped in training [s]; None: it did not.
    """
    vn = str(vecnormalize) if vecnormalize is not None else None
    if prior is None:
        view = AgentView(interface.OBS_DIM, ACTION_DIMS["wrench"], history, bool(asymmetric))  # the env's wrench
        if not view.active:
            return PolicySpec(name=name, kind="sb3", target=str(model_path), algo=algo, vecnormalize=vn)
        agent = SB3Agent(model_path, algo, vn, view, name)
        return PolicySpec(name=name, kind="object", target=agent, algo=algo,
                          config={"history": history, "asymmetric": bool(asymmetric)})
    policy = ResidualPolicy(model_path, prior, residual_scale, dict(env_kwargs or {}), algo, observe_prior,
                            dict(prior_config or {}) or None, vn, name, level=level, clock_cap_s=clock_cap_s)
    view = AgentView(policy.feature_dim, policy.action_dim, history, bool(asymmetric))
    if view.active:
        policy.model_view = view
    return PolicySpec(name=name, kind="object", target=policy, algo=algo,
                      config={"prior": prior, "residual_scale": policy.scale, "level": level, "history": history,
                              "asymmetric": bool(asymmetric),
                              **({"clock_cap_s": clock_cap_s} if clock_cap_s is not None else {})})


def load_agent(run_dir: str | pathlib.Path) -> PolicySpec:
    """The evaluable agent of a training run folder (reads its ``config.yml``); pass it to :func:`evaluate`.

    Level, residual scale, history, asymmetric critic and clock cap come from the saved arguments (older runs
    without them: wrench, 0.2, none, False, none).

    Raises:
        FileNotFoundError: The folder has no ``config.yml`` or no ``model.zip``, or no ``vecnormalize.pkl`` although
            its config normalises (one line naming the missing file).
    """
    root = pathlib.Path(run_dir)
    if not (root / "config.yml").is_file():
        raise FileNotFoundError(f"{root} is not a training run folder: {root / 'config.yml'} is missing")
    config = yaml.safe_load((root / "config.yml").read_text())
    if not isinstance(config, dict) or not isinstance(config.get("args"), dict):
        raise ValueError(f"{root / 'config.yml'} has no 'args' mapping: not written by python train.py train")
    a = config["args"]
    model = root / "model.zip"
    if not model.is_file():
        hint = " (the run was stopped: resume it with python train.py train --resume " \
               f"{root})" if (root / "checkpoints").is_dir() else ""
        raise FileNotFoundError(f"{root} has no trained model: {model} is missing{hint}")
    prior = a.get("prior")
    name = f"{a['algo']}+{prior}" if prior else str(a["algo"])
    vn = root / "vecnormalize.pkl"
    if (config.get("hyperparams") or {}).get("normalize") and not vn.is_file():
        raise FileNotFoundError(f"{root} normalised its observations in training but {vn} is missing")
    return agent_spec(name, check_model_file(model), a["algo"], prior, a.get("residual_scale"),
                      a.get("observe_prior", True), a.get("prior_config") or {}, config["env_kwargs"],
                      vn if vn.exists() else None, level=a.get("level", "wrench"), history=a.get("history"),
                      asymmetric=bool(a.get("asymmetric", False)), clock_cap_s=a.get("clock_cap_s"))


def parse_policy(text: str) -> PolicySpec:
    """A policy from its command-line form.

    Forms: ``<registry id>`` (e.g. ``st-smc``, gain set chosen by
    :func:`agents.policies.default_gains`); ``<registry id>@<gain set>`` with a set of
    :data:`agents.policies.GAIN_SETS` (``st-smc@book``, ``st-smc@realistic``, ``st-smc@tuned``; label: the whole
    text); ``<algo>:<path>`` (e.g. ``sac:runs/sac/model.zip``); a path to a
    saved SB3 ``.zip`` (algorithm read from the file); a run folder of ``python train.py train`` (it has a
    ``config.yml``; residual agents are rebuilt with their prior by :func:`load_agent`); any of these prefixed by
    ``<label>=`` to name it. Only the form is read here; :func:`check_specs` (called by :func:`evaluate` before any
    episode flies) checks that the model files exist and are saved models.

    Raises:
        TypeError: ``text`` is not a string.
        FileNotFoundError: A run folder without its ``model.zip``.
        ValueError: None of the forms (with the closest registry ids), an empty label, an unknown algorithm, or
            an unknown gain set after ``@`` (naming the accepted sets).
    """
    if not isinstance(text, str):
        raise TypeError(f"a policy is written as a string, got {text!r}")
    label, sep, body = text.partition("=")
    if not sep:
        label, body = "", text
    elif not label:
        raise ValueError(f"empty label in policy {text!r}: write 'label=<policy>'")
    algo, sep, path = body.partition(":")
    if sep and algo.lower() in SB3_ALGOS:
        return PolicySpec(name=label or _stem_name(algo.lower(), path), kind="sb3", target=path, algo=algo.lower())
    if body in baselines.REGISTRY:
        return PolicySpec(name=label or body, kind="controller", target=body)
    cid, at, gain_set = body.rpartition("@")
    if at and cid in baselines.REGISTRY:
        if gain_set not in GAIN_SETS:
            close = difflib.get_close_matches(gain_set, GAIN_SETS, n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"unknown gain set {gain_set!r} in policy {text!r}; accepted: "
                             f"{', '.join(GAIN_SETS)}.{hint}")
        return PolicySpec(name=label or body, kind="controller", target=cid, config={"gains": gain_set})
    p = pathlib.Path(body)
    if p.is_dir() and ((p / "config.yml").exists() or (p / "model.zip").exists() or (p / "checkpoints").is_dir()):
        spec = load_agent(p)
        return dataclasses.replace(spec, name=label or spec.name)
    if p.suffix == ".zip" or p.exists():
        return PolicySpec(name=label or _stem_name(None, body), kind="sb3", target=body)
    if sep:
        raise ValueError(f"unknown algorithm {algo!r} in policy {text!r}; known: {', '.join(sorted(SB3_ALGOS))}")
    close = difflib.get_close_matches(cid if at else body, list(baselines.REGISTRY), n=3)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise ValueError(f"unknown policy {text!r}: not a registry id (optionally '<id>@<gain set>'), not "
                     f"'<algo>:<path>' with algo in {sorted(SB3_ALGOS)}, not an existing file.{hint}")


def _stem_name(algo: str | None, path: str) -> str:
    p = pathlib.Path(path)
    stem = p.parent.name if p.stem in ("model", "best_model", "final_model") and p.parent.name else p.stem
    return f"{algo}-{stem}" if algo else stem


def as_spec(policy: str | PolicySpec | Any) -> PolicySpec:
    """A :class:`PolicySpec` from a string (:func:`parse_policy`), a spec, or an object with ``predict``."""
    if isinstance(policy, PolicySpec):
        return policy
    if isinstance(policy, str):
        return parse_policy(policy)
    if hasattr(policy, "predict"):
        return PolicySpec(name=str(getattr(policy, "name", type(policy).__name__)), kind="object", target=policy)
    raise TypeError(f"cannot evaluate {policy!r}: give a registry id, '<algo>:<path>', a PolicySpec or an object "
                    "with predict()")


def check_specs(specs: Sequence[PolicySpec]) -> None:
    """Raise before anything flies if a spec is bad.

    Bad: an unknown controller or gain set, tuned gains that do not exist or do not load, a missing or
    unreadable model.
    """
    for s in specs:
        if s.kind == "controller":
            if s.target not in baselines.REGISTRY:
                baselines.make(s.target)  # ValueError naming the known ids and the closest ones
            gain_set = dict(s.config).get("gains")
            if gain_set is not None and gain_set not in GAIN_SETS:
                raise ValueError(f"policy {s.name!r}: unknown gain set {gain_set!r}; accepted: {', '.join(GAIN_SETS)}")
            if gain_set == "tuned":
                baselines.gains.load_tuned(s.target)  # missing file or mismatched names, not a row of errors later
        elif s.kind == "sb3":
            check_model_file(s.target)


# ---------------------------------------------------------------------------------------------- episodes


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to fly: plain data, so it can run in another process.

    Attributes:
        index: Position of the result in the output (tasks may finish in any order).
        policy: What flies.
        seed: Reset seed (wind realisation, sampled plant, initial state).
        env_kwargs: ``gym.make("QuavWind-v0", **env_kwargs)``.
        options: ``env.reset(options=...)`` (per-episode overrides: wind_mean, turbulence, plant_factors...).
        att_ref_key: Attitude reference of the metrics (``"euler_ref"`` filtered or ``"euler_ref_raw"``).
        labels: Extra CSV columns of this episode (e.g. a sweep's condition).
        keep_log: Return the episode log with the row.
    """

    index: int
    policy: PolicySpec
    seed: int
    env_kwargs: Mapping[str, Any]
    options: Mapping[str, Any] | None = None
    att_ref_key: str = "euler_ref"
    labels: Mapping[str, Any] = field(default_factory=dict)
    keep_log: bool = True


@dataclass
class EpisodeResult:
    """The outcome of one :class:`EpisodeTask`: its CSV row and (optionally) its log."""

    index: int
    row: dict[str, Any]
    log: dict[str, Any] | None
    wall_s: float
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class BatchTask:
    """Episodes flown together: the same policy, env, reset options, attitude reference and labels.

    Attributes:
        tasks: The episodes (different seeds), in output order.
        positions: Where each episode's row goes among all the tasks of :func:`run_tasks`.
    """

    tasks: tuple[EpisodeTask, ...]
    positions: tuple[int, ...]

    @property
    def seeds(self) -> list[int]:
        """The reset seeds, one per episode."""
        return [t.seed for t in self.tasks]


def _same_batch(a: EpisodeTask, b: EpisodeTask) -> bool:
    """Whether two episodes can fly in one vector env (everything but the seed and the index alike)."""
    return (a.policy is b.policy or a.policy == b.policy) and a.env_kwargs == b.env_kwargs and \
        a.options == b.options and a.att_ref_key == b.att_ref_key and a.labels == b.labels and \
        a.keep_log == b.keep_log


def plan_batches(tasks: Sequence[EpisodeTask], batch_size: int = BATCH_SIZE) -> list[BatchTask]:
    """Cut the tasks into batches: runs of consecutive tasks that differ only by seed, at most ``batch_size`` each.

    The cut depends on the task list and ``batch_size`` only (never on the number of workers), so the batches,
    and therefore the results, are the same whatever runs them.
    """
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    out: list[BatchTask] = []
    run: list[int] = []
    for pos, task in enumerate(tasks):
        if run and (len(run) >= batch_size or not _same_batch(tasks[run[0]], task)):
            out.append(BatchTask(tuple(tasks[i] for i in run), tuple(run)))
            run = []
        run.append(pos)
    if run:
        out.append(BatchTask(tuple(tasks[i] for i in run), tuple(run)))
    return out


_OPENBLAS_THREAD_FUNCTIONS = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                              ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
                              ("openblas_get_num_threads", "openblas_set_num_threads"))


def _openblas_controls() -> list[tuple[Any, Any]]:
    """(get, set) thread-count functions of the OpenBLAS libraries bundled with numpy and scipy (best effort)."""
    import ctypes
    import importlib.util

    out: list[tuple[Any, Any]] = []
    for pkg in ("numpy", "scipy"):
        spec = importlib.util.find_spec(pkg)
        if spec is None or spec.origin is None:
            continue
        for path in sorted(pathlib.Path(spec.origin).parent.parent.glob(f"{pkg}.libs/*openblas*")):
            try:
                lib = ctypes.CDLL(str(path))
            except OSError:
                continue
            for get_name, set_name in _OPENBLAS_THREAD_FUNCTIONS:
                if hasattr(lib, get_name) and hasattr(lib, set_name):
                    out.append((getattr(lib, get_name), getattr(lib, set_name)))
                    break
    return out


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Run the block with the engine's numba step and numpy's and scipy's OpenBLAS on one thread each.

    The previous thread counts are restored afterwards. The numba setting is per calling thread; the OpenBLAS
    one (found best effort among the libraries numpy and scipy bundle) is per process.
    """
    import numba

    threads = numba.get_num_threads()
    blas = _openblas_controls()
    before = [get() for get, _ in blas]
    numba.set_num_threads(1)
    for _, set_threads in blas:
        set_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(threads)
        for (_, set_threads), n in zip(blas, before, strict=True):
            set_threads(n)


def run_batch(batch: BatchTask) -> list[EpisodeResult]:
    """Fly a batch of episodes with :func:`agents.rollout.rollout_batch` and summarise each.

    If the batch raises, its episodes are flown again one by one with :func:`run_episode` (which reports a
    failing episode in its row), so the results are those of :func:`run_episode` on every task. The batch runs
    :func:`single_threaded`.

    Returns:
        One result per task of the batch, in its order.
    """
    with single_threaded():
        return _run_batch(batch)


def _run_batch(batch: BatchTask) -> list[EpisodeResult]:
    t0 = time.perf_counter()
    first = batch.tasks[0]
    if len(batch.tasks) == 1:
        return [run_episode(first)]
    env = gym.make("QuavWind-v0", **dict(first.env_kwargs))
    try:
        policy = build_policy(first.policy, env)
        options = copy.deepcopy(dict(first.options)) if first.options is not None else None
        logs = rollout_batch(policy, batch.seeds, first.env_kwargs, options=options, batch_size=len(batch.tasks))
        notes = _policy_notes(first.policy, policy)
    except Exception:  # who failed, and why, is told by flying the episodes one at a time
        return [run_episode(t) for t in batch.tasks]
    finally:
        env.close()
    wall = (time.perf_counter() - t0) / len(batch.tasks)
    gains = policy_gains(policy)
    return [EpisodeResult(t.index, episode_row(t.policy.name, t.seed, t.labels, log, t.att_ref_key, gains=gains),
                          log if t.keep_log else None, wall, notes)
            for t, log in zip(batch.tasks, logs, strict=True)]


def _policy_notes(spec: PolicySpec, policy: Any) -> tuple[str, ...]:
    """Notes of a built policy: ``no_att_ref`` and ``gains_fallback``.

    ``no_att_ref``: a controller without an attitude reference; ``gains_fallback``: no tuned file, so the
    default gain set fell back to realistic.
    """
    notes = []
    if spec.kind == "controller" and not has_attitude_ref(policy):
        # rollout then logs (0, 0, psi_d) as the attitude reference: say so rather than score against it.
        notes.append("no_att_ref")
    if getattr(policy, "gains_fallback", ""):
        notes.append("gains_fallback")
    return tuple(notes)


def run_episode(task: EpisodeTask) -> EpisodeResult:
    """Fly one episode with :func:`agents.rollout.rollout` and summarise it with ``quav_gym.metrics.summarize``.

    An exception raised while flying (e.g. a controller returning a non-finite command, which the env refuses) is
    reported in the row's ``error`` and ``termination`` with NaN metrics and ``crashed = 1``; it does not stop
    the evaluation.
    """
    t0 = time.perf_counter()
    env = gym.make("QuavWind-v0", **dict(task.env_kwargs))
    notes: tuple[str, ...] = ()
    gains = ""
    try:
        policy = build_policy(task.policy, env)
        gains = policy_gains(policy)
        options = copy.deepcopy(dict(task.options)) if task.options is not None else None
        log: dict[str, Any] | None = rollout(env, policy, seed=task.seed, options=options)
        error = ""
        notes = _policy_notes(task.policy, policy)
    except Exception as exc:  # the instrument reports a failing policy instead of stopping
        log, error = None, f"{type(exc).__name__}: {exc}"
    finally:
        env.close()
    row = episode_row(task.policy.name, task.seed, task.labels, log, task.att_ref_key, error, gains)
    return EpisodeResult(task.index, row, log if task.keep_log else None, time.perf_counter() - t0, notes)


def episode_row(policy: str, seed: int, labels: Mapping[str, Any], log: Mapping[str, Any] | None,
                att_ref_key: str = "euler_ref", error: str = "", gains: str = "") -> dict[str, Any]:
    """The CSV row of one episode: policy, seed, labels, summarize keys, return, steps, termination, truncated.

    Then ``error`` and the gain set flown (``gains``, "" for a learned model).
    """
    from quav_gym import metrics

    row: dict[str, Any] = {"policy": policy, "seed": int(seed), **dict(labels)}
    if log is None:
        row.update(dict.fromkeys(SUMMARY_KEYS, math.nan))
        row.update({"crashed": 1.0, "return": math.nan, "steps": 0, "termination": "error", "truncated": False,
                    "error": error, "gains": gains})
        return row
    m = metrics.summarize(log, att_ref_key=att_ref_key)
    row.update(m)
    row.update({"return": float(log["return"]), "steps": int(log["steps"]), "termination": str(log["termination"]),
                "truncated": bool(log["truncated"]), "error": error, "gains": gains})
    return row


# ---------------------------------------------------------------------------------------------- backends


class Backend(Protocol):
    """Runs tasks and yields ``(index, result)`` as they finish (any order)."""

    def run(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Apply ``fn`` to every task; yield (position in ``tasks``, result)."""
        ...


class SerialBackend:
    """In this process, in order."""

    def run(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Apply ``fn`` to each task in turn."""
        for i, t in enumerate(tasks):
            yield i, fn(t)


class ProcessBackend:
    """``jobs`` worker processes (spawned, so it works the same on every platform and with numba)."""

    def __init__(self, jobs: int) -> None:
        if jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {jobs}")
        self.jobs = jobs

    def run(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Submit every task to a spawn-context ProcessPoolExecutor; yield results as they complete."""
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn")) as ex:
            futures = {ex.submit(fn, t): i for i, t in enumerate(tasks)}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()


class RayBackend:
    """Ray tasks, one per batch of episodes, on the Ray that is running, the cluster at ``address``, or a new one.

    If this process has not called ``ray.init`` yet, :meth:`run` connects to ``address`` (or ``RAY_ADDRESS``, which
    Ray reads itself) or, with neither, starts a local Ray with ``num_cpus`` CPUs and no dashboard; that Ray is
    left running for later calls and stops with the process. Every node must have the project installed
    (``pip install -e '.[distributed]'``): a task imports :mod:`agents.evaluate` there. Ray is optional and
    imported only here; without it this raises an ImportError saying how to install it.

    Args:
        address: ``HOST:6379`` of a running cluster (``ray start --head``), ``"auto"``, or None.
        num_cpus: CPUs of a new local Ray (None: all of this machine's).
    """

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        self.address = address
        self.num_cpus = num_cpus

    def run(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """One remote task per task (a batch of episodes); yield results as ``ray.wait`` returns them."""
        ray = init_ray(self.address, self.num_cpus)
        remote = ray.remote(num_cpus=1)(fn)
        pending = {remote.remote(t): i for i, t in enumerate(tasks)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)


def import_ray() -> Any:
    """``import ray`` with an explanation when it is missing."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError("--backend ray needs Ray, which is not installed: pip install -e '.[distributed]' "
                          "(or use the default in-process run / --jobs N)") from exc
    return ray


def init_ray(address: str | None = None, num_cpus: int | None = None) -> Any:
    """The ``ray`` module, connected to the Ray in use, to ``address`` / ``RAY_ADDRESS``, or to a new local Ray.

    A new local Ray gets ``num_cpus`` CPUs (None: all), no dashboard and one BLAS/OpenMP thread per worker.

    Used by the evaluation backend and by the multi-seed training (:func:`agents.train.train_seeds`).
    """
    ray = import_ray()
    if not ray.is_initialized():
        if address is not None or os.environ.get("RAY_ADDRESS"):
            ray.init(address=address, log_to_driver=False)  # a cluster's resources are its own
        else:
            # Each task runs single-threaded already; one thread per worker keeps them from oversubscribing cores.
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
                     runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}})
    return ray


def make_backend(backend: str | Backend | None = None, jobs: int = 1, ray_address: str | None = None) -> Backend:
    """A backend from its name; a Backend instance is returned unchanged.

    Names: None or ``"local"`` (serial for jobs = 1, processes otherwise), ``"serial"``, ``"process"``, ``"ray"``.
    """
    if backend is None or backend == "local":
        return SerialBackend() if jobs <= 1 else ProcessBackend(jobs)
    if isinstance(backend, str):
        if backend == "serial":
            return SerialBackend()
        if backend == "process":
            return ProcessBackend(jobs)
        if backend == "ray":
            return RayBackend(ray_address, num_cpus=jobs if jobs > 1 else None)
        raise ValueError(f"unknown backend {backend!r}; known: local, serial, process, ray")
    if not hasattr(backend, "run"):
        raise TypeError(f"a backend needs run(fn, tasks); got {type(backend).__name__}")
    return backend


def run_tasks(tasks: Sequence[EpisodeTask], backend: Backend, progress: bool = True, desc: str = "episodes",
              on_result: Callable[[EpisodeResult], None] | None = None,
              notes: dict[str, set[str]] | None = None, batch_size: int = BATCH_SIZE) -> list[dict[str, Any]]:
    """Run every task on ``backend``, in batches (:func:`plan_batches`), with a tqdm progress bar.

    The backend runs :func:`run_batch` on each :class:`BatchTask`. ``on_result`` sees each episode's result as
    it arrives (e.g. to write its log), after which the log is dropped. ``notes`` (if given) collects each
    policy's episode notes (e.g. ``"no_att_ref"``).

    Returns:
        The rows in task order.
    """
    from tqdm.auto import tqdm

    batches = plan_batches(tasks, batch_size)
    rows: list[dict[str, Any] | None] = [None] * len(tasks)
    with tqdm(total=len(tasks), desc=desc, disable=not progress_enabled(progress), file=sys.stderr) as bar:
        for b, results in backend.run(run_batch, batches):
            for pos, res in zip(batches[b].positions, results, strict=True):
                if on_result is not None:
                    on_result(res)
                if notes is not None:
                    notes.setdefault(str(res.row["policy"]), set()).update(res.notes)
                rows[pos] = res.row
                res.log = None
            bar.update(len(results))
    missing = [i for i, r in enumerate(rows) if r is None]
    if missing:
        raise RuntimeError(f"the backend returned no result for tasks {missing}")
    return [r for r in rows if r is not None]


# ------------------------------------------------------------------------------------------------- files


def recompute(folder: str | pathlib.Path, write: bool = False) -> list[dict[str, Any]]:
    """Rebuild the per-episode rows of an evaluation folder from its saved ``.npz`` logs alone.

    Args:
        folder: An evaluation (or sweep) output folder with ``episodes/**/*.npz``.
        write: Also write them to ``episodes_recomputed.csv`` in the folder.

    Returns:
        The rows in the order of ``episodes.csv`` (by task index), with the same columns.
    """
    root = pathlib.Path(folder)
    files = sorted((root / "episodes").rglob("*.npz"))
    if not files:
        raise FileNotFoundError(f"no episode logs under {root / 'episodes'}")
    entries = []
    for f in files:
        log, meta = load_log(f)
        row = episode_row(meta["policy"], int(meta["seed"]), meta.get("labels", {}), log,
                          meta.get("att_ref_key", "euler_ref"), meta.get("error", ""), meta.get("gains", ""))
        entries.append((int(meta["index"]), row))
    rows = [r for _, r in sorted(entries, key=lambda e: e[0])]
    if write:
        cols = list(rows[0])
        write_csv(root / "episodes_recomputed.csv", rows, cols)
    return rows


# ---------------------------------------------------------------------------------------------- evaluation


@dataclass
class Evaluation:
    """The result of :func:`evaluate`.

    Attributes:
        rows: Per-episode rows (policy-major, then seed order).
        stats: :func:`agents.stats.summary_stats` of every metric.
        policies: Policy names in the order given.
        seeds: The evaluation seeds.
        reference: The policy differences are taken against.
        markdown: The ``summary.md`` text.
        out: Output folder (None if nothing was written).
        wall_s: Wall time of the run [s].
        notes: Policy -> episode notes (``"no_att_ref"``: the controller exposes no attitude reference).
    """

    rows: list[dict[str, Any]]
    stats: list[dict[str, Any]]
    policies: list[str]
    seeds: list[int]
    reference: str | None
    markdown: str
    out: pathlib.Path | None
    wall_s: float
    notes: dict[str, set[str]] = field(default_factory=dict)

    def stat(self, policy: str, metric: str) -> dict[str, Any]:
        """The statistics entry of one policy and metric."""
        for s in self.stats:
            if s["policy"] == policy and s["metric"] == metric:
                return s
        raise KeyError((policy, metric))


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


@dataclass(frozen=True)
class EvalConfig:
    """How to evaluate: the condition, the seeds, how to run the episodes and what to write.

    Checked when built (``ValueError`` / ``TypeError`` naming the field and what it accepts), so a bad value
    fails before anything flies. ``dataclasses.replace(config, seeds=5)`` derives a variant.

    Attributes:
        scenario: Scenario id (``"default"`` is the default task; see ``quav scenarios``).
        seeds: A count n (the first n of :data:`agents.seeds.EVAL_SEEDS`) or an explicit list.
        env_kwargs: Further ``gym.make`` keywords (e.g. ``{"episode_s": 5.0}``); not the scenario.
        options: ``reset(options=...)`` of every episode (per-episode overrides), or None.
        reference: Policy the paired differences are taken against (None: the first).
        jobs: Worker processes of the ``local``/``process`` backends, CPUs of a local Ray (1: in this process).
            Results do not depend on it.
        backend: ``"local"`` (serial or processes by ``jobs``), ``"serial"``, ``"process"``, ``"ray"``, or an
            object with ``run(fn, tasks)`` (:class:`Backend`).
        ray_address: Address of a running Ray cluster for backend ``"ray"`` (None: ``RAY_ADDRESS`` or a new
            local Ray).
        batch_size: Largest number of episodes of one policy flown together (module docstring); the results do
            not depend on it for the book controllers.
        n_boot: Bootstrap resamples.
        boot_seed: Seed of the bootstrap.
        att_ref_key: Attitude reference of the attitude metrics: ``"euler_ref"`` (filtered) or
            ``"euler_ref_raw"`` (docs/conventions.md#attitude-reference-of-the-metrics).
        out: Output folder; None writes nothing.
        save_logs: Write one ``.npz`` per episode (needed by :func:`recompute` and the report's figures).
        progress: Show a progress bar (only on a terminal, and never with ``CI=true``).
        allow_train_seeds: Accept seeds from :data:`agents.seeds.TRAIN_SEED_RANGE`.
        title: First line of ``summary.md`` (None: "Evaluation on `<scenario>`").
    """

    scenario: str = "default"
    seeds: int | Sequence[int] | None = 10
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] | None = None
    reference: str | None = None
    jobs: int = 1
    backend: str | Backend = "local"
    ray_address: str | None = None
    batch_size: int = BATCH_SIZE
    n_boot: int = 2000
    boot_seed: int = 0
    att_ref_key: str = "euler_ref"
    out: str | pathlib.Path | None = None
    save_logs: bool = True
    progress: bool = True
    allow_train_seeds: bool = False
    title: str | None = None

    def __post_init__(self) -> None:
        from quav_gym import scenarios

        if not isinstance(self.scenario, str):
            raise TypeError(f"scenario must be a string id, got {self.scenario!r}")
        scenarios.get(self.scenario)  # ValueError naming the known ids and the closest ones
        if not isinstance(self.env_kwargs, Mapping):
            raise TypeError(f"env_kwargs must be a mapping of gym.make keywords, got {self.env_kwargs!r}")
        if "scenario" in self.env_kwargs:
            raise ValueError("give the scenario as EvalConfig.scenario, not inside env_kwargs")
        if self.options is not None and not isinstance(self.options, Mapping):
            raise TypeError(f"options must be a mapping of reset options or None, got {self.options!r}")
        if self.reference is not None and not isinstance(self.reference, str):
            raise TypeError(f"reference must be a policy name or None, got {self.reference!r}")
        for name in ("jobs", "batch_size", "n_boot"):
            v = getattr(self, name)
            if not _is_int(v) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not _is_int(self.boot_seed) or self.boot_seed < 0:
            raise ValueError(f"boot_seed must be an integer >= 0, got {self.boot_seed!r}")
        if isinstance(self.backend, str):
            if self.backend not in BACKENDS:
                close = difflib.get_close_matches(self.backend, BACKENDS, n=1)
                hint = f" Did you mean {close[0]!r}?" if close else ""
                raise ValueError(f"unknown backend {self.backend!r}; known: {', '.join(BACKENDS)}.{hint}")
        elif not callable(getattr(self.backend, "run", None)):
            raise TypeError(f"backend must be one of {', '.join(BACKENDS)} or an object with run(fn, tasks), "
                            f"got {self.backend!r}")
        if self.ray_address is not None and not isinstance(self.ray_address, str):
            raise TypeError(f"ray_address must be a string like 'HOST:6379' or None, got {self.ray_address!r}")
        if self.att_ref_key not in ATT_REF_KEYS:
            raise ValueError(f"att_ref_key must be one of {', '.join(ATT_REF_KEYS)}, got {self.att_ref_key!r}")
        if self.out is not None and not isinstance(self.out, (str, os.PathLike)):
            raise TypeError(f"out must be a folder path or None, got {self.out!r}")
        for name in ("save_logs", "progress", "allow_train_seeds"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")
        self.seed_list()  # the seeds' own checks (count, duplicates, training range)

    def seed_list(self) -> list[int]:
        """The evaluation seeds as an explicit list."""
        return resolve_seeds(self.seeds, self.allow_train_seeds)

    def out_dir(self) -> pathlib.Path | None:
        """The output folder, or None."""
        return pathlib.Path(self.out) if self.out is not None else None

    def make_backend(self) -> Backend:
        """The backend that runs the batches."""
        return make_backend(self.backend, self.jobs, self.ray_address)


def evaluate(policies: Sequence[str | PolicySpec | Any], config: EvalConfig | None = None) -> Evaluation:
    """Evaluate policies on the same seeds of one scenario; write the CSV, tables and logs to ``config.out``.

    Args:
        policies: Registry ids, ``"<algo>:<path>"`` strings, run folders, :class:`PolicySpec` or objects with
            ``predict``.
        config: How to evaluate (:class:`EvalConfig`; None: its defaults).

    Returns:
        An :class:`Evaluation`.

    Raises:
        ValueError, TypeError, FileNotFoundError: A bad policy (unknown id, missing or unreadable model), a
            repeated name or an unknown reference, before any episode flies.
    """
    cfg = EvalConfig() if config is None else config
    if not isinstance(cfg, EvalConfig):
        raise TypeError(f"config must be an EvalConfig, got {type(cfg).__name__}")
    if isinstance(policies, (str, PolicySpec)) or not isinstance(policies, Sequence):
        raise TypeError(f"policies must be a list (of ids, '<algo>:<path>', specs or objects), got {policies!r}")
    t0 = time.perf_counter()
    specs = [as_spec(p) for p in policies]
    names = [s.name for s in specs]
    if not specs:
        raise ValueError("no policies to evaluate")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"policy names must be unique, repeated: {dup} (name them with 'label=...')")
    check_specs(specs)
    seed_list = cfg.seed_list()
    ref = names[0] if cfg.reference is None else cfg.reference
    if ref not in names:
        raise ValueError(f"reference {ref!r} is not among the policies {names}")
    kwargs = {"scenario": cfg.scenario, **dict(cfg.env_kwargs)}
    options = dict(cfg.options) if cfg.options is not None else None
    out_dir = cfg.out_dir()
    tasks = [EpisodeTask(index=i * len(seed_list) + j, policy=spec, seed=s, env_kwargs=kwargs, options=options,
                         att_ref_key=cfg.att_ref_key, keep_log=cfg.save_logs and out_dir is not None)
             for i, spec in enumerate(specs) for j, s in enumerate(seed_list)]
    on_result = log_writer(out_dir, tasks) if (out_dir is not None and cfg.save_logs) else None
    notes: dict[str, set[str]] = {}
    try:
        rows = run_tasks(tasks, cfg.make_backend(), cfg.progress, desc=f"eval {cfg.scenario}", on_result=on_result,
                         notes=notes, batch_size=cfg.batch_size)
    finally:
        if on_result is not None:
            on_result.close()
    metric_keys = [*SUMMARY_KEYS, "return"]
    stats = summary_stats(rows, metric_keys, ref, cfg.n_boot, cfg.boot_seed)
    head = cfg.title or f"Evaluation on `{cfg.scenario}`"
    no_att = sorted(n for n, v in notes.items() if "no_att_ref" in v)
    gains = gain_sets(rows)
    fallback = sorted(n for n, v in notes.items() if "gains_fallback" in v)
    md = summary_markdown(stats, names, ref, seed_list, head, kwargs, options, cfg.n_boot, cfg.boot_seed, rows,
                          no_att, gains, fallback)
    wall = time.perf_counter() - t0
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_csv(out_dir / "episodes.csv", rows, ["policy", "seed", *RESULT_KEYS])
        stat_cols = ["policy", "metric", "n", "mean", "mean_lo", "mean_hi", "iqm", "iqm_lo", "iqm_hi", "std",
                     "diff_mean", "diff_lo", "diff_hi", "diff_iqm", "wins", "n_paired"]
        write_csv(out_dir / "summary.csv", stats, stat_cols)
        (out_dir / "summary.md").write_text(md)
        (out_dir / "benchmark.md").write_text(benchmark_markdown(stats, specs, seed_list, kwargs, head, gains))
        record = {"scenario": cfg.scenario, "env_kwargs": kwargs, "options": options, "seeds": seed_list,
                  "policies": [s.describe() for s in specs], "gains": gains, "reference": ref, "n_boot": cfg.n_boot,
                  "boot_seed": cfg.boot_seed, "att_ref_key": cfg.att_ref_key, "save_logs": cfg.save_logs,
                  "versions": versions()}
        (out_dir / "config.json").write_text(json.dumps(record, indent=2, default=json_default))
        (out_dir / "timing.json").write_text(json.dumps({"wall_s": wall, "episodes": len(tasks), "jobs": cfg.jobs,
                                                         "backend": str(cfg.backend),
                                                         "batch_size": cfg.batch_size}, indent=2))
        (out_dir / "notes.json").write_text(json.dumps({k: sorted(v) for k, v in notes.items()}, indent=2))
    return Evaluation(rows, stats, names, seed_list, ref, md, out_dir, wall, notes)


class LogWriter:
    """An ``on_result`` callback of :func:`run_tasks` that saves each episode's log under ``out_dir``.

    The files are written by one background thread (compression releases the GIL, so it overlaps with the
    flying); at most ``max_pending`` logs wait in memory. :meth:`close` waits for every file and re-raises the
    first error of the writer.

    Args:
        out_dir: The evaluation folder.
        tasks: The tasks of :func:`run_tasks` (a result's ``index`` is its task's position).
        max_pending: Logs queued before the caller waits for the writer.
    """

    def __init__(self, out_dir: pathlib.Path, tasks: Sequence[EpisodeTask], max_pending: int = 256) -> None:
        from concurrent.futures import ThreadPoolExecutor

        self.out_dir, self.tasks, self.max_pending = out_dir, tasks, max_pending
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="quav-logs")
        self._pending: deque[Future[pathlib.Path]] = deque()

    def __call__(self, res: EpisodeResult) -> None:
        """Queue the log of one result for writing; the result's log is dropped."""
        task = self.tasks[res.index]
        meta = {"index": task.index, "policy": task.policy.name, "seed": task.seed, "labels": dict(task.labels),
                "env_kwargs": dict(task.env_kwargs), "options": task.options, "att_ref_key": task.att_ref_key,
                "error": res.row.get("error", ""), "gains": res.row.get("gains", "")}
        path = log_path(self.out_dir, task.policy.name, task.seed, task.labels)
        self._pending.append(self._pool.submit(save_log, path, res.log, meta))
        res.log = None
        while self._pending and (self._pending[0].done() or len(self._pending) > self.max_pending):
            self._pending.popleft().result()

    def close(self) -> None:
        """Wait for every queued file (re-raising a writer error) and stop the thread."""
        try:
            while self._pending:
                self._pending.popleft().result()
        finally:
            self._pool.shutdown(wait=True)


def log_writer(out_dir: pathlib.Path, tasks: Sequence[EpisodeTask]) -> LogWriter:
    """A :class:`LogWriter` of ``tasks`` into ``out_dir`` (call its ``close()`` after :func:`run_tasks`)."""
    return LogWriter(out_dir, tasks)




# ------------------------------------------------------------------------------------------------ tables




def gain_sets(rows: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """Policy -> the gain set its episodes flew (the ``gains`` column), "-" for none (a learned model).

    Sets that differ between a policy's episodes are joined with "+" (e.g. ``realistic+tuned``: a tuned file
    appeared while the evaluation ran), so a mixed run is visible rather than averaged silently.
    """
    found: dict[str, set[str]] = {}
    for r in rows:
        found.setdefault(str(r["policy"]), set()).update({str(r.get("gains") or "")} - {""})
    return {p: "+".join(sorted(v)) or "-" for p, v in found.items()}


def summary_markdown(stats: Sequence[Mapping[str, Any]], policies: Sequence[str], reference: str | None,
                     seeds: Sequence[int], title: str, env_kwargs: Mapping[str, Any],
                     options: Mapping[str, Any] | None, n_boot: int, boot_seed: int,
                     rows: Sequence[Mapping[str, Any]] | None = None, no_att_ref: Sequence[str] = (),
                     gains: Mapping[str, str] | None = None, gains_fallback: Sequence[str] = ()) -> str:
    """The ``summary.md`` of an evaluation: overview, paired differences and one table per metric.

    ``no_att_ref`` lists controllers that expose no attitude reference in their ``diagnostics``; their attitude
    metrics are against (0, 0, psi_d) and flagged as such. ``gains`` (policy -> gain set, :func:`gain_sets`)
    adds a column to the overview; ``gains_fallback`` lists controllers whose default gain set fell back to
    ``realistic`` for want of a tuned file, said in bold above the tables.
    """
    idx = {(s["policy"], s["metric"]): s for s in stats}
    buf = io.StringIO()
    w = buf.write
    w(f"# {title}\n\n")
    seed_txt = f"{seeds[0]}..{seeds[-1]}" if list(seeds) == list(range(seeds[0], seeds[-1] + 1)) else str(list(seeds))
    w(f"{len(policies)} policies x {len(seeds)} seeds ({seed_txt}), the same seeds for every policy (paired). "
      f"Env: `{json.dumps(dict(env_kwargs), default=json_default)}`"
      + (f", reset options `{json.dumps(options, default=json_default)}`" if options else "") + ". "
      f"Intervals: 95 % percentile bootstrap over seeds ({n_boot} resamples, seed {boot_seed}); IQM = mean of the "
      "middle 50 %. Metrics of a crashed episode cover the part flown before the crash.\n\n")
    if rows is not None:
        errors = [r for r in rows if r.get("error")]
        if errors:
            w(f"**{len(errors)} episode(s) raised** (NaN metrics, counted as crashes): "
              + "; ".join(f"{r['policy']} seed {r['seed']}: {r['error']}" for r in errors[:10]) + "\n\n")
    if no_att_ref:
        w(f"**Attitude metrics not comparable** for {', '.join(no_att_ref)}: these controllers expose no "
          "`att_ref` in their `diagnostics`, so the log's attitude reference is (0, 0, psi_d), not their "
          "commanded roll/pitch.\n\n")
    if gains_fallback:
        w(f"**No tuned gains** for {', '.join(gains_fallback)}: flown with the `realistic` set instead "
          "(docs/controllers.md#tuning); the `gains` column says which set each policy flew.\n\n")
    g = dict(gains or {})
    w("## Overview\n\n")
    w("| policy | gains | RMSE 3-D [m] mean [95 % CI] | RMSE IQM [95 % CI] | max err [m] | att RMSE [rad] | "
      "crash rate [95 % CI] | return | n |\n|---|---|---|---|---|---|---|---|---|\n")
    order = sorted(policies, key=lambda p: (idx[(p, "crashed")]["mean"], nan_last(idx[(p, "rmse_3d")]["mean"])))
    for p in order:
        r, c = idx[(p, "rmse_3d")], idx[(p, "crashed")]
        w(f"| {p} | {g.get(p, '-')} | {fmt(r['mean'])} [{fmt(r['mean_lo'])}, {fmt(r['mean_hi'])}] | {fmt(r['iqm'])} "
          f"[{fmt(r['iqm_lo'])}, {fmt(r['iqm_hi'])}] | {fmt(idx[(p, 'max_err_3d')]['mean'])} | "
          f"{fmt(idx[(p, 'att_rmse')]['mean'])} | {fmt(c['mean'], 2)} [{fmt(c['mean_lo'], 2)}, "
          f"{fmt(c['mean_hi'], 2)}] | {fmt(idx[(p, 'return')]['mean'])} | {int(r['n'])} |\n")
    w("\nSorted by crash rate, then mean RMSE.\n\n")
    if reference is not None and len(policies) > 1:
        w(f"## Paired differences against `{reference}`\n\n")
        w("Per seed, policy minus reference; negative means lower (better for errors, worse for the return). "
          "`wins` = seeds where the policy's RMSE is lower.\n\n")
        keys = ["rmse_3d", "rmse_settled", "max_err_3d", "att_rmse", "effort", "crashed", "return"]
        w("| policy | " + " | ".join(f"Δ {k} [95 % CI]" for k in keys) + " | wins (RMSE) |\n")
        w("|---" * (len(keys) + 2) + "|\n")
        for p in order:
            if p == reference:
                continue
            cells = []
            for k in keys:
                s = idx[(p, k)]
                cells.append(f"{fmt(s['diff_mean'])} [{fmt(s['diff_lo'])}, {fmt(s['diff_hi'])}]")
            s = idx[(p, "rmse_3d")]
            w(f"| {p} | " + " | ".join(cells) + f" | {int(s['wins'])}/{int(s['n_paired'])} |\n")
        w("\n")
    w("## Per metric\n\n")
    for k, unit in TABLE_METRICS.items():
        w(f"### {k} [{unit}]\n\n| policy | mean | 95 % CI | IQM | 95 % CI | std | n |\n|---|---|---|---|---|---|---|\n")
        for p in policies:
            s = idx[(p, k)]
            w(f"| {p} | {fmt(s['mean'])} | [{fmt(s['mean_lo'])}, {fmt(s['mean_hi'])}] | {fmt(s['iqm'])} | "
              f"[{fmt(s['iqm_lo'])}, {fmt(s['iqm_hi'])}] | {fmt(s['std'])} | {int(s['n'])} |\n")
        w("\n")
    return buf.getvalue()


def benchmark_markdown(stats: Sequence[Mapping[str, Any]], specs: Sequence[PolicySpec], seeds: Sequence[int],
                       env_kwargs: Mapping[str, Any], title: str = "Benchmark",
                       gains: Mapping[str, str] | None = None) -> str:
    """The committed-results table (rl-zoo ``benchmark.md`` style): algo, prior, gains, scores, episodes, seeds.

    ``algo`` is the controller id or the SB3 algorithm; ``prior`` the controller a residual agent builds on when
    its spec's config names one (``config["prior"]``), "-" otherwise; ``gains`` the gain set flown (policy ->
    set, :func:`gain_sets`; "-" when not given or for a learned model).
    """
    flown = dict(gains or {})
    idx = {(s["policy"], s["metric"]): s for s in stats}
    seed_txt = f"{seeds[0]}..{seeds[-1]}" if list(seeds) == list(range(seeds[0], seeds[-1] + 1)) else str(list(seeds))
    lines = [f"# {title}", "",
             f"Env `QuavWind-v0` {json.dumps(dict(env_kwargs), default=json_default)}; evaluation seeds {seed_txt} "
             "(the same for every row). RMSE = 3-D position RMSE [m] over the flown part of each episode; CI = 95 % "
             "bootstrap of the mean.", "",
             "| algo | prior | gains | kind | RMSE mean | std | 95 % CI | IQM | crash rate | return mean | std "
             "| episodes | seeds |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for sp in sorted(specs, key=lambda sp: (idx[(sp.name, "crashed")]["mean"],
                                            nan_last(idx[(sp.name, "rmse_3d")]["mean"]))):
        r, c, g = idx[(sp.name, "rmse_3d")], idx[(sp.name, "crashed")], idx[(sp.name, "return")]
        algo = sp.name if sp.kind != "sb3" else f"{sp.algo or 'sb3'} ({sp.name})"
        prior = str(dict(sp.config).get("prior", "-"))
        lines.append(f"| {algo} | {prior} | {flown.get(sp.name, '-')} | {sp.kind} | {fmt(r['mean'])} | "
                     f"{fmt(r['std'])} | [{fmt(r['mean_lo'])}, {fmt(r['mean_hi'])}] | {fmt(r['iqm'])} | "
                     f"{fmt(c['mean'], 2)} | "
                     f"{fmt(g['mean'])} | {fmt(g['std'])} | {int(c['n'])} | {len(seeds)} |")
    return "\n".join(lines) + "\n"
