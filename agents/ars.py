"""Augmented Random Search (Mania, Guy & Recht 2018, ARS V2-t) of a residual agent, on the batched engine.

ARS is an RL method that needs no value function and no per-step credit assignment. It perturbs the policy's
weights in random directions, flies every perturbed policy, and steps the weights along the directions whose
episodes scored better. That suits this task: most of the score is made in the first two seconds (the catch-up from
rest), and the return of a whole episode is the score itself.

One iteration, with weights W (the linear policy of :mod:`agents.ars_policy`):

1. draw ``directions`` Gaussian directions d_k and ``episodes`` training seeds (from 0..8999; the validation seeds
   9000.. of reports and searches are never flown);
2. fly W + noise * d_k and W - noise * d_k on each of those seeds: every candidate on the same seeds (common random
   numbers), all of them at once on the batched engine (:func:`agents.rollout.rollout_batch` with one row per
   (candidate, seed));
3. score each episode with the tuning objective J = RMSE + crash_penalty * crashed + chatter_weight * torque TV
   (:func:`agents.tune.objective_value`, its default weights), so the return of a candidate is -mean J over the
   seeds. Optionally (``tail_weight`` > 0) it also pays, as tuning's tail term does, tail_weight times the mean
   peak position error of its worst ``tail_fraction`` of episodes (at least one: the worst of 16), so that a
   candidate that nearly blows up on any of its seeds scores worse before it does;
4. keep the ``top`` directions with the best max(r+, r-) and set W += step_size / (top * sigma_r) * sum
   (r+ - r-) d_k, where sigma_r is the standard deviation of the kept returns.

The observation statistics (VecNormalize, fixed for the run) come from ``stats_episodes`` episodes of the prior
alone. Entries that hardly vary there (std below 1 % of the statistics' own scale) are given a huge variance, so
the policy ignores them. The run folder has what :func:`agents.evaluate.load_agent` reads: ``model.zip`` (an
``sb3_contrib.ARS`` model), ``vecnormalize.pkl`` and ``config.yml`` (algorithm ``ars``). It also has
``timing.json``, ``progress.csv`` (one row per iteration), ``snapshots/<env steps>/`` and, with ``select_seeds``,
``best/``: the snapshot (or final weights) with the lowest J on held-out training seeds (SELECT_SEEDS). So
``python train.py eval --policies RUN`` and the agents report work on it unchanged.

``python train.py ars --seed 0 --out runs/ars/seed0`` trains one run (``--help`` for the settings).

Checkpoints: the loop's whole state (W in float64, the generator's state, the observation statistics, the env steps
and the progress rows) is small, so it is written after every iteration to ``checkpoints/ars_state.json``
(atomically, as :mod:`agents.checkpoint` writes SB3 checkpoints). SIGINT or SIGTERM ends the run cleanly after the
iteration in flight, without ``model.zip``, and ``python train.py ars --resume RUN`` (:func:`resume_args`, then
:func:`train` with ``resume=True``) continues it from its config.yml to the same iterations: the resumed run ends
with the same weights, bit for bit, as one that was never stopped (tested). ``--resume RUN --iterations N`` continues
it, a finished run too, to N iterations in all: the run configured with N from the start, bit for bit (tested).
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml
from gymnasium import spaces

import baselines
from agents import envs
from agents.checkpoint import CHECKPOINT_DIR, StopOnSignal, atomic_write
from agents.residual import ACTION_DIMS, LEVELS, ResidualPolicy, check_prior_level
from agents.rollout import rollout_batch
from agents.runio import plain, versions, write_csv
from agents.seeds import check_train_seed
from agents.tune import episode_terms, objective_value, tail_mean
from quav_gym import metrics, scenarios
from quav_gym.env import OBS_BOUND

#: Training seeds ARS draws its episodes from: below the validation seeds 9000.. (reports, searches).
ARS_SEEDS = range(0, 9000)
#: Training seeds of the selection of the best snapshot (``select_seeds``): the first N of them. Disjoint from
#: ARS_SEEDS and from the seeds reports and pilots score on (9000..9249), and below the evaluation seeds.
SELECT_SEEDS = range(9500, 10000)
#: The best snapshot's folder in the run folder, and the record of its score.
BEST_DIR = "best"
#: Std below which an observation entry counts as constant in the statistics (units of that entry).
CONSTANT_STD = 1e-2
#: The variance given to a constant entry: it then normalises to about 0, whatever it does later.
IGNORED_VAR = 1e18
#: The ARS checkpoint, in the run folder's checkpoints/ (module docstring).
STATE_FILE = "ars_state.json"


@dataclass
class ARSArgs:
    """Everything an ARS run depends on (one command-line option per field)."""

    prior: str = "nlimc"
    """Registry id of the controller the residual corrects."""
    prior_config: dict[str, Any] = field(default_factory=lambda: {"gains": "tuned"})
    """Constructor options of the prior."""
    level: str = "acceleration"
    """Residual level: wrench or acceleration (docs/controllers.md#residual-levels)."""
    residual_scale: float = 2.0
    """Largest residual per entry: m/s^2 at the acceleration level, normalised units at the wrench level."""
    taus: tuple[float, ...] = (0.5,)
    """Time constants [s] of the clock-modulated copies of the features (empty: a plain linear policy)."""
    knots: int = 0
    """Hat functions of an open-loop basis of the clock appended to the features, centred at 0, knot_dt, ... s
    (0: none): a feedforward through the catch-up, the same in every episode (agents.ars_policy)."""
    knot_dt: float = 0.1
    """Spacing and half-width of the hat functions [s]."""
    knot_scale: float = 5.0
    """Height of the hat functions: a weight perturbation moves the feedforward that many times as far as it
    moves the feedback on a feature of unit size."""
    knot_inputs: tuple[int, ...] = ()
    """Entries of the residual observation (0-based indices, agents.residual) whose normalised values times each hat
    function are features too: a feedback on them whose gains vary with time through the catch-up, so the
    correction can depend on what the episode has shown so far (empty: none; needs knots)."""
    knot_input_scale: float = 1.0
    """Height of those products: a weight perturbation moves their part of the residual that many times as far as it
    moves the feedback on a feature of unit size (as knot_scale does for the time basis)."""
    plain: bool = True
    """Whether the normalised observation itself is a feature. False: only its clock-modulated copies and the time
    basis are, so the residual fades out with the clock and the agent flies as its prior after the catch-up."""
    feedback_bound: float = 1.0
    """Bound of the feedback part of the residual, in (0, 1] of residual_scale (1: none). Below 1 only the
    feedforward of the time basis may use the rest of the box (agents.ars_policy); needs knots."""
    iterations: int = 60
    """ARS iterations."""
    directions: int = 8
    """Random directions per iteration (2x that many candidates)."""
    top: int = 4
    """Best directions kept for the step."""
    episodes: int = 16
    """Training seeds per iteration, the same for every candidate."""
    noise: float = 0.003
    """Perturbation size along a direction (weights act on normalised features)."""
    step_size: float = 0.002
    """Step size of the update."""
    stats_episodes: int = 32
    """Episodes of the prior alone for the observation statistics."""
    clip_obs: float = 10.0
    """Bound of the normalised observation (VecNormalize's clip_obs): how far outside the statistics an entry may
    push the linear policy."""
    crash_penalty: float = 10.0
    """Weight of the crash rate in J [m] (as tuning)."""
    chatter_weight: float = 0.01
    """Weight of the torque TV in J [m per N m/s] (as tuning)."""
    tail_weight: float = 0.0
    """Weight in J of the mean peak position error of a candidate's worst episodes [m per m] (0: off)."""
    tail_fraction: float = 0.05
    """Fraction of a candidate's episodes in that mean, in (0, 1] (the worst ceil(fraction * episodes), >= 1)."""
    seed: int = 0
    """The run's seed: directions and the draws of training seeds (0..9999)."""
    scenario: str = "default"
    """Scenario of training."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Further gym.make keywords of training."""
    snapshot_every: int = 10
    """Iterations between snapshots (for learning curves); 0: none."""
    select_seeds: int = 0
    """Training seeds (the first N of 9500..9999) on which every snapshot and the final weights are scored with J,
    on the scenario itself (without env_kwargs); the best so far is kept in best/ of the run folder, as SB3's
    EvalCallback keeps best_model (0: none; needs snapshots)."""
    out: str | None = None
    """Run folder; None: runs/ars/<prior>-seed<seed>."""

    def validate(self) -> ARSArgs:
        """Check every field (ValueError/TypeError naming it); returns self."""
        if self.prior not in baselines.REGISTRY:
            baselines.make(self.prior)  # ValueError with suggestions
        if self.level not in LEVELS:
            raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {self.level!r}")
        check_prior_level(baselines.REGISTRY[self.prior], self.level)
        for name in ("residual_scale", "noise", "step_size", "clip_obs", "knot_dt", "knot_scale",
                     "knot_input_scale"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        for name in ("crash_penalty", "chatter_weight", "tail_weight"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")
        for name in ("iterations", "directions", "top", "episodes", "stats_episodes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        for name, of in (("tail_fraction", ""), ("feedback_bound", " of residual_scale")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= 1:
                raise ValueError(f"{name} must be a fraction in (0, 1]{of}, got {v!r}")
        if self.feedback_bound < 1 and not self.knots:
            raise ValueError("feedback_bound < 1 needs knots: without a time basis it only lowers residual_scale")
        if self.top > self.directions:
            raise ValueError(f"top must be at most directions ({self.directions}), got {self.top}")
        for name, zero in (("knots", "no time basis"), ("snapshot_every", "none"), ("select_seeds", "none")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name} must be an integer >= 0 (0: {zero}), got {v!r}")
        if self.select_seeds > len(SELECT_SEEDS):
            raise ValueError(f"select_seeds must be at most {len(SELECT_SEEDS)} (seeds {SELECT_SEEDS.start}.."
                             f"{SELECT_SEEDS.stop - 1}), got {self.select_seeds}")
        if self.select_seeds and not self.snapshot_every:
            raise ValueError("select_seeds needs snapshots (snapshot_every >= 1): the candidates are the snapshots")
        if not isinstance(self.plain, bool):
            raise TypeError(f"plain must be True or False, got {self.plain!r}")
        self.taus = tuple(self.taus)
        if not all(isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) and t > 0
                   for t in self.taus):
            raise ValueError(f"taus must be positive time constants [s], got {self.taus!r}")
        self.knot_inputs = tuple(self.knot_inputs)
        if not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in self.knot_inputs) \
                or len(set(self.knot_inputs)) != len(self.knot_inputs):
            raise ValueError(f"knot_inputs must be distinct indices >= 0 into the residual observation, got "
                             f"{self.knot_inputs!r}")
        if self.knot_inputs and not self.knots:
            raise ValueError("knot_inputs need knots: they are multiplied by the hat functions")
        if not (self.plain or self.taus or self.knots):
            raise ValueError("plain=False needs taus or knots: the policy would have no features")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise TypeError(f"seed must be an int, got {self.seed!r}")
        check_train_seed(self.seed)
        scenarios.get(self.scenario)
        if not isinstance(self.env_kwargs, dict) or "scenario" in self.env_kwargs:
            raise ValueError("env_kwargs must be a dict of gym.make keywords without the scenario (give it as "
                             f"scenario), got {self.env_kwargs!r}")
        return self

    def run_dir(self) -> pathlib.Path:
        """The run folder."""
        return pathlib.Path(self.out) if self.out else pathlib.Path("runs") / "ars" / f"{self.prior}-seed{self.seed}"


class _Bank:
    """The model the trainer's ResidualPolicy asks: row i of a batch flies ``weights[i // rows_per]``.

    With ``weights`` None it returns zeros and records the raw observations (the statistics pass).
    """

    def __init__(self, action_dim: int, policy: Any = None, normalizer: Any = None) -> None:
        self.action_dim = action_dim
        self.policy = policy
        self.normalizer = normalizer
        self.weights: npt.NDArray[np.float32] | None = None
        self.rows_per = 1
        self.seen: list[npt.NDArray[np.float32]] = []

    def predict(self, observation: npt.ArrayLike, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[npt.NDArray[np.float32], Any]:
        from agents.ars_policy import batch_residuals

        obs = np.asarray(observation, dtype=np.float32)
        if self.weights is None:
            self.seen.append(obs.copy())
            return np.zeros((obs.shape[0], self.action_dim), np.float32), state
        z = self.normalizer.normalize_obs(obs)
        return batch_residuals(self.policy, z, self.weights, self.rows_per), state


def ars_update(weights: npt.NDArray[np.float64], deltas: npt.NDArray[np.float64], r_plus: npt.NDArray[np.float64],
               r_minus: npt.NDArray[np.float64], top: int, step_size: float) -> npt.NDArray[np.float64]:
    """One ARS V2-t step: W + step_size / (top * sigma) * sum over the best ``top`` directions of (r+ - r-) d.

    Args:
        weights: W.
        deltas: The directions (k, *W.shape); W is a matrix (action_dim, features_dim).
        r_plus: Returns (k,) of W + noise * d.
        r_minus: Returns (k,) of W - noise * d.
        top: Directions kept, by max(r+, r-) (ties: the first drawn).
        step_size: Step size.

    Returns:
        The new weights; W unchanged when the kept returns are all equal (sigma = 0).
    """
    best = np.argsort(-np.maximum(r_plus, r_minus), kind="stable")[:top]
    sigma = float(np.concatenate([r_plus[best], r_minus[best]]).std())
    if sigma == 0:
        return weights
    return weights + step_size / (top * sigma) * np.einsum("k,kij->ij", r_plus[best] - r_minus[best], deltas[best])


def episode_objective(logs: Sequence[dict[str, Any]], crash_penalty: float, chatter_weight: float
                      ) -> npt.NDArray[np.float64]:
    """J of each episode log (:func:`agents.tune.objective_value` of that one episode)."""
    out = []
    for log in logs:
        m = metrics.summarize(log)
        tv = sum(m[f"tv_u{i}"] for i in (2, 3, 4))
        out.append(objective_value([m["rmse_3d"]], [tv], [m["crashed"]], crash_penalty, chatter_weight))
    return np.array(out)


def candidate_returns(logs: Sequence[dict[str, Any]], candidates: int, args: ARSArgs) -> npt.NDArray[np.float64]:
    """-J of each candidate, (candidates,): ``logs`` holds one block per candidate of one episode per seed.

    J is the mean of :func:`episode_objective` over the candidate's episodes, plus ``args.tail_weight`` times
    :func:`agents.tune.tail_mean` of their peak position errors (:func:`agents.tune.episode_terms`) when the
    weight is positive.
    """
    j = episode_objective(logs, args.crash_penalty, args.chatter_weight).reshape(candidates, -1).mean(axis=1)
    if args.tail_weight > 0:
        peaks = np.array([episode_terms(log)[3] for log in logs]).reshape(candidates, -1)
        j = j + args.tail_weight * np.array([tail_mean(p, args.tail_fraction) for p in peaks])
    return -j


def _statistics(policy: ResidualPolicy, bank: _Bank, env_kwargs: dict[str, Any], seeds: list[int]
                ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int]:
    """Mean and variance of the residual observation over episodes of the prior alone; env steps flown."""
    bank.weights, bank.seen = None, []
    logs = rollout_batch(policy, seeds, env_kwargs, batch_size=len(seeds))
    x = np.concatenate(bank.seen).astype(np.float64)
    bank.seen = []
    mean, var = x.mean(axis=0), x.var(axis=0)
    var[np.sqrt(var) < CONSTANT_STD] = IGNORED_VAR
    return mean, var, sum(len(log["t"]) - 1 for log in logs)


def _normalizer(obs_space: Any, act_space: Any, mean: npt.NDArray[np.float64], var: npt.NDArray[np.float64],
                clip_obs: float) -> Any:
    """A VecNormalize (observations only, clipped at ``clip_obs``) holding fixed statistics, on a stand-in env."""
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.ars_policy import SpacesEnv

    vn = VecNormalize(DummyVecEnv([lambda: SpacesEnv(obs_space, act_space)]), norm_obs=True, norm_reward=False,
                      clip_obs=clip_obs, training=False)
    rms = vn.obs_rms
    assert isinstance(rms, RunningMeanStd)  # a Box observation space: one set of statistics
    rms.mean = mean.copy()
    rms.var = var.copy()
    return vn


def check_knot_inputs(args: ARSArgs, feature_dim: int | None = None) -> None:
    """ValueError naming knot_inputs if one indexes past the prior's residual observation.

    Args:
        args: The settings (validated).
        feature_dim: Length of that observation; None: built from ``args`` (the prior's internal state sets it).
    """
    if not args.knot_inputs:
        return
    if feature_dim is None:
        feature_dim = ResidualPolicy("unused.zip", args.prior, args.residual_scale,
                                     {"scenario": args.scenario, **args.env_kwargs}, algo="ars",
                                     prior_config=args.prior_config, level=args.level).feature_dim
    if max(args.knot_inputs) >= feature_dim:
        raise ValueError(f"knot_inputs must index the residual observation of {args.prior} (0..{feature_dim - 1}), "
                         f"got {list(args.knot_inputs)}")


def train(args: ARSArgs, resume: bool = False) -> pathlib.Path:
    """Run ARS (module docstring) into ``args.run_dir()``; returns the run folder.

    Args:
        args: The settings.
        resume: Continue the run from its checkpoint (``checkpoints/ars_state.json``) instead of starting it.

    Raises:
        FileNotFoundError: ``resume`` and the run folder has no checkpoint.
    """
    from agents.ars_policy import make_model

    args.validate()
    t_start = time.perf_counter()
    run_dir = args.run_dir()
    env_kwargs = {"scenario": args.scenario, **args.env_kwargs}
    policy = ResidualPolicy("unused.zip", args.prior, args.residual_scale, env_kwargs, algo="ars",
                            prior_config=args.prior_config, level=args.level)
    rng = np.random.default_rng(args.seed)
    obs_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (policy.feature_dim,), np.float32)
    check_knot_inputs(args, policy.feature_dim)
    run_dir.mkdir(parents=True, exist_ok=True)
    act_space = spaces.Box(-1.0, 1.0, (ACTION_DIMS[args.level],), np.float32)
    rows: list[dict[str, Any]] = []
    done, earlier_s = 0, 0.0  # iterations and wall time [s] before this call
    state: dict[str, Any] = {}
    select = [int(s) for s in SELECT_SEEDS[:args.select_seeds]]
    if resume:
        state = read_state(run_dir)
        mean, var = np.array(state["mean"]), np.array(state["var"])
        steps, done, earlier_s, rows = int(state["env_steps"]), int(state["iteration"]), float(state["train_s"]), \
            list(state["rows"])
        rng.bit_generator.state = state["rng"]
    else:
        draws = rng.choice(len(ARS_SEEDS), args.stats_episodes, replace=False)
        probe = _Bank(ACTION_DIMS[args.level])
        policy.model = probe
        mean, var, steps = _statistics(policy, probe, env_kwargs, [int(ARS_SEEDS[i]) for i in draws])
    vn = _normalizer(obs_space, act_space, mean, var, float(args.clip_obs))
    clock_std = float(np.sqrt(var[-1] + vn.epsilon))
    model = make_model(obs_space, act_space, args.taus, float(mean[-1]), clock_std, args.seed, args.knots,
                       float(args.knot_dt), float(args.knot_scale), args.plain, float(args.feedback_bound),
                       args.knot_inputs, float(args.knot_input_scale))
    bank = _Bank(ACTION_DIMS[args.level], model.policy, vn)
    policy.model = bank
    weights = np.array(state["weights"]) if resume else np.zeros((ACTION_DIMS[args.level],
                                                                  model.policy.features_dim))
    if not resume:
        config = _config(args, env_kwargs, model.policy.features_dim)
        (run_dir / "config.yml").write_text(yaml.safe_dump(plain(config), sort_keys=False))
    else:
        _record_iterations(run_dir, args.iterations)
    with StopOnSignal() as stop:
        for it in range(done, args.iterations):
            seeds = [int(ARS_SEEDS[i]) for i in rng.choice(len(ARS_SEEDS), args.episodes, replace=False)]
            deltas = rng.standard_normal((args.directions, *weights.shape))
            cands = np.concatenate([weights + args.noise * deltas, weights - args.noise * deltas])
            bank.weights, bank.rows_per = cands.astype(np.float32), len(seeds)
            logs = rollout_batch(policy, seeds * len(cands), env_kwargs, batch_size=len(seeds) * len(cands))
            steps += sum(len(log["t"]) - 1 for log in logs)
            r = candidate_returns(logs, len(cands), args)
            weights = ars_update(weights, deltas, r[:args.directions], r[args.directions:], args.top, args.step_size)
            wall_s = earlier_s + time.perf_counter() - t_start
            rows.append({"iteration": it + 1, "env_steps": steps, "mean_return": float(r.mean()),
                         "best_return": float(r.max()), "weight_norm": float(np.linalg.norm(weights)),
                         "wall_s": wall_s})
            write_csv(run_dir / "progress.csv", rows)  # every iteration, so a long run can be watched
            snapshot = args.snapshot_every and (it + 1) % args.snapshot_every == 0
            if snapshot:
                _save(model, vn, weights, run_dir / "snapshots" / str(steps))
            if select and (snapshot or it + 1 == args.iterations):
                state["best"] = _select(policy, bank, weights, select, args, state.get("best"),
                                        {"iteration": it + 1, "env_steps": steps}, (model, vn, run_dir))
            done = it + 1
            _save_state(run_dir, {"iteration": done, "env_steps": steps, "train_s": wall_s, "weights": weights.tolist(),
                                  "rng": rng.bit_generator.state, "mean": mean.tolist(), "var": var.tolist(),
                                  "rows": rows, "reason": stop.requested or "periodic", "best": state.get("best")})
            if stop.requested:
                return run_dir
    _save(model, vn, weights, run_dir)
    train_s = earlier_s + time.perf_counter() - t_start
    (run_dir / "timing.json").write_text(json.dumps({"train_s": train_s, "train_steps": float(steps),
                                                     "train_steps_per_s": steps / train_s, "total_s": train_s},
                                                    indent=2))
    return run_dir


def read_state(run_dir: str | pathlib.Path) -> dict[str, Any]:
    """The ARS checkpoint of a run folder (module docstring).

    Raises:
        FileNotFoundError: There is none, naming the file looked for.
    """
    path = pathlib.Path(run_dir) / CHECKPOINT_DIR / STATE_FILE
    if not path.is_file():
        raise FileNotFoundError(f"no ARS checkpoint {path} (written after each iteration of python train.py ars)")
    state: dict[str, Any] = json.loads(path.read_text())
    return state


def resume_args(run_dir: str | pathlib.Path, iterations: int | None = None) -> ARSArgs:
    """The :class:`ARSArgs` of the run in ``run_dir`` (its config.yml), to continue it with ``train(.., resume=True)``.

    Args:
        run_dir: The run folder.
        iterations: Iterations in all, instead of the configured number (None: as configured). More than the
            configured number extends the run, a finished one too: nothing in an iteration depends on how many
            follow it, so the result is the run that was configured with ``iterations`` from the start, bit for
            bit. It may not be fewer than the iterations already done.

    Raises:
        FileNotFoundError: No config.yml or no checkpoint.
        ValueError: ``iterations`` is not an integer >= 1 or is below the iterations done (naming it).
    """
    path = pathlib.Path(run_dir) / "config.yml"
    if not path.is_file():
        raise FileNotFoundError(f"no run folder with a config.yml at {run_dir}")
    done = int(read_state(run_dir)["iteration"])
    saved = yaml.safe_load(path.read_text())["args"]
    fields = {f.name: saved[f.name] for f in dataclasses.fields(ARSArgs) if f.name in saved}
    fields["taus"] = tuple(fields.get("taus", ()))
    fields["knot_inputs"] = tuple(fields.get("knot_inputs", ()))
    fields["out"] = str(run_dir)  # the run continues where it is (its folder may have moved since)
    if iterations is not None:
        fields["iterations"] = iterations
    args = ARSArgs(**fields).validate()
    if args.iterations < done:
        raise ValueError(f"iterations must be at least the {done} the run has done, got {args.iterations}")
    return args


def _record_iterations(run_dir: pathlib.Path, iterations: int) -> None:
    """Set the iterations of a resumed run's config.yml to ``iterations`` if they differ, noting the command."""
    path = run_dir / "config.yml"
    config = yaml.safe_load(path.read_text())
    if config["args"].get("iterations") == iterations:
        return
    config["args"]["iterations"] = iterations
    config["hyperparams"]["iterations"] = iterations
    config.setdefault("extended_by", []).append(" ".join(sys.argv))
    atomic_write(path, lambda tmp: tmp.write_text(yaml.safe_dump(config, sort_keys=False)))


def _save_state(run_dir: pathlib.Path, state: dict[str, Any]) -> None:
    """Write the checkpoint atomically (floats as their repr, so W and the statistics come back bit for bit)."""
    folder = run_dir / CHECKPOINT_DIR
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write(folder / STATE_FILE, lambda tmp: tmp.write_text(json.dumps(plain(state))))


def _select(policy: ResidualPolicy, bank: _Bank, weights: npt.NDArray[np.float64], seeds: list[int], args: ARSArgs,
            best: dict[str, Any] | None, at: dict[str, int], saving: tuple[Any, Any, pathlib.Path]) -> dict[str, Any]:
    """Score ``weights`` by mean J on ``seeds``; if below ``best``'s, write them to best/ and return the new record.

    The episodes are the task itself (``args.scenario`` without the training keywords of ``args.env_kwargs``): a run
    trained on wider plants than the task's is still chosen for the task.

    The record (also best/best.json) holds the iteration and env steps ``at`` which the weights were reached and
    their J [m]. A tie keeps the earlier weights. The flights use no draw of the run's generator, so a run with
    selection trains the same weights as one without.
    """
    bank.weights, bank.rows_per = weights[None].astype(np.float32), len(seeds)
    logs = rollout_batch(policy, seeds, {"scenario": args.scenario}, batch_size=len(seeds))
    value = float(episode_objective(logs, args.crash_penalty, args.chatter_weight).mean())
    if best is not None and not value < best["objective"]:
        return best
    model, vn, run_dir = saving
    folder = run_dir / BEST_DIR
    _save(model, vn, weights, folder)
    (folder / "config.yml").write_text((run_dir / "config.yml").read_text())  # a run folder load_agent takes
    record = {**at, "objective": value, "seeds": f"{seeds[0]}..{seeds[-1]}"}
    text = json.dumps(record, indent=2)
    atomic_write(folder / "best.json", lambda tmp: tmp.write_text(text))
    return record


def _save(model: Any, vn: Any, weights: npt.NDArray[np.float64], folder: pathlib.Path) -> None:
    """model.zip with ``weights`` and vecnormalize.pkl in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    model.policy.set_weights(weights)
    model.save(folder / "model.zip")
    vn.save(str(folder / "vecnormalize.pkl"))


def _config(args: ARSArgs, env_kwargs: dict[str, Any], features_dim: int) -> dict[str, Any]:
    """config.yml: the keys :func:`agents.evaluate.load_agent` reads, and the ARS settings."""
    ars = {k: v for k, v in dataclasses.asdict(args).items()
           if k not in ("prior", "prior_config", "level", "residual_scale", "seed", "scenario", "env_kwargs", "out")}
    return {
        "args": {"algo": "ars", "prior": args.prior, "level": args.level, "residual_scale": args.residual_scale,
                 "history": None, "asymmetric": False, "observe_prior": True, "clock_cap_s": None,
                 "prior_config": dict(args.prior_config), "seed": args.seed, "scenario": args.scenario,
                 "env_kwargs": dict(args.env_kwargs), **ars},
        "env_id": envs.ENV_ID,
        "env_kwargs": env_kwargs,
        "level": args.level,
        "residual_scale": args.residual_scale,
        "history": None,
        "asymmetric": False,
        "hyperparams": {"normalize": True, "features_dim": features_dim, **ars},
        "versions": versions(),
        "command": " ".join(sys.argv),
    }
