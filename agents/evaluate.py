"""Paired evaluation of policies on a fixed list of seeds: episodes, per-episode CSV, statistics, logs.

Every policy (a registry controller through :class:`~agents.policies.ControllerPolicy`, a saved SB3 model, or
any object with SB3's ``predict``) flies the same episodes: one per evaluation seed, where the seed fixes the
wind realisation, the sampled plant and the initial state (``env.reset(seed=...)``). Differences between two
policies are therefore paired by seed, and their bootstrap resamples the seeds jointly.

Batches
-------
The episodes of one policy in one condition are flown together, up to :data:`BATCH_SIZE` at a time, on the
batched engine (:func:`agents.rollout.rollout_batch`: one vector env, one ``predict`` call per control step
for the whole batch). Sub-env i of a batch flies exactly the episode of a single env reset with its seed, so
the rows, logs and tables are those of flying the seeds one by one (bit for bit for the book controllers). A
backend runs batches, not episodes; how the seeds are cut into batches depends on ``batch_size`` only, never on
``jobs``. A batch that raises (a policy that refuses a batch of observations, or an episode whose policy fails)
is flown again one episode at a time, so a failing episode is reported on its own row as before.

A batch runs single-threaded (:func:`single_threaded`): the engine's compiled step on one numba thread and the
BLAS of numpy and scipy on one thread. The batch is the parallelism; more cores are used by ``jobs`` worker
processes and by the background thread that compresses the logs. (Several threads per process only wait for
each other when the cores are shared: a Dryden discretisation at reset then takes milliseconds instead of
tens of microseconds.) The numbers do not depend on it.

Seeds
-----
:data:`EVAL_SEEDS` is the block 10 000..10 999; :data:`TRAIN_SEED_RANGE` (0..9 999) is where training seeds
must come from (:func:`check_train_seed`), so no evaluation episode was ever seen in training. SB3's
``make_vec_env(seed=s, n_envs=n)`` uses the seeds s..s+n-1; pass ``n_envs`` to the check.

Statistics
----------
Per policy and metric over the episodes: the mean, the IQM (interquartile mean, the mean of the middle half:
``scipy.stats.trim_mean(x, 0.25)``, as rliable), the standard deviation, and 95 % percentile-bootstrap confidence
intervals of the mean and of the IQM (``n_boot`` = 2000 resamples of the seeds, from ``boot_seed``; no
stratification). Paired differences ``policy - reference`` are taken seed by seed and bootstrapped the same way.
Every vector of n values is resampled with the same (n_boot, n) index matrix drawn from ``boot_seed``, so the
tables do not depend on the order of the policies. NaN values (an episode that raised) are left out and
counted; metrics of a crashed episode cover the part that was flown (its crash is in ``crashed``).

Outputs (folder ``out``)
------------------------
* ``episodes.csv``: one row per policy x seed: policy, seed, every :data:`quav_gym.metrics.SUMMARY_KEYS`
  entry, return, steps, termination, truncated, error (floats written with ``repr``, so exact).
* ``summary.md`` (tables) and ``summary.csv`` (every metric's statistics and paired differences).
* ``episodes/<policy>/seed<seed>.npz``: the episode logs; :func:`recompute` rebuilds ``episodes.csv`` from them.
* ``config.json``: everything needed to rerun the evaluation.

``python -m agents.evaluate`` / ``quav eval`` / ``python train.py eval`` run it from the command line.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import csv
import dataclasses
import difflib
import io
import json
import math
import pathlib
import re
import sys
import time
import zipfile
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from quav_gym.metrics import SUMMARY_KEYS

#: First evaluation seed; the evaluation block is EVAL_SEED_START .. EVAL_SEED_START + 999.
EVAL_SEED_START = 10_000
#: The evaluation seeds, in the order they are used (``seeds=n`` takes the first n).
EVAL_SEEDS: tuple[int, ...] = tuple(range(EVAL_SEED_START, EVAL_SEED_START + 1000))
#: Seeds training code may use (environment resets and vec-env seeds); disjoint from :data:`EVAL_SEEDS`.
TRAIN_SEED_RANGE = range(0, EVAL_SEED_START)

#: Columns of ``episodes.csv`` besides the policy, the seed and any condition columns.
RESULT_KEYS: tuple[str, ...] = (*SUMMARY_KEYS, "return", "steps", "termination", "truncated", "error")

#: Metrics of the Markdown tables, with their units.
TABLE_METRICS: dict[str, str] = {
    "rmse_3d": "m",
    "max_err_3d": "m",
    "att_rmse": "rad",
    "effort": "s",
    "tv_u1": "N/s",
    "tv_u2": "N m/s",
    "sat_frac": "-",
    "crashed": "crash rate",
    "return": "-",
}

#: SB3 algorithms that ``algo:path`` policy strings may name (lowercase -> class name).
SB3_ALGOS = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "a2c": "A2C", "ddpg": "DDPG", "dqn": "DQN"}

#: Largest number of episodes of one policy flown together (one vector env of that many sub-envs).
BATCH_SIZE = 128

#: VecNormalize statistics looked for beside a saved model when none is given.
VECNORMALIZE_NAMES = ("vecnormalize.pkl", "vec_normalize.pkl")


# ------------------------------------------------------------------------------------------------ seeds


def eval_seeds(n: int | None = None, offset: int = 0) -> list[int]:
    """The first ``n`` evaluation seeds after ``offset`` (all 1000 when ``n`` is None)."""
    if offset < 0 or (n is not None and n < 1):
        raise ValueError(f"need n >= 1 and offset >= 0, got n={n}, offset={offset}")
    stop = len(EVAL_SEEDS) if n is None else offset + n
    if stop > len(EVAL_SEEDS):
        raise ValueError(f"only {len(EVAL_SEEDS)} evaluation seeds exist; asked for {n} after offset {offset}")
    return list(EVAL_SEEDS[offset:stop])


def check_train_seed(seed: int, n_envs: int = 1) -> int:
    """Raise ``ValueError`` unless the seeds ``seed .. seed + n_envs - 1`` all lie in :data:`TRAIN_SEED_RANGE`.

    Training code calls this on its ``--seed`` so that no training episode shares a seed with the evaluation.

    Returns:
        ``seed``, for chaining.
    """
    last = seed + n_envs - 1
    if seed not in TRAIN_SEED_RANGE or last not in TRAIN_SEED_RANGE:
        raise ValueError(f"training seeds {seed}..{last} must lie in {TRAIN_SEED_RANGE.start}.."
                         f"{TRAIN_SEED_RANGE.stop - 1}; {EVAL_SEED_START}.. is reserved for evaluation")
    return seed


def resolve_seeds(seeds: int | Sequence[int] | None, allow_train_seeds: bool = False) -> list[int]:
    """An explicit seed list from a count (the first n of :data:`EVAL_SEEDS`) or a list (validated)."""
    if seeds is None:
        return eval_seeds(10)
    if isinstance(seeds, (int, np.integer)):
        return eval_seeds(int(seeds))
    out = [int(s) for s in seeds]
    if not out:
        raise ValueError("the seed list is empty")
    if len(set(out)) != len(out):
        raise ValueError(f"the seed list has duplicates: {out}")
    bad = [s for s in out if s in TRAIN_SEED_RANGE]
    if bad and not allow_train_seeds:
        raise ValueError(f"seeds {bad} lie in the training range {TRAIN_SEED_RANGE}; evaluate on EVAL_SEEDS "
                         "(or pass allow_train_seeds=True)")
    return out


# --------------------------------------------------------------------------------------------- policies


@dataclass(frozen=True)
class PolicySpec:
    """What to evaluate, as plain data so it can be sent to another process.

    Attributes:
        name: Label in every table and file name (unique within an evaluation).
        kind: ``"controller"`` (registry id), ``"sb3"`` (path of a saved model) or ``"object"`` (``target``
            has ``predict``; deep-copied per batch of episodes, so it must be picklable for ``jobs > 1``; it
            should accept a batch of observations (n, obs_dim) with ``episode_start`` (n,) and keep its rows
            independent, as SB3 policies do; one that only takes a single observation is flown one episode
            at a time).
        target: Registry id, model path, or the object.
        algo: SB3 algorithm (``"ppo"``, ``"sac"``, ``"td3"``...) of a saved model; None: read from the file.
        config: Constructor options of a controller (e.g. ``{"gains": "book"}``).
        vecnormalize: Path of the VecNormalize statistics of a saved model; None: looked for beside it.
    """

    name: str
    kind: str
    target: Any
    algo: str | None = None
    config: Mapping[str, Any] = field(default_factory=dict)
    vecnormalize: str | None = None

    def describe(self) -> dict[str, Any]:
        """JSON-friendly description (objects by type name)."""
        target = self.target if self.kind != "object" else type(self.target).__name__
        return {"name": self.name, "kind": self.kind, "target": str(target), "algo": self.algo,
                "config": dict(self.config), "vecnormalize": self.vecnormalize}


def parse_policy(text: str) -> PolicySpec:
    """A policy from its command-line form.

    Forms: ``<registry id>`` (e.g. ``st-smc``); ``<algo>:<path>`` (e.g. ``sac:runs/sac/model.zip``); a path to a
    saved SB3 ``.zip`` (algorithm read from the file); a run folder of ``python train.py train`` (it has a
    ``config.yml``; residual agents are rebuilt with their prior by :func:`agents.train.load_agent`); any of these
    prefixed by ``<label>=`` to name it.
    """
    import baselines

    label, sep, body = text.partition("=")
    if not sep:
        label, body = "", text
    algo, sep, path = body.partition(":")
    if sep and algo.lower() in SB3_ALGOS:
        return PolicySpec(name=label or _stem_name(algo.lower(), path), kind="sb3", target=path, algo=algo.lower())
    if body in baselines.REGISTRY:
        return PolicySpec(name=label or body, kind="controller", target=body)
    p = pathlib.Path(body)
    if p.is_dir() and (p / "config.yml").exists():
        from agents.train import load_agent

        spec = load_agent(p)
        return dataclasses.replace(spec, name=label or spec.name)
    if p.suffix == ".zip" or p.exists():
        return PolicySpec(name=label or _stem_name(None, body), kind="sb3", target=body)
    close = difflib.get_close_matches(body, list(baselines.REGISTRY), n=3)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise ValueError(f"unknown policy {text!r}: not a registry id, not '<algo>:<path>' with algo in "
                     f"{sorted(SB3_ALGOS)}, not an existing file.{hint}")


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


def infer_sb3_algo(path: str | pathlib.Path) -> str:
    """The algorithm of a saved SB3 model, read from its zip's ``data`` (policy class module and fields).

    SAC, TD3 (also DDPG, a TD3 subclass) and DQN have their own policy modules; PPO and A2C share the
    actor-critic policy and are told apart by PPO's ``clip_range``.
    """
    with zipfile.ZipFile(path) as zf:
        data = json.loads(zf.read("data").decode())
    policy_class = data.get("policy_class", {})
    module = policy_class.get("__module__", "") if isinstance(policy_class, dict) else ""
    for algo in ("sac", "td3", "dqn", "ppo", "a2c"):
        if f".{algo}." in f".{module}.":
            return algo
    if module.endswith("common.policies"):
        return "ppo" if "clip_range" in data else "a2c"
    raise ValueError(f"cannot tell the algorithm of {path} (policy module {module!r}); write it as 'sac:{path}'")


class SB3Policy:
    """A loaded SB3 model with its (optional) VecNormalize observation statistics, behind ``predict``."""

    def __init__(self, model: Any, obs_normalizer: Any = None, name: str = "") -> None:
        self.model = model
        self.obs_normalizer = obs_normalizer
        self.name = name

    def predict(self, observation: npt.ArrayLike, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """SB3 ``predict``, on normalised observations when statistics were loaded."""
        obs = np.asarray(observation, dtype=np.float32)
        if self.obs_normalizer is not None:
            obs = np.asarray(self.obs_normalizer.normalize_obs(obs), dtype=np.float32)
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


#: Models loaded in this process (path, algo, stats) -> SB3Policy; predict is stateless for MLP policies.
_MODEL_CACHE: dict[tuple[str, int, int, str, str | None], SB3Policy] = {}


def load_sb3(path: str | pathlib.Path, algo: str | None = None, vecnormalize: str | None = None,
             name: str = "") -> SB3Policy:
    """Load a saved SB3 model (importing stable_baselines3 only now) and its VecNormalize statistics.

    Args:
        path: The model's ``.zip``.
        algo: ``"ppo"``, ``"sac"``, ``"td3"``...; None reads it from the file.
        vecnormalize: Path of pickled VecNormalize statistics; None looks for ``vecnormalize.pkl`` (or
            ``vec_normalize.pkl``) beside the model and uses none if absent.
        name: Label of the policy.
    """
    import pickle

    import stable_baselines3

    p = pathlib.Path(path)
    algo = (algo or infer_sb3_algo(p)).lower()
    if algo not in SB3_ALGOS:
        raise ValueError(f"unknown SB3 algorithm {algo!r}; known: {sorted(SB3_ALGOS)}")
    if vecnormalize is None:
        found = [p.parent / n for n in VECNORMALIZE_NAMES if (p.parent / n).exists()]
        vecnormalize = str(found[0]) if found else None
    # The file's identity is part of the key, so a model re-saved at the same path is loaded again, not served stale.
    st = p.stat()
    key = (str(p.resolve()), st.st_mtime_ns, st.st_size, algo, vecnormalize)
    if key not in _MODEL_CACHE:
        model = getattr(stable_baselines3, SB3_ALGOS[algo]).load(str(p), device="cpu")
        normalizer = None
        if vecnormalize is not None:
            with open(vecnormalize, "rb") as fh:
                normalizer = pickle.load(fh)  # a VecNormalize without its venv: normalize_obs still works
            normalizer.training = False
        _MODEL_CACHE[key] = SB3Policy(model, normalizer, name)
    return _MODEL_CACHE[key]


def build_policy(spec: PolicySpec, env: Any) -> Any:
    """The object whose ``predict`` flies a batch of episodes of ``spec`` in ``env`` (fresh for controllers)."""
    if spec.kind == "controller":
        from agents.policies import ControllerPolicy

        return ControllerPolicy(spec.target, env, **dict(spec.config))
    if spec.kind == "sb3":
        return load_sb3(spec.target, spec.algo, spec.vecnormalize, spec.name)
    if spec.kind == "object":
        # A copy per batch, so an object with internal state flies every batch from the same start and a run in
        # processes (which pickles it) equals the in-process run.
        return copy.deepcopy(spec.target)
    raise ValueError(f"unknown policy kind {spec.kind!r}")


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
    import gymnasium as gym

    import quav_gym  # noqa: F401  (registers QuavWind-v0)
    from agents.rollout import has_attitude_ref, rollout_batch

    t0 = time.perf_counter()
    first = batch.tasks[0]
    if len(batch.tasks) == 1:
        return [run_episode(first)]
    env = gym.make("QuavWind-v0", **dict(first.env_kwargs))
    try:
        policy = build_policy(first.policy, env)
        options = copy.deepcopy(dict(first.options)) if first.options is not None else None
        logs = rollout_batch(policy, batch.seeds, first.env_kwargs, options=options, batch_size=len(batch.tasks))
        notes = ("no_att_ref",) if first.policy.kind == "controller" and not has_attitude_ref(policy) else ()
    except Exception:  # who failed, and why, is told by flying the episodes one at a time
        return [run_episode(t) for t in batch.tasks]
    finally:
        env.close()
    wall = (time.perf_counter() - t0) / len(batch.tasks)
    return [EpisodeResult(t.index, episode_row(t.policy.name, t.seed, t.labels, log, t.att_ref_key),
                          log if t.keep_log else None, wall, notes)
            for t, log in zip(batch.tasks, logs, strict=True)]


def run_episode(task: EpisodeTask) -> EpisodeResult:
    """Fly one episode with :func:`agents.rollout.rollout` and summarise it with ``quav_gym.metrics.summarize``.

    An exception raised while flying (e.g. a controller returning a non-finite command, which the env refuses) is
    reported in the row's ``error`` and ``termination`` with NaN metrics and ``crashed = 1``; it does not stop
    the evaluation.
    """
    import gymnasium as gym

    import quav_gym  # noqa: F401  (registers QuavWind-v0)
    from agents.rollout import has_attitude_ref, rollout

    t0 = time.perf_counter()
    env = gym.make("QuavWind-v0", **dict(task.env_kwargs))
    notes: list[str] = []
    try:
        policy = build_policy(task.policy, env)
        options = copy.deepcopy(dict(task.options)) if task.options is not None else None
        log: dict[str, Any] | None = rollout(env, policy, seed=task.seed, options=options)
        error = ""
        if task.policy.kind == "controller" and not has_attitude_ref(policy):
            # rollout then logs (0, 0, psi_d) as the attitude reference: say so rather than score against it.
            notes.append("no_att_ref")
    except Exception as exc:  # the instrument reports a failing policy instead of stopping
        log, error = None, f"{type(exc).__name__}: {exc}"
    finally:
        env.close()
    row = episode_row(task.policy.name, task.seed, task.labels, log, task.att_ref_key, error)
    return EpisodeResult(task.index, row, log if task.keep_log else None, time.perf_counter() - t0, tuple(notes))


def episode_row(policy: str, seed: int, labels: Mapping[str, Any], log: Mapping[str, Any] | None,
                att_ref_key: str = "euler_ref", error: str = "") -> dict[str, Any]:
    """The CSV row of one episode: policy, seed, labels, summarize keys, return, steps, termination, truncated."""
    from quav_gym import metrics

    row: dict[str, Any] = {"policy": policy, "seed": int(seed), **dict(labels)}
    if log is None:
        row.update(dict.fromkeys(SUMMARY_KEYS, math.nan))
        row.update({"crashed": 1.0, "return": math.nan, "steps": 0, "termination": "error", "truncated": False,
                    "error": error})
        return row
    m = metrics.summarize(log, att_ref_key=att_ref_key)
    row.update(m)
    row.update({"return": float(log["return"]), "steps": int(log["steps"]), "termination": str(log["termination"]),
                "truncated": bool(log["truncated"]), "error": error})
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
    """Ray tasks (``ray.init()`` on a local Ray unless one is running or ``address`` is given).

    Ray is optional and imported only here; without it this raises an ImportError saying how to install it.
    """

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        self.address = address
        self.num_cpus = num_cpus

    def run(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """One remote task per task (a batch of episodes); yield results as ``ray.wait`` returns them."""
        ray = import_ray()
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {}
            if self.address is not None:
                kwargs["address"] = self.address
            if self.num_cpus is not None:
                kwargs["num_cpus"] = self.num_cpus
            ray.init(**kwargs)
        remote = ray.remote(fn)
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
        raise ImportError("--backend ray needs Ray, which is not installed: pip install 'ray[default]' "
                          "(or use the default in-process run / --jobs N)") from exc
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
    with tqdm(total=len(tasks), desc=desc, disable=not progress, file=sys.stderr) as bar:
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


# ---------------------------------------------------------------------------------------------- statistics


def iqm(x: npt.ArrayLike, axis: int = -1) -> float | np.ndarray:
    """Interquartile mean: mean of the values left after cutting ``floor(n / 4)`` from each end.

    Equals ``scipy.stats.trim_mean(x, 0.25)`` (the IQM of Agarwal et al. 2021, rliable); for n < 4 nothing is
    cut and it is the mean.
    """
    a = np.sort(np.asarray(x, dtype=np.float64), axis=axis)
    n = a.shape[axis]
    if n == 0:
        raise ValueError("iqm of an empty sample")
    cut = n // 4
    kept = np.take(a, np.arange(cut, n - cut), axis=axis)
    out = np.mean(kept, axis=axis)
    return float(out) if np.ndim(out) == 0 else out


def bootstrap_indices(n: int, n_boot: int = 2000, seed: int = 0) -> np.ndarray:
    """The (n_boot, n) resampling index matrix of a sample of size n, drawn from ``default_rng(seed)``."""
    if n < 1 or n_boot < 1:
        raise ValueError(f"need n >= 1 and n_boot >= 1, got n={n}, n_boot={n_boot}")
    return np.random.default_rng(seed).integers(0, n, size=(n_boot, n))


def _stat_fn(stat: str | Callable[..., Any]) -> Callable[..., Any]:
    if callable(stat):
        return stat
    if stat == "mean":
        return lambda a, axis=-1: np.mean(a, axis=axis)
    if stat == "iqm":
        return iqm
    raise ValueError(f"stat must be 'mean', 'iqm' or a callable, got {stat!r}")


def bootstrap_ci(x: npt.ArrayLike, stat: str | Callable[..., Any] = "mean", n_boot: int = 2000,
                 confidence: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap confidence interval of a statistic of a 1-D sample.

    Args:
        x: The sample (n,), e.g. one metric over the evaluation seeds.
        stat: ``"mean"``, ``"iqm"`` or ``f(array, axis=-1)``.
        n_boot: Number of resamples (with replacement, size n each).
        confidence: Coverage of the interval (0.95: the 2.5 % and 97.5 % quantiles of the resampled statistic).
        seed: Seed of the resampling (:func:`bootstrap_indices`).

    Returns:
        (low, high).
    """
    a = np.asarray(x, dtype=np.float64).ravel()
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    idx = bootstrap_indices(a.size, n_boot, seed)
    with np.errstate(invalid="ignore"):
        dist = np.asarray(_stat_fn(stat)(a[idx], axis=1), dtype=np.float64)
        alpha = (1.0 - confidence) / 2.0
        lo, hi = np.quantile(dist, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def describe(x: npt.ArrayLike, n_boot: int = 2000, seed: int = 0, confidence: float = 0.95) -> dict[str, float]:
    """mean, IQM, std and their bootstrap CIs of a sample; NaN entries are left out (``n`` counts the rest)."""
    a = np.asarray(x, dtype=np.float64).ravel()
    a = a[~np.isnan(a)]
    out = {"n": float(a.size)}
    if a.size == 0:
        out.update(dict.fromkeys(("mean", "mean_lo", "mean_hi", "iqm", "iqm_lo", "iqm_hi", "std"), math.nan))
        return out
    out["mean"] = float(np.mean(a))
    out["mean_lo"], out["mean_hi"] = bootstrap_ci(a, "mean", n_boot, confidence, seed)
    out["iqm"] = float(iqm(a))
    out["iqm_lo"], out["iqm_hi"] = bootstrap_ci(a, "iqm", n_boot, confidence, seed)
    with np.errstate(invalid="ignore"):  # an infinite settling time makes the spread NaN, not a warning
        out["std"] = float(np.std(a, ddof=1)) if a.size > 1 else 0.0
    return out


def paired_difference(x: npt.ArrayLike, ref: npt.ArrayLike, n_boot: int = 2000, seed: int = 0,
                      confidence: float = 0.95) -> dict[str, float]:
    """Seed-by-seed difference ``x - ref`` (same seed order): mean and bootstrap CI, IQM, wins.

    Seeds where either value is NaN are left out. ``wins`` counts seeds with ``x < ref`` (lower is better for
    error metrics), ``n`` the seeds compared.
    """
    a, b = np.asarray(x, dtype=np.float64).ravel(), np.asarray(ref, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired samples need the same length, got {a.size} and {b.size}")
    ok = ~(np.isnan(a) | np.isnan(b))
    with np.errstate(invalid="ignore"):
        d = a[ok] - b[ok]
    out = {"n": float(d.size), "wins": float(np.count_nonzero(a[ok] < b[ok]))}
    if d.size == 0:
        out.update(dict.fromkeys(("diff_mean", "diff_lo", "diff_hi", "diff_iqm"), math.nan))
        return out
    with np.errstate(invalid="ignore"):  # inf - inf (e.g. two never-settled runs) is NaN, reported as such
        out["diff_mean"] = float(np.mean(d))
        out["diff_lo"], out["diff_hi"] = bootstrap_ci(d, "mean", n_boot, confidence, seed)
        out["diff_iqm"] = float(iqm(d))
    return out


def summary_stats(rows: Sequence[Mapping[str, Any]], metrics: Iterable[str], reference: str | None = None,
                  n_boot: int = 2000, seed: int = 0) -> list[dict[str, Any]]:
    """Statistics of every (policy, metric) of per-episode rows, with paired differences against ``reference``.

    Returns:
        One dict per policy and metric: policy, metric, n, mean, mean_lo, mean_hi, iqm, iqm_lo, iqm_hi, std and,
        for non-reference policies, diff_mean, diff_lo, diff_hi, diff_iqm, wins, n_paired.
    """
    by_policy: dict[str, dict[int, Mapping[str, Any]]] = {}
    for r in rows:
        by_policy.setdefault(str(r["policy"]), {})[int(r["seed"])] = r
    if reference is not None and reference not in by_policy:
        raise ValueError(f"reference policy {reference!r} is not among {sorted(by_policy)}")
    out: list[dict[str, Any]] = []
    for name, per_seed in by_policy.items():
        seeds = sorted(per_seed)
        for metric in metrics:
            x = np.array([_as_float(per_seed[s].get(metric)) for s in seeds])
            entry: dict[str, Any] = {"policy": name, "metric": metric, **describe(x, n_boot, seed)}
            if reference is not None and name != reference:
                ref_rows = by_policy[reference]
                common = [s for s in seeds if s in ref_rows]
                xr = np.array([_as_float(ref_rows[s].get(metric)) for s in common])
                xp = np.array([_as_float(per_seed[s].get(metric)) for s in common])
                d = paired_difference(xp, xr, n_boot, seed)
                entry.update({k: v for k, v in d.items() if k != "n"}, n_paired=d["n"])
            out.append(entry)
    return out


def _as_float(v: Any) -> float:
    if v is None or v == "":
        return math.nan
    if isinstance(v, str) and v in ("True", "False"):
        return 1.0 if v == "True" else 0.0
    return float(v)


# ------------------------------------------------------------------------------------------------- files


def safe_name(name: str) -> str:
    """A file-name-safe version of a policy label."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_") or "policy"


def format_value(v: Any) -> str:
    """CSV text of one value: floats with ``repr`` (exact round trip), bools as True/False."""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def write_csv(path: str | pathlib.Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None
              ) -> pathlib.Path:
    """Write rows (dicts) as CSV with :func:`format_value`; columns default to the first row's keys."""
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    cols = list(columns) if columns is not None else (list(rows[0]) if rows else [])
    with open(p, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([format_value(r.get(c, "")) for c in cols])
    return p


def read_csv(path: str | pathlib.Path) -> list[dict[str, str]]:
    """The rows of a CSV file as dicts of strings."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def log_path(folder: str | pathlib.Path, policy: str, seed: int, labels: Mapping[str, Any] | None = None
             ) -> pathlib.Path:
    """Where the log of one episode lives: ``episodes/<policy>/[<labels>_]seed<seed>.npz``."""
    tag = "_".join(f"{k}-{safe_name(format_value(v))}" for k, v in (labels or {}).items())
    return pathlib.Path(folder) / "episodes" / safe_name(policy) / f"{tag + '_' if tag else ''}seed{seed}.npz"


#: Deflate level of the saved logs (1: fastest; any level gives the same arrays back).
LOG_COMPRESSLEVEL = 1


def save_log(path: str | pathlib.Path, log: Mapping[str, Any] | None, meta: Mapping[str, Any]) -> pathlib.Path:
    """Save an episode log (its arrays plus termination, truncated, steps, return, params) and ``meta`` (JSON).

    The file is what ``np.savez_compressed`` writes (a zip of ``.npy`` members, deflated), at deflate level
    :data:`LOG_COMPRESSLEVEL`.
    """
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    payload: dict[str, Any] = {"meta_json": np.array(json.dumps(dict(meta), default=_json_default))}
    if log is not None:
        payload.update({k: v for k, v in log.items() if isinstance(v, np.ndarray)})
        payload["termination"] = np.array(str(log["termination"]))
        payload["truncated"] = np.array(bool(log["truncated"]))
        payload["steps"] = np.array(int(log["steps"]))
        payload["return"] = np.array(float(log["return"]))
        payload["params_json"] = np.array(json.dumps(log.get("params", {}), default=_json_default))
    with zipfile.ZipFile(p, mode="w", compression=zipfile.ZIP_DEFLATED, compresslevel=LOG_COMPRESSLEVEL) as zf:
        for key, value in payload.items():
            with zf.open(f"{key}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.asanyarray(value), allow_pickle=False)
    return p


def load_log(path: str | pathlib.Path) -> tuple[dict[str, Any] | None, dict[str, Any]]:
    """(log, meta) of a file written by :func:`save_log`; log is None for an episode that raised."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta_json"]))
        if "t" not in z.files:
            return None, meta
        log: dict[str, Any] = {k: z[k] for k in z.files if k not in ("meta_json", "params_json", "termination",
                                                                       "truncated", "steps", "return")}
        log["termination"] = str(z["termination"])
        log["truncated"] = bool(z["truncated"])
        log["steps"] = int(z["steps"])
        log["return"] = float(z["return"])
        log["params"] = json.loads(str(z["params_json"]))
    return log, meta


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, (tuple, set)):
        return list(o)
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        return dataclasses.asdict(o)
    return str(o)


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
                          meta.get("att_ref_key", "euler_ref"), meta.get("error", ""))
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
        stats: :func:`summary_stats` of every metric.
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


