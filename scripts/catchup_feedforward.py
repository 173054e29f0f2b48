"""Can a residual shorten the catch-up from rest? An open-loop feedforward on tuned NLIMC, optimised, then scored.

    python -m scripts.catchup_feedforward [--seeds 100] [--evals 1500] [--train-seeds 16] [--train-evals 600]
                                          [--train-bound 2] [--holdout 100] [--bounds 0.6,1,2]

Every default-task episode starts at rest on a helix that already moves at 1 m/s, and that catch-up holds most of
the best tuned controller's squared error (results/error_budget.md). No learned residual has improved it much.
This script asks whether a residual at the acceleration level *could*, with the simplest thing a policy can
represent: a fixed correction as a function of time since reset, zero after ``T_FF`` (the residual observation
holds the prior's clock, so any agent could express it).

* The correction is piecewise linear between knots every ``KNOT_DT`` over [0, T_FF] on each of the three axes of
  the virtual acceleration [m/s^2], clipped to +-``SCALE``.
* Its knots are fitted by Powell's method to the mean squared position error over [0, 2 s), twice: on the one
  deterministic episode of the nominal plant in calm air (nothing is drawn), and on the mean over training
  seeds 0..N-1 of the default task (randomised plant, wind), flown together on the batched engine. No
  evaluation seed is used to fit either.
* Both are then flown unchanged beside NLIMC alone, paired, on held-out training seeds (1000..: what a fit can
  know about episodes it did not see) and on the evaluation seeds; the tables report the RMSE over the episode
  and on each side of t = 2 s.
* How much of the nominal gain a smaller residual bound keeps: the nominal fit again within each of ``--bounds``
  (the residual scales the agents train with), scored only on its own objective.

Writes ``results/catchup_feedforward.md``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quav_gym.metrics import SETTLE_AFTER_S  # noqa: E402

#: Length of the feedforward [s], knot spacing [s] and its bound per axis [m/s^2].
T_FF = 1.0
KNOT_DT = 0.1
SCALE = 6.0
PRIOR = "nlimc"
#: First of the held-out training seeds the fits are checked on (above any --train-seeds, below the validation
#: seeds 9000.. of agents and tuning).
HOLDOUT_FIRST = 1000
CALM_NOMINAL: dict[str, Any] = {"turbulence": "none", "wind_mean": 0.0, "randomize": False}

Array = npt.NDArray[np.float64]


def knots_times() -> Array:
    """Knot times [s] of the correction."""
    return np.arange(0.0, T_FF + 1e-9, KNOT_DT)


def correction(knots: Array, t: float) -> Array:
    """The feedforward [m/s^2] at time ``t`` [s]: linear between the knots (3 axes each), 0 from T_FF on."""
    if t >= T_FF:
        return np.zeros(3)
    k = knots.reshape(3, -1)
    return np.array([np.interp(t, knots_times(), k[i]) for i in range(3)])


class Feedforward:
    """Tuned NLIMC with the correction added to its virtual acceleration, behind SB3's ``predict``.

    The same hook as the acceleration-level residual (agents.residual.apply_acceleration_residual), so
    agents.rollout.rollout (one env) and rollout_batch (a batch of rows that all start together) fly it and
    quav_gym.metrics scores it like any policy. Every row gets the same correction: it depends on time only.
    """

    def __init__(self, env: Any) -> None:
        from agents.policies import ControllerPolicy

        self.prior = ControllerPolicy(PRIOR, env, gains="tuned")
        self.dt = float(env.unwrapped.dt)  # control period [s]
        self.knots = np.zeros(3 * knots_times().size)
        self.k = 0  # control steps since reset

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:
        """The prior's actions with the correction of this step; the clock restarts when every row starts anew.

        A row that ended early and restarted is flown on with the others' clock; the rollouts do not log it.
        """
        from agents.residual import apply_acceleration_residual, fit_batch

        batch = np.asarray(obs, dtype=np.float32)
        single = batch.ndim == 1
        batch = batch[None] if single else batch
        n = batch.shape[0]
        start = np.zeros(n, dtype=bool) if episode_start is None else \
            np.broadcast_to(np.atleast_1d(np.asarray(episode_start, dtype=bool)), (n,))
        if start.all():
            self.k = 0
        fit_batch(self.prior, batch)  # at this batch size before the residual is set (a rebuild would drop it)
        apply_acceleration_residual(self.prior.batch_controller,
                                    np.repeat(correction(self.knots, self.k * self.dt)[None], n, axis=0))
        self.k += 1
        out, _ = self.prior.predict(batch, episode_start=start)
        return (out[0] if single else out), state


_FLYERS: dict[str, tuple[Any, Feedforward]] = {}


def _flyer(env_kwargs: dict[str, Any]) -> tuple[Any, Feedforward]:
    """The env and the policy of one set of gym.make keywords, built once (that costs more than an episode)."""
    import gymnasium as gym

    key = repr(sorted(env_kwargs.items()))
    if key not in _FLYERS:
        env = gym.make("QuavWind-v0", **env_kwargs)
        _FLYERS[key] = (env, Feedforward(env))
    return _FLYERS[key]


def _scores(log: dict[str, Any]) -> dict[str, float]:
    """RMSE over the episode, before and from SETTLE_AFTER_S [m], and the crash flag of one episode's log."""
    from quav_gym import metrics

    m = metrics.summarize(log)
    return {"rmse": m["rmse_3d"], "start": m["rmse_start"], "settled": m["rmse_settled"], "crashed": m["crashed"]}


