"""``quav`` / ``python train.py`` / ``python -m agents``: the project's command line (every argparse definition).

Subcommands:

* ``fly``: fly registry controllers in a scenario, write per-episode metrics (JSON + Markdown), the episode
  logs (``.npz``) and a figure per controller.
* ``scenarios``: list the scenario ids.
* ``bench``: the throughput benchmark of :mod:`quav_gym.bench`; ``--training`` adds the prior's cost and the
  PPO training throughput (:mod:`agents.bench`).
* ``eval``: paired evaluation of policies on the fixed evaluation seeds (:mod:`agents.evaluate`).
* ``report``: figures and report of an evaluation folder, or ``--book``: the book-reproduction tables
  (:mod:`agents.report`).
* ``sweep``: robustness sweep over wind, turbulence and mass/inertia (:mod:`agents.sweep`).
* ``tune``: an Optuna study of a controller's gains on training seeds (:mod:`agents.tune`).
* ``search``: an Optuna search of an agent's hyperparameters, pruned on validation RMSE (:mod:`agents.search`).
* ``train``: train an SB3 agent from scratch or as a residual on a controller, save a run folder and evaluate
  it against its prior and baselines (:mod:`agents.train`); ``--seeds 0-4`` trains one run per seed, serially
  or as Ray tasks.

Each option shared by several subcommands is defined once, by one ``_add_*`` function below. A mistake on the
command line is reported as one line on stderr (``train.py: error: --policies: no model at ...``) with exit
code 2, before anything runs: the commands check their options first (:class:`UserError`), and only those
checks are turned into that form, so an error while running keeps its traceback. Nothing imports this module;
it imports every other one.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import pathlib
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, NoReturn

import gymnasium as gym
import numpy as np

import baselines
from agents import algos, ars, checkpoint, envs, search, tune
from agents import bench as agents_bench
from agents.evaluate import BACKENDS, BATCH_SIZE, EvalConfig, as_spec, check_specs, evaluate, single_threaded
from agents.policies import ControllerPolicy
from agents.report import book_report, book_table_keys, metrics_markdown, plot_episode, report
from agents.residual import LEVELS
from agents.rollout import rollout
from agents.runio import plain, progress_enabled
from agents.seeds import check_train_seed, parse_seed_spec, resolve_seeds
from agents.sweep import SweepGrid, sweep
from agents.train import (
    RESUME_FREE,
    SIGNAL_EXIT_CODES,
    TRAIN_BACKENDS,
    TrainArgs,
    field_docs,
    read_run_config,
    resume_args,
    train_seeds,
)
from quav_gym import bench as env_bench
from quav_gym import metrics, scenarios

#: Metrics shown in the ``fly`` table.
FLY_KEYS = ["rmse_3d", "rmse_start", "rmse_settled", "max_err_3d", "rmse_x", "rmse_y", "rmse_z", "att_rmse", "tv_u2",
            "tv_u3", "tv_u4", "sat_frac", "crashed", "duration"]


class UserError(Exception):
    """A mistake in the command line, found before anything runs: one line on stderr and exit code 2."""


@contextlib.contextmanager
def _flag(name: str) -> Iterator[None]:
    """Turn the validation errors of the block into a :class:`UserError` that names the option ``name``.

    Only the checks of the options run inside such a block, so a ValueError of a bug while running is not
    mistaken for a user's mistake.
    """
    try:
        yield
    except (ValueError, TypeError, FileNotFoundError, KeyError) as exc:
        text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
        own = name.lstrip("-").replace("-", "_") + ": "
        raise UserError(f"{name}: {text.removeprefix(own)}") from exc


#: EvalConfig / TuneConfig fields whose option is not ``--<field with dashes>``.
_FIELD_FLAGS = {"env_kwargs": "--env-json", "options": "--options-json", "att_ref_key": "--att-ref",
                "n_trials": "--trials", "n_jobs": "--jobs", "study_name": "--study", "run_dir": "--out",
                "pruning": "--no-pruning", "val_seeds": "--val-seeds", "prior_config": "--prior-json"}


@contextlib.contextmanager
def _config_flag() -> Iterator[None]:
    """As :func:`_flag`, naming the option of the config field the error message starts with."""
    try:
        yield
    except (ValueError, TypeError, FileNotFoundError, KeyError) as exc:
        text = str(exc)
        first = text.split(" ", 1)[0].rstrip(":")
        name = _FIELD_FLAGS.get(first, "--" + first.replace("_", "-") if first.isidentifier() else "options")
        raise UserError(f"{name}: {text.removeprefix(first + ': ')}") from exc


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (``prog: error: ...``, exit code 2), without the usage block."""

    def error(self, message: str) -> NoReturn:
        """Print ``prog: error: message`` (and where to find help) and exit with code 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# ----------------------------------------------------------------------------------------- value types


def _int_at_least(text: str, low: int, what: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if v < low:
        raise argparse.ArgumentTypeError(f"must be {what}, got {v}")
    return v


def _positive_int(text: str) -> int:
    return _int_at_least(text, 1, "a positive integer")


def _nonneg_int(text: str) -> int:
    return _int_at_least(text, 0, "an integer >= 0")


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text}")
    return v


def _seed_spec(text: str) -> int | list[int]:
    try:
        return parse_seed_spec(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _json_object(text: str) -> dict[str, Any]:
    try:
        v = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON ({exc.msg} at character {exc.pos}): {text!r}") from None
    if not isinstance(v, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object like '{{\"episode_s\": 5}}', got {text!r}")
    return v


# ------------------------------------------------------------------------- options shared by subcommands


def _add_prior_json(p: argparse.ArgumentParser, help_text: str) -> None:
    p.add_argument("--prior-json", type=_json_object, default=None, help=help_text)


def _add_scenario(p: argparse.ArgumentParser, help_text: str = "scenario id (see `quav scenarios`)") -> None:
    p.add_argument("--scenario", default="default", help=help_text)


def _add_episode_s(p: argparse.ArgumentParser, help_text: str = "episode length override [s]") -> None:
    p.add_argument("--episode-s", type=_positive_float, default=None, help=help_text)


def _add_resume(p: argparse.ArgumentParser, help_text: str) -> None:
    p.add_argument("--resume", default=None, metavar="RUN", help=help_text)


def _add_seed(p: argparse.ArgumentParser, default: int | None, help_text: str) -> None:
    p.add_argument("--seed", type=_nonneg_int, default=default, help=help_text)


def _add_env_overrides(p: argparse.ArgumentParser, env_json_help: str = "further gym.make keywords") -> None:
    """Env keywords on top of the scenario: ``--episode-s``, ``--ctrl-dt``, ``--preset``, ``--env-json``."""
    _add_episode_s(p)
    p.add_argument("--ctrl-dt", type=_positive_float, default=None, help="control period override [s]")
    p.add_argument("--preset", choices=["book", "realistic"], default=None, help="plant preset override")
    p.add_argument("--env-json", type=_json_object, default=None, help=env_json_help + ", as a JSON object")


def _add_policies(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policies", nargs="+", required=True,
                   help="registry ids ('all' for every one; '<id>@book', '@realistic' or '@tuned' picks a gain set, "
                        "'all@tuned' every id with it), '<algo>:<model.zip>', model paths or training run folders; "
                        "'label=...' names one")


def _add_seeds(p: argparse.ArgumentParser, default: int | None, help_text: str) -> None:
    p.add_argument("--seeds", type=_seed_spec, default=default, help=help_text)


def _add_seed_list(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed-list", type=int, nargs="+", default=None, help="explicit evaluation seeds")


def _add_jobs(p: argparse.ArgumentParser, name: str = "--jobs",
              help_text: str = "worker processes (results do not depend on it)") -> None:
    p.add_argument(name, type=_positive_int, default=1, help=help_text)


def _add_backend(p: argparse.ArgumentParser, choices: Sequence[str], default: str, help_text: str) -> None:
    p.add_argument("--backend", choices=list(choices), default=default, help=help_text)
    p.add_argument("--ray-address", default=None,
                   help="HOST:6379 of a running Ray cluster for --backend ray (default: RAY_ADDRESS, else a new "
                        "local Ray)")


def _add_batching(p: argparse.ArgumentParser) -> None:
    p.add_argument("--batch-size", type=_positive_int, default=BATCH_SIZE,
                   help="largest number of episodes of one policy flown together on the batched engine")


def _add_bootstrap(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n-boot", type=_positive_int, default=2000, help="bootstrap resamples")
    p.add_argument("--boot-seed", type=_nonneg_int, default=0, help="bootstrap seed")


def _add_progress(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress bar (there is none anyway when stderr is not a terminal or CI=true)")


def _add_out(p: argparse.ArgumentParser, default: str | None, help_text: str = "output folder") -> None:
    p.add_argument("--out", default=default, help=help_text)


def _add_eval_run(p: argparse.ArgumentParser, seeds: int) -> None:
    """The options of running an evaluation or a sweep: seeds, workers, backend, batches, bootstrap, progress."""
    _add_seeds(p, seeds, "evaluation seeds: a count N (the first N of EVAL_SEEDS), a range A-B or a list A,B,C")
    _add_seed_list(p)
    _add_jobs(p)
    _add_backend(p, BACKENDS, "local", "local: in-process (--jobs 1) or processes; serial; process; ray: Ray tasks "
                 "(pip install -e '.[distributed]')")
    _add_batching(p)
    _add_bootstrap(p)
    _add_progress(p)


# ------------------------------------------------------------------------------------- option checks


def _check_scenario(name: str) -> str:
    with _flag("--scenario"):
        scenarios.get(name)
    return name


def _check_controllers(flag: str, ids: Sequence[str]) -> list[str]:
    """The registry ids, ``all`` expanded; an unknown one is an error with the closest ids."""
    out: list[str] = []
    for name in ids:
        if name == "all":
            out.extend(baselines.names())
            continue
        with _flag(flag):
            baselines.make(name)  # ValueError naming the known ids and the closest ones
        out.append(name)
    return out


def policies_from(names: Sequence[str]) -> list[str]:
    """Expand ``all`` into every registry id and ``all@<set>`` into every ``<id>@<set>``.

    The set after ``@`` is checked by :func:`agents.evaluate.parse_policy`, once per expanded id.
    """
    out: list[str] = []
    for n in names:
        if n == "all":
            out.extend(baselines.names())
        elif n.startswith("all@"):
            out.extend(f"{cid}@{n[4:]}" for cid in baselines.names())
        else:
            out.append(n)
    return out


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The ``gym.make`` keywords (without the scenario) of the :func:`_add_env_overrides` options."""
    kw: dict[str, Any] = dict(args.env_json or {})
    if "scenario" in kw:
        raise UserError("--env-json: give the scenario with --scenario, not inside --env-json")
    for name in ("episode_s", "ctrl_dt", "preset"):
        v = getattr(args, name, None)
        if v is not None:
            kw[name] = v
    return kw


