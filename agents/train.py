"""Train an SB3 agent (from scratch or as a residual on a book controller), save a run folder, evaluate it.

``python train.py train --algo sac --prior st-smc --timesteps 20000`` (or ``quav train ...``) runs
:func:`train` with a :class:`TrainArgs`; every option of the command line (:mod:`agents.cli`) is a field of that
dataclass and its help text is the field's docstring. ``--seeds 0-4`` trains one run per seed
(:func:`train_seeds`), one after the other or as Ray tasks (``--backend ray``).

Run folder (``--out``, default ``runs/train/<algo>-<prior or scratch>-seed<seed>``)::

    model.zip            the trained SB3 model (written when training ends, not after a signal)
    vecnormalize.pkl     observation statistics (when the config normalises; evaluation loads them)
    config.yml           resolved configuration: these arguments (level, history, asymmetric included), the
                         hyperparameters as used, the residual scale in use, versions; never rewritten by --resume
    monitor/monitor.csv  training episodes of all sub-envs (return r, length l, wall time t, termination);
                         a resumed run first renames the earlier part to monitor/monitor.until-<steps>.csv
    checkpoints/         the latest checkpoint (agents.checkpoint): model.zip, vecnormalize.pkl, optionally
                         replay_buffer.pkl, checkpoint.json; every --checkpoint-every steps, on SIGINT/SIGTERM
                         and at the end (unless --checkpoint-every 0)
    snapshots/<steps>/   model.zip (+ vecnormalize.pkl) every --snapshot-every steps, for learning curves
    timing.json          wall times and steps/s of training and evaluation
    eval/                agents.evaluate output: episodes.csv, summary.md, summary.csv, benchmark.md, logs
    summary.md           headline (agent against its prior or the first baseline) + the evaluation overview
    result.json          the headline numbers
    tb/                  SB3's TensorBoard logs, with ``--tensorboard``

What the agent sees and does: ``--level wrench|acceleration`` (docs/controllers.md#residual-levels; the scale
defaults to the level's, :data:`agents.residual.DEFAULT_SCALES`), ``--history K`` and ``--asymmetric``
(docs/tasks.md#what-the-agent-sees). The training stack is :func:`agents.envs.make_vec_env`'s; evaluation
rebuilds the same observation in front of the model (:func:`agents.evaluate.agent_spec`).

Stopping and resuming: SIGINT/SIGTERM during training end ``learn`` at the next step
(:class:`agents.checkpoint.StopOnSignal`), write the checkpoint, print how to resume and skip the evaluation (the
command line exits with 130 / 143). ``python train.py train --resume RUN`` reads ``RUN/config.yml``, rebuilds the
env stack and the model from the checkpoint and continues to the same total step count; an option given with it
that contradicts the saved config is an error naming the option. With PPO the rollout in progress at the signal is
dropped (its steps still count), so a resumed run is a continuation, not a bit-exact replay.

The evaluation flies the trained agent, its prior and a few baselines on the same
:data:`~agents.seeds.EVAL_SEEDS` (disjoint from the training seeds), so "residual minus prior" is a paired
difference with a bootstrap confidence interval. A residual agent is evaluated through
:class:`agents.residual.ResidualPolicy`, which rebuilds its wrapper's observation around the plain env.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib.util
import inspect
import itertools
import json
import math
import pathlib
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import yaml

import baselines
from agents import algos, checkpoint, envs
from agents.algos import check_algo
from agents.evaluate import EvalConfig, Evaluation, agent_spec, evaluate, init_ray, single_threaded
from agents.residual import DEFAULT_SCALES, LEVELS, check_clock_cap, check_prior_level
from agents.runio import fmt, plain, progress_enabled, versions
from agents.seeds import check_train_seed
from quav_gym import scenarios

#: Baselines evaluated beside every trained agent (and its prior) unless told otherwise.
DEFAULT_BASELINES: tuple[str, ...] = ("st-smc", "st-pid-ismc")
#: On-policy algorithms (no replay buffer to checkpoint).
ON_POLICY = ("ppo",)
#: Exit codes of a run stopped by a signal (128 + the signal number, what a shell reports).
SIGNAL_EXIT_CODES = {"SIGINT": 130, "SIGTERM": 143}


@dataclass
class TrainArgs:
    """Everything a training run depends on (the command line maps one option to each field)."""

    algo: str = "sac"
    """Algorithm: ppo, sac, td3 (SB3) or tqc, crossq (sb3-contrib); hyperparameters from
    agents/hyperparams/<algo>.yaml."""
    prior: str | None = None
    """Registry id of the controller the agent corrects (residual RL); None trains from scratch."""
    level: str = "wrench"
    """Residual level: wrench (added to the prior's normalised action) or acceleration (added to its virtual
    acceleration; needs a prior that supports it, docs/controllers.md#residual-levels)."""
    residual_scale: float | None = None
    """Largest residual per entry: normalised action units at the wrench level, m/s^2 at the acceleration level;
    None: the level's default (agents.residual.DEFAULT_SCALES: 0.2 and 2.0 m/s^2)."""
    history: int | None = None
    """History length k: the agent sees its last k observations and actions (docs/tasks.md#what-the-agent-sees);
    None: the current observation only."""
    asymmetric: bool = False
    """Asymmetric actor-critic: the critic also sees the true wind and plant parameters, the actor does not
    (ppo, sac, td3, tqc, crossq; docs/tasks.md#what-the-agent-sees)."""
    observe_prior: bool = True
    """Append the prior's action, symlog internal state and clock to the agent's observation."""
    clock_cap_s: float | None = None
    """Where the prior's clock in the observation stops [s] (e.g. the training episode_s when it is shorter than
    the task's, docs/tasks.md#what-the-agent-sees); None: it does not stop."""
    prior_config: dict[str, Any] = field(default_factory=dict)
    """Constructor options of the prior (e.g. {"gains": "book"}); default: ControllerPolicy's."""
    total_timesteps: int | None = None
    """Environment steps to train for; None uses the YAML's n_timesteps."""
    n_envs: int | None = None
    """Number of training sub-envs (one batched vector env, agents.vec); None uses the YAML's n_envs."""
    seed: int = 0
    """The run's one seed: torch, SB3, action sampling, and env resets seed..seed+n_envs-1 (in 0..9999)."""
    scenario: str = "default"
    """Scenario of training and evaluation (see `quav scenarios`)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Further gym.make keywords of training and evaluation (e.g. {"episode_s": 5.0})."""
    hyperparams: dict[str, Any] = field(default_factory=dict)
    """Overrides of the YAML hyperparameters (e.g. {"learning_rate": 1e-4}); policy_kwargs merge key by key."""
    hyperparams_file: str | None = None
    """YAML file to read instead of agents/hyperparams/<algo>.yaml."""
    eval_seeds: int = 5
    """Evaluation episodes per policy: the first n of agents.seeds.EVAL_SEEDS (0: no evaluation)."""
    baselines: tuple[str, ...] = DEFAULT_BASELINES
    """Registry controllers evaluated beside the agent and its prior."""
    out: str | None = None
    """Run folder; None: runs/train/<algo>-<prior or scratch>-seed<seed>."""
    eval_jobs: int = 1
    """Worker processes of the evaluation (results do not depend on it)."""
    save_eval_logs: bool = True
    """Write one .npz log per evaluation episode (for agents.report figures)."""
    verbose: int = 0
    """SB3 verbosity (0 silent, 1 tables)."""
    progress: bool = True
    """Progress bars of training and evaluation (drawn only on a terminal, never with CI=true)."""
    tensorboard: bool = False
    """Write SB3's TensorBoard logs under <run folder>/tb/ (view with `tensorboard --logdir <run folder>/tb`)."""
    checkpoint_every: int = 100_000
    """Env steps (all sub-envs) between checkpoints in <run folder>/checkpoints/; 0: none periodic (a caught
    SIGINT/SIGTERM still writes one)."""
    save_replay_buffer: bool = False
    """Also checkpoint the replay buffer (off-policy algorithms only; it can be large), so a resumed run continues
    with it instead of an empty one."""
    snapshot_every: int | None = None
    """Env steps between model snapshots in <run folder>/snapshots/<steps>/ (for learning curves); None or 0: none."""
    resume: str | None = None
    """Run folder to resume from its checkpoint: same config, continued to the same total step count."""

    def validate(self) -> TrainArgs:
        """Check every field (ValueError/TypeError with the reason); returns self for chaining."""
        self.algo = check_algo(self.algo)
        if self.prior is not None and self.prior not in baselines.REGISTRY:
            baselines.make(self.prior)  # raises ValueError with suggestions
        for name in self.baselines:
            if name not in baselines.REGISTRY:
                baselines.make(name)
        if self.level not in LEVELS:
            raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {self.level!r}")
        if self.level != "wrench":
            if self.prior is None:
                raise ValueError(f"level {self.level!r} needs a prior (--prior): from scratch the agent acts on the "
                                 "wrench")
            check_prior_level(baselines.REGISTRY[self.prior], self.level)  # names the level and the controller
        if self.residual_scale is not None and not (
                isinstance(self.residual_scale, (int, float)) and not isinstance(self.residual_scale, bool)
                and math.isfinite(self.residual_scale) and self.residual_scale > 0):
            raise ValueError(f"residual_scale must be a positive number (or None: the level's default), "
                             f"got {self.residual_scale!r}")
        if self.history is not None:
            from agents.history import check_history  # imports SB3: only when a history is asked for

            self.history = check_history(self.history)
        if self.clock_cap_s is not None and self.prior is None:
            raise ValueError("clock_cap_s caps the prior's clock in a residual agent's observation: it needs a prior "
                             "(--prior)")
        self.clock_cap_s = check_clock_cap(self.clock_cap_s, self.observe_prior)
        if not isinstance(self.asymmetric, bool):
            raise TypeError(f"asymmetric must be a bool, got {self.asymmetric!r}")
        if self.asymmetric:
            from agents.asymmetric import check_asymmetric  # imports SB3 and sb3-contrib

            check_asymmetric(self.algo)
        for name in ("checkpoint_every", "snapshot_every"):
            v = getattr(self, name)
            if v is None and name == "snapshot_every":
                continue
            if isinstance(v, bool) or not (isinstance(v, int) and v >= 0):
                raise ValueError(f"{name} must be an integer number of env steps >= 0 (0: off), got {v!r}")
        if not isinstance(self.save_replay_buffer, bool):
            raise TypeError(f"save_replay_buffer must be a bool, got {self.save_replay_buffer!r}")
        if self.save_replay_buffer and self.algo in ON_POLICY:
            raise ValueError(f"save_replay_buffer: {self.algo} is on-policy and has no replay buffer "
                             f"(off-policy: {', '.join(a for a in algos.ALGOS if a not in ON_POLICY)})")
        if self.resume is not None:
            if not isinstance(self.resume, str) or not self.resume:
                raise TypeError(f"resume must be a run folder path, got {self.resume!r}")
            if self.out is not None and pathlib.Path(self.out) != pathlib.Path(self.resume):
                raise ValueError(f"resume: the run continues in its own folder {self.resume}, not --out {self.out}")
        if self.total_timesteps is not None and not (isinstance(self.total_timesteps, int)
                                                     and self.total_timesteps >= 1):
            raise ValueError(f"total_timesteps must be an integer >= 1, got {self.total_timesteps!r}")
        if self.n_envs is not None and not (isinstance(self.n_envs, int) and self.n_envs >= 1):
            raise ValueError(f"n_envs must be an integer >= 1, got {self.n_envs!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise TypeError(f"seed must be an int, got {self.seed!r}")
        check_train_seed(self.seed, self.n_envs or 1)
        scenarios.get(self.scenario)
        for name in ("env_kwargs", "hyperparams", "prior_config"):
            if not isinstance(getattr(self, name), dict):
                raise TypeError(f"{name} must be a dict, got {getattr(self, name)!r}")
        if "scenario" in self.env_kwargs:
            raise ValueError("give the scenario as TrainArgs.scenario, not inside env_kwargs")
        if not (isinstance(self.eval_seeds, int) and 0 <= self.eval_seeds <= 1000):
            raise ValueError(f"eval_seeds must be an integer in 0..1000, got {self.eval_seeds!r}")
        if self.tensorboard and importlib.util.find_spec("tensorboard") is None:
            raise ValueError("tensorboard logs need the tensorboard package: pip install -e '.[train]'")
        if not (isinstance(self.eval_jobs, int) and self.eval_jobs >= 1):
            raise ValueError(f"eval_jobs must be an integer >= 1, got {self.eval_jobs!r}")
        self.baselines = tuple(self.baselines)
        return self

    @property
    def run_name(self) -> str:
        """``<algo>-<prior or scratch>-seed<seed>``."""
        return f"{self.algo}-{self.prior or 'scratch'}-seed{self.seed}"

    @property
    def agent_name(self) -> str:
        """Label of the trained agent in the evaluation tables: ``sac+st-smc`` or ``sac``."""
        return f"{self.algo}+{self.prior}" if self.prior else self.algo

    def run_dir(self) -> pathlib.Path:
        """The run folder (the resumed one with ``resume``)."""
        if self.resume:
            return pathlib.Path(self.resume)
        return pathlib.Path(self.out) if self.out else pathlib.Path("runs") / "train" / self.run_name

    @property
    def scale(self) -> float:
        """The residual scale in use: ``residual_scale``, or the level's default."""
        return float(self.residual_scale) if self.residual_scale is not None else DEFAULT_SCALES[self.level]


@dataclass
class TrainResult:
    """What :func:`train` produced.

    Attributes:
        run_dir: The run folder.
        model_path: ``run_dir / "model.zip"``.
        config: The resolved configuration (as in ``config.yml``).
        timing: Wall times [s] and training steps/s (as in ``timing.json``).
        evaluation: The :class:`agents.evaluate.Evaluation`, or None with ``eval_seeds = 0``.
        headline: Agent against its reference (prior, else the first baseline): RMSE means and paired difference.
        stopped_by: ``"SIGINT"`` / ``"SIGTERM"`` when a signal stopped training (checkpoint written, no model.zip
            of this run's end, no evaluation); None for a finished run.
    """

    run_dir: pathlib.Path
    model_path: pathlib.Path
    config: dict[str, Any]
    timing: dict[str, float]
    evaluation: Any = None
    headline: dict[str, Any] = field(default_factory=dict)
    stopped_by: str | None = None


def train(args: TrainArgs, callbacks: Sequence[Any] = ()) -> TrainResult:
    """Train, save the run folder, and evaluate the agent beside its prior and baselines (module docstring).

    One torch thread, one seed: ``set_random_seed(seed)`` (Python, NumPy's legacy global generator that SB3
    itself uses, torch) before anything is built, then SB3 seeds the model, its action space and the envs'
    first resets from the same integer.

    With ``args.resume`` the run folder's ``config.yml`` is the configuration (left unchanged), the model, its
    normalisation statistics (and replay buffer) come from its checkpoint (:func:`agents.checkpoint.load_checkpoint`)
    on a freshly built env stack, and ``learn`` continues to the saved total step count. A resumed run does not
    replay the random streams of an uninterrupted one (the envs restart from their seeds; an on-policy rollout in
    progress at the signal is lost), so it is a continuation, not a bit-exact copy.

    SIGINT/SIGTERM during ``learn`` (:class:`agents.checkpoint.StopOnSignal`) end it at the next step; then the
    final checkpoint is written, one line says how to resume, evaluation is skipped and the result has
    ``stopped_by`` set (the command line exits with :data:`SIGNAL_EXIT_CODES`).

    Args:
        args: The run's arguments (validated here).
        callbacks: Further SB3 callbacks of ``learn`` (e.g. a test's), after the project's own.
    """
    import stable_baselines3
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.utils import set_random_seed

    args.validate()
    run_dir = args.run_dir()
    if args.resume:
        config = read_run_config(run_dir)
        index = checkpoint.read_checkpoint(run_dir)  # FileNotFoundError naming what is missing, before any build
        monitor_csv = run_dir / "monitor" / "monitor.csv"
        if monitor_csv.is_file():  # VecMonitor rewrites its file: keep the episodes before the checkpoint
            monitor_csv.rename(monitor_csv.with_name(f"monitor.until-{int(index['num_timesteps'])}.csv"))
        hp, n_envs, total = config["hyperparams"], int(config["n_envs"]), int(config["total_timesteps"])
        env_kwargs = dict(config["env_kwargs"])
    else:
        hp = algos.read_hyperparams(args.algo, envs.ENV_ID, args.hyperparams_file, args.hyperparams)
        if hp.get("env_kwargs"):
            raise ValueError(f"the {envs.ENV_ID} entry sets env_kwargs {hp['env_kwargs']!r}: that key is read by "
                             "rl-zoo3 only; give env options as TrainArgs.env_kwargs (--env-json) and the prior as "
                             "--prior")
        n_envs = int(args.n_envs or hp.get("n_envs", 1))
        check_train_seed(args.seed, n_envs)
        total = int(args.total_timesteps or hp.get("n_timesteps", 100_000))
        env_kwargs = {"scenario": args.scenario, **args.env_kwargs}
    normalize = hp.get("normalize", False)
    gamma = float(hp.get("gamma", 0.99))

    torch.set_num_threads(1)
    set_random_seed(args.seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    if not args.resume:
        config = {
            "args": plain(dataclasses.asdict(args)),
            "env_id": envs.ENV_ID,
            "env_kwargs": plain(env_kwargs),
            "level": args.level,
            "residual_scale": args.scale if args.prior else None,
            "history": args.history,
            "asymmetric": args.asymmetric,
            "n_envs": n_envs,
            "total_timesteps": total,
            "hyperparams": plain(hp),
            "hyperparams_file": str(args.hyperparams_file or algos.hyperparams_path(args.algo)),
            "versions": {"python": sys.version.split()[0], "torch": torch.__version__,
                         "stable_baselines3": stable_baselines3.__version__, **versions()},
            "command": " ".join(sys.argv),
        }
        (run_dir / "config.yml").write_text(yaml.safe_dump(plain(config), sort_keys=False))

    venv = envs.make_vec_env(envs.ENV_ID, n_envs, args.seed, args.prior, args.scale, env_kwargs,
                             run_dir / "monitor", normalize, gamma, args.observe_prior, args.prior_config or None,
                             level=args.level, history=args.history, asymmetric=args.asymmetric,
                             clock_cap_s=args.clock_cap_s)
    tb_dir = run_dir / "tb" if args.tensorboard else None
    if args.resume:
        model = checkpoint.load_checkpoint(run_dir, algos.algo_class(args.algo), venv)
        if tb_dir is not None:
            model.tensorboard_log = str(tb_dir)
    else:
        model = algos.make_model(args.algo, venv, hp, args.seed, verbose=args.verbose,
                                 tensorboard_log=str(tb_dir) if tb_dir is not None else None,
                                 asymmetric=args.asymmetric)
    start_steps = int(model.num_timesteps)
    # SB3's own bar (tqdm + rich) on a terminal; in a log file a line every 10 % instead of a redrawn bar.
    bar = progress_enabled(args.progress) and importlib.util.find_spec("rich") is not None
    stop = checkpoint.StopOnSignal()
    chain = [_progress_callback(total, args.progress and not bar),
             checkpoint.checkpoint_callback(run_dir, args.checkpoint_every, stop, args.save_replay_buffer)]
    if args.snapshot_every:
        chain.append(checkpoint.snapshot_callback(run_dir, args.snapshot_every))
    chain.extend(callbacks)
    t0 = time.perf_counter()
    with stop:
        if total > start_steps:
            # SB3 adds num_timesteps to the budget when it does not reset the count: the run ends at `total`.
            model.learn(total_timesteps=total - start_steps, callback=CallbackList(chain), progress_bar=bar,
                        tb_log_name=args.run_name, reset_num_timesteps=not args.resume)
        if stop.requested:  # still inside the handlers: a second signal while saving raises KeyboardInterrupt
            checkpoint.save_checkpoint(model, run_dir, args.save_replay_buffer, reason=f"signal {stop.requested}")
    train_s = time.perf_counter() - t0
    if stop.requested:
        venv.close()
        print(f"stopped by {stop.requested} at {model.num_timesteps}/{total} steps; checkpoint in "
              f"{checkpoint.checkpoint_dir(run_dir)}; resume with: python train.py train --resume {run_dir}",
              flush=True)
        return TrainResult(run_dir, run_dir / "model.zip", config,
                           {"train_s": train_s, "train_steps": float(model.num_timesteps)},
                           stopped_by=stop.requested)
    if args.checkpoint_every:
        checkpoint.save_checkpoint(model, run_dir, args.save_replay_buffer, reason="final")
    model_path = run_dir / "model.zip"
    model.save(model_path)
    vecnorm_path = run_dir / "vecnormalize.pkl"
    if hasattr(venv, "obs_rms"):  # VecNormalize
        venv.save(str(vecnorm_path))
    elif vecnorm_path.exists():
        vecnorm_path.unlink()  # a stale file from an earlier run in the same folder would be loaded by evaluation
    venv.close()
    steps = model.num_timesteps - start_steps
    timing: dict[str, float] = {"train_s": train_s, "train_steps": float(model.num_timesteps),
                                "train_steps_per_s": steps / train_s if train_s > 0 else math.nan}
    if args.progress:
        print(f"trained {steps} steps in {train_s:.1f} s ({timing['train_steps_per_s']:.0f} steps/s); "
              f"saved {model_path}", flush=True)

    result = TrainResult(run_dir, model_path, config, timing)
    if args.eval_seeds > 0:
        t1 = time.perf_counter()
        result.evaluation, result.headline = _evaluate(args, model_path, env_kwargs,
                                                       vecnorm_path if vecnorm_path.exists() else None)
        timing["eval_s"] = time.perf_counter() - t1
    timing["total_s"] = timing["train_s"] + timing.get("eval_s", 0.0)
    (run_dir / "timing.json").write_text(json.dumps(timing, indent=2))
    if result.evaluation is not None:
        (run_dir / "result.json").write_text(json.dumps(result.headline, indent=2))
        (run_dir / "summary.md").write_text(_summary_md(args, result))
    return result


#: Fields of :class:`TrainArgs` that may differ from the saved config on ``--resume`` (they change neither the
#: model nor the evaluation's numbers: output, and how often the run is saved).
RESUME_FREE = ("resume", "progress", "verbose", "eval_jobs", "save_eval_logs", "tensorboard", "checkpoint_every",
               "snapshot_every", "save_replay_buffer")


def read_run_config(run_dir: str | pathlib.Path) -> dict[str, Any]:
    """The ``config.yml`` of a run folder.

    Raises:
        FileNotFoundError: The folder or its ``config.yml`` is missing (naming the file).
    """
    path = pathlib.Path(run_dir) / "config.yml"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: {pathlib.Path(run_dir)} is not a training run folder")
    config: dict[str, Any] = yaml.safe_load(path.read_text())
    if not isinstance(config, dict) or not isinstance(config.get("args"), dict):
        raise ValueError(f"{path} has no 'args' mapping: not written by python train.py train")
    return config


def resume_args(run_dir: str | pathlib.Path, **given: Any) -> TrainArgs:
    """The :class:`TrainArgs` of the run in ``run_dir`` (its ``config.yml``), to continue it with :func:`train`.

    Args:
        run_dir: The run folder.
        **given: Fields the caller sets explicitly (e.g. from command-line flags); those of :data:`RESUME_FREE`
            replace the saved ones, any other must equal the saved value.

    Raises:
        FileNotFoundError: No ``config.yml``.
        ValueError: A given field conflicts with the saved configuration (naming the field), or an unknown field.
    """
    saved = read_run_config(run_dir)["args"]
    names = {f.name for f in dataclasses.fields(TrainArgs)}
    fields = {k: v for k, v in saved.items() if k in names}
    for k, v in given.items():
        if k not in names:
            raise ValueError(f"resume: unknown TrainArgs field {k!r}")
        if k in RESUME_FREE:
            fields[k] = v
        elif plain(v) != plain(fields.get(k)):
            raise ValueError(f"resume: {k} = {v!r} conflicts with the saved run's {fields.get(k)!r} "
                             f"({pathlib.Path(run_dir) / 'config.yml'}); drop it to continue the run as configured")
    fields["resume"] = str(run_dir)
    fields["out"] = None  # the run continues where it is (its folder may have moved since)
    fields["baselines"] = tuple(fields.get("baselines") or ())
    return TrainArgs(**fields).validate()


#: Backends of :func:`train_seeds`.
TRAIN_BACKENDS = ("serial", "ray")


def seed_args(args: TrainArgs, seeds: Sequence[int]) -> list[TrainArgs]:
    """One :class:`TrainArgs` per seed: ``args`` with that seed, each run in its own folder.

    The folder is the default ``runs/train/<algo>-<prior>-seed<seed>``, or ``<out>/<algo>-<prior>-seed<seed>``
    when ``args.out`` is set and there are several seeds (one seed keeps ``args.out`` itself, as a single run).

    Raises:
        ValueError: No seeds, a repeated seed, or a seed outside the training range.
    """
    seed_list = list(seeds)
    if not seed_list:
        raise ValueError("no training seeds given")
    if len(set(seed_list)) != len(seed_list):
        raise ValueError(f"the training seeds repeat a seed: {seed_list}")
    out = []
    for s in seed_list:
        a = dataclasses.replace(args, seed=int(s))
        if args.out is not None and len(seed_list) > 1:
            a = dataclasses.replace(a, out=str(pathlib.Path(args.out) / a.run_name))
        out.append(a.validate())
    return out


def train_seeds(args: TrainArgs, seeds: Sequence[int], backend: str = "serial",
                ray_address: str | None = None) -> list[TrainResult]:
    """Train one run per seed (:func:`seed_args`), one after the other or as parallel Ray tasks.

    Each run is exactly :func:`train` of its arguments (one torch thread, its own seed), so the two backends give
    the same models and evaluations. With ``"ray"`` each run is a Ray task of one CPU on the Ray that is running,
    the cluster at ``ray_address`` (or ``RAY_ADDRESS``), or a new local Ray; every node needs the project
    installed (``pip install -e '.[distributed]'``) and the run folders are written on the node that trains, so
    give ``--out`` a shared file system on a cluster.

    Returns:
        The results in the order of ``seeds``.
    """
    runs = seed_args(args, seeds)
    if backend == "serial":
        results = []
        for a in runs:
            results.append(train(a))
            if results[-1].stopped_by:  # a signal stops the whole fan-out, not only the run it reached
                break
        return results
    if backend != "ray":
        raise ValueError(f"unknown training backend {backend!r}; known: {', '.join(TRAIN_BACKENDS)}")
    ray = init_ray(ray_address)
    remote = ray.remote(num_cpus=1)(_train_one_thread)
    return list(ray.get([remote.remote(a) for a in runs]))


def _train_one_thread(args: TrainArgs) -> TrainResult:
    """:func:`train` with the engine on one numba thread (a Ray task holds one CPU).

    Several processes with numba's default of one thread per core oversubscribe the machine (about 8x slower,
    measured with five processes on two cores). The results do not depend on the thread count (each vehicle is
    computed alone).
    """
    with single_threaded():
        return train(args)


def _evaluate(args: TrainArgs, model_path: pathlib.Path, env_kwargs: dict[str, Any],
              vecnormalize: pathlib.Path | None) -> tuple[Evaluation, dict[str, Any]]:
    agent = agent_spec(args.agent_name, model_path, args.algo, args.prior, args.scale, args.observe_prior,
                       args.prior_config, env_kwargs, vecnormalize, level=args.level, history=args.history,
                       asymmetric=args.asymmetric, clock_cap_s=args.clock_cap_s)
    others = [b for b in ([args.prior] if args.prior else []) + list(args.baselines) if b is not None]
    others = list(dict.fromkeys(others))  # the prior once, even when it is also a baseline
    reference = args.prior if args.prior else (others[0] if others else None)
    scenario_kwargs = {k: v for k, v in env_kwargs.items() if k != "scenario"}
    ev = evaluate([agent, *others], EvalConfig(
        scenario=args.scenario, seeds=args.eval_seeds, env_kwargs=scenario_kwargs, reference=reference,
        out=args.run_dir() / "eval", jobs=args.eval_jobs, save_logs=args.save_eval_logs, progress=args.progress,
        title=f"{args.agent_name} ({args.run_name}) on `{args.scenario}`"))
    headline: dict[str, Any] = {"agent": args.agent_name, "reference": reference, "seeds": ev.seeds}
    for key, name in (("agent", args.agent_name), ("reference", reference)):
        if name is None:
            continue
        for metric in ("rmse_3d", "crashed", "return"):
            s = ev.stat(name, metric)
            headline[f"{key}_{metric}"] = s["mean"]
            headline[f"{key}_{metric}_ci"] = [s["mean_lo"], s["mean_hi"]]
    if reference is not None:
        for metric in ("rmse_3d", "crashed", "return"):
            s = ev.stat(args.agent_name, metric)
            headline[f"diff_{metric}"] = s["diff_mean"]
            headline[f"diff_{metric}_ci"] = [s["diff_lo"], s["diff_hi"]]
        headline["wins_rmse"] = ev.stat(args.agent_name, "rmse_3d")["wins"]
    return ev, headline


def _summary_md(args: TrainArgs, result: TrainResult) -> str:
    h, t = result.headline, result.timing
    lines = [f"# {args.run_name}", "",
             f"{args.agent_name} trained {int(t['train_steps'])} steps on `{args.scenario}` "
             f"{json.dumps(args.env_kwargs)} in {t['train_s']:.0f} s ({t['train_steps_per_s']:.0f} steps/s), "
             f"seed {args.seed}; evaluated on {len(h['seeds'])} seeds {h['seeds'][0]}..{h['seeds'][-1]}.", ""]
    if h.get("reference") is not None:
        lo, hi = h["diff_rmse_3d_ci"]
        lines += [f"RMSE 3-D: agent {fmt(h['agent_rmse_3d'])} m, `{h['reference']}` {fmt(h['reference_rmse_3d'])} m; "
                  f"paired difference agent - reference {fmt(h['diff_rmse_3d'])} m [95 % CI {fmt(lo)}, {fmt(hi)}], "
                  f"agent lower on {int(h['wins_rmse'])}/{len(h['seeds'])} seeds.", ""]
    md = result.evaluation.markdown.split("## Per metric")[0]
    return "\n".join(lines) + "\n" + md


def _progress_callback(total: int, enabled: bool) -> Any:
    """An SB3 callback printing steps, steps/s and the recent episodes every 10 % (SB3 imported lazily)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.every = max(1, total // 10)
            self.next = self.every
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if enabled and self.num_timesteps >= self.next:
                self.next += self.every
                eps = list(self.model.ep_info_buffer or [])[-10:]
                rate = self.num_timesteps / max(time.perf_counter() - self.t0, 1e-9)
                txt = ""
                if eps:
                    ret = sum(e["r"] for e in eps) / len(eps)
                    crash = sum(1 for e in eps if e.get("termination")) / len(eps)
                    txt = f", last {len(eps)} episodes: return {ret:.1f}, crash rate {crash:.1f}"
                print(f"  {self.num_timesteps}/{total} steps, {rate:.0f} steps/s{txt}", flush=True)
            return True

    return Progress()






# ------------------------------------------------------------------------------------------------- CLI


def field_docs(cls: type = TrainArgs) -> dict[str, str]:
    """The docstring under each field of a dataclass (CleanRL style), read from its source with ``ast``."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in itertools.pairwise(body):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
            docs[node.target.id] = nxt.value.value
    return docs






