"""The residual-agent experiment: train each configuration on 5 seeds, score it on 100 paired evaluation seeds.

    python scripts/agents_experiment.py train [--configs NAME ...] [--seeds 0-4] [--timesteps N]
    python scripts/agents_experiment.py report [--eval-seeds 100] [--curve-seeds 20]

``train`` trains every (configuration, seed) into ``runs/agents/<config>/seed<k>/`` (no evaluation; snapshots for
the learning curves). ``report`` then

* picks, per configuration, the seed whose agent is best on 50 *training* seeds 9000..9049 (never flown in
  training: the training envs are reset with seeds 0..n_envs-1 + seed and continue from their own generators)
  and ships that run under ``results/agents/<config>/`` (model.zip, vecnormalize.pkl, config.yml, summary.md);
* evaluates the 5 agents of every configuration, their prior and the best tuned baseline on the evaluation seeds
  10000..10099 (paired); the configuration's score on a seed is the mean over its 5 agents (the protocol:
  averaged over training seeds, not the best seed), compared seed by seed with the prior and the best baseline
  (mean, IQM, 95 % bootstrap CIs, probability of improvement);
* evaluates every other snapshot of each run (a quarter of training apart) on the first 20 evaluation seeds for
  the learning curves;
* writes ``results/agents.md`` and ``results/agents/learning_curves.png``.

The prior and the best baseline are chosen on training seeds only: the controller with the lowest tuning
objective (its tuned file's provenance, seeds 0..31). Nothing is selected on evaluation seeds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import shutil
import sys
import time
from typing import Any

import numpy as np
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quav_gym.metrics import SETTLE_AFTER_S  # noqa: E402

RUNS = ROOT / "runs" / "agents"
RESULTS = ROOT / "results"
VALIDATION_SEEDS = list(range(9000, 9050))

#: PPO sized for the engine (256 sub-envs, 8,192 samples per update): the same file `make run` trains with.
HYPERPARAMS = ROOT / "agents" / "hyperparams" / "ppo-engine.yaml"


def _searched_entry(path: pathlib.Path) -> dict[str, Any]:
    """The ``QuavWindResidual-v0`` entry of a searched hyperparameter file (agents.search --write-yaml)."""
    return dict(yaml.safe_load(path.read_text())["QuavWindResidual-v0"])


def _searched_scale(path: pathlib.Path) -> float:
    """The residual scale [m/s^2] a searched hyperparameter file chose."""
    return float(_searched_entry(path)["env_kwargs"]["scale"])


#: The searched PPO file (agents.search) and its entry.
SEARCHED = ROOT / "agents" / "hyperparams" / "ppo-engine-searched.yaml"
_SEARCHED_PPO = _searched_entry(SEARCHED)
#: The residual scale it chose [m/s^2].
SEARCHED_SCALE = float(_SEARCHED_PPO["env_kwargs"]["scale"])
#: Its learning rate.
SEARCHED_LR = float(_SEARCHED_PPO["learning_rate"])
#: Its initial log standard deviation of the residual action (units of the scale).
SEARCHED_LOG_STD = float(_SEARCHED_PPO["policy_kwargs"]["log_std_init"])
#: The searched TD3 file (agents.search on agents/hyperparams/td3-engine.yaml, the td3-acc footing).
TD3_SEARCHED = ROOT / "agents" / "hyperparams" / "td3-engine-searched.yaml"
#: Every searched file (the ablation marks its configurations).
SEARCHED_FILES = (SEARCHED, TD3_SEARCHED)

#: Algorithm id -> the name the reports print.
ALGO_NAMES = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "tqc": "TQC", "crossq": "CrossQ", "ars": "ARS"}


def _off_policy(algo: str) -> tuple[dict[str, Any], str]:
    """An off-policy configuration of the algorithm axis: residual at the acceleration level on 64 sub-envs.

    Every off-policy algorithm stands on SAC's footing: its own file under agents/hyperparams/ for the rest, 8
    gradient steps per vector step (one update per 8 samples), 6,400 uniform-random steps first and 200k steps in
    all; the updates, not the engine, set the cost on one torch thread (SAC about 160 updates/s).
    """
    name = ALGO_NAMES[algo]
    return ({"algo": algo, "level": "acceleration", "residual_scale": 1.0, "n_envs": 64,
             "hyperparams_file": str(ROOT / "agents" / "hyperparams" / f"{algo}.yaml"),
             "hyperparams": {"gradient_steps": 8, "learning_starts": 6400}, "timesteps_factor": 0.2},
            f"{name} residual, acceleration level, 64 sub-envs, 200k steps")


def _scale2(tail: str, noise: bool = False, hyperparams: dict[str, Any] | None = None,
            env_kwargs: dict[str, Any] | None = None, **train: Any) -> tuple[dict[str, Any], str]:
    """The searched PPO configuration with a residual bound of 2 m/s^2 instead of the searched one, 5M steps.

    ``noise``: start from the searched exploration noise in m/s^2 (log-std shifted by log(searched scale / 2))
    instead of the searched log-std, which at scale 2 is 3.3 times the noise in m/s^2. ``train``: further TrainArgs
    keywords.
    """
    hp = dict(hyperparams or {})
    if noise:
        hp["policy_kwargs"] = {"log_std_init": SEARCHED_LOG_STD + math.log(SEARCHED_SCALE / 2.0)}
    kw: dict[str, Any] = {"algo": "ppo", "level": "acceleration", "hyperparams_file": str(SEARCHED),
                          "residual_scale": 2.0, "timesteps_factor": 5}
    if hp:
        kw["hyperparams"] = hp
    if env_kwargs:
        kw["env_kwargs"] = env_kwargs
    kw.update(train)
    return kw, f"PPO residual, acceleration level, searched hyperparameters, scale 2 m/s^2{tail}, 5M steps"


#: name -> (TrainArgs keywords, description). ``prior`` is filled in with the best tuned controller.
CONFIGS: dict[str, tuple[dict[str, Any], str]] = {
    "ppo-wrench": ({"algo": "ppo", "level": "wrench"}, "PPO residual, wrench level"),
    "ppo-acc": ({"algo": "ppo", "level": "acceleration", "residual_scale": 1.0},
                "PPO residual, acceleration level"),
    "ppo-acc-h4": ({"algo": "ppo", "level": "acceleration", "residual_scale": 1.0, "history": 4},
                   "PPO residual, acceleration level, history 4"),
    "ppo-acc-h4-asym": ({"algo": "ppo", "level": "acceleration", "residual_scale": 1.0, "history": 4,
                         "asymmetric": True},
                        "PPO residual, acceleration level, history 4, asymmetric critic"),
    "ppo-scratch": ({"algo": "ppo", "prior": None}, "PPO from scratch (no prior)"),
    # The configuration that is best on the validation seeds (ppo-acc) on a weaker prior: tuned ST-SMC (a
    # sliding-mode law of the book, 0.069 m on the benchmark against NLIMC's 0.024 m) leaves more to learn.
    "ppo-acc-stsmc": ({"algo": "ppo", "level": "acceleration", "residual_scale": 1.0, "prior": "st-smc"},
                      "PPO residual on tuned ST-SMC, acceleration level"),
    # Reward variant: the default proximity term exp(-|e| / 0.5 m) is nearly flat at the tuned prior's 2 cm
    # (0.96 against 0.98 per step for 2 cm against 1 cm), so a linear tracking term (-2 |e| per step) is added to
    # give the residual a gradient there; smaller exploration (std 0.2 m/s^2) and twice the steps.
    "ppo-acc-h4-track": ({"algo": "ppo", "level": "acceleration", "residual_scale": 1.0, "history": 4,
                          "env_kwargs": {"reward_weights": {"tracking": 2.0}},
                          "hyperparams": {"policy_kwargs": {"log_std_init": -1.6}}, "timesteps_factor": 2},
                         "PPO residual, acceleration level, history 4, reward + linear tracking, 2x steps"),
    # The best configuration of the Optuna search (python train.py search ..., docs/tasks.md#hyperparameter-search):
    # hyperparameters and residual scale picked on the validation seeds 9000..9031 after 400k-step trials.
    "ppo-acc-searched": ({"algo": "ppo", "level": "acceleration", "hyperparams_file": str(SEARCHED),
                          "residual_scale": SEARCHED_SCALE},
                         "PPO residual, acceleration level, hyperparameters from the Optuna search"),
    # The same, five times longer: does more training move the searched configuration away from a tie?
    "ppo-acc-searched-5m": ({"algo": "ppo", "level": "acceleration", "hyperparams_file": str(SEARCHED),
                             "residual_scale": SEARCHED_SCALE, "timesteps_factor": 5},
                            "PPO residual, acceleration level, searched hyperparameters, 5M steps"),
    "ppo-acc-searched-10m": ({"algo": "ppo", "level": "acceleration", "hyperparams_file": str(SEARCHED),
                              "residual_scale": SEARCHED_SCALE, "timesteps_factor": 10},
                             "PPO residual, acceleration level, searched hyperparameters, 10M steps"),
    # A larger residual bound for the catch-up from rest (86 % of the prior's squared error, results/error_budget.md):
    # an open-loop correction fitted on the nominal plant shortens it by 13 % within +-0.6 m/s^2 (the searched
    # scale) and by 30 % within +-2 m/s^2 (results/catchup_feedforward.md). The searched hyperparameters with scale
    # 2 m/s^2, 5M steps (against ppo-acc-searched-5m): once with the searched log-std (exploration noise 3.3x larger
    # in m/s^2), once with the same noise in m/s^2 as the searched scale.
    "ppo-acc-s2-5m": _scale2(""),
    "ppo-acc-s2-noise-5m": _scale2(" with the searched exploration noise in m/s^2", noise=True),
    # The same with the squared tracking term in the reward (docs/tasks.md#reward): its episode sum is the squared
    # error the score is the root of, where the default proximity term is nearly linear in the error and so
    # weighs the catch-up's large errors less than the RMSE does. With w = 100 per m^2 its slope (2 w ||e||)
    # overtakes the proximity term's (2 per m) above 1 cm of error: the catch-up (up to 0.17 m) is then scored
    # like the squared error, the settled tracking (about 8 mm) still mostly by the proximity term.
    "ppo-acc-s2-sq-5m": _scale2(" with the searched noise, reward + squared tracking 100", noise=True,
                                env_kwargs={"reward_weights": {"tracking_sq": 100.0}}),
    # A longer horizon for the catch-up: at gamma = 0.98 and 100 Hz the return looks about 0.5 s ahead, while the
    # catch-up lasts 1-2 s and a correction early in it pays off later; gamma = 0.995 looks about 2 s ahead.
    "ppo-acc-s2-g995-5m": _scale2(" with the searched noise, gamma 0.995", noise=True, hyperparams={"gamma": 0.995}),
    # Larger updates: the agents keep their catch-up corrections far inside the bound (results/residual_magnitude.md),
    # and the searched learning rate (3.7e-5, picked after 400k-step trials) is conservative; three times it.
    "ppo-acc-s2-lr3-5m": _scale2(" with the searched noise, learning rate x3", noise=True,
                                 hyperparams={"learning_rate": 3 * SEARCHED_LR}),
    # More of the samples in the catch-up: it holds 86 % of the prior's squared error but only the first 2 s of a 20 s
    # episode, a tenth of the samples. Trained on 5 s episodes (the catch-up is then 40 % of the samples, and every
    # 5M steps hold four times as many starts), the prior's clock in the observation capped at 5 s so that after
    # 5 s of a full episode the agent sees the last clock value it was trained on; otherwise as s2-lr3-5m.
    "ppo-acc-s2-lr3-ep5-5m": _scale2(" with the searched noise, learning rate x3, trained on 5 s episodes (clock "
                                     "capped at 5 s)", noise=True, hyperparams={"learning_rate": 3 * SEARCHED_LR},
                                     env_kwargs={"episode_s": 5.0}, clock_cap_s=5.0),
    # Random search instead of a gradient of the return (agents.ars, ARS V2-t): a linear residual on the normalised
    # observation and on a copy of it modulated by exp(-t / 0.5 s), so that its feedback can differ in the catch-up
    # from rest; every candidate flown on the same 16 training seeds per iteration, scored with the tuning objective.
    # Its settings are those of two pilots (40 and 30 iterations, one seed each, scored on training seeds 9000..9015).
    "ars-acc": ({"algo": "ars", "level": "acceleration", "residual_scale": 2.0,
                 "ars": {"taus": (0.5,), "iterations": 60, "snapshot_every": 10}},
                "ARS residual, acceleration level, scale 2 m/s^2, linear on the observation and its clock-modulated "
                "copy (tau 0.5 s), 60 iterations of 16 candidates x 16 training seeds"),
    # The same with the normalised observation clipped at 3 instead of 10: ars-acc improves most episodes but a few
    # rare ones (an extreme plant whose catch-up error reaches 1 m even for NLIMC) blow up, where the linear policy
    # extrapolates far outside its statistics (seen on training seeds 9050..9249: results/ars_tail.md).
    "ars-acc-clip3": ({"algo": "ars", "level": "acceleration", "residual_scale": 2.0,
                       "ars": {"taus": (0.5,), "iterations": 60, "snapshot_every": 10, "clip_obs": 3.0}},
                      "ARS residual as ars-acc, normalised observation clipped at 3 instead of 10"),
    # ars-acc-clip3 plus an open-loop time basis: 11 hat functions of the clock, 0.1 s apart over the first second,
    # height 30 (agents.ars_policy), so that the residual can learn a feedforward through the catch-up as well as a
    # feedback. Picked on training seeds 9000..9049 among one-seed pilots of heights 5, 15 and 30 and of 21 knots
    # (2 s) at height 15: -10.0, -12.2, -12.5 and -8.3 % against NLIMC, where clip3's seed 0 is at -3.7 %.
    "ars-acc-ff30": ({"algo": "ars", "level": "acceleration", "residual_scale": 2.0,
                      "ars": {"taus": (0.5,), "iterations": 60, "snapshot_every": 10, "clip_obs": 3.0,
                              "knots": 11, "knot_dt": 0.1, "knot_scale": 30.0}},
                     "ARS residual as ars-acc-clip3, plus an open-loop feedforward over the first second (11 hat "
                     "functions of the clock, 0.1 s apart, height 30)"),
    # ars-acc-ff30 without the plain copy of the observation: every feature fades with the clock (the modulated
    # copy with exp(-t / 0.5 s), the hat functions by 1.1 s), so after the catch-up the agent flies as NLIMC. Its
    # one-seed pilot on training seeds 9000..9049: -16.0 % against NLIMC, where ars-acc-ff30's seed 0 is at -12.5 %
    # (ars-acc-ff30's seeds 1 and 3 were 12-13 % worse than NLIMC after t = 2 s there).
    "ars-acc-ff30-fade": ({"algo": "ars", "level": "acceleration", "residual_scale": 2.0,
                           "ars": {"taus": (0.5,), "iterations": 60, "snapshot_every": 10, "clip_obs": 3.0,
                                   "knots": 11, "knot_dt": 0.1, "knot_scale": 30.0, "plain": False}},
                          "ARS residual as ars-acc-ff30 without the plain copy of the observation: the residual "
                          "fades out with the clock"),
    # ars-acc-ff30-fade trained on a wider plant distribution: mass factor U[0.6, 1.4] instead of U[0.7, 1.3] (the
    # default task's, on which it is evaluated). ars-acc-ff30-fade's agents blow up on the lightest vehicles of the
    # task (mass factor about 0.7: the z push of the catch-up makes them climb, NLIMC cuts the thrust until rotors
    # stop and loses attitude authority; results/ars_tail.md, results/tail_episode.md). One-seed pilots on training
    # seeds 9000..9249 against NLIMC, where ars-acc-ff30-fade's seed 0 is at -7.7 % (median -16.4 %): this one
    # -16.2 % (median -13.2 %); a tail term in J of weight 0.05 / 0.2 +19 / +13 %; the feedback held to 2 of a
    # 4 m/s^2 box -1.4 %; 21 knots 0.05 s apart +18 %; observation clipped at 1 instead of 3 -1.9 %.
    "ars-acc-ff30-fade-m40": ({"algo": "ars", "level": "acceleration", "residual_scale": 2.0,
                               "ars": {"taus": (0.5,), "iterations": 60, "snapshot_every": 10, "clip_obs": 3.0,
                                       "knots": 11, "knot_dt": 0.1, "knot_scale": 30.0, "plain": False,
                                       "env_kwargs": {"randomize_ranges": {"m": 0.4}}}},
                              "ARS residual as ars-acc-ff30-fade, trained with the mass randomised +-40 % instead of "
                              "+-30 %"),
    # Its ablation without any feedback: no feature but the 11 hat functions of the clock (no taus, no plain copy),
    # so the residual is one open-loop correction of the catch-up, the same in every episode. One-seed pilot on
    # training seeds 9000..9249 (results/pilots_m40_structure.md): -22.0 % against NLIMC (median -9.6 %), where
    # ars-acc-ff30-fade-m40's seed 0 is at -16.2 % (median -13.2 %).
    "ars-acc-ffonly-m40": ({"algo": "ars", "level": "acceleration", "residual_scale": 2.0,
                            "ars": {"taus": (), "iterations": 60, "snapshot_every": 10, "clip_obs": 3.0,
                                    "knots": 11, "knot_dt": 0.1, "knot_scale": 30.0, "plain": False,
                                    "env_kwargs": {"randomize_ranges": {"m": 0.4}}}},
                           "ARS open-loop feedforward alone (11 knots over the first second, no feedback), trained "
                           "as ars-acc-ff30-fade-m40"),
    # ars-acc-ff30-fade-m40 with the best snapshot kept (select_seeds: every 10th iteration and the last scored by J
    # on training seeds 9500..9699, agents.ars). The selection draws nothing from the run's generator, so the runs
    # train the same weights as ars-acc-ff30-fade-m40's. Chosen on training seeds: on 9000..9249 the five
    # selected snapshots of ars-acc-ff30-fade-m40's runs are -23.3 % against NLIMC on average where their final
    # weights are -18.1 % (fewer blow-ups), but -10.0 % against -12.3 % by the median (snapshots scored offline with
    # one axis's torque TV in J; the runs, scoring all three, kept the same five snapshots).
    "ars-acc-ff30-fade-m40-sel": ({"algo": "ars", "level": "acceleration", "residual_scale": 2.0,
                                   "ars": {"taus": (0.5,), "iterations": 60, "snapshot_every": 10, "clip_obs": 3.0,
                                           "knots": 11, "knot_dt": 0.1, "knot_scale": 30.0, "plain": False,
                                           "env_kwargs": {"randomize_ranges": {"m": 0.4}}, "select_seeds": 200}},
                                  "ARS residual as ars-acc-ff30-fade-m40, the snapshot with the lowest J on 200 "
                                  "training seeds kept"),
    # The algorithm axis of the ablation (off-policy, below): SAC, TD3, TQC, CrossQ.
    **{f"{algo}-acc": _off_policy(algo) for algo in ("sac", "td3", "tqc", "crossq")},
    # TD3 with the hyperparameters and residual scale of its Optuna search (100k-step trials, validation seeds
    # 9000..9031) on the td3-acc footing; 200k steps like td3-acc.
    "td3-acc-searched": ({"algo": "td3", "level": "acceleration", "n_envs": 64,
                          "hyperparams_file": str(TD3_SEARCHED), "residual_scale": _searched_scale(TD3_SEARCHED),
                          "timesteps_factor": 0.2},
                         "TD3 residual, acceleration level, 64 sub-envs, hyperparameters from the Optuna search, "
                         "200k steps"),
}


def best_tuned() -> tuple[str, dict[str, Any]]:
    """The controller with the lowest tuning objective on the training seeds, and its provenance."""
    best: tuple[float, str, dict[str, Any]] | None = None
    for path in sorted((ROOT / "baselines" / "tuned").glob("*.json")):
        prov = json.loads(path.read_text())["provenance"]
        if best is None or prov["best_value"] < best[0]:
            best = (float(prov["best_value"]), path.stem, prov)
    if best is None:
        raise SystemExit("no tuned gain sets in baselines/tuned/: run `python train.py tune --controller all` first")
    return best[1], best[2]


def _prior(kw: dict[str, Any]) -> str | None:
    """A configuration's prior: the one it names (None: from scratch), else the best tuned controller."""
    return kw["prior"] if "prior" in kw else best_tuned()[0]


