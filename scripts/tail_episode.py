"""One episode of a shipped residual agent beside its prior, step by step through its first seconds.

``python -m scripts.tail_episode`` flies the shipped ``ars-acc-ff30-fade`` agent and tuned NLIMC on training seed
9241, the episode that every one of that configuration's five agents loses (results/ars_tail.md), and writes
``results/tail_episode.md``: the plant, then every 0.05 s the position error, the collective thrust against the
vehicle's weight, the slowest rotor, the tilt and the applied residual. It shows how a light vehicle loses attitude
authority after the catch-up (docs/tasks.md#random-search-ars). ``--run`` and ``--seed`` pick another agent or
episode (training seeds only: the evaluation seeds are for reports).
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

from scripts.residual_magnitude import Recorder  # noqa: E402

#: The agent and episode of the default table.
DEFAULT_RUN = "results/agents/ars-acc-ff30-fade"
DEFAULT_SEED = 9241
#: Rows every this many control steps, through this many seconds.
EVERY = 5
UNTIL_S = 2.5


def trace(log: dict[str, Any], residual: npt.NDArray[np.float64] | None) -> list[str]:
    """Table rows of one episode log, every EVERY control steps through UNTIL_S.

    Columns: t [s], |e| [m], e_z [m], u1 / (m g), slowest rotor [rad/s], tilt [rad], and the norm of the applied
    residual [m/s^2] when it is given.
    """
    weight = float(log["params"]["m"]) * float(log["params"]["g"])  # N
    err = np.asarray(log["pos"]) - np.asarray(log["ref_pos"])
    tilt = np.max(np.abs(np.asarray(log["euler"])[:, :2]), axis=1)
    rows = []
    for k in range(0, min(len(log["t"]), round(UNTIL_S / float(log["t"][1] - log["t"][0])) + 1), EVERY):
        cells = [f"{log['t'][k]:.2f}", f"{np.linalg.norm(err[k]):.3f}", f"{err[k, 2]:+.3f}",
                 f"{log['wrench'][k, 0] / weight:.2f}", f"{np.min(log['rotor_speeds'][k]):.0f}", f"{tilt[k]:.2f}"]
        if residual is not None:
            cells.append(f"{np.linalg.norm(residual[k]):.2f}")
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def main(argv: list[str] | None = None) -> None:
    """Fly both and write the table."""
    import gymnasium as gym

    import quav_gym  # noqa: F401  (registers QuavWind-v0)
    from agents.evaluate import load_agent, parse_policy
    from agents.policies import build_policy
    from agents.report import markdown_head
    from agents.rollout import rollout_batch
    from agents.seeds import check_train_seed
    from quav_gym import metrics

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", default=DEFAULT_RUN, help="a shipped acceleration-level agent (run folder)")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED, help="a training seed (0..9999)")
    ap.add_argument("--out", default=str(ROOT / "results" / "tail_episode.md"))
    ns = ap.parse_args(argv)
    run = Path(ns.run) if Path(ns.run).is_absolute() else ROOT / ns.run
    if not (run / "config.yml").is_file():
        ap.error(f"--run: no run folder with a config.yml at {ns.run}")
    try:
        check_train_seed(ns.seed)
    except ValueError as exc:
        ap.error(f"--seed: {exc}")
    t0 = time.perf_counter()
    rec = Recorder(load_agent(run).target)
    agent = rollout_batch(rec, [ns.seed], {})[0]
    prior = rollout_batch(build_policy(parse_policy("nlimc@tuned"), gym.make("QuavWind-v0")), [ns.seed], {})[0]
    residual = np.stack(rec.residuals)[:, 0]
    p = agent["params"]
    head = "| t [s] | position error [m] | z error [m] | thrust / weight | slowest rotor [rad/s] | tilt [rad] |"
    lines = [*markdown_head(f"One episode, step by step: `{ns.run}` and tuned NLIMC on training seed {ns.seed}",
                            f"python -m scripts.tail_episode --run {ns.run} --seed {ns.seed}"),
             f"Plant: mass {p['m']:.3f} kg, inertia ({p['ixx']:.4f}, {p['iyy']:.4f}, {p['izz']:.4f}) kg m^2, "
             f"motor time constant {p['tau_m'] * 1000:.1f} ms; rotor speeds 0..{p['omega_max']:.0f} rad/s. "
             "The controllers hold the nominal parameters. Position error is 3-D; the z error is positive above "
             "the reference; thrust is the applied collective u1 over m g; tilt is max(|roll|, |pitch|).", ""]
    for name, log, res in (("agent", agent, residual), ("nlimc@tuned", prior, None)):
        n = int(log["steps"])
        rmse = metrics.rmse_3d(log["pos"][:n], log["ref_pos"][:n])
        lines += [f"## {name}: RMSE {rmse:.4f} m over the episode", "",
                  head + (" residual [m/s^2] |" if res is not None else ""),
                  "|---" * (7 if res is not None else 6) + "|"]
        lines += trace(log, res)
        lines.append("")
    lines.append(f"Flown in {time.perf_counter() - t0:.0f} s.")
    Path(ns.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {ns.out}")


if __name__ == "__main__":
    main()