def fly(knots: Array, env_kwargs: dict[str, Any], seed: int | None, bound: float = SCALE) -> dict[str, float]:
    """One episode of NLIMC plus the feedforward within +-``bound`` [m/s^2]: :func:`_scores` of its log."""
    from agents.rollout import rollout

    env, policy = _flyer(env_kwargs)
    policy.knots = np.clip(knots, -bound, bound)
    return _scores(rollout(env, policy, seed=seed))


def fly_many(knots: Array, env_kwargs: dict[str, Any], seeds: list[int],
             bound: float = SCALE) -> list[dict[str, float]]:
    """:func:`fly` for many seeds at once on the batched engine (agents.rollout.rollout_batch), in seed order.

    The policy is :func:`fly`'s (its prior is rebuilt at the batch size); the rollout builds its own vector env.
    """
    from agents.rollout import rollout_batch

    _, policy = _flyer(env_kwargs)
    policy.knots = np.clip(knots, -bound, bound)
    return [_scores(log) for log in rollout_batch(policy, seeds, env_kwargs)]


def optimise(budget: int, train_seeds: list[int] | None = None, bound: float = SCALE,
             fit_kwargs: dict[str, Any] | None = None) -> tuple[Array, float, float]:
    """Knots within +-``bound`` [m/s^2] minimising the start MSE over 2-s episodes; (knots, start RMSE before, after).

    ``train_seeds`` None: the one calm nominal episode (no draw at all); else the mean over these training seeds
    of the default task (randomised plant, wind and turbulence), with ``fit_kwargs`` (gym.make keywords) on top:
    e.g. calm air, so that the fit knows the seeds' plants but not their wind.
    """
    from scipy.optimize import minimize

    kw = {**(CALM_NOMINAL if train_seeds is None else {}), **(fit_kwargs or {}), "episode_s": SETTLE_AFTER_S}
    n = 3 * knots_times().size

    def cost(x: Array) -> float:
        if train_seeds is None:
            return float(fly(x, kw, None, bound)["start"] ** 2)
        return float(np.mean([f["start"] ** 2 for f in fly_many(x, kw, list(train_seeds), bound)]))

    x0 = np.zeros(n)
    before = float(np.sqrt(cost(x0)))
    res = minimize(cost, x0, method="Powell", options={"maxfev": budget, "xtol": 1e-3, "ftol": 1e-6})
    x = np.clip(res.x, -bound, bound)
    return x, before, float(np.sqrt(cost(x)))


