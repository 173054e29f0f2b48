"""Can a residual shorten the catch-up from rest? An open-loop feedforward on tuned NLIMC, optimised, then scored.

    python -m scripts.catchup_feedforward [--seeds 100] [--evals 1500] [--train-seeds 6] [--train-evals 500]

Every default-task episode starts at rest on a helix that already moves at 1 m/s, and that catch-up holds most of
the best tuned controller's squared error (results/error_budget.md). No learned residual has improved it much.
This script asks whether a residual at the acceleration level *could*, with the simplest thing a policy can
represent: a fixed correction as a function of time since reset, zero after ``T_FF`` (the residual observation
holds the prior's clock, so any agent could express it).

* The correction is piecewise linear between knots every ``KNOT_DT`` over [0, T_FF] on each of the three axes of
  the virtual acceleration [m/s^2], clipped to +-``SCALE``.
* Its knots are fitted by Powell's method to the mean squared position error over [0, 2 s), twice: on the one
  deterministic episode of the nominal plant in calm air (nothing is drawn), and on the mean over a few
  training seeds of the default task (randomised plant, wind). No evaluation seed is used to fit either.
* Both are then flown unchanged on the evaluation seeds of the default task beside NLIMC alone, paired; the
  table reports the RMSE over the episode and on each side of t = 2 s.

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
    """Tuned NLIMC with the correction added to its virtual acceleration, behind SB3's ``predict`` (one env).

    The same hook as the acceleration-level residual (agents.residual.apply_acceleration_residual), so
    agents.rollout.rollout flies it and quav_gym.metrics scores it like any policy.
    """

    def __init__(self, env: Any) -> None:
        from agents.policies import ControllerPolicy

        self.prior = ControllerPolicy(PRIOR, env, gains="tuned")
        self.dt = float(env.unwrapped.dt)  # control period [s]
        self.knots = np.zeros(3 * knots_times().size)
        self.k = 0  # control steps since reset

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:
        """The prior's action with the correction of this step; restarts the prior and the clock on a new episode."""
        from agents.residual import apply_acceleration_residual

        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
            self.prior.reset(0)
            self.k = 0
        apply_acceleration_residual(self.prior.batch_controller, correction(self.knots, self.k * self.dt)[None])
        self.k += 1
        return self.prior.act(obs, 0), state


_FLYERS: dict[str, tuple[Any, Feedforward]] = {}


def fly(knots: Array, env_kwargs: dict[str, Any], seed: int | None) -> dict[str, float]:
    """One episode of NLIMC plus the feedforward: RMSE over the episode and before / from SETTLE_AFTER_S [m].

    One env and policy per set of gym.make keywords (building them costs more than flying an episode).
    """
    import gymnasium as gym

    from agents.rollout import rollout
    from quav_gym import metrics

    key = repr(sorted(env_kwargs.items()))
    if key not in _FLYERS:
        env = gym.make("QuavWind-v0", **env_kwargs)
        _FLYERS[key] = (env, Feedforward(env))
    env, policy = _FLYERS[key]
    policy.knots = np.clip(knots, -SCALE, SCALE)
    m = metrics.summarize(rollout(env, policy, seed=seed))
    return {"rmse": m["rmse_3d"], "start": m["rmse_start"], "settled": m["rmse_settled"], "crashed": m["crashed"]}


def optimise(budget: int, train_seeds: list[int] | None = None) -> tuple[Array, float, float]:
    """Knots minimising the start MSE over 2-s episodes; (knots, start RMSE before, after).

    ``train_seeds`` None: the one calm nominal episode (no draw at all); else the mean over these training seeds
    of the default task (randomised plant, wind and turbulence).
    """
    from scipy.optimize import minimize

    kw = {**(CALM_NOMINAL if train_seeds is None else {}), "episode_s": SETTLE_AFTER_S}
    seeds: list[int | None] = [None] if train_seeds is None else list(train_seeds)
    n = 3 * knots_times().size

    def cost(x: Array) -> float:
        return float(np.mean([fly(x, kw, s)["start"] ** 2 for s in seeds]))

    x0 = np.zeros(n)
    before = float(np.sqrt(cost(x0)))
    res = minimize(cost, x0, method="Powell", options={"maxfev": budget, "xtol": 1e-3, "ftol": 1e-6})
    x = np.clip(res.x, -SCALE, SCALE)
    return x, before, float(np.sqrt(cost(x)))


