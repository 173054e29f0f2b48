"""Optuna search of an agent's hyperparameters on training seeds, pruned on validation RMSE.

``python train.py search --algo ppo --prior nlimc --level acceleration --trials 20 --timesteps 300000`` runs
:func:`search` with a :class:`SearchConfig`. Each trial trains one agent (:func:`agents.train.train`, training
seed ``train_seed``, env resets ``train_seed .. train_seed + n_envs - 1``) with hyperparameters drawn from the
algorithm's declared space (:data:`SPACES`), and at ``rungs`` evenly spaced points of its budget flies the agent
on the **validation seeds** (training seeds 9000.. by default, never an evaluation seed and never a seed the
agent trained on) and reports

    J = mean RMSE_3d [m] + crash_penalty * crash_rate + chatter_weight * mean torque TV [N m/s]

(the objective of :mod:`agents.tune`, same default weights) to a ``MedianPruner``; a pruned trial stops
training there. The last rung is the trial's value. Studies live in an RDB storage (default
``sqlite:///runs/search/<algo>-<prior>/search.db``) and resume with ``load_if_exists``, as tuning's do.

:func:`write_hyperparams` writes the best trial as a zoo-compatible YAML (the base file's ``QuavWind-v0`` entry
with the best values applied, plus a ``QuavWindResidual-v0`` entry naming the prior, level and residual scale),
with the study's provenance in its header (docs/tasks.md#hyperparameter-search).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import pathlib
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any

import numpy as np
import yaml

import baselines
from agents import algos
from agents.checkpoint import find_vecnormalize
from agents.evaluate import EvalConfig, agent_spec, evaluate
from agents.residual import LEVELS, check_prior_level
from agents.seeds import check_train_seed
from agents.train import TrainArgs, train
from agents.tune import check_train_seeds, objective_value, open_storage
from quav_gym import scenarios


@dataclass(frozen=True)
class Param:
    """One searched hyperparameter.

    Attributes:
        key: Hyperparameter key (``learning_rate``), ``policy_kwargs.<key>`` for a policy keyword, or
            ``residual_scale`` (the agent's residual scale, a training argument, not a YAML key).
        low: Lower bound (numeric ranges).
        high: Upper bound.
        log: Sample log-uniformly.
        choices: A categorical choice instead of a range.
    """

    key: str
    low: float = 0.0
    high: float = 0.0
    log: bool = False
    choices: tuple[Any, ...] = ()

    def suggest(self, trial: Any) -> Any:
        """Draw this parameter from an Optuna trial."""
        if self.choices:
            return trial.suggest_categorical(self.key, list(self.choices))
        if isinstance(self.low, int) and isinstance(self.high, int) and not self.log:
            return trial.suggest_int(self.key, self.low, self.high)
        return trial.suggest_float(self.key, self.low, self.high, log=self.log)


_OFF_POLICY = (
    Param("learning_rate", 3e-5, 1e-3, log=True),
    Param("gamma", choices=(0.98, 0.99, 0.995)),
    Param("tau", 0.002, 0.05, log=True),
    Param("residual_scale", 0.25, 2.0, log=True),
)
#: Searched hyperparameters per algorithm. Ranges bracket the committed YAMLs; the residual scale is searched
#: because it sets both the agent's authority and, through the normalised action, its exploration noise.
SPACES: dict[str, tuple[Param, ...]] = {
    "ppo": (
        Param("learning_rate", 3e-5, 1e-3, log=True),
        Param("n_epochs", choices=(3, 5, 10)),
        Param("clip_range", 0.05, 0.3),
        Param("gamma", choices=(0.98, 0.99, 0.995)),
        Param("policy_kwargs.log_std_init", -3.0, -0.5),
        Param("residual_scale", 0.25, 2.0, log=True),
    ),
    "sac": _OFF_POLICY,
    "td3": _OFF_POLICY,
    "tqc": _OFF_POLICY,
    "crossq": _OFF_POLICY[:2] + _OFF_POLICY[3:],  # CrossQ has no target network: no tau
}
#: Default validation seeds: training seeds no training run of the search resets with (it uses 0..n_envs - 1).
DEFAULT_VAL_SEEDS: tuple[int, ...] = tuple(range(9000, 9032))


@dataclass(frozen=True)
class SearchConfig:
    """One hyperparameter search (plain data).

    Attributes:
        algo: ppo, sac, td3, tqc or crossq.
        prior: Registry id of the residual's prior (None: from scratch).
        level: Residual level (``wrench`` or ``acceleration``).
        prior_config: Constructor options of the prior (e.g. ``{"gains": "tuned"}``).
        hyperparams_file: Base YAML (None: ``agents/hyperparams/<algo>.yaml``).
        n_trials: Total finished trials the study should hold (a resumed study runs the missing ones).
        timesteps: Env steps of each trial's training.
        rungs: Validation points per trial, evenly spaced over ``timesteps`` (the last is the trial's value).
        n_envs: Training sub-envs (None: the YAML's).
        train_seed: Training seed of every trial (the search compares hyperparameters, not seeds).
        val_seeds: Validation seeds (training range, disjoint from ``train_seed .. train_seed + n_envs - 1``).
        scenario: Scenario of training and validation.
        env_kwargs: Further ``gym.make`` keywords of training and validation (e.g. ``{"episode_s": 5.0}``).
        run_dir: Run folder (default ``runs/search/<algo>-<prior or scratch>``): trial folders, the SQLite file.
        storage: Optuna RDB URL (default ``sqlite:///<run_dir>/search.db``).
        study_name: Study name (default ``search-<algo>-<prior or scratch>-<level>``).
        sampler_seed: Seed of the TPE sampler.
        crash_penalty: Weight of the crash rate [m] (as tuning).
        chatter_weight: Weight of the torque TV [m per N m/s] (as tuning).
        pruning: Median pruning at the rungs.
        timeout: Wall-time budget [s] (None: none).
    """

    algo: str = "ppo"
    prior: str | None = "nlimc"
    level: str = "acceleration"
    prior_config: Mapping[str, Any] = field(default_factory=lambda: {"gains": "tuned"})
    hyperparams_file: str | None = None
    n_trials: int = 20
    timesteps: int = 300_000
    rungs: int = 3
    n_envs: int | None = None
    train_seed: int = 0
    val_seeds: tuple[int, ...] = DEFAULT_VAL_SEEDS
    scenario: str = "default"
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    run_dir: str | None = None
    storage: str | None = None
    study_name: str | None = None
    sampler_seed: int = 0
    crash_penalty: float = 10.0
    chatter_weight: float = 0.01
    pruning: bool = True
    timeout: float | None = None

    @property
    def tag(self) -> str:
        """``<algo>-<prior or scratch>``."""
        return f"{self.algo}-{self.prior or 'scratch'}"

    def resolved_run_dir(self) -> pathlib.Path:
        """The run folder, ``runs/search/<algo>-<prior>`` unless set."""
        return pathlib.Path(self.run_dir) if self.run_dir else pathlib.Path("runs") / "search" / self.tag

    def resolved_storage(self) -> str:
        """The storage URL, ``sqlite:///<run folder>/search.db`` unless set."""
        return self.storage or f"sqlite:///{self.resolved_run_dir() / 'search.db'}"

    def resolved_study_name(self) -> str:
        """The study name, ``search-<algo>-<prior>-<level>`` unless set."""
        return self.study_name or f"search-{self.tag}-{self.level}"


def check_search(config: SearchConfig) -> SearchConfig:
    """Validate a search configuration; every message starts with the field's name.

    Raises:
        ValueError: An algorithm without a search space, an unknown prior or level (or one the prior does not
            support), non-positive counts, fewer steps than rungs, validation seeds outside the training range or
            overlapping the training resets, negative weights.
    """
    if not isinstance(config, SearchConfig):
        raise TypeError(f"config must be a SearchConfig, got {type(config).__name__}")
    algo = algos.check_algo(config.algo)
    if algo not in SPACES:
        raise ValueError(f"algo: no search space for {algo!r}; searchable: {', '.join(SPACES)}")
    if config.prior is not None and config.prior not in baselines.REGISTRY:
        try:
            baselines.make(config.prior)
        except ValueError as exc:
            raise ValueError(f"prior: {exc}") from None
    if config.level not in LEVELS:
        raise ValueError(f"level: must be one of {', '.join(LEVELS)}, got {config.level!r}")
    if config.level != "wrench":
        if config.prior is None:
            raise ValueError(f"level: {config.level!r} needs a prior")
        try:
            check_prior_level(baselines.REGISTRY[config.prior], config.level)
        except ValueError as exc:
            raise ValueError(f"level: {exc}") from None
    for name in ("n_trials", "timesteps", "rungs"):
        v = getattr(config, name)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name}: must be a positive integer, got {v!r}")
    if config.timesteps < config.rungs:
        raise ValueError(f"timesteps: {config.timesteps} steps cannot hold {config.rungs} rungs")
    if config.n_envs is not None and (isinstance(config.n_envs, bool) or not isinstance(config.n_envs, int)
                                      or config.n_envs < 1):
        raise ValueError(f"n_envs: must be a positive integer or None, got {config.n_envs!r}")
    n_envs = config.n_envs or int(algos.read_hyperparams(algo, path=config.hyperparams_file).get("n_envs", 1))
    try:
        check_train_seed(config.train_seed, n_envs)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"train_seed: {exc}") from None
    seeds = check_train_seeds(config.val_seeds, "val_seeds")
    resets = range(config.train_seed, config.train_seed + n_envs)
    overlap = sorted(set(seeds) & set(resets))
    if overlap:
        raise ValueError(f"val_seeds: {overlap[:5]} are reset seeds of the training run ({resets.start}.."
                         f"{resets.stop - 1}); validate on seeds the agent never trained on")
    for name in ("crash_penalty", "chatter_weight"):
        v = getattr(config, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
    if config.timeout is not None and not (isinstance(config.timeout, (int, float)) and config.timeout > 0):
        raise ValueError(f"timeout: must be a positive number of seconds or None, got {config.timeout!r}")
    if "scenario" in config.env_kwargs:
        raise ValueError("env_kwargs: give the scenario as SearchConfig.scenario, not inside env_kwargs")
    try:
        scenarios.get(config.scenario)
    except ValueError as exc:
        raise ValueError(f"scenario: {exc}") from None
    return dataclasses.replace(config, algo=algo, val_seeds=seeds, env_kwargs=dict(config.env_kwargs),
                               prior_config=dict(config.prior_config))


def split_params(params: Mapping[str, Any]) -> tuple[dict[str, Any], float | None]:
    """Searched parameters as (hyperparameter overrides, residual scale).

    ``policy_kwargs.<key>`` entries go into one ``policy_kwargs`` mapping (merged key by key over the base file by
    :func:`agents.algos.read_hyperparams`); ``residual_scale`` is a training argument, not a YAML key (None when
    not searched).
    """
    hp: dict[str, Any] = {}
    scale = None
    for key, value in params.items():
        if key == "residual_scale":
            scale = float(value)
        elif key.startswith("policy_kwargs."):
            hp.setdefault("policy_kwargs", {})[key.split(".", 1)[1]] = value
        else:
            hp[key] = value
    return hp, scale


def trial_args(config: SearchConfig, params: Mapping[str, Any], out: str | pathlib.Path) -> TrainArgs:
    """The training arguments of one trial: the base YAML with ``params`` applied (``policy_kwargs.*`` merged)."""
    hp, scale = split_params(params)
    return TrainArgs(algo=config.algo, prior=config.prior, level=config.level, residual_scale=scale,
                     prior_config=dict(config.prior_config), total_timesteps=int(config.timesteps),
                     n_envs=config.n_envs, seed=config.train_seed, scenario=config.scenario,
                     env_kwargs=dict(config.env_kwargs),
                     hyperparams=hp, hyperparams_file=config.hyperparams_file, eval_seeds=0, out=str(out),
                     save_eval_logs=False, progress=False, checkpoint_every=0)


def validation_value(config: SearchConfig, args: TrainArgs, model_path: pathlib.Path,
                     vecnormalize: pathlib.Path | None) -> dict[str, float]:
    """J and its terms for a saved agent on the validation seeds (module docstring)."""
    spec = agent_spec("agent", model_path, args.algo, args.prior, args.scale if args.prior else None,
                      args.observe_prior, args.prior_config, {"scenario": args.scenario, **args.env_kwargs},
                      vecnormalize, level=args.level, history=args.history, asymmetric=args.asymmetric,
                      clock_cap_s=args.clock_cap_s)
    ev = evaluate([spec], EvalConfig(scenario=args.scenario, seeds=list(config.val_seeds),
                                     env_kwargs=dict(args.env_kwargs), allow_train_seeds=True, save_logs=False,
                                     progress=False))
    rows = [r for r in ev.rows if r["policy"] == "agent"]
    rmse = np.array([float(r["rmse_3d"]) for r in rows])
    crashed = np.array([float(r["crashed"]) for r in rows])
    tv = np.array([sum(float(r[f"tv_u{i}"]) for i in (2, 3, 4)) for r in rows])
    j = objective_value(rmse, tv, crashed, config.crash_penalty, config.chatter_weight)
    return {"objective": j, "rmse": float(np.nanmean(rmse)), "crash_rate": float(np.mean(crashed)),
            "tv_torque": float(np.nanmean(tv))}


def _rung_callback(config: SearchConfig, args: TrainArgs, trial: Any, folder: pathlib.Path) -> Any:
    """An SB3 callback: at each rung save the agent, validate it, report J, and stop ``learn`` when pruned."""
    from stable_baselines3.common.callbacks import BaseCallback

    marks = [round(config.timesteps * (k + 1) / config.rungs) for k in range(config.rungs)]

    class Rungs(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.pending = list(marks)
            self.pruned = False
            self.last: dict[str, float] = {}

        def _on_step(self) -> bool:
            if not self.pending or self.num_timesteps < self.pending[0]:
                return True
            while self.pending and self.num_timesteps >= self.pending[0]:
                self.pending.pop(0)
            self.last = self.validate()
            trial.report(self.last["objective"], step=int(self.num_timesteps))
            if config.pruning and trial.should_prune():
                self.pruned = True
                return False
            return True

        def validate(self) -> dict[str, float]:
            at = folder / "rung"
            at.mkdir(parents=True, exist_ok=True)
            self.model.save(at / "model.zip")
            vn = find_vecnormalize(self.model.get_env())
            vn_path = None
            if vn is not None:
                vn_path = at / "vecnormalize.pkl"
                vn.save(str(vn_path))
            return validation_value(config, args, at / "model.zip", vn_path)

    return Rungs()


def _objective(config: SearchConfig) -> Any:
    def objective(trial: Any) -> float:
        import optuna

        params = {p.key: p.suggest(trial) for p in SPACES[config.algo]}
        folder = config.resolved_run_dir() / "trials" / f"{trial.number:04d}"
        args = trial_args(config, params, folder)
        cb = _rung_callback(config, args, trial, folder)
        train(args, callbacks=[cb])
        if not cb.last:  # a final rung the step count did not reach exactly (SB3 rounds to its rollouts)
            cb.last = cb.validate()
            trial.report(cb.last["objective"], step=int(config.timesteps))
        for k in ("rmse", "crash_rate", "tv_torque"):
            trial.set_user_attr(k, cb.last[k])
        if cb.pruned:
            raise optuna.TrialPruned(f"validation J {cb.last['objective']:.4g}")
        return float(cb.last["objective"])

    return objective


def search(config: SearchConfig) -> Any:
    """Run (or resume) the search and return the ``optuna.Study``.

    Raises:
        ValueError: An invalid configuration (:func:`check_search`) or storage (:func:`agents.tune.open_storage`).
    """
    import optuna

    config = check_search(config)
    storage = open_storage(config.resolved_storage())
    # Two complete trials before anything is pruned (a trial is minutes of training, the budget is small).
    pruner = (optuna.pruners.MedianPruner(n_startup_trials=2, n_warmup_steps=0) if config.pruning
              else optuna.pruners.NopPruner())
    study = optuna.create_study(storage=storage, study_name=config.resolved_study_name(), direction="minimize",
                                sampler=optuna.samplers.TPESampler(seed=config.sampler_seed), pruner=pruner,
                                load_if_exists=True)
    saved = study.user_attrs.get("config")
    record = {"algo": config.algo, "prior": config.prior, "level": config.level,
              "prior_config": dict(config.prior_config), "hyperparams_file": config.hyperparams_file,
              "timesteps": config.timesteps, "rungs": config.rungs, "n_envs": config.n_envs,
              "train_seed": config.train_seed, "val_seeds": list(config.val_seeds),
              "scenario": config.scenario, "env_kwargs": dict(config.env_kwargs), "crash_penalty": config.crash_penalty,
              "chatter_weight": config.chatter_weight, "sampler_seed": config.sampler_seed}
    if saved is None:
        study.set_user_attr("config", record)
    elif saved != record:
        changed = sorted(k for k in record if saved.get(k) != record[k])
        raise ValueError(f"study_name: study {config.resolved_study_name()!r} was made with other settings "
                         f"({', '.join(changed)}); use another study name")
    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    remaining = config.n_trials - len(study.get_trials(deepcopy=False, states=done))
    if remaining > 0:
        study.optimize(_objective(config), n_trials=remaining, timeout=config.timeout, gc_after_trial=True)
    return study


def write_hyperparams(study: Any, path: str | pathlib.Path, command: str | None = None) -> pathlib.Path:
    """Write the study's best trial as a zoo-compatible hyperparameter YAML (module docstring).

    Raises:
        ValueError: The study has no complete trial or was not made by :func:`search`.
    """
    import optuna

    cfg = study.user_attrs.get("config")
    if not cfg:
        raise ValueError(f"study {study.study_name!r} was not made by agents.search (no 'config' attribute)")
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        raise ValueError(f"study {study.study_name!r} has no complete trial to write")
    best = study.best_trial
    overrides, scale = split_params(best.params)
    hp = algos.read_hyperparams(cfg["algo"], path=cfg["hyperparams_file"], overrides=overrides)  # validated
    pruned = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.PRUNED,))
    cmd = command if command is not None else " ".join([pathlib.Path(sys.argv[0]).name, *sys.argv[1:]])
    header = [
        f"# {cfg['algo'].upper()} hyperparameters from an Optuna search (agents.search; "
        "docs/tasks.md#hyperparameter-search).",
        f"# study {study.study_name}: {len(complete)} complete + {len(pruned)} pruned trials, best trial "
        f"{best.number}, validation J {best.value:.4g} (RMSE {best.user_attrs.get('rmse', math.nan):.4g} m, crash "
        f"rate {best.user_attrs.get('crash_rate', math.nan):.3g})",
        f"# prior {cfg['prior']} {cfg['prior_config']}, level {cfg['level']}, residual scale {scale}; "
        f"{cfg['timesteps']} steps per trial, training seed {cfg['train_seed']}, validation seeds "
        f"{cfg['val_seeds'][0]}..{cfg['val_seeds'][-1]} (training range)",
        f"# base file {cfg['hyperparams_file'] or algos.hyperparams_path(cfg['algo']).name}; date "
        f"{datetime.now(timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ')}; command: {cmd}",
    ]
    data: dict[str, Any] = {"QuavWind-v0": hp}
    if cfg["prior"] is not None:
        data["QuavWindResidual-v0"] = {**copy.deepcopy(hp), "env_kwargs": {  # copies: no YAML anchors
            "prior": cfg["prior"], "level": cfg["level"], "scale": scale, "prior_config": cfg["prior_config"]}}
    out = pathlib.Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(header) + "\n" + yaml.safe_dump(data, sort_keys=False))
    algos.read_hyperparams(cfg["algo"], path=out)  # the file must read back
    return out


def trials_table(study: Any) -> list[dict[str, Any]]:
    """One row per finished trial: number, state, value, validation terms and parameters."""
    import optuna

    rows = []
    for t in study.get_trials(deepcopy=False):
        if t.state not in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED):
            continue
        last = max(t.intermediate_values) if t.intermediate_values else None
        value = t.value if t.value is not None else (t.intermediate_values[last] if last is not None else math.nan)
        rows.append({"trial": t.number, "state": t.state.name.lower(), "value": float(value),
                     "steps": last, **{k: t.user_attrs.get(k) for k in ("rmse", "crash_rate", "tv_torque")},
                     **t.params})
    return rows