def _table(rows: dict[str, dict[str, Array]], fits: dict[str, Any], labels: dict[str, str]) -> list[str]:
    """Paired rows (fit x metric) of the feedforward against NLIMC alone on one set of seeds."""
    from agents.stats import describe, diff_cell, mean_cell, paired_difference

    base = rows["NLIMC"]
    lines = ["| feedforward | metric | NLIMC [m] | NLIMC + feedforward [m] | difference [m] | relative | crash rate |",
             "|---|---|---|---|---|---|---|"]
    for key in fits:
        ff = rows[key]
        for m, label in (("rmse", "RMSE, whole episode"), ("start", f"RMSE before {SETTLE_AFTER_S:g} s"),
                         ("settled", f"RMSE from {SETTLE_AFTER_S:g} s on")):
            a, b = describe(base[m]), describe(ff[m])
            d = paired_difference(ff[m], base[m])
            lines.append(f"| {labels[key]} | {label} | {mean_cell(a)} | {mean_cell(b)} | {diff_cell(d)} | "
                         f"{100 * d['diff_mean'] / a['mean']:+.1f} % | {ff['crashed'].mean():.2f} |")
    return [*lines, "", f"NLIMC alone crashes on {base['crashed'].mean():.2f} of these seeds."]


def main(argv: list[str] | None = None) -> None:
    """Fit the knots on the calm nominal episode and on training seeds; fly them on held-out and evaluation seeds."""
    from agents.report import markdown_head
    from agents.seeds import eval_seeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="evaluation seeds of the default task (the first N)")
    ap.add_argument("--evals", type=int, default=1500, help="budget of episodes for Powell's method")
    ap.add_argument("--train-seeds", type=int, default=16,
                    help="training seeds 0..N-1 of the default task for the second fit")
    ap.add_argument("--train-evals", type=int, default=600, help="episode-set budget of the second fit")
    ap.add_argument("--train-bound", type=float, default=2.0,
                    help="bound [m/s^2] of the second fit (the residual scale of the agents it is compared with)")
    ap.add_argument("--holdout", type=int, default=100,
                    help=f"held-out training seeds {HOLDOUT_FIRST}..{HOLDOUT_FIRST}+N-1 both fits are flown on")
    ap.add_argument("--bounds", default="0.6,1,2",
                    help="comma-separated smaller bounds [m/s^2] of a nominal fit each (empty: none)")
    ap.add_argument("--out", default=str(ROOT / "results" / "catchup_feedforward.md"))
    ns = ap.parse_args(argv)
    try:
        bounds = [float(b) for b in ns.bounds.split(",") if b.strip()]
    except ValueError:
        ap.error(f"--bounds takes comma-separated positive numbers [m/s^2], got {ns.bounds!r}")
    if any(not 0.0 < b <= SCALE for b in bounds):
        ap.error(f"--bounds must lie in (0, {SCALE:g}] m/s^2, got {ns.bounds!r}")
    if not 0.0 < ns.train_bound <= SCALE:
        ap.error(f"--train-bound must lie in (0, {SCALE:g}] m/s^2, got {ns.train_bound!r}")
    if not 1 <= ns.train_seeds <= HOLDOUT_FIRST:
        ap.error(f"--train-seeds must lie in 1..{HOLDOUT_FIRST} (below the held-out seeds), got {ns.train_seeds}")
    if not 1 <= ns.holdout <= 9000 - HOLDOUT_FIRST:
        ap.error(f"--holdout must lie in 1..{9000 - HOLDOUT_FIRST}, got {ns.holdout}")
    t0 = time.perf_counter()
    fits = {"nominal": optimise(ns.evals),
            "training": optimise(ns.train_evals, list(range(ns.train_seeds)), bound=ns.train_bound)}
    by_bound = {b: optimise(ns.evals, bound=b) for b in bounds}
    t_opt = time.perf_counter() - t0
    policies = {"NLIMC": np.zeros_like(fits["nominal"][0]), "nominal": fits["nominal"][0],
                "training": fits["training"][0]}
    bound_of = {"NLIMC": SCALE, "nominal": SCALE, "training": ns.train_bound}

    def flown(seeds: list[int]) -> dict[str, dict[str, Array]]:
        out = {}
        for name, x in policies.items():
            f = fly_many(x, {}, seeds, bound_of[name])
            out[name] = {k: np.array([r[k] for r in f]) for k in ("rmse", "start", "settled", "crashed")}
        return out

    holdout = flown(list(range(HOLDOUT_FIRST, HOLDOUT_FIRST + ns.holdout)))
    evaluation = flown(list(eval_seeds(ns.seeds)))
    wall = time.perf_counter() - t0
    tr = f"training seeds 0..{ns.train_seeds - 1}"
    labels = {"nominal": f"fitted on the calm nominal episode (+-{SCALE:g} m/s^2)",
              "training": f"fitted on {tr} of the default task (+-{ns.train_bound:g} m/s^2)"}
    cmd = (f"python -m scripts.catchup_feedforward --seeds {ns.seeds} --evals {ns.evals} "
           f"--train-seeds {ns.train_seeds} --train-evals {ns.train_evals} --train-bound {ns.train_bound:g} "
           f"--holdout {ns.holdout} --bounds {ns.bounds}")
    ho = f"{HOLDOUT_FIRST}..{HOLDOUT_FIRST + ns.holdout - 1}"
    lines = [*markdown_head("An open-loop feedforward on tuned NLIMC through the catch-up from rest", cmd),
             f"{wall:.0f} s wall ({t_opt:.0f} s of fitting). The correction: piecewise linear in the time since "
             f"reset, knots every {KNOT_DT:g} s over [0, {T_FF:g} s), zero after, on the three axes of NLIMC's "
             "virtual acceleration (the acceleration-level residual), the same for every episode. Its "
             f"{3 * knots_times().size} knot values are fitted by Powell's method to minimise the squared position "
             "error over [0, 2 s) of 2-s episodes, twice: within +-"
             f"{SCALE:g} m/s^2 on the one deterministic episode of the nominal plant in calm air (at most "
             f"{ns.evals} episodes), and within +-{ns.train_bound:g} m/s^2 (the bound of the scale-2 residual "
             f"agents) on the mean over {tr} of the default task (randomised plant, wind; at most "
             f"{ns.train_evals} evaluations of that set). Both are then flown on {ns.holdout} held-out training "
             f"seeds {ho} (what a fit on training seeds can know about new episodes) and, for the record, on "
             f"{ns.seeds} evaluation seeds. No evaluation seed is used to fit or choose anything.", "",
             "| fit | its own objective: RMSE over [0, 2 s) before -> after [m] |", "|---|---|"]
    for key, (_, before, after) in fits.items():
        lines.append(f"| {labels[key]} | {before:.4f} -> {after:.4f} ({100 * (after / before - 1):+.0f} %) |")
    if by_bound:
        lines += ["", "The nominal fit again within a smaller bound (the residual scales the agents train with; "
                  "own objective only):", "", "| bound [m/s^2] | RMSE over [0, 2 s) before -> after [m] |", "|---|---|"]
        for b, (_, before, after) in [*by_bound.items(), (SCALE, fits["nominal"])]:
            lines.append(f"| {b:g} | {before:.4f} -> {after:.4f} ({100 * (after / before - 1):+.0f} %) |")
    lines += ["", f"Flown unchanged on the {ns.holdout} held-out training seeds {ho} of the default task (paired; "
              "difference = with the feedforward minus NLIMC alone, 95 % bootstrap CI):", "",
              *_table(holdout, fits, labels),
              "", f"Flown unchanged on {ns.seeds} evaluation seeds of the default task (paired, as above):", "",
              *_table(evaluation, fits, labels)]
    for key, (knots, _, _) in fits.items():
        lines += ["", f"Knots {labels[key]} [m/s^2] (rows x, y, z; columns t = "
                  + ", ".join(f"{t:g}" for t in knots_times()) + " s):", "", "```",
                  *(" ".join(f"{v:+6.2f}" for v in row) for row in knots.reshape(3, -1)), "```"]
    Path(ns.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