def _eval_seeds(args: argparse.Namespace) -> int | list[int]:
    seeds = args.seed_list if args.seed_list else args.seeds
    with _flag("--seed-list" if args.seed_list else "--seeds"):
        resolve_seeds(seeds)
    return seeds


def _eval_config(args: argparse.Namespace, **fields: Any) -> EvalConfig:
    """The :class:`EvalConfig` of the shared evaluation options (plus ``fields``), every option checked."""
    scenario = _check_scenario(args.scenario)
    seeds = _eval_seeds(args)
    kwargs = _env_kwargs(args)
    with _flag("--env-json / --episode-s / --ctrl-dt / --preset"):
        gym.make("QuavWind-v0", scenario=scenario, **kwargs).close()  # the env's own checks, before anything flies
    with _flag("--ray-address"):
        if args.ray_address is not None and args.backend != "ray":
            raise ValueError(f"is only used with --backend ray (got --backend {args.backend})")
    with _config_flag():
        return EvalConfig(scenario=scenario, seeds=seeds, env_kwargs=kwargs, jobs=args.jobs, backend=args.backend,
                          ray_address=args.ray_address, batch_size=args.batch_size, n_boot=args.n_boot,
                          boot_seed=args.boot_seed, progress=args.progress, **fields)


def _specs(names: Sequence[str]) -> list[Any]:
    """The policies of ``--policies``, each parsed and checked (unknown ids, missing models) before any episode."""
    out = []
    for text in policies_from(names):
        with _flag("--policies"):
            out.append(as_spec(text))
            check_specs(out[-1:])
    return out


