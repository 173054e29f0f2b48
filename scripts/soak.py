"""Soak test: many default-task episodes of every tuned controller on training seeds, batched on the engine.

``python -m scripts.soak [--episodes 10000] [--batch 1000] [--controllers <ids with tuned gains>] [--jobs 2]
[--out results/soak.md]``

Each controller flies ``--episodes`` episodes of the default task with its tuned gains (``gains="tuned"``,
docs/controllers.md#tuning) on the training seeds 0..E-1 (agents.seeds: the evaluation block is never used),
``--batch`` sub-envs at a time in one ``QuavWindVectorEnv`` with one ``ControllerPolicy.predict`` per control
step for the whole batch. Nothing is logged per step: the loop only checks that every observation, reward and
action of a flying episode is finite and counts how each episode ended, so a batch costs the engine's step and
the controller's law and little else. An exception, or a non-finite observation, reward or action, is recorded
with its controller, seed and step (a non-finite action is replaced by zeros for that row, and its episode
stops counting, so the env does not refuse the whole batch); the script exits with code 1 if any occurred.

Output: a Markdown table (``--out``, default ``results/soak.md``, the command at the top): per controller the
episodes, crashes, termination reasons with counts, problems, wall time and episodes/s, and every crashed seed.
With ``--update`` the rows of the controllers flown replace theirs in the existing ``--out`` and the other rows are
kept (read back by :func:`read_soak_markdown`), with every command that made a row listed at the top: after a
few ids get new gains, only those ids are flown again.
"""

from __future__ import annotations

import argparse
import collections
import pathlib
import re
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import baselines
import quav_gym  # noqa: F401  (registers QuavWind-v0, also in a spawned worker)
from agents.evaluate import single_threaded
from agents.policies import ControllerPolicy
from agents.report import markdown_head
from agents.seeds import check_train_seed
from baselines import gains as gainsets

#: Largest number of problems kept per batch (the count is always exact).
MAX_PROBLEMS = 20


@dataclass
class SoakResult:
    """What a controller's episodes (one batch, or all of them merged) showed.

    Attributes:
        controller: Registry id.
        gains: The gain set flown (``ControllerPolicy.gains``).
        episodes: Episodes that ended (crash, time limit, or stopped by a problem).
        crashes: Episodes terminated before the time limit.
        reasons: Termination reason -> count ("time_limit" for the episodes that reached it).
        problems: Count of exceptions and non-finite values.
        examples: The first problems, as text (controller, seed, step, what).
        crash_seeds: Reset seeds of the crashed episodes, in order.
        wall_s: Wall time [s].
    """

    controller: str
    gains: str = ""
    episodes: int = 0
    crashes: int = 0
    reasons: dict[str, int] = field(default_factory=dict)
    problems: int = 0
    examples: list[str] = field(default_factory=list)
    crash_seeds: list[int] = field(default_factory=list)
    wall_s: float = 0.0

    def merge(self, other: SoakResult) -> None:
        """Add another batch's counts to this one."""
        self.gains = self.gains or other.gains
        self.episodes += other.episodes
        self.crashes += other.crashes
        for k, v in other.reasons.items():
            self.reasons[k] = self.reasons.get(k, 0) + v
        self.problems += other.problems
        self.examples.extend(other.examples[: max(0, MAX_PROBLEMS - len(self.examples))])
        self.crash_seeds = sorted(self.crash_seeds + other.crash_seeds)
        self.wall_s += other.wall_s

    @property
    def rate(self) -> float:
        """Episodes per second of wall time [1/s]."""
        return self.episodes / self.wall_s if self.wall_s > 0 else float("nan")