def config_from_args(a: Mapping[str, Any], seeds: Sequence[int] | None = None) -> SearchConfig:
    """The :class:`SearchConfig` of ``train.py search``'s options (not yet checked: :func:`check_search`).

    Args:
        a: ``algo``, ``trials``, ``timesteps``, ``rungs`` and optionally ``prior``, ``level``, ``prior_config``,
            ``hyperparams_file``, ``n_envs``, ``train_seed``, ``scenario``, ``env`` (``QuavWind-v0`` keywords),
            ``out``, ``storage``, ``study``, ``sampler_seed``, ``no_pruning``, ``timeout``.
        seeds: Validation seeds (default :data:`DEFAULT_VAL_SEEDS`).
    """
    return SearchConfig(
        algo=a["algo"], prior=a.get("prior"), level=a.get("level", "acceleration"),
        prior_config=dict(a.get("prior_config") or {}), hyperparams_file=a.get("hyperparams_file"),
        n_trials=int(a["trials"]), timesteps=int(a["timesteps"]), rungs=int(a["rungs"]), n_envs=a.get("n_envs"),
        train_seed=int(a.get("train_seed") or 0), val_seeds=tuple(seeds) if seeds else DEFAULT_VAL_SEEDS,
        scenario=a.get("scenario", "default"), env_kwargs=dict(a.get("env") or {}), run_dir=a.get("out"),
        storage=a.get("storage"),
        study_name=a.get("study"), sampler_seed=int(a.get("sampler_seed") or 0), pruning=not a.get("no_pruning"),
        timeout=a.get("timeout"))


def main_from_args(a: Mapping[str, Any], seeds: Sequence[int] | None = None) -> int:
    """Run what ``train.py search`` asks for (the argparse definition lives in agents.cli).

    Args:
        a: The options of :func:`config_from_args`, and optionally ``write`` (the YAML file to write).
        seeds: Validation seeds (default :data:`DEFAULT_VAL_SEEDS`).
    """
    config = config_from_args(a, seeds)
    study = search(config)
    for row in trials_table(study):
        print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))
    line = f"{study.study_name}: best trial {study.best_trial.number}, validation J {study.best_value:.4g}"
    if a.get("write"):
        line += f" -> {write_hyperparams(study, a['write'])}"
    print(line)
    return 0