def evaluate(policies: Sequence[str | PolicySpec | Any], *, scenario: str = "default",
             seeds: int | Sequence[int] | None = 10, env_kwargs: Mapping[str, Any] | None = None,
             options: Mapping[str, Any] | None = None, reference: str | None = None,
             out: str | pathlib.Path | None = None, jobs: int = 1, backend: str | Backend | None = None,
             ray_address: str | None = None, n_boot: int = 2000, boot_seed: int = 0,
             att_ref_key: str = "euler_ref", save_logs: bool = True, progress: bool = True,
             allow_train_seeds: bool = False, title: str | None = None, batch_size: int = BATCH_SIZE) -> Evaluation:
    """Evaluate policies on the same seeds of one scenario; write the CSV, tables and logs to ``out``.

    Args:
        policies: Registry ids, ``"<algo>:<path>"`` strings, :class:`PolicySpec` or objects with ``predict``.
        scenario: Scenario id (``"default"`` is the default task).
        seeds: A count n (the first n of :data:`EVAL_SEEDS`) or an explicit list.
        env_kwargs: Further ``gym.make`` keywords (e.g. ``{"episode_s": 5.0}``).
        options: ``reset(options=...)`` of every episode.
        reference: Policy the paired differences are taken against (default: the first).
        out: Output folder; None writes nothing.
        jobs: Worker processes (1: in this process). Results do not depend on it.
        backend: None/"local" (serial or processes by ``jobs``), "process", "serial", "ray", or a Backend.
        ray_address: Address of a running Ray cluster (backend "ray"; None starts a local one).
        n_boot: Bootstrap resamples.
        boot_seed: Seed of the bootstrap.
        att_ref_key: Attitude reference of the attitude metrics: ``"euler_ref"`` (filtered, default) or
            ``"euler_ref_raw"`` (docs/conventions.md#attitude-reference-of-the-metrics).
        save_logs: Write one ``.npz`` per episode (needed by :func:`recompute` and the report's figures).
        progress: Show a tqdm progress bar.
        allow_train_seeds: Accept seeds from :data:`TRAIN_SEED_RANGE`.
        title: First line of ``summary.md``.
        batch_size: Largest number of episodes of one policy flown together (module docstring); the results do
            not depend on it for the book controllers.

    Returns:
        An :class:`Evaluation`.
    """
    t0 = time.perf_counter()
    specs = [as_spec(p) for p in policies]
    names = [s.name for s in specs]
    if not specs:
        raise ValueError("no policies to evaluate")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"policy names must be unique, repeated: {dup} (name them with 'label=...')")
    seed_list = resolve_seeds(seeds, allow_train_seeds)
    ref = names[0] if reference is None else reference
    if ref not in names:
        raise ValueError(f"reference {ref!r} is not among the policies {names}")
    kwargs = {"scenario": scenario, **dict(env_kwargs or {})}
    tasks = [EpisodeTask(index=i * len(seed_list) + j, policy=spec, seed=s, env_kwargs=kwargs,
                         options=dict(options) if options is not None else None, att_ref_key=att_ref_key,
                         keep_log=save_logs and out is not None)
             for i, spec in enumerate(specs) for j, s in enumerate(seed_list)]
    out_dir = pathlib.Path(out) if out is not None else None
    on_result = log_writer(out_dir, tasks) if (out_dir is not None and save_logs) else None
    notes: dict[str, set[str]] = {}
    try:
        rows = run_tasks(tasks, make_backend(backend, jobs, ray_address), progress, desc=f"eval {scenario}",
                         on_result=on_result, notes=notes, batch_size=batch_size)
    finally:
        if on_result is not None:
            on_result.close()
    metric_keys = [*SUMMARY_KEYS, "return"]
    stats = summary_stats(rows, metric_keys, ref, n_boot, boot_seed)
    head = title or f"Evaluation on `{scenario}`"
    no_att = sorted(n for n, v in notes.items() if "no_att_ref" in v)
    md = summary_markdown(stats, names, ref, seed_list, head, kwargs, options, n_boot, boot_seed, rows, no_att)
    wall = time.perf_counter() - t0
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_csv(out_dir / "episodes.csv", rows, ["policy", "seed", *RESULT_KEYS])
        stat_cols = ["policy", "metric", "n", "mean", "mean_lo", "mean_hi", "iqm", "iqm_lo", "iqm_hi", "std",
                     "diff_mean", "diff_lo", "diff_hi", "diff_iqm", "wins", "n_paired"]
        write_csv(out_dir / "summary.csv", stats, stat_cols)
        (out_dir / "summary.md").write_text(md)
        (out_dir / "benchmark.md").write_text(benchmark_markdown(stats, specs, seed_list, kwargs, head))
        config = {"scenario": scenario, "env_kwargs": kwargs, "options": options, "seeds": seed_list,
                  "policies": [s.describe() for s in specs], "reference": ref, "n_boot": n_boot,
                  "boot_seed": boot_seed, "att_ref_key": att_ref_key, "save_logs": save_logs,
                  "versions": _versions()}
        (out_dir / "config.json").write_text(json.dumps(config, indent=2, default=_json_default))
        (out_dir / "timing.json").write_text(json.dumps({"wall_s": wall, "episodes": len(tasks), "jobs": jobs,
                                                         "backend": str(backend or "local"),
                                                         "batch_size": batch_size}, indent=2))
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
                "error": res.row.get("error", "")}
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