def soak_batch(controller: str, seeds: Sequence[int], gains: str = "tuned",
               env_kwargs: Mapping[str, Any] | None = None) -> SoakResult:
    """Fly one episode per seed of ``controller`` at once and check every step (module docstring).

    Args:
        controller: Registry id.
        seeds: Reset seeds, one sub-env each (training seeds).
        gains: Gain set (``"tuned"``, ``"realistic"`` or ``"book"``).
        env_kwargs: Further ``QuavWind-v0`` keywords (default task without).

    Returns:
        The batch's counts; an exception is a problem of every episode still flying, not raised.
    """
    t0 = time.perf_counter()
    res = SoakResult(controller)
    n = len(seeds)
    reasons: collections.Counter[str] = collections.Counter()
    active = np.ones(n, dtype=bool)
    k = 0

    def problem(rows: np.ndarray, what: str) -> None:
        res.problems += int(rows.size)
        for i in rows[: max(0, MAX_PROBLEMS - len(res.examples))].tolist():
            res.examples.append(f"{controller} seed {seeds[i]} step {k}: {what}")

    with single_threaded():
        venv = gym.make_vec("QuavWind-v0", num_envs=n, vectorization_mode="vector_entry_point",
                            autoreset_mode="next_step", **dict(env_kwargs or {}))
        try:
            policy = ControllerPolicy(controller, venv, gains=gains)
            res.gains = policy.gains
            obs, _ = venv.reset(seed=list(seeds))
            start = np.ones(n, dtype=bool)
            while active.any():
                bad = ~np.isfinite(obs).all(axis=1) & active
                if bad.any():
                    problem(np.flatnonzero(bad), "non-finite observation")
                    reasons["stopped"] += int(bad.sum())
                    active &= ~bad
                action, _ = policy.predict(obs, episode_start=start)
                bad = ~np.isfinite(action).all(axis=1)
                if bad.any():  # the env refuses a non-finite action: zero the row so the others fly on
                    action = np.where(bad[:, None], 0.0, action).astype(np.float32)
                    bad &= active
                    if bad.any():
                        problem(np.flatnonzero(bad), "non-finite action")
                        reasons["stopped"] += int(bad.sum())
                        active &= ~bad
                obs, reward, term, trunc, info = venv.step(action)
                k += 1
                bad = ~np.isfinite(reward) & active
                if bad.any():
                    problem(np.flatnonzero(bad), "non-finite reward")
                # Rows whose episode ended are reset by the vector env on the next step (next_step autoreset):
                # their new episodes are not counted, but the policy must restart those rows.
                start = term | trunc
                ended = start & active
                if ended.any():
                    crashed = ended & term
                    reasons.update(str(r) for r in info["termination"][crashed])
                    reasons["time_limit"] += int((ended & ~term).sum())
                    res.crashes += int(crashed.sum())
                    res.crash_seeds.extend(int(seeds[i]) for i in np.flatnonzero(crashed))
                    active &= ~ended
        except Exception as exc:  # a soak reports, it does not stop at the first failure
            rows = np.flatnonzero(active)
            problem(rows, f"{type(exc).__name__}: {exc}")
            reasons["exception"] += int(rows.size)
        finally:
            venv.close()
    res.episodes = n
    res.reasons = dict(reasons)
    res.wall_s = time.perf_counter() - t0
    return res


def _run_task(task: tuple[str, list[int], str, dict[str, Any]]) -> SoakResult:
    return soak_batch(*task)