def train_args(name: str, seed: int, timesteps: int) -> Any:
    """The TrainArgs of one (configuration, seed)."""
    from agents.train import TrainArgs

    kw, _ = CONFIGS[name]
    prior = _prior(kw)
    extra = {k: v for k, v in kw.items() if k not in ("prior", "timesteps_factor", "ars")}
    timesteps = int(timesteps * float(kw.get("timesteps_factor", 1)))
    # The prior flies its tuned gains (explicitly: the configuration must not depend on a default).
    prior_config = {"gains": "tuned"} if prior else {}
    extra.setdefault("hyperparams_file", str(HYPERPARAMS))
    return TrainArgs(prior=prior, prior_config=prior_config, total_timesteps=timesteps, seed=seed, eval_seeds=0,
                     out=str(RUNS / name / f"seed{seed}"), progress=False,
                     snapshot_every=max(timesteps // 8, 1), checkpoint_every=0, **extra)


def ars_args(name: str, seed: int) -> Any:
    """The ARSArgs of one (ARS configuration, seed): the prior flies its tuned gains, as for every configuration."""
    from agents.ars import ARSArgs

    kw, _ = CONFIGS[name]
    prior = _prior(kw)
    if prior is None:  # an ARS agent is a residual: CONFIGS never names one from scratch
        raise ValueError(f"ARS configuration {name} has no prior")
    return ARSArgs(prior=prior, prior_config={"gains": "tuned"}, level=kw["level"],
                   residual_scale=kw["residual_scale"], seed=seed, out=str(RUNS / name / f"seed{seed}"), **kw["ars"])


def cmd_train(ns: argparse.Namespace) -> None:
    """Train every (configuration, seed) of ``ns``."""
    from agents.ars import train as train_ars
    from agents.evaluate import single_threaded
    from agents.train import train

    for name in ns.configs:
        for seed in ns.seeds:
            t0 = time.perf_counter()
            if CONFIGS[name][0]["algo"] == "ars":
                with single_threaded():
                    run = train_ars(ars_args(name, seed))
                if not (run / "timing.json").is_file():  # stopped by SIGINT/SIGTERM after a checkpoint
                    raise SystemExit(f"{name} seed {seed} stopped; python train.py ars --resume {run} continues it")
                steps = json.loads((run / "timing.json").read_text())["train_steps"]
                print(f"{name} seed {seed}: {steps:.0f} steps in {time.perf_counter() - t0:.0f} s", flush=True)
                continue
            res = train(train_args(name, seed, ns.timesteps))
            print(f"{name} seed {seed}: {res.timing['train_steps']:.0f} steps in {time.perf_counter() - t0:.0f} s "
                  f"({res.timing['train_steps_per_s']:.0f} steps/s)", flush=True)


def agent_folders(name: str) -> list[tuple[pathlib.Path, pathlib.Path]]:
    """(run folder, agent folder) of each finished seed of a configuration, in seed order.

    The agent is the run's final weights, or its best/ folder (the snapshot chosen on training seeds
    9500.., agents.ars) for an ARS configuration with ``select_seeds``.
    """
    from agents.ars import BEST_DIR

    best = CONFIGS[name][0].get("ars", {}).get("select_seeds", 0) > 0
    runs = sorted((RUNS / name).glob("seed*"), key=lambda p: int(p.name[4:]))
    return [(r, r / BEST_DIR if best else r) for r in runs if (r / "model.zip").exists()]


def rows_by(ev: Any, policy: str, key: str) -> np.ndarray:
    """One policy's ``key`` per episode of an evaluation, in seed order."""
    rows = sorted((r for r in ev.rows if r["policy"] == policy), key=lambda r: r["seed"])
    return np.array([float(r[key]) for r in rows])


def snapshot_spec(run: pathlib.Path, steps: int, folder: pathlib.Path) -> Any:
    """The agent spec of one snapshot of ``run``, named ``<run>@<env steps>``."""
    from agents.evaluate import load_agent

    # A snapshot folder plus its run's config.yml is a run folder load_agent understands.
    shutil.copy2(run / "config.yml", folder / "config.yml")
    return dataclasses.replace(load_agent(folder), name=f"{run.name}@{steps}")


def _tv(ev: Any, policy: str) -> np.ndarray:
    return sum(rows_by(ev, policy, f"tv_u{i}") for i in (2, 3, 4))  # type: ignore[return-value]


def cmd_report(ns: argparse.Namespace) -> None:
    """Select, evaluate, ship and write results/agents.md (module docstring)."""
    from agents.checkpoint import snapshots
    from agents.evaluate import EvalConfig, evaluate, load_agent
    from agents.stats import describe, paired_difference

    prior_id, prov = best_tuned()
    seeds_eval = ns.eval_seeds
    lines: list[str] = []
    table: list[dict[str, Any]] = []
    curves: dict[str, dict[int, list[float]]] = {}
    for name in ns.configs:
        folders = agent_folders(name)
        runs = [r for r, _ in folders]
        if not runs:
            print(f"{name}: no trained runs, skipped")
            continue
        specs = [dataclasses.replace(load_agent(f), name=f"{name}/{r.name}") for r, f in folders]
        # Selection of the shipped seed on training seeds (validation), never on evaluation seeds.
        # The configuration's own prior (the best baseline for a from-scratch agent) and the best tuned baseline.
        own = train_args(name, 0, 1).prior or prior_id
        val = evaluate([*specs, own], EvalConfig(seeds=VALIDATION_SEEDS, allow_train_seeds=True, jobs=ns.jobs,
                                                 save_logs=False, progress=False))
        val_rows = {s.name: rows_by(val, s.name, "rmse_3d") for s in specs}
        val_rmse = {k: float(np.mean(v)) for k, v in val_rows.items()}
        chosen = min(val_rmse, key=lambda k: val_rmse[k])
        # Comparing configurations is done here too, on training seeds: the configuration's mean over its agents
        # against its prior, paired on the validation seeds.
        val_own = rows_by(val, own, "rmse_3d")
        val_diff = paired_difference(np.mean(list(val_rows.values()), axis=0), val_own)
        val_prior = float(np.mean(val_own))
        ev = evaluate([*specs, *dict.fromkeys([own, prior_id])],
                      EvalConfig(seeds=seeds_eval, jobs=ns.jobs, save_logs=False, progress=False, reference=own,
                                 out=str(RUNS / name / "eval")))
        agents_rmse = np.mean([rows_by(ev, s.name, "rmse_3d") for s in specs], axis=0)
        agents_crash = np.mean([rows_by(ev, s.name, "crashed") for s in specs], axis=0)
        agents_tv = np.mean([_tv(ev, s.name) for s in specs], axis=0)
        agents_sat = np.mean([rows_by(ev, s.name, "sat_frac") for s in specs], axis=0)
        p_rmse = rows_by(ev, own, "rmse_3d")
        d = describe(agents_rmse)
        diff = paired_difference(agents_rmse, p_rmse)
        diff_best = paired_difference(agents_rmse, rows_by(ev, prior_id, "rmse_3d"))
        per_seed_means = [float(np.mean(rows_by(ev, s.name, "rmse_3d"))) for s in specs]
        p_improve = float(np.mean([np.mean(rows_by(ev, s.name, "rmse_3d") < p_rmse) for s in specs]))
        # The same comparison on each side of the start transient (quav_gym.metrics.SETTLE_AFTER_S): a seed on
        # which an agent ended before the split has no settled value; paired_difference drops it and counts.
        split = {}
        for key in ("rmse_start", "rmse_settled"):
            a_k = np.mean([rows_by(ev, s.name, key) for s in specs], axis=0)
            p_k = rows_by(ev, own, key)
            both = ~(np.isnan(a_k) | np.isnan(p_k))
            pd_k = paired_difference(a_k, p_k)
            split[key] = {"agent": describe(a_k[both]), "prior": describe(p_k[both]), "diff": pd_k,
                          "rel": pd_k["diff_mean"] / float(np.mean(p_k[both]))}
        table.append({"config": name, "desc": CONFIGS[name][1], "n_agents": len(specs), "rmse": d,
                      "crash": float(np.mean(agents_crash)), "tv": float(np.mean(agents_tv)),
                      "sat": float(np.mean(agents_sat)), "diff": diff, "diff_best": diff_best, "prior": own,
                      "report": ns.out,
                      "rel": diff["diff_mean"] / float(np.mean(p_rmse)), "p_improve": p_improve,
                      "per_seed": per_seed_means, "chosen": chosen, "val": val_rmse, "split": split,
                      "val_diff": val_diff, "val_prior": val_prior,
                      "prior_rmse": describe(p_rmse), "prior_crash": float(np.mean(rows_by(ev, own, "crashed"))),
                      "prior_tv": float(np.mean(_tv(ev, own))),
                      "prior_sat": float(np.mean(rows_by(ev, own, "sat_frac"))),
                      "steps": json.loads((runs[0] / "timing.json").read_text()).get("train_steps"),
                      "train_s": [json.loads((r / "timing.json").read_text())["train_s"] for r in runs]})
        ship(*folders[[s.name for s in specs].index(chosen)], name, table[-1])
        # Learning curves: every snapshot of every seed on the first curve seeds (reporting only).
        # Points by snapshot index, at the mean step count over the seeds: PPO's seeds snapshot at the same steps,
        # ARS's at slightly different ones (an episode that crashes is shorter).
        by_index: dict[int, list[tuple[int, float]]] = {}
        for run in runs:
            # Every other snapshot (4 points per run): each snapshot is one batched rollout whose cost is per step,
            # not per seed, so the points, not the seeds, set the report's wall time.
            snaps = snapshots(run)[1::2]
            snap_specs = [snapshot_spec(run, steps, folder) for steps, folder in snaps]
            if snap_specs:
                cev = evaluate(snap_specs, EvalConfig(seeds=ns.curve_seeds, jobs=ns.jobs, save_logs=False,
                                                      progress=False))
                for k, ((steps, _), sp) in enumerate(zip(snaps, snap_specs, strict=True)):
                    by_index.setdefault(k, []).append((steps, float(np.mean(rows_by(cev, sp.name, "rmse_3d")))))
        curves[name] = {int(np.mean([st for st, _ in pts]) + 0.5): [v for _, v in pts] for pts in by_index.values()}
    priors = list(dict.fromkeys([prior_id, *(r["prior"] for r in table)]))
    pev = evaluate(priors, EvalConfig(seeds=ns.curve_seeds, jobs=1, save_logs=False, progress=False))
    prior_curves = {p: float(np.mean(rows_by(pev, p, "rmse_3d"))) for p in priors}
    plot_curves(curves, prior_id, prior_curves, RESULTS / ns.curves)
    write_markdown(table, prior_id, prov, seeds_eval, lines, RESULTS / ns.out, ns.curves)


def ship(run: pathlib.Path, folder: pathlib.Path, name: str, row: dict[str, Any]) -> None:
    """Copy the chosen agent (``folder``: the run or its best/) under results/agents/<name>/ with a summary."""
    dest = RESULTS / "agents" / name
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    for f in ("model.zip", "vecnormalize.pkl", "config.yml", "best.json"):
        if (folder / f).exists():
            shutil.copy2(folder / f, dest / f)
    d = row["rmse"]
    (dest / "summary.md").write_text(
        f"# {name}: {row['desc']}\n\nShipped run: `{folder.relative_to(ROOT)}` (seed {run.name[4:]}), chosen as the "
        "best "
        f"of {row['n_agents']} training seeds on the validation seeds 9000..9049 (training range; mean RMSE "
        f"{row['val'][row['chosen']]:.4f} m).\n\nThe configuration (mean of its {row['n_agents']} agents) on the "
        f"evaluation seeds: RMSE {d['mean']:.4f} m [{d['mean_lo']:.4f}, {d['mean_hi']:.4f}]; see "
        f"results/{row.get('report', 'agents.md')}.\n\n"
        f"`python train.py eval --policies results/agents/{name}` flies it.\n")


def plot_curves(curves: dict[str, dict[int, list[float]]], prior_id: str, prior_rmse: dict[str, float],
                path: pathlib.Path) -> None:
    """Mean and 95 % bootstrap band over seeds of the snapshot RMSE against env steps."""
    from agents.report import pyplot
    from agents.stats import bootstrap_ci

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, curve in curves.items():
        if not curve:
            continue
        steps = sorted(curve)
        mean = [float(np.mean(curve[s])) for s in steps]
        lo_hi = [bootstrap_ci(np.array(curve[s]), "mean") if len(curve[s]) > 1 else (mean[i], mean[i])
                 for i, s in enumerate(steps)]
        ax.plot(steps, mean, marker="o", label=name)
        ax.fill_between(steps, [a for a, _ in lo_hi], [b for _, b in lo_hi], alpha=0.2)
    for k, (pid, value) in enumerate(prior_rmse.items()):
        label = f"best tuned baseline ({pid}; the prior of the others)" if pid == prior_id else f"prior {pid}"
        ax.axhline(value, color="k", ls=("--", ":", "-.")[k % 3], label=label)
    ax.set_xlabel("env steps")
    ax.set_ylabel("evaluation RMSE 3-D [m] (first 20 evaluation seeds)")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


#: Column of the settled comparison in the configuration table (read back by scripts/ablation_table).
SETTLED_HEAD = f"settled (t >= {SETTLE_AFTER_S:g} s): agent - prior [95 % CI]"


def write_markdown(table: list[dict[str, Any]], prior_id: str, prov: dict[str, Any], n_eval: int,
                   extra: list[str], path: pathlib.Path, curves: str) -> None:
    """results/agents.md (or ``path``): the ablation table and the paired comparisons."""
    from agents.stats import diff_cell, mean_cell

    if not table:
        return
    cmd = " ".join(["python scripts/agents_experiment.py", *sys.argv[1:]])
    out = ["# Residual agents against the best tuned SMC", "",
           f"Command: `python scripts/agents_experiment.py train` then `{cmd}` "
           f"(2-core AMD EPYC, one torch thread, {time.strftime('%Y-%m-%d')}).", "",
           f"Best tuned baseline: `{prior_id}` with `gains=\"tuned\"` (lowest tuning objective on the training "
           f"seeds: {prov['best_value']:.4f}, study `{prov.get('study')}`), the prior of every configuration that "
           f"names no other. Every configuration: 5 training seeds, scored on {n_eval} paired evaluation seeds "
           f"10000..{10000 + n_eval - 1} of the default task; the configuration's RMSE on a seed is the mean over "
           "its 5 agents. Differences are agent - prior and agent - best baseline (negative = better), 95 % "
           "bootstrap CIs.", ""]
    seen: set[str] = set()
    for r in table:
        if r["prior"] in seen:
            continue
        seen.add(r["prior"])
        pr = r["prior_rmse"]
        out.append(f"Prior `{r['prior']}` (tuned): RMSE {pr['mean']:.4f} m [{pr['mean_lo']:.4f}, {pr['mean_hi']:.4f}], "
                   f"IQM {pr['iqm']:.4f} m, crash rate {r['prior_crash']:.3f}, torque TV {r['prior_tv']:.2f} N m/s, "
                   f"saturation {r['prior_sat']:.3f}.")
    out += ["", "| configuration | prior | steps/seed | RMSE mean [95 % CI] | IQM | agent - prior [95 % CI] | "
            "relative | agent - best baseline [95 % CI] | P(improve) | crash | torque TV [N m/s] | sat | "
            f"{SETTLED_HEAD} | per-seed means | train s/seed |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in table:
        d, df, db = r["rmse"], r["diff"], r["diff_best"]
        sd = r["split"]["rmse_settled"]
        out.append(f"| {r['desc']} (`{r['config']}`) | {r['prior']} | {r['steps']:.0f} | {mean_cell(d)} | "
                   f"{d['iqm']:.4f} | {diff_cell(df)} | {100 * r['rel']:+.1f} % | {diff_cell(db)} | "
                   f"{r['p_improve']:.2f} | {r['crash']:.3f} | "
                   f"{r['tv']:.2f} | {r['sat']:.3f} | {diff_cell(sd['diff'])} ({100 * sd['rel']:+.1f} %) | "
                   f"{', '.join(f'{x:.3f}' for x in r['per_seed'])} | {np.median(r['train_s']):.0f} |")
    split_s = f"{SETTLE_AFTER_S:g} s"
    out += ["", f"Where the difference is made: the same paired comparison on each side of t = {split_s} "
            f"(`rmse_start`, `rmse_settled` of quav_gym.metrics). The vehicle starts at rest on a reference that "
            f"already moves at 1 m/s, so the first second is a catch-up transient that holds most of the squared "
            f"error; from {split_s} on it is tracking under wind and plant error. Pairs = evaluation seeds on which "
            "every agent and the prior have a value on that side (an episode that ended before the split has no "
            "settled part).", "",
            f"| configuration (split at {split_s}) | prior start RMSE [m] | agent start RMSE [m] | start: agent - "
            "prior [95 % CI] | prior settled RMSE [m] | agent settled RMSE [m] | settled: agent - prior [95 % CI] | "
            "pairs |", "|---|---|---|---|---|---|---|---|"]
    for r in table:
        st, se = r["split"]["rmse_start"], r["split"]["rmse_settled"]
        out.append(f"| `{r['config']}` | {mean_cell(st['prior'])} | {mean_cell(st['agent'])} | {diff_cell(st['diff'])} "
                   f"({100 * st['rel']:+.1f} %) | {mean_cell(se['prior'])} | {mean_cell(se['agent'])} | "
                   f"{diff_cell(se['diff'])} ({100 * se['rel']:+.1f} %) | {se['diff']['n']:.0f} |")
    v0, v1 = VALIDATION_SEEDS[0], VALIDATION_SEEDS[-1]
    out += ["", f"Selection between configurations, on training seeds only: the same paired comparison on the "
            f"validation seeds {v0}..{v1} (the seeds that also pick each configuration's shipped agent).", "",
            f"| configuration | prior RMSE, seeds {v0}..{v1} [m] | agent - prior [95 % CI] | relative |",
            "|---|---|---|---|"]
    for r in table:
        vd = r["val_diff"]
        out.append(f"| `{r['config']}` | {r['val_prior']:.4f} | {diff_cell(vd)} | "
                   f"{100 * vd['diff_mean'] / r['val_prior']:+.1f} % |")
    out += ["", "Training wall time (`train s/seed`, median over the seeds): two or three processes shared the 2 "
            "cores, so it is an upper bound.",
            "", f"Learning curves: `results/{curves}` (mean and 95 % CI over the 5 seeds of each configuration's "
            "snapshots on the first 20 evaluation seeds; the horizontal lines are the priors).", "",
            "Shipped agents (`results/agents/<configuration>/`, the best seed on the validation seeds "
            "9000..9049): " + ", ".join(f"`{r['config']}` ({r['chosen'].split('/')[-1]})" for r in table) + ".",
            *extra]
    path.write_text("\n".join(out) + "\n")


def main() -> None:
    """Command line (module docstring)."""
    from agents.seeds import parse_seed_spec

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    t.add_argument("--seeds", default="0-4")
    t.add_argument("--timesteps", type=int, default=1_000_000)
    r = sub.add_parser("report")
    r.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    r.add_argument("--eval-seeds", type=int, default=100)
    r.add_argument("--curve-seeds", type=int, default=20)
    r.add_argument("--jobs", type=int, default=1)
    r.add_argument("--out", default="agents.md", help="Markdown file under results/")
    r.add_argument("--curves", default="agents/learning_curves.png", help="figure under results/")
    ns = ap.parse_args()
    if ns.cmd == "train":
        seeds = parse_seed_spec(ns.seeds)
        ns.seeds = list(range(seeds)) if isinstance(seeds, int) else seeds
        cmd_train(ns)
    else:
        cmd_report(ns)


if __name__ == "__main__":
    main()