def _versions() -> dict[str, str]:
    import gymnasium

    return {"numpy": np.__version__, "gymnasium": gymnasium.__version__, "python": sys.version.split()[0]}


# ------------------------------------------------------------------------------------------------ tables


def fmt(v: Any, digits: int = 4) -> str:
    """A compact number: 4 significant digits, 'nan'/'inf' as such."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    if math.isnan(f):
        return "nan"
    if math.isinf(f):
        return "inf" if f > 0 else "-inf"
    return f"{f:.{digits}g}"


def summary_markdown(stats: Sequence[Mapping[str, Any]], policies: Sequence[str], reference: str | None,
                     seeds: Sequence[int], title: str, env_kwargs: Mapping[str, Any],
                     options: Mapping[str, Any] | None, n_boot: int, boot_seed: int,
                     rows: Sequence[Mapping[str, Any]] | None = None, no_att_ref: Sequence[str] = ()) -> str:
    """The ``summary.md`` of an evaluation: overview, paired differences and one table per metric.

    ``no_att_ref`` lists controllers that expose no attitude reference in their ``diagnostics``; their attitude
    metrics are against (0, 0, psi_d) and flagged as such.
    """
    idx = {(s["policy"], s["metric"]): s for s in stats}
    buf = io.StringIO()
    w = buf.write
    w(f"# {title}\n\n")
    seed_txt = f"{seeds[0]}..{seeds[-1]}" if list(seeds) == list(range(seeds[0], seeds[-1] + 1)) else str(list(seeds))
    w(f"{len(policies)} policies x {len(seeds)} seeds ({seed_txt}), the same seeds for every policy (paired). "
      f"Env: `{json.dumps(dict(env_kwargs), default=_json_default)}`"
      + (f", reset options `{json.dumps(options, default=_json_default)}`" if options else "") + ". "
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
    w("## Overview\n\n")
    w("| policy | RMSE 3-D [m] mean [95 % CI] | RMSE IQM [95 % CI] | max err [m] | att RMSE [rad] | crash rate "
      "[95 % CI] | return | n |\n|---|---|---|---|---|---|---|---|\n")
    order = sorted(policies, key=lambda p: (idx[(p, "crashed")]["mean"], _nan_last(idx[(p, "rmse_3d")]["mean"])))
    for p in order:
        r, c = idx[(p, "rmse_3d")], idx[(p, "crashed")]
        w(f"| {p} | {fmt(r['mean'])} [{fmt(r['mean_lo'])}, {fmt(r['mean_hi'])}] | {fmt(r['iqm'])} "
          f"[{fmt(r['iqm_lo'])}, {fmt(r['iqm_hi'])}] | {fmt(idx[(p, 'max_err_3d')]['mean'])} | "
          f"{fmt(idx[(p, 'att_rmse')]['mean'])} | {fmt(c['mean'], 2)} [{fmt(c['mean_lo'], 2)}, "
          f"{fmt(c['mean_hi'], 2)}] | {fmt(idx[(p, 'return')]['mean'])} | {int(r['n'])} |\n")
    w("\nSorted by crash rate, then mean RMSE.\n\n")
    if reference is not None and len(policies) > 1:
        w(f"## Paired differences against `{reference}`\n\n")
        w("Per seed, policy minus reference; negative means lower (better for errors, worse for the return). "
          "`wins` = seeds where the policy's RMSE is lower.\n\n")
        keys = ["rmse_3d", "max_err_3d", "att_rmse", "effort", "crashed", "return"]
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
                       env_kwargs: Mapping[str, Any], title: str = "Benchmark") -> str:
    """The committed-results table (rl-zoo ``benchmark.md`` style): algo, prior, scores, episodes, seeds.

    ``algo`` is the controller id or the SB3 algorithm; ``prior`` the controller a residual agent builds on when
    its spec's config names one (``config["prior"]``), "-" otherwise.
    """
    idx = {(s["policy"], s["metric"]): s for s in stats}
    seed_txt = f"{seeds[0]}..{seeds[-1]}" if list(seeds) == list(range(seeds[0], seeds[-1] + 1)) else str(list(seeds))
    lines = [f"# {title}", "",
             f"Env `QuavWind-v0` {json.dumps(dict(env_kwargs), default=_json_default)}; evaluation seeds {seed_txt} "
             "(the same for every row). RMSE = 3-D position RMSE [m] over the flown part of each episode; CI = 95 % "
             "bootstrap of the mean.", "",
             "| algo | prior | kind | RMSE mean | std | 95 % CI | IQM | crash rate | return mean | std | episodes "
             "| seeds |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for sp in sorted(specs, key=lambda sp: (idx[(sp.name, "crashed")]["mean"],
                                            _nan_last(idx[(sp.name, "rmse_3d")]["mean"]))):
        r, c, g = idx[(sp.name, "rmse_3d")], idx[(sp.name, "crashed")], idx[(sp.name, "return")]
        algo = sp.name if sp.kind != "sb3" else f"{sp.algo or 'sb3'} ({sp.name})"
        prior = str(dict(sp.config).get("prior", "-"))
        lines.append(f"| {algo} | {prior} | {sp.kind} | {fmt(r['mean'])} | {fmt(r['std'])} | "
                     f"[{fmt(r['mean_lo'])}, {fmt(r['mean_hi'])}] | {fmt(r['iqm'])} | {fmt(c['mean'], 2)} | "
                     f"{fmt(g['mean'])} | {fmt(g['std'])} | {int(c['n'])} | {len(seeds)} |")
    return "\n".join(lines) + "\n"


def _nan_last(v: float) -> float:
    return math.inf if math.isnan(v) else v


# --------------------------------------------------------------------------------------------------- CLI


def add_env_arguments(ap: argparse.ArgumentParser) -> None:
    """Scenario and env-override options shared by ``eval``, ``sweep`` and ``report --book``."""
    ap.add_argument("--scenario", default="default", help="scenario id (see `quav scenarios`)")
    ap.add_argument("--episode-s", type=float, default=None, help="episode length override [s]")
    ap.add_argument("--ctrl-dt", type=float, default=None, help="control period override [s]")
    ap.add_argument("--preset", choices=["book", "realistic"], default=None, help="plant preset override")
    ap.add_argument("--env-json", default=None, help="further gym.make keywords as a JSON object")


def env_kwargs_from(args: argparse.Namespace) -> dict[str, Any]:
    """The ``gym.make`` keywords (without the scenario) of parsed :func:`add_env_arguments` options."""
    kw: dict[str, Any] = json.loads(args.env_json) if getattr(args, "env_json", None) else {}
    for name in ("episode_s", "ctrl_dt", "preset"):
        v = getattr(args, name, None)
        if v is not None:
            kw[name] = v
    return kw


def add_run_arguments(ap: argparse.ArgumentParser) -> None:
    """Execution options: seeds, jobs, backend, bootstrap, progress."""
    ap.add_argument("--seeds", type=int, default=10, help="number of evaluation seeds (the first n of EVAL_SEEDS)")
    ap.add_argument("--seed-list", type=int, nargs="+", default=None, help="explicit evaluation seeds")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (results do not depend on it)")
    ap.add_argument("--batch-size", type=int, default=BATCH_SIZE,
                    help="largest number of episodes of one policy flown together on the batched engine")
    ap.add_argument("--backend", choices=["local", "process", "ray"], default="local",
                    help="local: in-process (--jobs 1) or processes; ray: Ray tasks (needs ray installed)")
    ap.add_argument("--ray-address", default=None, help="address of a running Ray cluster (default: local Ray)")
    ap.add_argument("--n-boot", type=int, default=2000, help="bootstrap resamples")
    ap.add_argument("--boot-seed", type=int, default=0, help="bootstrap seed")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")


def policies_from(names: Sequence[str]) -> list[str]:
    """Expand ``all`` into every registry id."""
    import baselines

    out: list[str] = []
    for n in names:
        out.extend(baselines.names() if n == "all" else [n])
    return out


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``quav eval``."""
    ap.add_argument("--policies", nargs="+", required=True,
                    help="registry ids ('all' for every one), '<algo>:<model.zip>', or model paths; "
                         "'label=...' names one")
    add_env_arguments(ap)
    add_run_arguments(ap)
    ap.add_argument("--options-json", default=None, help="reset options of every episode, as a JSON object")
    ap.add_argument("--reference", default=None, help="policy of the paired differences (default: the first)")
    ap.add_argument("--att-ref", choices=["filtered", "raw"], default="filtered",
                    help="attitude reference of the attitude metrics (docs/conventions.md#metrics)")
    ap.add_argument("--no-logs", action="store_true", help="do not save the per-episode .npz logs")
    ap.add_argument("--out", default="runs/eval", help="output folder")