def soak(controllers: Sequence[str], episodes: int = 10_000, batch: int = 1000, gains: str = "tuned",
         env_kwargs: Mapping[str, Any] | None = None, jobs: int = 1, progress: bool = True) -> list[SoakResult]:
    """Soak every controller: ``episodes`` episodes on training seeds 0..episodes-1, ``batch`` at a time.

    Args:
        controllers: Registry ids.
        episodes: Episodes per controller (>= 1; seeds 0..episodes-1 must lie in the training range).
        batch: Sub-envs per vector env (memory and the law's cost grow with it; 1000-2000 amortise the
            per-step Python work of the policy).
        gains: Gain set of every controller.
        env_kwargs: Further ``QuavWind-v0`` keywords.
        jobs: Worker processes (spawned), each flying whole batches.
        progress: Print one line per finished batch on stderr.

    Returns:
        One merged :class:`SoakResult` per controller, in order; ``wall_s`` is the sum of its batches' times.
    """
    if episodes < 1 or batch < 1 or jobs < 1:
        raise ValueError(f"episodes, batch and jobs must be >= 1, got {episodes}, {batch}, {jobs}")
    check_train_seed(0, episodes)  # never an evaluation seed
    for c in controllers:
        baselines.make(c)
        if gains == "tuned":
            gainsets.load_tuned(c)  # a missing or broken file fails here, not in every batch
    tasks = [(c, list(range(s, min(s + batch, episodes))), gains, dict(env_kwargs or {}))
             for c in controllers for s in range(0, episodes, batch)]
    merged = {c: SoakResult(c) for c in controllers}

    def done(r: SoakResult) -> None:
        merged[r.controller].merge(r)
        if progress:
            print(f"{r.controller}: {r.episodes} episodes in {r.wall_s:.1f} s ({r.rate:.1f}/s), {r.crashes} crashes, "
                  f"{r.problems} problems", file=sys.stderr, flush=True)

    if jobs == 1:
        for t in tasks:
            done(_run_task(t))
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as ex:
            for r in ex.map(_run_task, tasks):
                done(r)
    return [merged[c] for c in controllers]