def main(argv: list[str] | None = None) -> None:
    """Optimise the knots on the calm nominal episode, then fly them on the evaluation seeds."""
    from agents.seeds import eval_seeds
    from agents.stats import describe, diff_cell, mean_cell, paired_difference

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="evaluation seeds of the default task (the first N)")
    ap.add_argument("--evals", type=int, default=1500, help="budget of episodes for Powell's method")
    ap.add_argument("--train-seeds", type=int, default=6,
                    help="training seeds 0..N-1 of the default task for the second fit")
    ap.add_argument("--train-evals", type=int, default=500, help="episode-set budget of the second fit")
    ap.add_argument("--out", default=str(ROOT / "results" / "catchup_feedforward.md"))
    ns = ap.parse_args(argv)
    t0 = time.perf_counter()
    fits = {"nominal": optimise(ns.evals), "training": optimise(ns.train_evals, list(range(ns.train_seeds)))}
    t_opt = time.perf_counter() - t0
    seeds = eval_seeds(ns.seeds)
    rows: dict[str, dict[str, Array]] = {}
    for name, x in (("NLIMC", np.zeros_like(fits["nominal"][0])), ("nominal", fits["nominal"][0]),
                    ("training", fits["training"][0])):
        flown = [fly(x, {}, s) for s in seeds]
        rows[name] = {k: np.array([f[k] for f in flown]) for k in ("rmse", "start", "settled", "crashed")}
    wall = time.perf_counter() - t0
    base = rows["NLIMC"]
    labels = {"nominal": "fitted on the calm nominal episode",
              "training": f"fitted on training seeds 0..{ns.train_seeds - 1} of the default task"}
    cmd = (f"python -m scripts.catchup_feedforward --seeds {ns.seeds} --evals {ns.evals} "
           f"--train-seeds {ns.train_seeds} --train-evals {ns.train_evals}")
    lines = ["# An open-loop feedforward on tuned NLIMC through the catch-up from rest", "", "```", cmd, "```", "",
             f"{wall:.0f} s wall ({t_opt:.0f} s of fitting). The correction: piecewise linear in the time since "
             f"reset, knots every {KNOT_DT:g} s over [0, {T_FF:g} s), zero after, on the three axes of NLIMC's "
             f"virtual acceleration, bounded by +-{SCALE:g} m/s^2 (the acceleration-level residual with scale "
             f"{SCALE:g}), the same for every episode. Its {3 * knots_times().size} knot values are fitted by "
             "Powell's method to minimise the squared position error over [0, 2 s) of 2-s episodes, twice: on the "
             f"one deterministic episode of the nominal plant in calm air (at most {ns.evals} episodes), and on "
             f"the mean over training seeds 0..{ns.train_seeds - 1} of the default task (randomised plant, wind; at "
             f"most {ns.train_evals} evaluations of that set). No evaluation seed is used to fit either.", "",
             "| fit | its own objective: RMSE over [0, 2 s) before -> after [m] |", "|---|---|"]
    for key, (_, before, after) in fits.items():
        lines.append(f"| {labels[key]} | {before:.4f} -> {after:.4f} ({100 * (after / before - 1):+.0f} %) |")
    lines += ["", f"Flown unchanged on {ns.seeds} evaluation seeds of the default task (paired; difference = with the "
              "feedforward minus NLIMC alone, 95 % bootstrap CI):", "",
              "| feedforward | metric | NLIMC [m] | NLIMC + feedforward [m] | difference [m] | relative | crash rate |",
              "|---|---|---|---|---|---|---|"]
    for key in fits:
        ff = rows[key]
        for m, label in (("rmse", "RMSE, whole episode"), ("start", f"RMSE before {SETTLE_AFTER_S:g} s"),
                         ("settled", f"RMSE from {SETTLE_AFTER_S:g} s on")):
            a, b = describe(base[m]), describe(ff[m])
            d = paired_difference(ff[m], base[m])
            lines.append(f"| {labels[key]} | {label} | {mean_cell(a)} | {mean_cell(b)} | {diff_cell(d)} | "
                         f"{100 * d['diff_mean'] / a['mean']:+.1f} % | {ff['crashed'].mean():.2f} |")
    lines += ["", f"NLIMC alone crashes on {base['crashed'].mean():.2f} of the seeds."]
    for key, (knots, _, _) in fits.items():
        lines += ["", f"Knots {labels[key]} [m/s^2] (rows x, y, z; columns t = "
                  + ", ".join(f"{t:g}" for t in knots_times()) + " s):", "", "```",
                  *(" ".join(f"{v:+6.2f}" for v in row) for row in knots.reshape(3, -1)), "```"]
    Path(ns.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