def main(args: argparse.Namespace) -> int:
    """Run ``quav eval`` with parsed arguments."""
    ev = evaluate(policies_from(args.policies), scenario=args.scenario,
                  seeds=args.seed_list if args.seed_list else args.seeds, env_kwargs=env_kwargs_from(args),
                  options=json.loads(args.options_json) if args.options_json else None, reference=args.reference,
                  out=args.out, jobs=args.jobs, backend=args.backend, ray_address=args.ray_address,
                  n_boot=args.n_boot, boot_seed=args.boot_seed,
                  att_ref_key="euler_ref_raw" if args.att_ref == "raw" else "euler_ref",
                  save_logs=not args.no_logs, progress=not args.no_progress, batch_size=args.batch_size)
    print(ev.markdown.split("## Per metric")[0])
    print(f"{len(ev.rows)} episodes in {ev.wall_s:.1f} s; wrote {ev.out}/episodes.csv, summary.md, summary.csv"
          + (", episodes/*/*.npz" if not args.no_logs else ""))
    return 0


if __name__ == "__main__":
    # Through the CLI, so that worker processes see the classes of ``agents.evaluate``, not of ``__main__``.
    from agents.cli import main as _cli_main

    raise SystemExit(_cli_main(["eval", *sys.argv[1:]]))