def soak_markdown(results: Sequence[SoakResult], command: str, episodes: int, batch: int, wall_s: float,
                  jobs: int, earlier: Sequence[str] = (), flown: Sequence[str] | None = None) -> str:
    """The ``soak.md`` text.

    Args:
        results: One merged result per controller, in table order.
        command: The command that flew ``flown`` (all of ``results`` unless ``flown`` is given).
        episodes: Episodes per controller of that command.
        batch: Its sub-envs per batch.
        jobs: Its worker processes.
        wall_s: That command's wall time [s].
        earlier: Commands of an earlier file whose rows ``results`` keeps (``--update``).
        flown: The controllers this command flew, when it updated an earlier file.
    """
    flew = [r for r in results if flown is None or r.controller in flown]
    total = sum(r.episodes for r in flew)
    problems = sum(r.problems for r in results)
    commands = [*earlier, command]
    lines = markdown_head("Soak test: tuned controllers on training seeds", *commands)
    if flown is not None:
        lines += [f"The last command flew {', '.join(f'`{c}`' for c in flown)} again (new gains) and replaced "
                  "their rows; the other rows are from the command(s) above it, on the same seeds and task.", ""]
    lines += [f"Default task, {episodes} episodes per controller on training seeds 0..{episodes - 1}, {batch} "
              f"sub-envs per batch, {jobs} worker process(es); {total} episodes in {wall_s:.0f} s wall "
              f"({total / wall_s if wall_s > 0 else float('nan'):.1f} episodes/s overall) by the last command. "
              "Checked at every step of every flying episode: no exception, finite observation, reward and action "
              f"(scripts/soak.py). **{problems} problem(s)** in all the rows.", "",
             "| controller | gains | episodes | crashes | termination reasons | problems | wall [s] | episodes/s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results:
        why = ", ".join(f"{k} {v}" for k, v in sorted(r.reasons.items(), key=lambda kv: -kv[1]))
        lines.append(f"| {r.controller} | {r.gains} | {r.episodes} | {r.crashes} | {why} | {r.problems} | "
                     f"{r.wall_s:.1f} | {r.rate:.1f} |")
    lines.append("")
    crashed = [r for r in results if r.crash_seeds]
    if crashed:
        lines += ["Crashed seeds (training seeds; every one is listed):", ""]
        lines += [f"* {r.controller}: {', '.join(str(x) for x in r.crash_seeds)}" for r in crashed]
        lines.append("")
    lines.append("Wall time per controller is the sum of its batches' times (with several workers the batches "
                 "overlap). `time_limit`: the episode flew to its end.")
    examples = [e for r in results for e in r.examples]
    if examples:
        lines += ["", "## Problems (first ones)", "", *[f"* {e}" for e in examples[:50]]]
    return "\n".join(lines) + "\n"


def read_soak_markdown(text: str) -> tuple[list[SoakResult], list[str], int]:
    """The rows, the commands and the episodes per controller of a ``soak.md`` written by :func:`soak_markdown`.

    Problem examples are not read back (their count is). Raises ``ValueError`` on a file of another shape.
    """
    m = re.search(r"(\d+) episodes per controller on training seeds", text)
    block = re.search(r"```\n(.*?)\n```", text, re.S)
    if m is None or block is None:
        raise ValueError("not a soak.md of scripts/soak.py (no command block or episode count)")
    seeds = {c: [int(x) for x in v.split(", ")]
             for c, v in re.findall(r"^\* ([a-z0-9-]+): ([0-9, ]+)$", text, re.M)}
    out = []
    for row in re.findall(r"^\| ([a-z0-9-]+) \| (\w+) \| (\d+) \| (\d+) \| ([^|]*) \| (\d+) \| ([0-9.]+) \|",
                          text, re.M):
        cid, gains, eps, crashes, why, problems, wall = row
        reasons = {k: int(v) for k, v in (item.rsplit(" ", 1) for item in why.split(", ") if item.strip())}
        out.append(SoakResult(cid, gains, int(eps), int(crashes), reasons, int(problems), [], seeds.get(cid, []),
                              float(wall)))
    return out, block.group(1).splitlines(), int(m.group(1))


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of :func:`soak`; returns 1 if any problem was found."""
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10_000, help="episodes per controller (training seeds 0..E-1)")
    ap.add_argument("--batch", type=int, default=1000, help="sub-envs per vector env")
    ap.add_argument("--controllers", nargs="+", default=None, help="registry ids (default: every id with tuned gains)")
    ap.add_argument("--gains", default="tuned", choices=["tuned", "realistic", "book"], help="gain set")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--episode-s", type=float, default=None, help="episode length override [s] (tests only)")
    ap.add_argument("--out", default="results/soak.md", help="Markdown output")
    ap.add_argument("--quiet", dest="progress", action="store_false", help="no per-batch lines")
    ap.add_argument("--update", action="store_true",
                    help="replace the rows of these controllers in the existing --out and keep the others")
    a = ap.parse_args(argv)
    ids = a.controllers if a.controllers else [c for c in baselines.names() if gainsets.tuned_path(c).is_file()]
    if not ids:
        print(f"no controller has tuned gains in {gainsets.tuned_dir()}", file=sys.stderr)
        return 2
    env = {"episode_s": a.episode_s} if a.episode_s is not None else None
    t0 = time.perf_counter()
    results = soak(ids, a.episodes, a.batch, a.gains, env, a.jobs, a.progress)
    wall = time.perf_counter() - t0
    cmd = shlex.join(["python", "-m", "scripts.soak", *(sys.argv[1:] if argv is None else argv)])
    out = pathlib.Path(a.out)
    if a.update and out.is_file():
        old, earlier, old_episodes = read_soak_markdown(out.read_text())
        if old_episodes != a.episodes:
            print(f"--update: {out} has {old_episodes} episodes per controller, this run {a.episodes}",
                  file=sys.stderr)
            return 2
        new = {r.controller: r for r in results}
        rows = [new.pop(r.controller, r) for r in old] + list(new.values())
        text = soak_markdown(rows, cmd, a.episodes, a.batch, wall, a.jobs, earlier=earlier, flown=ids)
    else:
        text = soak_markdown(results, cmd, a.episodes, a.batch, wall, a.jobs)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    return 1 if any(r.problems for r in results) else 0


if __name__ == "__main__":
    raise SystemExit(main())
