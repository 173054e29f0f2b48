"""Feasibility of the default task's wind, and its realised statistics over training seeds.

``python -m scripts.feasibility [--seeds 1000] [--controllers fo-st-pid-smc st-smc] [--out results/feasibility.md]``

1. **Steady-state force balance** for the lightest and heaviest vehicle of the default randomisation
   (mass factor 0.7 / 1.3; every other factor at its worst bound for the check: translational drag x1.3,
   thrust coefficient k_p x0.95, so the largest drag push and the smallest maximum thrust), hovering at rest in
   the strongest steady wind of the distribution (the upper bound of the mean range) plus a 3-sigma gust of
   that wind's own turbulence (``turbulence="mil"``). The thrust vector balances weight and drag,
   T = m g e_z - F_drag(R, v - v_w), with F_drag the plant's own drag function (:func:`quav_gym.aero.drag_force_1`,
   body-axis linear drag on the air-relative velocity) and the attitude R aligned with T (yaw 0, a fixed
   point: the drag depends on R when the axes differ). Criteria: |T| < 80 % of the maximum collective thrust
   4 k_p Omega_max^2 and tilt < 45 deg. Gust cases: the along-wind +3 sigma_u gust (the criterion), and, as a
   stricter look, the worst point of the 3-sigma ellipsoid (u/sigma_u)^2 + (v/sigma_v)^2 + (w/sigma_w)^2 = 9
   for each criterion separately.
2. **Realised statistics** over the episodes of seeds 0..N-1 (training seeds) of the default task flown by the
   best controllers (batched, ``agents.rollout.rollout_batch``): per-episode mean wind, sigma_u, sigma_w (from
   the reset ``info["turbulence"]``), peak horizontal gust (largest |horizontal wind - mean| over the control
   grid) and peak horizontal wind speed, and each controller's saturation fraction and crash count; then the
   same seeds with the previous default (``--compare moderate``) for comparison.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

import quav_gym  # noqa: F401  (registers QuavWind-v0)
from quav_gym import metrics, scenarios
from quav_gym.aero import drag_force_1
from quav_gym.motors import SAT_PITCH, SAT_ROLL, SAT_THRUST, SAT_YAW
from quav_gym.params import QuadParams, max_thrust
from quav_gym.randomize import DEFAULT_RANGES
from quav_gym.wind import dryden_scales, episode_w20

Array = npt.NDArray[np.float64]

#: Saturation flag bits of the priority mixer, by channel.
SAT_BITS = {"thrust": SAT_THRUST, "roll": SAT_ROLL, "pitch": SAT_PITCH, "yaw": SAT_YAW}

#: Thrust fraction and tilt limits of the criterion.
THRUST_LIMIT = 0.80  # fraction of the maximum collective thrust
TILT_LIMIT_DEG = 45.0  # deg


def _rotation(b_z: Array) -> Array:
    """Body-to-world rotation with body z along ``b_z`` and zero yaw (the smallest rotation from e_z)."""
    z = b_z / np.linalg.norm(b_z)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z  # the body x axis in the x-z plane of the heading
    if np.linalg.norm(x) < 1e-9:
        x = np.array([0.0, 1.0, 0.0]) - z[1] * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def hover_balance(p: QuadParams, wind: Array) -> tuple[float, float]:
    """Thrust [N] and tilt [rad] that hold ``p`` at rest in the steady ``wind`` (3,) [m/s] (E frame)."""
    arr = p.to_array()
    v_rel = -np.asarray(wind, dtype=np.float64)  # vehicle at rest
    thrust = np.array([0.0, 0.0, p.m * p.g])
    for _ in range(100):  # fixed point on the attitude; converges in a few iterations (drag nearly isotropic)
        r = _rotation(thrust)
        f = np.array(drag_force_1(tuple(r.ravel()), v_rel[0], v_rel[1], v_rel[2], arr))
        new = np.array([0.0, 0.0, p.m * p.g]) - f
        if np.linalg.norm(new - thrust) < 1e-12:
            break
        thrust = new
    mag = float(np.linalg.norm(thrust))
    return mag, math.acos(thrust[2] / mag)


def corner(nominal: QuadParams, mass_factor: float) -> QuadParams:
    """A vehicle at the randomisation bounds: mass x ``mass_factor``, drag at +r, k_p at -r (worst case)."""
    r = DEFAULT_RANGES
    return nominal.replace(m=nominal.m * mass_factor,
                           k_trans=tuple(k * (1.0 + r["k_trans"]) for k in nominal.k_trans),
                           cda=nominal.cda * (1.0 + r["cda"]), kp=nominal.kp * (1.0 - r["kp"]))


def ellipsoid_points(sigma: Array, n: int = 91) -> Array:
    """Points (k, 3) of the 3-sigma ellipsoid of (u, v, w) [m/s] on a latitude-longitude grid."""
    th, ph = np.meshgrid(np.linspace(0.0, np.pi, n), np.linspace(0.0, 2.0 * np.pi, 2 * n))
    unit = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1).reshape(-1, 3)
    return 3.0 * unit * sigma


def feasibility() -> dict[str, Any]:
    """The force-balance check of the module docstring."""
    sc = scenarios.get("default")
    spec = sc.wind
    assert spec is not None and isinstance(spec.mean, tuple)
    w_max = float(spec.mean[1])  # m/s, strongest steady wind of the distribution
    w20 = episode_w20(spec.turbulence, w_max, spec.shear_exponent, spec.shear_ref)
    sigma, length = dryden_scales(spec.altitude, w20)
    nominal = sc.plant_nominal()
    out: dict[str, Any] = {"w_max": w_max, "w20": w20, "sigma": sigma, "length": length, "rows": []}
    lo, hi = 1.0 - DEFAULT_RANGES["m"], 1.0 + DEFAULT_RANGES["m"]
    pts = ellipsoid_points(sigma)
    for label, mf in (("lightest", lo), ("heaviest", hi)):
        p = corner(nominal, mf)
        t_max = max_thrust(p)
        cases = {"steady": np.array([w_max, 0.0, 0.0]),
                 "steady + 3 sigma_u along-wind": np.array([w_max + 3.0 * sigma[0], 0.0, 0.0])}
        bal = {k: hover_balance(p, w) for k, w in cases.items()}
        ell = [hover_balance(p, np.array([w_max, 0.0, 0.0]) + g) for g in pts]
        thr = np.array([b[0] for b in ell])
        tilt = np.array([b[1] for b in ell])
        bal["3-sigma ellipsoid, worst thrust"] = (float(thr.max()), float(tilt[thr.argmax()]))
        bal["3-sigma ellipsoid, worst tilt"] = (float(thr[tilt.argmax()]), float(tilt.max()))
        out["rows"].append({"label": label, "params": p, "t_max": t_max, "cases": bal,
                            "worst_tilt_gust": pts[tilt.argmax()], "worst_thrust_gust": pts[thr.argmax()]})
    return out


def episode_statistics(n_seeds: int, controllers: list[str], turbulence: str | None = None) -> dict[str, Any]:
    """Per-episode wind statistics and each controller's saturation and crashes on seeds 0..n_seeds-1.

    ``turbulence`` overrides the default task's setting (None: the task's own, ``"mil"``).
    """
    from agents.policies import ControllerPolicy
    from agents.rollout import rollout_batch

    seeds = list(range(n_seeds))
    kw: dict[str, Any] = {"scenario": "default"} | ({} if turbulence is None else {"turbulence": turbulence})
    env = gym.make("QuavWind-v0", **kw)
    turb, means = [], []
    for s in seeds:  # each seed's reset info: the same draws as the flown episode of that seed
        _, info = env.reset(seed=s)
        ti = info["turbulence"]
        turb.append((float(np.linalg.norm(info["wind_mean"])), ti["w20"], ti["sigma"][0], ti["sigma"][2]))
        means.append(info["wind_mean"][:2])
    res: dict[str, Any] = {"seeds": n_seeds, "turb": np.array(turb), "ctrl": {}, "setting": ti["setting"]}
    for cid in controllers:
        t0 = time.perf_counter()
        logs = rollout_batch(ControllerPolicy(cid, env), seeds, kw)
        wall = time.perf_counter() - t0
        sat, crash, rmse, gust, peak, crashes, flags = [], [], [], [], [], [], []
        for s, lg, m in zip(seeds, logs, means, strict=True):
            n = lg["steps"]
            sat.append(metrics.saturation_fraction(lg["sat_flags"][:n], kind="flags"))
            flags.append(np.asarray(lg["sat_flags"][:n], dtype=np.int64))
            crash.append(metrics.crashed(lg["termination"]))
            rmse.append(metrics.rmse_3d(lg["pos"], lg["ref_pos"]))
            w = lg["wind"][:, :2]
            gust.append(float(np.linalg.norm(w - m, axis=1).max()))
            peak.append(float(np.linalg.norm(w, axis=1).max()))
            if crash[-1]:
                crashes.append(f"seed {s}: {lg['termination']} at {n * env.unwrapped.dt:.2f} s, W = "
                               f"{turb[s][0]:.2f} m/s, m = {lg['params']['m']:.3f} kg")
        allf = np.concatenate(flags)
        by_channel = {name: float(np.mean((allf & bit) != 0)) for name, bit in SAT_BITS.items()}
        res["ctrl"][cid] = {"sat": np.array(sat), "crash": np.array(crash), "rmse": np.array(rmse),
                            "gust": np.array(gust), "peak": np.array(peak), "wall": wall, "crashes": crashes,
                            "by_channel": by_channel}
    env.close()
    return res


def _q(x: Array) -> str:
    qs = np.quantile(x, [0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0])
    return " | ".join(f"{v:.3g}" for v in qs)


def _stats_section(stats: dict[str, Any], title: str) -> list[str]:
    t = stats["turb"]
    first_id, first = next(iter(stats["ctrl"].items()))
    lines = [
        f"## {title}",
        "",
        f"Turbulence `{stats['setting']!r}`. Mean wind, W20 and sigma from each episode's reset "
        "`info[\"turbulence\"]`; peak horizontal gust = largest |horizontal wind - horizontal mean wind| over the "
        "episode's control-grid samples (the wind at the last 1 ms sub-step of each 10 ms step), peak speed = "
        f"largest |horizontal wind|, both from the episodes flown by `{first_id}` (the flown part where an episode "
        "terminated).",
        "",
        "| quantity | min | 5 % | 25 % | median | 75 % | 95 % | max |",
        "|---|---|---|---|---|---|---|---|",
        f"| mean wind W [m/s] | {_q(t[:, 0])} |",
        f"| W20 [m/s] | {_q(t[:, 1])} |",
        f"| sigma_u = sigma_v [m/s] | {_q(t[:, 2])} |",
        f"| sigma_w [m/s] | {_q(t[:, 3])} |",
        f"| peak horizontal gust [m/s] | {_q(first['gust'])} |",
        f"| peak horizontal wind speed [m/s] | {_q(first['peak'])} |",
        "",
        "Saturation fraction = share of control steps with any mixer saturation flag "
        "(`quav_gym.metrics.saturation_fraction` on `sat_flags`, per episode); the channel columns are the share "
        "of all flown steps with that channel limited by the priority mixer; crash = any termination "
        "(`quav_gym.metrics.crashed`); RMSE over the flown part.",
        "",
        "| controller | crashes | sat. fraction mean | median | 95 % | max | thrust / roll / pitch / yaw sat. | "
        "RMSE 3-D mean [m] | median | max | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cid, c in stats["ctrl"].items():
        sat, rm = c["sat"], c["rmse"]
        ch = " / ".join(f"{v:.4f}" for v in c["by_channel"].values())
        lines.append(f"| {cid} | {int(c['crash'].sum())} / {len(sat)} | {sat.mean():.4f} | {np.median(sat):.4f} | "
                     f"{np.quantile(sat, 0.95):.4f} | {sat.max():.4f} | {ch} | {rm.mean():.4f} | "
                     f"{np.median(rm):.4f} | {rm.max():.4f} | {c['wall']:.0f} |")
    for cid, c in stats["ctrl"].items():
        if c["crashes"]:
            lines += ["", f"{cid} crashes: " + "; ".join(c["crashes"][:20])
                      + (f"; ... ({len(c['crashes'])} in all)" if len(c["crashes"]) > 20 else "")]
    lines.append("")
    return lines


def report(feas: dict[str, Any], stats: list[tuple[str, dict[str, Any]]], cmd: str, wall: float) -> str:
    """The markdown of results/feasibility.md."""
    sig, lng = feas["sigma"], feas["length"]
    lines = [
        "# Feasibility of the default task's wind",
        "",
        f"`{cmd}` (wall time {wall:.0f} s on a shared 2-core machine).",
        "",
        "Default wind: mean W ~ U[3, 6] m/s, turbulence `\"mil\"` (W20 = the episode's W, no shear) at h = 5 m "
        "(docs/tasks.md#default-task-wind-statistics).",
        "",
        "## Steady-state force balance",
        "",
        f"Strongest steady wind W = {feas['w_max']:.1f} m/s, W20 = {feas['w20']:.2f} m/s: sigma_u = sigma_v = "
        f"{sig[0]:.3f} m/s, sigma_w = {sig[2]:.3f} m/s, L_u = L_v = {lng[0]:.2f} m, L_w = {lng[2]:.2f} m. "
        f"The vehicle hovers at rest; thrust T = m g e_z - F_drag(R, -v_w) with the plant's drag function, R "
        f"aligned with T. Vehicles at the randomisation bounds: mass x0.7 / x1.3, translational drag x1.3 on "
        f"every axis, k_p x0.95 (largest push, smallest maximum thrust). Criterion: |T| < "
        f"{THRUST_LIMIT:.0%} of 4 k_p Omega_max^2 and tilt < {TILT_LIMIT_DEG:.0f} deg.",
        "",
        "| vehicle | m [kg] | k_t [N s/m] | T_max [N] | wind case | thrust [N] | thrust / T_max | tilt [deg] | ok |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in feas["rows"]:
        p = row["params"]
        for case, (thr, tilt) in row["cases"].items():
            ok = thr / row["t_max"] < THRUST_LIMIT and math.degrees(tilt) < TILT_LIMIT_DEG
            lines.append(f"| {row['label']} | {p.m:.4f} | {p.k_trans[0]:.4f} | {row['t_max']:.2f} | {case} | "
                         f"{thr:.3f} | {thr / row['t_max']:.1%} | {math.degrees(tilt):.1f} | "
                         f"{'yes' if ok else 'no'} |")
    lines += [
        "",
        "The criterion is the along-wind 3-sigma gust (rows \"steady + 3 sigma_u along-wind\"). The ellipsoid rows "
        "search every (u, v, w) with (u/sigma_u)^2 + (v/sigma_v)^2 + (w/sigma_w)^2 = 9 for the worst thrust and "
        "the worst tilt separately: the worst tilt combines an along-wind gust with an updraft, which unloads the "
        "vehicle while the drag pushes it sideways; the worst thrust combines it with a downdraft.",
        "",
    ]
    for title, st in stats:
        lines += _stats_section(st, title)
    return "\n".join(lines)


def main() -> None:
    """Run both parts and write the report."""
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1000, help="episodes (seeds 0..N-1); 0 skips part 2")
    ap.add_argument("--controllers", nargs="*", default=["fo-st-pid-smc", "st-smc"])
    ap.add_argument("--compare", default="moderate",
                    help="also fly the same seeds with this turbulence (the previous default); 'skip' for none")
    ap.add_argument("--out", default="results/feasibility.md")
    args = ap.parse_args()
    cmd = "python -m scripts.feasibility " + " ".join(sys.argv[1:])
    t0 = time.perf_counter()
    feas = feasibility()
    stats: list[tuple[str, dict[str, Any]]] = []
    if args.seeds > 0:
        stats.append((f"Realised wind over {args.seeds} training-seed episodes (seeds 0..{args.seeds - 1})",
                      episode_statistics(args.seeds, args.controllers)))
        if args.compare != "skip":
            stats.append((f"Before: the same seeds with turbulence {args.compare!r}",
                          episode_statistics(args.seeds, args.controllers, args.compare)))
    text = report(feas, stats, cmd.strip(), time.perf_counter() - t0)
    pathlib.Path(args.out).write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