# ----------------------------------------------------------------------------------------- subcommands


def _fly(args: argparse.Namespace) -> int:
    scenario = _check_scenario(args.scenario)
    names = _check_controllers("--controllers", args.controllers)
    env_kwargs: dict[str, Any] = {"scenario": scenario, **_env_kwargs(args)}
    with _flag("--episode-s / --ctrl-dt / --preset / --env-json"):
        gym.make("QuavWind-v0", **env_kwargs).close()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict[str, float]] = {}
    for name in names:
        env = gym.make("QuavWind-v0", **env_kwargs)
        policy = ControllerPolicy(name, env)
        t0 = time.perf_counter()
        log = rollout(env, policy, seed=args.seed)
        wall = time.perf_counter() - t0
        m = metrics.summarize(log)
        rows[name] = m
        arrays = {k: v for k, v in log.items() if isinstance(v, np.ndarray)}
        arrays["termination"] = np.array(log["termination"])
        np.savez_compressed(out / f"{name}.npz", **arrays)  # type: ignore[arg-type]
        plot_episode(log, out / f"{name}.png", title=f"{name} on {scenario} (seed {args.seed})")
        print(f"{name:>14s}: rmse_3d = {m['rmse_3d']:.4f} m, max = {m['max_err_3d']:.3f} m, "
              f"termination = {log['termination'] or '-'}, {log['steps']} steps in {wall:.1f} s", flush=True)
    (out / "metrics.json").write_text(json.dumps(rows, indent=2))
    md = f"# {scenario}, seed {args.seed}\n\n" + metrics_markdown(rows, FLY_KEYS)
    (out / "metrics.md").write_text(md)
    print(md)
    print(f"wrote {out}/metrics.md, metrics.json, <controller>.png, <controller>.npz")
    return 0


