"""Statistics of per-episode results: IQM, percentile-bootstrap confidence intervals, paired differences (numpy).

Per policy and metric over the episodes: the mean, the IQM (interquartile mean, the mean of the middle half:
``scipy.stats.trim_mean(x, 0.25)``, as rliable), the standard deviation, and 95 % percentile-bootstrap confidence
intervals of the mean and of the IQM (``n_boot`` = 2000 resamples of the seeds, from ``boot_seed``; no
stratification). Paired differences ``policy - reference`` are taken seed by seed and bootstrapped the same way.
Every vector of n values is resampled with the same (n_boot, n) index matrix drawn from ``boot_seed``, so the
tables do not depend on the order of the policies. NaN values (an episode that raised) are left out and
counted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt


def iqm(x: npt.ArrayLike, axis: int = -1) -> float | np.ndarray:
    """Interquartile mean: mean of the values left after cutting ``floor(n / 4)`` from each end.

    Equals ``scipy.stats.trim_mean(x, 0.25)`` (the IQM of Agarwal et al. 2021, rliable); for n < 4 nothing is
    cut and it is the mean.
    """
    a = np.sort(np.asarray(x, dtype=np.float64), axis=axis)
    n = a.shape[axis]
    if n == 0:
        raise ValueError("iqm of an empty sample")
    cut = n // 4
    kept = np.take(a, np.arange(cut, n - cut), axis=axis)
    out = np.mean(kept, axis=axis)
    return float(out) if np.ndim(out) == 0 else out


def bootstrap_indices(n: int, n_boot: int = 2000, seed: int = 0) -> np.ndarray:
    """The (n_boot, n) resampling index matrix of a sample of size n, drawn from ``default_rng(seed)``."""
    if n < 1 or n_boot < 1:
        raise ValueError(f"need n >= 1 and n_boot >= 1, got n={n}, n_boot={n_boot}")
    return np.random.default_rng(seed).integers(0, n, size=(n_boot, n))


def _stat_fn(stat: str | Callable[..., Any]) -> Callable[..., Any]:
    if callable(stat):
        return stat
    if stat == "mean":
        return lambda a, axis=-1: np.mean(a, axis=axis)
    if stat == "iqm":
        return iqm
    raise ValueError(f"stat must be 'mean', 'iqm' or a callable, got {stat!r}")


def bootstrap_ci(x: npt.ArrayLike, stat: str | Callable[..., Any] = "mean", n_boot: int = 2000,
                 confidence: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile-bootstrap confidence interval of a statistic of a 1-D sample.

    Args:
        x: The sample (n,), e.g. one metric over the evaluation seeds.
        stat: ``"mean"``, ``"iqm"`` or ``f(array, axis=-1)``.
        n_boot: Number of resamples (with replacement, size n each).
        confidence: Coverage of the interval (0.95: the 2.5 % and 97.5 % quantiles of the resampled statistic).
        seed: Seed of the resampling (:func:`bootstrap_indices`).

    Returns:
        (low, high).
    """
    a = np.asarray(x, dtype=np.float64).ravel()
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    idx = bootstrap_indices(a.size, n_boot, seed)
    with np.errstate(invalid="ignore"):
        dist = np.asarray(_stat_fn(stat)(a[idx], axis=1), dtype=np.float64)
        alpha = (1.0 - confidence) / 2.0
        lo, hi = np.quantile(dist, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def describe(x: npt.ArrayLike, n_boot: int = 2000, seed: int = 0, confidence: float = 0.95) -> dict[str, float]:
    """mean, IQM, std and their bootstrap CIs of a sample; NaN entries are left out (``n`` counts the rest)."""
    a = np.asarray(x, dtype=np.float64).ravel()
    a = a[~np.isnan(a)]
    out = {"n": float(a.size)}
    if a.size == 0:
        out.update(dict.fromkeys(("mean", "mean_lo", "mean_hi", "iqm", "iqm_lo", "iqm_hi", "std"), math.nan))
        return out
    out["mean"] = float(np.mean(a))
    out["mean_lo"], out["mean_hi"] = bootstrap_ci(a, "mean", n_boot, confidence, seed)
    out["iqm"] = float(iqm(a))
    out["iqm_lo"], out["iqm_hi"] = bootstrap_ci(a, "iqm", n_boot, confidence, seed)
    with np.errstate(invalid="ignore"):  # an infinite settling time makes the spread NaN, not a warning
        out["std"] = float(np.std(a, ddof=1)) if a.size > 1 else 0.0
    return out


def mean_cell(d: Mapping[str, float]) -> str:
    """``mean [lo, hi]`` of a :func:`describe` result, 4 decimals (the results tables' cell)."""
    return f"{d['mean']:.4f} [{d['mean_lo']:.4f}, {d['mean_hi']:.4f}]"


def diff_cell(d: Mapping[str, float]) -> str:
    """``+diff [+lo, +hi]`` of a :func:`paired_difference` result, signed, 4 decimals."""
    return f"{d['diff_mean']:+.4f} [{d['diff_lo']:+.4f}, {d['diff_hi']:+.4f}]"


def paired_difference(x: npt.ArrayLike, ref: npt.ArrayLike, n_boot: int = 2000, seed: int = 0,
                      confidence: float = 0.95) -> dict[str, float]:
    """Seed-by-seed difference ``x - ref`` (same seed order): mean and bootstrap CI, IQM, wins.

    Seeds where either value is NaN are left out. ``wins`` counts seeds with ``x < ref`` (lower is better for
    error metrics), ``n`` the seeds compared.
    """
    a, b = np.asarray(x, dtype=np.float64).ravel(), np.asarray(ref, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired samples need the same length, got {a.size} and {b.size}")
    ok = ~(np.isnan(a) | np.isnan(b))
    with np.errstate(invalid="ignore"):
        d = a[ok] - b[ok]
    out = {"n": float(d.size), "wins": float(np.count_nonzero(a[ok] < b[ok]))}
    if d.size == 0:
        out.update(dict.fromkeys(("diff_mean", "diff_lo", "diff_hi", "diff_iqm"), math.nan))
        return out
    with np.errstate(invalid="ignore"):  # inf - inf (e.g. two never-settled runs) is NaN, reported as such
        out["diff_mean"] = float(np.mean(d))
        out["diff_lo"], out["diff_hi"] = bootstrap_ci(d, "mean", n_boot, confidence, seed)
        out["diff_iqm"] = float(iqm(d))
    return out


def summary_stats(rows: Sequence[Mapping[str, Any]], metrics: Iterable[str], reference: str | None = None,
                  n_boot: int = 2000, seed: int = 0) -> list[dict[str, Any]]:
    """Statistics of every (policy, metric) of per-episode rows, with paired differences against ``reference``.

    Returns:
        One dict per policy and metric: policy, metric, n, mean, mean_lo, mean_hi, iqm, iqm_lo, iqm_hi, std and,
        for non-reference policies, diff_mean, diff_lo, diff_hi, diff_iqm, wins, n_paired.
    """
    by_policy: dict[str, dict[int, Mapping[str, Any]]] = {}
    for r in rows:
        by_policy.setdefault(str(r["policy"]), {})[int(r["seed"])] = r
    if reference is not None and reference not in by_policy:
        raise ValueError(f"reference policy {reference!r} is not among {sorted(by_policy)}")
    out: list[dict[str, Any]] = []
    for name, per_seed in by_policy.items():
        seeds = sorted(per_seed)
        for metric in metrics:
            x = np.array([_as_float(per_seed[s].get(metric)) for s in seeds])
            entry: dict[str, Any] = {"policy": name, "metric": metric, **describe(x, n_boot, seed)}
            if reference is not None and name != reference:
                ref_rows = by_policy[reference]
                common = [s for s in seeds if s in ref_rows]
                xr = np.array([_as_float(ref_rows[s].get(metric)) for s in common])
                xp = np.array([_as_float(per_seed[s].get(metric)) for s in common])
                d = paired_difference(xp, xr, n_boot, seed)
                entry.update({k: v for k, v in d.items() if k != "n"}, n_paired=d["n"])
            out.append(entry)
    return out


def _as_float(v: Any) -> float:
    if v is None or v == "":
        return math.nan
    if isinstance(v, str) and v in ("True", "False"):
        return 1.0 if v == "True" else 0.0
    return float(v)