def _scenarios(args: argparse.Namespace) -> int:
    for name in scenarios.names():
        sc = scenarios.get(name)
        print(f"{name:16s} {sc.description}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    if args.json is not None and not pathlib.Path(args.json).parent.is_dir():
        raise UserError(f"--json: no folder {pathlib.Path(args.json).parent} to write into")
    stages: list[tuple[str, Callable[[dict[str, Any]], None]]] = [
        ("engine", lambda r: r.update(env_bench.run(args.seconds, sizes=(1, 64) if args.quick else env_bench.SIZES)))]
    if args.training:
        stages += [("prior", lambda r: r.__setitem__("prior_st_smc", agents_bench.prior_cost(seconds=args.seconds))),
                   ("ppo", lambda r: r.__setitem__("ppo", agents_bench.ppo_throughput(args.ppo_steps)))]
    res: dict[str, Any] = {}
    with tqdm(stages, desc="bench", disable=not progress_enabled(args.progress), file=sys.stderr) as bar:
        for name, stage in bar:
            bar.set_postfix_str(name)
            stage(res)
    print(agents_bench.markdown(res) if args.training else env_bench.markdown(res))
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


def _eval(args: argparse.Namespace) -> int:
    specs = _specs(args.policies)
    with _flag("--reference"):
        names = [s.name for s in specs]
        if args.reference is not None and args.reference not in names:
            raise ValueError(f"{args.reference!r} is not among the policies {names}")
    cfg = _eval_config(args, options=args.options_json, reference=args.reference, out=args.out,
                       att_ref_key="euler_ref_raw" if args.att_ref == "raw" else "euler_ref",
                       save_logs=not args.no_logs)
    ev = evaluate(specs, cfg)
    print(ev.markdown.split("## Per metric")[0])
    print(f"{len(ev.rows)} episodes in {ev.wall_s:.1f} s; wrote {ev.out}/episodes.csv, summary.md, summary.csv"
          + (", episodes/*/*.npz" if not args.no_logs else ""))
    return 0


def _report(args: argparse.Namespace) -> int:
    if args.book:
        with _flag("--tables"):
            book_table_keys(args.tables)
        with _flag("--seeds"):
            resolve_seeds(args.seeds)
        path = book_report(args.out or "runs/book", args.tables, args.seeds, args.episode_s, args.jobs,
                           args.backend, progress=args.progress)
        print(path.read_text())
        print(f"wrote {path}")
        return 0
    if args.folder is None:
        raise UserError("report: give an evaluation folder, or --book")
    if not (pathlib.Path(args.folder) / "episodes.csv").is_file():
        raise UserError(f"report: {args.folder} is not an evaluation folder (no episodes.csv); run `eval` first")
    path = report(args.folder, args.out)
    print(f"wrote {path} and its figures/")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    d = SweepGrid()
    for flag, field_name, value in (("--wind", "wind", tuple(args.wind)), ("--mass", "mass", tuple(args.mass)),
                                    ("--turbulence", "turbulence", tuple(args.turbulence)),
                                    ("--base-wind", "base_wind", args.base_wind),
                                    ("--base-turbulence", "base_turbulence", args.base_turbulence)):
        with _flag(flag):
            dataclasses.replace(d, **{field_name: value})  # type: ignore[arg-type]
    grid = SweepGrid(wind=tuple(args.wind), turbulence=tuple(args.turbulence), mass=tuple(args.mass),
                     base_wind=args.base_wind, base_turbulence=args.base_turbulence)
    specs = _specs(args.policies)
    cfg = _eval_config(args, out=args.out, save_logs=args.save_logs)
    if args.randomize:
        cfg = dataclasses.replace(cfg, env_kwargs={**cfg.env_kwargs, "randomize": True})
    res = sweep(specs, grid, cfg)
    print(res.markdown)
    print(f"{len(res.rows)} episodes in {res.wall_s:.1f} s; wrote {res.out}/sweep.md, sweep.csv, sweep.png")
    return 0


def _tune(args: argparse.Namespace) -> int:
    scenario = _check_scenario(args.scenario)
    if args.controller != "all":
        _check_controllers("--controller", [args.controller])
    env_kwargs = {"scenario": scenario, **_env_kwargs(args)}
    with _flag("--env-json / --episode-s / --ctrl-dt / --preset"):
        gym.make("QuavWind-v0", **env_kwargs).close()
    if args.seeds is None:
        seed_text = None
    elif isinstance(args.seeds, int):
        seed_text = f"0-{args.seeds - 1}"
    else:
        seed_text = ",".join(str(s) for s in args.seeds)
    fields = {"controller": args.controller, "trials": args.trials, "seeds": seed_text, "env": env_kwargs,
              "out": args.out, "storage": args.storage, "study": args.study, "sampler_seed": args.sampler_seed,
              "timeout": args.timeout, "chatter_weight": args.chatter_weight, "crash_penalty": args.crash_penalty,
              "tail_weight": args.tail_weight, "tail_fraction": args.tail_fraction, "jobs": args.jobs,
              "no_pruning": args.no_pruning, "max_steps": args.max_steps, "warm_start": args.warm_start,
              "refine_factor": args.refine_factor, "write": args.write, "tuned_dir": args.tuned_dir}
    with _config_flag():
        tune.check_config(tune.config_from_args(fields))  # the same TuneConfig main_from_args runs
        if args.storage is not None:
            tune.open_storage(args.storage)  # a URL that is not a database, or one that cannot be opened
    return tune.main_from_args(fields)


def _search(args: argparse.Namespace) -> int:
    scenario = _check_scenario(args.scenario)
    env_kwargs = _env_kwargs(args)
    prior = None if args.prior in (None, "none") else args.prior
    seeds = None
    if args.val_seeds is not None:
        with _config_flag():
            seeds = tune.parse_seeds(args.val_seeds, "val_seeds")
    fields = {"algo": args.algo, "prior": prior, "level": args.level, "prior_config": args.prior_json or {},
              "hyperparams_file": args.hyperparams_file, "trials": args.trials, "timesteps": args.total_timesteps,
              "rungs": args.rungs, "n_envs": args.n_envs, "train_seed": args.train_seed, "env": env_kwargs,
              "scenario": scenario,
              "out": args.out, "storage": args.storage, "study": args.study, "sampler_seed": args.sampler_seed,
              "no_pruning": args.no_pruning, "timeout": args.timeout, "write": args.write_yaml}
    with _config_flag():
        search.check_search(search.config_from_args(fields, seeds))  # the config main_from_args runs
        if args.storage is not None:
            tune.open_storage(args.storage)
    return search.main_from_args(fields, seeds)


def _indices(text: str) -> tuple[int, ...]:
    """Comma-separated indices and half-open ranges, ``38:41,3`` -> (38, 39, 40, 3); '' -> ()."""
    out: list[int] = []
    try:
        for part in (p.strip() for p in text.split(",")):
            if ":" in part:
                lo, hi = (int(x) for x in part.split(":"))
                out += range(lo, hi)
            elif part:
                out.append(int(part))
    except ValueError:
        raise ValueError(f"expected comma-separated indices or ranges like 38:41,3 (or ''), got {text!r}") from None
    return tuple(out)


def _ars(args: argparse.Namespace) -> int:
    if args.resume is not None:
        given = [d for d in _given_dests(args, "ars") if d != "iterations"]
        if given:  # a switch that defaults to on is given as --no-NAME (build_parser)
            flag = ("--no-" if getattr(ars.ARSArgs(), given[0], None) is True else "--") + given[0].replace("_", "-")
            raise UserError(f"{flag}: cannot be combined with --resume (a resume continues the run as configured; "
                            "only --iterations may change)")
        with _flag("--resume"):
            ars.resume_args(args.resume)  # the run folder first: its errors name --resume
        with _flag("--iterations"):
            config = ars.resume_args(args.resume, args.iterations)
        resume = True
    else:
        if args.iterations is None:  # None only tells a resume whether --iterations was given
            args.iterations = ars.ARSArgs.iterations
        fields = {f.name: getattr(args, f.name) for f in dataclasses.fields(ars.ARSArgs)
                  if f.name not in ("prior_config", "env_kwargs", "taus", "knot_inputs")}
        with _flag("--taus"):
            try:
                taus = tuple(float(t) for t in args.taus.split(",") if t.strip())
            except ValueError:
                raise ValueError(f"expected comma-separated time constants [s] like 0.5,2 (or ''), got "
                                 f"{args.taus!r}") from None
        with _flag("--knot-inputs"):
            fields["knot_inputs"] = _indices(args.knot_inputs)
        with _config_flag():
            given_prior = {"prior_config": args.prior_json} if args.prior_json is not None else {}
            config = ars.ARSArgs(env_kwargs=_env_kwargs(args), taus=taus, **given_prior, **fields).validate()
        resume = False
    with _flag("--knot-inputs"):  # an index beyond the prior's observation is only known once it is built
        ars.check_knot_inputs(config)
    with single_threaded():
        run = ars.train(config, resume=resume)
    done = ars.read_state(run)["iteration"]
    if done < config.iterations:
        print(f"stopped after iteration {done} of {config.iterations}; python train.py ars --resume {run} continues it")
    else:
        print(f"wrote {run} (python train.py eval --policies {run} flies it)")
    return 0


#: ``train`` options (argparse dest) and the TrainArgs field each sets, where the names differ.
_TRAIN_DEST_FIELDS = {"hyperparams_json": "hyperparams", "prior_json": "prior_config"}
#: ``train`` options whose flag is not ``--<dest with dashes>``.
_TRAIN_DEST_FLAGS = {"total_timesteps": "--timesteps", "observe_prior": "--no-observe-prior",
                     "clock_cap_s": "--clock-cap",
                     "save_eval_logs": "--no-eval-logs", "progress": "--no-progress"}
#: ``train`` options that set gym.make keywords (TrainArgs.env_kwargs).
_ENV_DESTS = ("env_json", "episode_s", "ctrl_dt", "preset")
#: ``train`` options that have no TrainArgs field (how runs are fanned out).
_FANOUT_DESTS = ("seeds", "backend", "ray_address")


def _given_dests(ns: argparse.Namespace, command: str) -> list[str]:
    """The options of ``command`` given with another value than their default (dest names), besides --resume."""
    defaults = vars(build_parser().parse_args([command]))
    return [d for d, v in vars(ns).items() if d not in ("func", "command", "resume") and v != defaults.get(d)]


def _resume_args(ns: argparse.Namespace) -> TrainArgs:
    """The TrainArgs of ``--resume RUN``: the saved run's, with the options given checked against them.

    An option left at its default is not "given"; one given with a value the saved config does not have is a
    UserError naming it (only output options such as ``--quiet`` or ``--eval-jobs`` may differ).
    """
    run = ns.resume
    with _flag("--resume"):
        saved = read_run_config(run)["args"]
        checkpoint.read_checkpoint(run)
    free: dict[str, Any] = {}
    for dest in _given_dests(ns, "train"):
        value = getattr(ns, dest)
        flag = _TRAIN_DEST_FLAGS.get(dest, "--" + dest.replace("_", "-"))
        if dest in _FANOUT_DESTS:
            raise UserError(f"{flag}: cannot be combined with --resume (a resume continues one run)")
        if dest in _ENV_DESTS:
            field, value = "env_kwargs", _env_kwargs(ns)
        else:
            field = _TRAIN_DEST_FIELDS.get(dest, dest)
        if dest == "prior" and value in ("", "none", "None"):
            value = None
        if field in RESUME_FREE:
            free[field] = value
        elif plain(value) != plain(saved.get(field)):
            raise UserError(f"{flag}: {value!r} conflicts with the resumed run's {field} = {saved.get(field)!r} "
                            f"({pathlib.Path(run) / 'config.yml'}); drop {flag} to continue the run as configured")
    with _flag("--resume"):
        return resume_args(run, **free)


def train_args(ns: argparse.Namespace) -> TrainArgs:
    """A :class:`TrainArgs` from parsed ``train`` options, every option checked (UserError naming it)."""
    if ns.resume is not None:
        return _resume_args(ns)
    scenario = _check_scenario(ns.scenario)
    prior = None if ns.prior in (None, "", "none", "None") else ns.prior
    if prior is not None:
        _check_controllers("--prior", [prior])
    baseline_ids = tuple(_check_controllers("--baselines", ns.baselines))
    env_kwargs = _env_kwargs(ns)
    with _flag("--env-json / --episode-s / --ctrl-dt / --preset"):
        gym.make("QuavWind-v0", scenario=scenario, **env_kwargs).close()
    seed = TrainArgs.seed if ns.seed is None else ns.seed
    with _flag("--seed"):
        check_train_seed(seed, ns.n_envs or 1)
    with _flag("--hyperparams-json / --hyperparams-file"):
        algos.read_hyperparams(ns.algo, envs.ENV_ID, ns.hyperparams_file, ns.hyperparams_json or {})
    if ns.eval_seeds > 1000:
        raise UserError(f"--eval-seeds: at most 1000 evaluation seeds exist, got {ns.eval_seeds}")
    if ns.level != "wrench" and prior is None:
        raise UserError(f"--level: {ns.level} needs --prior (a residual on a controller); from scratch the agent "
                        "acts on the wrench")
    with _flag("--level"):
        TrainArgs(prior=prior, level=ns.level).validate()  # a prior without the acceleration hook: baselines' error
    if ns.history is not None:
        with _flag("--history"):
            TrainArgs(history=ns.history).validate()
    if ns.asymmetric:
        with _flag("--asymmetric"):
            TrainArgs(algo=ns.algo, asymmetric=True).validate()
    if ns.clock_cap_s is not None:
        with _flag("--clock-cap"):
            TrainArgs(prior=prior, clock_cap_s=ns.clock_cap_s, observe_prior=ns.observe_prior).validate()
    if ns.save_replay_buffer:
        with _flag("--save-replay-buffer"):
            TrainArgs(algo=ns.algo, save_replay_buffer=True).validate()
    args = TrainArgs(algo=ns.algo, prior=prior, level=ns.level, residual_scale=ns.residual_scale,
                     history=ns.history, asymmetric=ns.asymmetric, clock_cap_s=ns.clock_cap_s,
                     observe_prior=ns.observe_prior,
                     prior_config=ns.prior_json or {}, total_timesteps=ns.total_timesteps, n_envs=ns.n_envs,
                     seed=seed, scenario=scenario, env_kwargs=env_kwargs, hyperparams=ns.hyperparams_json or {},
                     hyperparams_file=ns.hyperparams_file, eval_seeds=ns.eval_seeds, baselines=baseline_ids,
                     out=ns.out, eval_jobs=ns.eval_jobs, save_eval_logs=ns.save_eval_logs, verbose=ns.verbose,
                     progress=ns.progress, tensorboard=ns.tensorboard, checkpoint_every=ns.checkpoint_every,
                     save_replay_buffer=ns.save_replay_buffer, snapshot_every=ns.snapshot_every or None)
    with _flag("train"):
        return args.validate()


def _train_seed_list(ns: argparse.Namespace, args: TrainArgs) -> list[int]:
    """The seeds of ``--seeds`` (a count N: ``--seed`` .. ``--seed`` + N - 1), each checked with ``--n-envs``."""
    if ns.seeds is None:
        return [args.seed]
    if ns.seed is not None:
        raise UserError("--seeds: give either --seed or --seeds, not both")
    seeds = list(range(args.seed, args.seed + ns.seeds)) if isinstance(ns.seeds, int) else list(ns.seeds)
    with _flag("--seeds"):  # every run's env seeds s .. s + n_envs - 1, reported as one range
        lo, hi = min(seeds), max(seeds)
        check_train_seed(lo, hi - lo + (args.n_envs or 1))
    return seeds


def _train(ns: argparse.Namespace) -> int:
    args = train_args(ns)
    seeds = _train_seed_list(ns, args)
    if ns.ray_address is not None and ns.backend != "ray":
        raise UserError(f"--ray-address: is only used with --backend ray (got --backend {ns.backend})")
    results = train_seeds(args, seeds, ns.backend, ns.ray_address)
    stopped = [r.stopped_by for r in results if r.stopped_by]
    if stopped:  # train() wrote the checkpoint and printed how to resume; no evaluation, no traceback
        return SIGNAL_EXIT_CODES.get(stopped[0], 1)
    for res in results:
        if res.evaluation is not None:
            print((res.run_dir / "summary.md").read_text())
        print(f"wrote {res.run_dir}/: model.zip, config.yml, timing.json, monitor/"
              + (", vecnormalize.pkl" if (res.run_dir / "vecnormalize.pkl").exists() else "")
              + (", checkpoints/" if (res.run_dir / "checkpoints").is_dir() else "")
              + (", snapshots/" if (res.run_dir / "snapshots").is_dir() else "")
              + (", tb/" if args.tensorboard else "")
              + (", eval/, summary.md, result.json" if res.evaluation is not None else ""))
    return 0


# -------------------------------------------------------------------------------------------- parsers


def _add_agent(p: argparse.ArgumentParser, algos_: Iterable[str], algo: str, prior: str | None, level: str,
               helps: dict[str, str]) -> None:
    """What is trained: ``--algo``, ``--prior``, ``--level``, ``--prior-json``, ``--hyperparams-file``."""
    p.add_argument("--algo", default=algo, choices=sorted(algos_), help=helps["algo"])
    p.add_argument("--prior", default=prior, help=helps["prior"] + " ('none' also means from scratch)")
    p.add_argument("--level", default=level, choices=list(LEVELS), help=helps["level"])
    _add_prior_json(p, helps["prior_config"] + " As a JSON object.")
    p.add_argument("--hyperparams-file", default=None, help=helps["hyperparams_file"])


def _add_budget(p: argparse.ArgumentParser, timesteps: int | None, timesteps_help: str, n_envs_help: str) -> None:
    """How long and how wide one training run is: ``--timesteps`` and ``--n-envs``."""
    p.add_argument("--timesteps", "--total-timesteps", dest="total_timesteps", type=_positive_int, default=timesteps,
                   help=timesteps_help)
    p.add_argument("--n-envs", type=_positive_int, default=None, help=n_envs_help)


def _add_study(p: argparse.ArgumentParser, trials: int, db: str, study: str, timeout_help: str,
               pruning_help: str) -> None:
    """An Optuna study's options: trials, storage, study name, timeout, sampler seed, pruning."""
    p.add_argument("--trials", type=_positive_int, default=trials, help="trials the study should hold in total")
    p.add_argument("--storage", default=None,
                   help=f"Optuna RDB URL (default sqlite:///<out>/{db}; postgresql://... to share a study)")
    p.add_argument("--study", default=None, help=f"study name (default {study})")
    p.add_argument("--timeout", type=_positive_float, default=None, help=timeout_help)
    p.add_argument("--sampler-seed", type=_nonneg_int, default=0, help="seed of the TPE sampler")
    p.add_argument("--no-pruning", action="store_true", help=pruning_help)


def _add_train_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``train`` (one per :class:`TrainArgs` field; help = the field's docstring)."""
    d = field_docs()
    defaults = TrainArgs()
    _add_agent(ap, algos.ALGOS, defaults.algo, None, defaults.level, d)
    ap.add_argument("--residual-scale", type=_positive_float, default=defaults.residual_scale,
                    help=d["residual_scale"])
    ap.add_argument("--history", type=int, default=defaults.history, metavar="K", help=d["history"])
    ap.add_argument("--asymmetric", action="store_true", help=d["asymmetric"])
    ap.add_argument("--clock-cap", dest="clock_cap_s", type=_positive_float, default=defaults.clock_cap_s,
                    metavar="SECONDS", help=d["clock_cap_s"])
    ap.add_argument("--checkpoint-every", type=_nonneg_int, default=defaults.checkpoint_every, metavar="STEPS",
                    help=d["checkpoint_every"] + f" Default {defaults.checkpoint_every}.")
    ap.add_argument("--save-replay-buffer", action="store_true", help=d["save_replay_buffer"])
    ap.add_argument("--snapshot-every", type=_nonneg_int, default=defaults.snapshot_every, metavar="STEPS",
                    help=d["snapshot_every"])
    _add_resume(ap, d["resume"] + " Other options may be left out; one that conflicts with the saved config is an "
                "error.")
    ap.add_argument("--no-observe-prior", dest="observe_prior", action="store_false", help=d["observe_prior"]
                    + " (this flag turns it off)")
    _add_budget(ap, None, d["total_timesteps"], d["n_envs"])
    _add_seed(ap, None, d["seed"] + f" Default {defaults.seed}.")
    _add_seeds(ap, None, "train one run per seed, each in its own folder: a range A-B, a list A,B,C or a count N "
               "(--seed .. --seed+N-1); training seeds lie in 0..9999")
    _add_backend(ap, TRAIN_BACKENDS, "serial", "how the runs of --seeds are trained: serial (one after the other) "
                 "or ray (parallel Ray tasks, pip install -e '.[distributed]')")
    _add_scenario(ap, d["scenario"])
    _add_env_overrides(ap, "further gym.make keywords of training and evaluation (e.g. {\"wind_mean\": 2.0})")
    ap.add_argument("--hyperparams-json", type=_json_object, default=None, help=d["hyperparams"] + " As a JSON object.")
    ap.add_argument("--eval-seeds", type=_nonneg_int, default=defaults.eval_seeds, help=d["eval_seeds"])
    ap.add_argument("--baselines", nargs="*", default=list(defaults.baselines), help=d["baselines"])
    _add_out(ap, None, d["out"] + " With several --seeds: one sub-folder per run.")
    _add_jobs(ap, "--eval-jobs", d["eval_jobs"])
    ap.add_argument("--no-eval-logs", dest="save_eval_logs", action="store_false", help=d["save_eval_logs"])
    ap.add_argument("--verbose", type=_nonneg_int, default=defaults.verbose, help=d["verbose"])
    ap.add_argument("--tensorboard", action="store_true", help=d["tensorboard"])
    _add_progress(ap)
    ap.add_argument("--quiet", dest="progress", action="store_false", help="no progress output (= --no-progress)")


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of every subcommand (``prog``: the program name in messages; default: argv[0])."""
    if prog is None:
        base = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
        prog = base if base in ("train.py", "quav") else "quav"
    ap = _Parser(prog=prog, description="QuavWind: SMC baselines and RL agents in wind.")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    fly = sub.add_parser("fly", help="fly controllers in a scenario; write metrics, logs and figures")
    _add_scenario(fly)
    fly.add_argument("--controllers", nargs="+", default=["st-pid-ismc"], help="registry ids ('all' for every one)")
    _add_seed(fly, 1000, "reset seed (fixes wind, plant and initial state)")
    _add_env_overrides(fly)
    _add_out(fly, "runs/fly")
    fly.set_defaults(func=_fly)

    sc = sub.add_parser("scenarios", help="list scenario ids")
    sc.set_defaults(func=_scenarios)

    b = sub.add_parser("bench", help="throughput benchmark (engine; --training: prior cost and PPO)")
    b.add_argument("--seconds", type=_positive_float, default=3.0, help="duration of each measurement [s]")
    b.add_argument("--training", action="store_true",
                   help="also the prior's batched predict cost and residual-PPO vs Pendulum PPO throughput")
    b.add_argument("--ppo-steps", type=_positive_int, default=2 * 512 * agents_bench.N_ENVS,
                   help="with --training: timed PPO env-steps per run")
    b.add_argument("--quick", action="store_true", help="only N = 1 and 64 for the vector env")
    b.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    _add_progress(b)
    b.set_defaults(func=_bench)

    ev = sub.add_parser("eval", help="paired evaluation of policies on the evaluation seeds")
    _add_policies(ev)
    _add_scenario(ev)
    _add_env_overrides(ev)
    _add_eval_run(ev, seeds=10)
    ev.add_argument("--options-json", type=_json_object, default=None,
                    help="reset options of every episode, as a JSON object")
    ev.add_argument("--reference", default=None, help="policy of the paired differences (default: the first)")
    ev.add_argument("--att-ref", choices=["filtered", "raw"], default="filtered",
                    help="attitude reference of the attitude metrics (docs/conventions.md#metrics)")
    ev.add_argument("--no-logs", action="store_true", help="do not save the per-episode .npz logs")
    _add_out(ev, "runs/eval")
    ev.set_defaults(func=_eval)

    rp = sub.add_parser("report", help="figures and report of an evaluation folder, or --book tables")
    rp.add_argument("folder", nargs="?", default=None, help="evaluation folder written by `eval`")
    _add_out(rp, None, "output folder (default: the evaluation folder; runs/book for --book)")
    rp.add_argument("--book", action="store_true", help="run the book-reproduction tables (3.2, 6.1, 6.2, 8.3)")
    rp.add_argument("--tables", nargs="+", default=None, help="with --book: which tables (default all)")
    _add_seeds(rp, 1, "with --book: evaluation seeds per table (a count N, a range A-B or a list A,B,C)")
    _add_episode_s(rp, "with --book: shorten runs (tests only)")
    _add_jobs(rp)
    _add_backend(rp, BACKENDS, "local", "episode backend")
    _add_progress(rp)
    rp.set_defaults(func=_report)

    sw = sub.add_parser("sweep", help="robustness sweep over wind, turbulence and mass/inertia")
    d = SweepGrid()
    _add_policies(sw)
    _add_scenario(sw)
    _add_env_overrides(sw)
    _add_eval_run(sw, seeds=5)
    sw.add_argument("--wind", type=float, nargs="*", default=list(d.wind), help="mean wind speeds [m/s] (>= 0)")
    sw.add_argument("--turbulence", nargs="*", default=list(d.turbulence), help="turbulence severities")
    sw.add_argument("--mass", type=float, nargs="*", default=list(d.mass), help="mass/inertia factors (> 0)")
    sw.add_argument("--base-wind", type=float, default=d.base_wind, help="mean wind of the other axes [m/s]")
    sw.add_argument("--base-turbulence", default=d.base_turbulence, help="turbulence of the other axes")
    sw.add_argument("--randomize", action="store_true", help="keep the per-episode plant randomisation on")
    sw.add_argument("--save-logs", action="store_true", help="also save every episode's .npz")
    _add_out(sw, "runs/sweep")
    sw.set_defaults(func=_sweep)

    tu = sub.add_parser("tune", help="Optuna study of a controller's gains on training seeds (resumable storage)")
    tu.add_argument("--controller", required=True, help="registry id of the controller to tune, or 'all'")
    _add_seeds(tu, None, "training seeds of every trial: a range A-B, a list A,B,C, both (0-499,535,592-593) "
               "or a count N (0..N-1); "
               "default 0-31")
    _add_scenario(tu)
    _add_env_overrides(tu)
    _add_study(tu, 200, "tune.db", "tune-<id>", "wall-time budget of each worker [s]",
               "no median pruning at 25/50/75 %% of the horizon")
    _add_jobs(tu, help_text="worker processes sharing the study")
    tune_defaults = {fd.name: fd.default for fd in dataclasses.fields(tune.TuneConfig)}
    tu.add_argument("--chatter-weight", type=float, default=tune_defaults["chatter_weight"],
                    help="weight of the torque TV [m per N m/s]")
    tu.add_argument("--crash-penalty", type=float, default=tune_defaults["crash_penalty"],
                    help="weight of the crash rate [m]")
    tu.add_argument("--tail-weight", type=float, default=tune_defaults["tail_weight"],
                    help="weight of the mean of the worst --tail-fraction of the episodes' peak position errors "
                         "[m per m]; 0: off (docs/controllers.md#tuning)")
    tu.add_argument("--tail-fraction", type=float, default=tune_defaults["tail_fraction"],
                    help="fraction of the episodes in that tail, in (0, 1]")
    tu.add_argument("--max-steps", type=_positive_int, default=None, help="cap on the episode length [steps]")
    tu.add_argument("--warm-start", action="store_true",
                    help="also start from the committed tuned gains (refine them, e.g. on more seeds)")
    tu.add_argument("--refine-factor", type=_positive_float, default=None,
                    help="with --warm-start: search [v/F, v*F] around each committed gain (F > 1) instead of the "
                         "declared space")
    tu.add_argument("--write", action="store_true", help="write the best gains to baselines/tuned/<id>.json")
    tu.add_argument("--tuned-dir", default=None, help="folder of the tuned files (default baselines/tuned)")
    _add_out(tu, None, "run folder (default runs/tune/<id>)")
    tu.set_defaults(func=_tune)

    se = sub.add_parser("search", help="Optuna search of an agent's hyperparameters on training seeds (pruned on "
                        "validation RMSE)")
    sd = search.SearchConfig()
    _add_agent(se, search.SPACES, sd.algo, sd.prior, sd.level, {
        "algo": "algorithm to search", "prior": "registry id of the residual's prior", "level": "residual level",
        "prior_config": "constructor options of the prior (default {\"gains\": \"tuned\"}).",
        "hyperparams_file": "base YAML (default agents/hyperparams/<algo>.yaml)"})
    _add_budget(se, sd.timesteps, "env steps of each trial", "training sub-envs (default: the YAML's)")
    se.add_argument("--rungs", type=_positive_int, default=sd.rungs,
                    help="validation points per trial (median pruning; the last is the trial's value)")
    se.add_argument("--train-seed", type=_nonneg_int, default=sd.train_seed, help="training seed of every trial")
    se.add_argument("--val-seeds", default=None,
                    help="validation seeds (training range, 'A-B' or 'a,b,c'; default 9000-9031)")
    _add_scenario(se)
    _add_env_overrides(se)
    _add_study(se, sd.n_trials, "search.db", "search-<algo>-<prior>-<level>", "wall-time budget [s]",
               "no median pruning at the rungs")
    se.add_argument("--write-yaml", default=None, metavar="YAML",
                    help="write the best trial as a zoo-compatible hyperparameter file")
    _add_out(se, None, "run folder (default runs/search/<algo>-<prior>)")
    se.set_defaults(func=_search)

    ar = sub.add_parser("ars", help="random search (ARS) of a linear residual agent on the batched engine")
    docs, ad = field_docs(ars.ARSArgs), ars.ARSArgs()
    for f in dataclasses.fields(ars.ARSArgs):
        if f.name in ("prior_config", "env_kwargs", "scenario"):
            continue
        value = getattr(ad, f.name)
        if f.name == "taus":
            ar.add_argument("--taus", default=",".join(f"{t:g}" for t in value), help=docs["taus"]
                            + " Comma-separated; '' for none.")
            continue
        if f.name == "knot_inputs":
            ar.add_argument("--knot-inputs", default=",".join(str(i) for i in value), help=docs["knot_inputs"]
                            + " Comma-separated indices or half-open ranges, e.g. 38:41,3:6; '' for none.")
            continue
        if isinstance(value, bool):  # a switch: --no-NAME turns a default-on setting off, --NAME the reverse
            flag = ("--no-" if value else "--") + f.name.replace("_", "-")
            ar.add_argument(flag, dest=f.name, action="store_false" if value else "store_true",
                            help=docs[f.name] + f" Default {value}.")
            continue
        kind = float if isinstance(value, float) else int if isinstance(value, int) else str
        ar.add_argument("--" + f.name.replace("_", "-"), type=kind, default=value, help=docs[f.name]
                        + (f" Default {value}." if value is not None else ""))
    ar.set_defaults(iterations=None)  # a resume must see whether it was given (help: the default above)
    _add_prior_json(ar, docs["prior_config"] + f" As a JSON object; default {json.dumps(ad.prior_config)}.")
    _add_scenario(ar)
    _add_env_overrides(ar)
    _add_resume(ar, "continue a stopped run (SIGINT/SIGTERM) from its checkpoint, as configured in its config.yml; "
                "with --iterations N, continue a run (a finished one too) to N iterations in all, the same run as one "
                "configured with N from the start; no other option")
    ar.set_defaults(func=_ars)

    tr = sub.add_parser("train", help="train an SB3 agent (optionally residual on a controller) and evaluate it")
    _add_train_arguments(tr)
    tr.set_defaults(func=_train)
    return ap


def main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """Run the command line; a mistake in it exits with code 2 after one line on stderr.

    Raises:
        SystemExit: Code 2 on a command-line mistake (argparse's or one found by the checks of a command).
    """
    parser = build_parser(prog)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        return int(args.func(args))
    except UserError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:  # Ctrl-C outside a training's learn() (which stops cleanly on its own)
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
