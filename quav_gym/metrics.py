"""Performance metrics of one logged episode: pure numpy functions of logged arrays.

Every comparison in the project (book tables, baselines against agents) is read from these functions, so each
definition is fixed here once (docs/conventions.md#metrics).

Time grid and integration rule
------------------------------
The log holds N samples on the control grid, ``t`` (N,) [s], strictly increasing; sample k is the value held
over the control interval that starts at ``t[k]`` (zero-order hold, as the env applies its action). Integrals
use this **left rectangle rule** with per-sample weights

    w[k] = t[k+1] - t[k]  for k < N-1,      w[N-1] = t[N-1] - t[N-2]  (the last interval is repeated),

i.e. ``w = np.diff(t)`` with its last entry appended once more. On a uniform grid this is exactly
``dt = t[1] - t[0]`` for every sample, so the uniform and the general formulas are the same number. The run
length is ``duration = sum(w) = t[-1] - t[0] + w[-1]`` [s]: N steps of 1 ms give exactly N ms (80 000 steps
give 80 s, the T of docs/conventions.md#metrics). Integrals run over the whole log, which starts at t = 0 for an episode
(IAE/ISE over the whole run from t = 0, docs/conventions.md#metrics). At the book's 1 ms sampling the rectangle rule
differs from the exact integral of a smooth signal by O(dt / T), < 1e-3 relative for every book scenario.

Definitions (``e`` is an error signal, ``a`` the normalised action, ``u`` the wrench)
-------------------------------------------------------------------------------------
* Position error ``e = pos - ref_pos`` [m]. Attitude error ``e = wrap(euler - euler_ref)`` [rad], each angle
  wrapped into (-pi, pi] (docs/controllers.md#common-11). Which attitude reference is used (filtered ``euler_ref`` or a
  raw one) is the caller's choice; the Ch. 6 tables use the filtered one
  (docs/conventions.md#attitude-reference-of-the-metrics).
* ``rmse(e) = sqrt(mean_k e[k]^2)`` per axis [unit of e]; ``rmse_3d = sqrt(mean_k |e[k]|^2)`` with |.| the
  Euclidean norm over the axes [m]; ``mean_error = mean_k |e[k]|``, ``max_error = max_k |e[k]|`` [unit of e].
  These are sample statistics (every sample weighs the same), equal to the time averages on a uniform grid.
* ``rmse_start`` and ``rmse_settled`` split ``rmse_3d`` at ``t = settle_after`` (2 s by default): the 3-D RMSE of
  the samples before it and of those from it on [m]. On the tasks the vehicle starts at rest on a reference that
  already moves, so the first second is a catch-up transient that holds most of the squared error;
  ``rmse_settled`` is the tracking under wind and plant error once that is over (docs/conventions.md#metrics).
  NaN (not available) when no sample lies on that side, e.g. ``rmse_settled`` of an episode that ended before
  ``settle_after``.
* ``attitude_rmse = sqrt(mean_k |wrap(euler[k] - euler_ref[k])|^2)`` [rad] (3-D RMSE of the wrapped error).
* ``IAE = sum_k |e[k]| w[k]`` [unit·s], ``ISE = sum_k e[k]^2 w[k]`` [unit²·s],
  ``ITAE = sum_k t[k] |e[k]| w[k]`` [unit·s²] with ``t`` as logged (time since reset), per axis.
* ``control_effort = sum_k sum_i a_i[k]^2 w[k]`` [s] on the normalised action a in [-1, 1]^4, or on the
  wrench divided channel-wise by a scale vector (u1 [N], u2..u4 [N·m] over the same units): dimensionless
  squared amplitude integrated over time.
* ``total_variation_rate`` (chattering) ``TV_i = sum_{k<N-1} |u_i[k+1] - u_i[k]| / duration`` per channel,
  on the raw wrench: [N/s] for u1, [N·m/s] for u2..u4 (docs/conventions.md#metrics; compare only at equal ctrl_dt).
* ``saturation_fraction``: fraction of the N steps whose saturation flags are nonzero (optionally masked to
  some bits of ``quav_gym.motors.SAT_*``), or whose action has any channel with |a_i| >= 1 - eps [-].
* ``settling_time(t, e, band)``: the first logged time t[k] after which the error norm |e[j]| <= band for
  every j >= k until the end [s, same time base as ``t``]; ``t[0]`` if always inside, ``inf`` if the last
  sample is outside the band (never settled). The band is inclusive.
* ``crashed``: True when the termination reason is a non-empty string other than "none" (case-insensitive),
  or a nonzero/True flag; for an array of reasons, True if any entry is a crash.

Episode logs of ``agents.rollout.rollout``
----------------------------------------
Such a log has N = steps + 1 rows: the states at t = 0, ctrl_dt, ..., T and, in row k, the command applied
during step k, with a padding row of zeros last. :func:`summarize` then uses the first ``steps`` rows only:
they are exactly the left-rectangle samples of [0, T], so ``duration = T`` and the padding's jump to zero
(4.8 N in u1 at hover, +0.06 N/s of TV over 80 s) stays out of the TV, while the final state (weight 0 in the
left rule) is not counted. The crash itself is reported by ``crashed``.

Input checking and NaN
----------------------
Every function raises ``ValueError`` with the offending name on: empty arrays, too few samples (two for
anything that needs ``t``), shape mismatches, a non-finite or non-increasing ``t``, and non-finite (NaN or
+-inf) values in the signals. With ``allow_nan=True`` non-finite signal values are accepted and propagate by
numpy's rules (a NaN sample makes that axis's RMSE/IAE/ISE/ITAE/mean/max/TV/effort NaN; the settling time
treats it as outside the band). ``t`` must always be finite. Nothing returns NaN for finite input, with the
one documented exception of :func:`summarize` for metrics whose optional inputs were not logged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

#: Position axes and attitude angles, in log column order.
POS_AXES = ("x", "y", "z")
ATT_AXES = ("phi", "theta", "psi")

#: Every key :func:`summarize` returns, in this order.
SUMMARY_KEYS: tuple[str, ...] = (
    "rmse_x",
    "rmse_y",
    "rmse_z",
    "rmse_3d",
    "mean_err_3d",
    "max_err_3d",
    "rmse_start",
    "rmse_settled",
    *(f"iae_{a}" for a in POS_AXES + ATT_AXES),
    *(f"ise_{a}" for a in POS_AXES + ATT_AXES),
    *(f"itae_{a}" for a in POS_AXES),
    "att_rmse",
    "effort",
    "tv_u1",
    "tv_u2",
    "tv_u3",
    "tv_u4",
    "sat_frac",
    "settling_time",
    "crashed",
    "duration",
)

_NO_CRASH = ("", "none")

#: Default split of ``rmse_start`` / ``rmse_settled`` [s]: on the default task's training seeds the error is back
#: at its steady level about 1 s after the start; 2 s leaves a margin.
SETTLE_AFTER_S = 2.0


# --------------------------------------------------------------------------------------------- validation


def _time(t: npt.ArrayLike, min_len: int = 2) -> Array:
    """Check a time vector: 1-D, finite, strictly increasing, at least ``min_len`` samples."""
    arr = np.asarray(t, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"t must be 1-D (N,), got shape {arr.shape}")
    if arr.size < min_len:
        raise ValueError(f"t needs at least {min_len} samples, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("t contains non-finite values")
    if np.any(np.diff(arr) <= 0.0):
        raise ValueError("t must be strictly increasing")
    return arr


def _signal(
    x: npt.ArrayLike, name: str, *, n: int | None = None, allow_nan: bool = False, min_len: int = 1
) -> Array:
    """Check a signal: (N,) or (N, d), non-empty, N matching ``n``, finite unless ``allow_nan``."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim not in (1, 2):
        raise ValueError(f"{name} must be (N,) or (N, d), got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} is empty")
    if arr.shape[0] < min_len:
        raise ValueError(f"{name} needs at least {min_len} samples, got {arr.shape[0]}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} has {arr.shape[0]} samples but t has {n}")
    if not allow_nan and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf (pass allow_nan=True to propagate it)")
    return arr


def _pair(a: npt.ArrayLike, b: npt.ArrayLike, names: tuple[str, str], allow_nan: bool) -> tuple[Array, Array]:
    """Check two signals of identical shape."""
    x = _signal(a, names[0], allow_nan=allow_nan)
    y = _signal(b, names[1], allow_nan=allow_nan)
    if x.shape != y.shape:
        raise ValueError(f"{names[0]} has shape {x.shape} but {names[1]} has shape {y.shape}")
    return x, y


def _out(v: Array | np.floating[Any] | float) -> float | Array:
    """Python float for a scalar result, float array otherwise."""
    arr = np.asarray(v, dtype=np.float64)
    return float(arr) if arr.ndim == 0 else arr


def _vec(v: float | Array) -> Array:
    """A per-axis result as a 1-D float array."""
    return np.atleast_1d(np.asarray(v, dtype=np.float64))


def _norm(e: Array) -> Array:
    """Euclidean norm of each sample: |e| for (N,), row norms for (N, d)."""
    return np.abs(e) if e.ndim == 1 else np.sqrt(np.sum(e * e, axis=1))


def time_weights(t: npt.ArrayLike) -> Array:
    """Rectangle-rule weights w [s] of the control grid: ``np.diff(t)`` with its last entry repeated.

    Args:
        t: Sample times (N,) [s], strictly increasing, N >= 2.

    Returns:
        (N,) weights; ``sum(w)`` is the run duration [s].
    """
    tt = _time(t)
    d = np.diff(tt)
    return np.append(d, d[-1])


def duration(t: npt.ArrayLike) -> float:
    """Run length ``t[-1] - t[0] + (t[-1] - t[-2])`` [s]: N control intervals of the logged grid."""
    return float(np.sum(time_weights(t)))


def wrap_angle(a: npt.ArrayLike) -> Array:
    """Wrap angles [rad] into (-pi, pi] elementwise (pi stays pi, -pi becomes pi)."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=np.float64), 2.0 * np.pi)


# ------------------------------------------------------------------------------------------ sample stats


def rmse(err: npt.ArrayLike, axis: int | None = 0, *, allow_nan: bool = False) -> float | Array:
    """Root-mean-square of an error signal over samples.

    Args:
        err: Error (N,) or (N, d) [unit of e].
        axis: Axis to average over (0: over time, per column; None: over every entry).
        allow_nan: Propagate NaN/inf instead of raising.

    Returns:
        ``sqrt(mean(err**2, axis))`` [unit of e]: a float for (N,) input or ``axis=None``, else (d,).
    """
    e = _signal(err, "err", allow_nan=allow_nan)
    return _out(np.sqrt(np.mean(e * e, axis=axis)))


def rmse_3d(pos: npt.ArrayLike, ref: npt.ArrayLike, *, allow_nan: bool = False) -> float:
    """3-D RMSE ``sqrt(mean_k |pos[k] - ref[k]|^2)`` [m] of a position against its reference.

    Args:
        pos: Positions (N, 3) [m] (any (N, d) works).
        ref: Reference positions, same shape [m].
        allow_nan: Propagate NaN/inf instead of raising.
    """
    p, r = _pair(pos, ref, ("pos", "ref"), allow_nan)
    e = p - r
    return float(np.sqrt(np.mean(_norm(e) ** 2)))


def mean_error(err: npt.ArrayLike, *, per_axis: bool = False, allow_nan: bool = False) -> float | Array:
    """Mean error magnitude over samples.

    Args:
        err: Error (N,) or (N, d) [unit of e].
        per_axis: For (N, d): mean |e_i| of each column, (d,); otherwise the mean Euclidean norm.
        allow_nan: Propagate NaN/inf instead of raising.

    Returns:
        ``mean_k |e[k]|`` [unit of e] (Euclidean norm per sample), or the per-column mean absolute error.
    """
    e = _signal(err, "err", allow_nan=allow_nan)
    if per_axis and e.ndim == 2:
        return _out(np.mean(np.abs(e), axis=0))
    return float(np.mean(_norm(e)))


def max_error(err: npt.ArrayLike, *, per_axis: bool = False, allow_nan: bool = False) -> float | Array:
    """Largest error magnitude over samples.

    Args:
        err: Error (N,) or (N, d) [unit of e].
        per_axis: For (N, d): max |e_i| of each column, (d,); otherwise the max Euclidean norm.
        allow_nan: Propagate NaN/inf instead of raising.

    Returns:
        ``max_k |e[k]|`` [unit of e] (Euclidean norm per sample), or the per-column maximum absolute error.
    """
    e = _signal(err, "err", allow_nan=allow_nan)
    if per_axis and e.ndim == 2:
        return _out(np.max(np.abs(e), axis=0))
    return float(np.max(_norm(e)))


def attitude_error(euler: npt.ArrayLike, euler_ref: npt.ArrayLike, *, allow_nan: bool = False) -> Array:
    """Attitude error ``wrap(euler - euler_ref)`` [rad], each angle wrapped into (-pi, pi].

    Args:
        euler: ZYX Euler angles (N, 3) (phi, theta, psi) [rad].
        euler_ref: Reference angles, same shape [rad].
        allow_nan: Propagate NaN/inf instead of raising.
    """
    e, r = _pair(euler, euler_ref, ("euler", "euler_ref"), allow_nan)
    return wrap_angle(e - r)


def attitude_rmse(
    euler: npt.ArrayLike, euler_ref: npt.ArrayLike, *, per_axis: bool = False, allow_nan: bool = False
) -> float | Array:
    """RMSE of the wrapped attitude error [rad].

    Args:
        euler: ZYX Euler angles (N, 3) [rad].
        euler_ref: Reference angles, same shape [rad].
        per_axis: Return the (3,) per-angle RMSE instead of the 3-D one.
        allow_nan: Propagate NaN/inf instead of raising.

    Returns:
        ``sqrt(mean_k |wrap(euler[k] - euler_ref[k])|^2)`` [rad], or per angle with ``per_axis``.
    """
    e = attitude_error(euler, euler_ref, allow_nan=allow_nan)
    if per_axis:
        return rmse(e, axis=0, allow_nan=allow_nan)
    return float(np.sqrt(np.mean(_norm(e) ** 2)))


# ------------------------------------------------------------------------------------------- integrals


def _integrate(t: npt.ArrayLike, f: npt.ArrayLike, name: str, allow_nan: bool) -> tuple[Array, Array, Array]:
    """Checked (t, w, f) for a rectangle-rule integral of f over the grid t."""
    tt = _time(t)
    ff = _signal(f, name, n=tt.size, allow_nan=allow_nan)
    return tt, time_weights(tt), ff


def _weighted_sum(w: Array, f: Array) -> float | Array:
    """sum_k w[k] f[k] over the time axis, per column for (N, d)."""
    return _out(np.tensordot(w, f, axes=(0, 0)))


def iae(t: npt.ArrayLike, err: npt.ArrayLike, *, allow_nan: bool = False) -> float | Array:
    """Integral of the absolute error, ``sum_k |e[k]| w[k]`` [unit·s] (rectangle rule, module docstring).

    Args:
        t: Sample times (N,) [s].
        err: Error (N,) or (N, d) [unit of e].
        allow_nan: Propagate NaN/inf instead of raising.

    Returns:
        A float for (N,) input, else (d,) per column.
    """
    _, w, e = _integrate(t, err, "err", allow_nan)
    return _weighted_sum(w, np.abs(e))


def ise(t: npt.ArrayLike, err: npt.ArrayLike, *, allow_nan: bool = False) -> float | Array:
    """Integral of the squared error, ``sum_k e[k]^2 w[k]`` [unit²·s] (rectangle rule, module docstring).

    Args:
        t: Sample times (N,) [s].
        err: Error (N,) or (N, d) [unit of e].
        allow_nan: Propagate NaN/inf instead of raising.

    Returns:
        A float for (N,) input, else (d,) per column.
    """
    _, w, e = _integrate(t, err, "err", allow_nan)
    return _weighted_sum(w, e * e)


def itae(t: npt.ArrayLike, err: npt.ArrayLike, *, allow_nan: bool = False) -> float | Array:
    """Integral of time-weighted absolute error, ``sum_k t[k] |e[k]| w[k]`` [unit·s²].

    ``t`` is used as logged (time since reset, so an episode log starts at 0); pass ``t - t[0]`` to weight by
    the time since the start of a window instead.

    Args:
        t: Sample times (N,) [s].
        err: Error (N,) or (N, d) [unit of e].
        allow_nan: Propagate NaN/inf instead of raising.

    Returns:
        A float for (N,) input, else (d,) per column.
    """
    tt, w, e = _integrate(t, err, "err", allow_nan)
    return _weighted_sum(w * tt, np.abs(e))


def control_effort(
    t: npt.ArrayLike,
    action: npt.ArrayLike,
    *,
    scale: npt.ArrayLike | None = None,
    per_channel: bool = False,
    allow_nan: bool = False,
) -> float | Array:
    """Integral of the squared normalised command, ``sum_k sum_i (a_i[k])^2 w[k]`` [s].

    Args:
        t: Sample times (N,) [s].
        action: Normalised action (N, 4) in [-1, 1] [-], or, with ``scale``, the wrench (N, 4)
            (u1 [N], u2..u4 [N·m]). (N,) is one channel.
        scale: Per-channel divisor (4,) in the wrench's units [N, N·m, N·m, N·m], all > 0; None if ``action``
            is already normalised.
        per_channel: Return the (d,) per-channel integrals instead of their sum.
        allow_nan: Propagate NaN/inf instead of raising.

    Returns:
        Dimensionless squared amplitude times time [s]: a float, or (d,) with ``per_channel``.
    """
    _, w, a = _integrate(t, action, "action", allow_nan)
    if scale is not None:
        s = np.asarray(scale, dtype=np.float64)
        width = 1 if a.ndim == 1 else a.shape[1]
        if s.ndim > 1 or s.size not in (1, width):
            raise ValueError(f"scale must be a scalar or ({width},), got shape {s.shape}")
        if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
            raise ValueError("scale must be finite and > 0")
        a = a / s
    per = _weighted_sum(w, a * a)
    if per_channel or a.ndim == 1:
        return per
    return float(np.sum(per))


def total_variation_rate(t: npt.ArrayLike, u: npt.ArrayLike, *, allow_nan: bool = False) -> float | Array:
    """Chattering: total variation per second, ``TV_i = sum_k |u_i[k+1] - u_i[k]| / duration``.

    See docs/conventions.md#metrics.

    Args:
        t: Sample times (N,) [s] of the control grid.
        u: Command (N,) or (N, d), e.g. the wrench (u1 [N], u2..u4 [N·m]).
        allow_nan: Propagate NaN/inf instead of raising.

    Returns:
        [unit of u / s] (N/s for u1, N·m/s for torques): a float for (N,), else (d,).
    """
    tt = _time(t)
    x = _signal(u, "u", n=tt.size, allow_nan=allow_nan)
    tv = np.sum(np.abs(np.diff(x, axis=0)), axis=0)
    return _out(tv / duration(tt))


# ---------------------------------------------------------------------------------- events and fractions


def saturation_fraction(
    flags_or_action: npt.ArrayLike,
    *,
    kind: Literal["auto", "flags", "action"] = "auto",
    eps: float = 1e-6,
    mask: int | None = None,
) -> float:
    """Fraction of control steps spent saturated [-].

    Args:
        flags_or_action: Either saturation flags (N,) (ints, bools or floats; nonzero = saturated, e.g. the
            ``quav_gym.motors.SAT_*`` bit flags), or a normalised action (N, d).
        kind: "flags", "action", or "auto" (1-D means flags, 2-D means action).
        eps: For actions: a step is saturated when any channel has |a_i| >= 1 - eps.
        mask: For integer flags: count only steps with ``flags & mask != 0`` (e.g. ``SAT_ROLL | SAT_PITCH``).

    Returns:
        Number of saturated steps over N.
    """
    arr = np.asarray(flags_or_action)
    if arr.size == 0:
        raise ValueError("flags_or_action is empty")
    if kind == "auto":
        if arr.ndim not in (1, 2):
            raise ValueError(f"flags must be (N,) or action (N, d), got shape {arr.shape}")
        kind = "flags" if arr.ndim == 1 else "action"
    if kind == "flags":
        if arr.ndim != 1:
            raise ValueError(f"flags must be 1-D (N,), got shape {arr.shape}")
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise ValueError("flags contain NaN or inf")
        if mask is not None:
            if arr.dtype.kind not in "iub":
                raise ValueError(f"mask needs integer flags, got dtype {arr.dtype}")
            sat = (arr.astype(np.int64) & int(mask)) != 0
        else:
            sat = arr != 0
    elif kind == "action":
        if mask is not None:
            raise ValueError("mask applies to flags, not to an action")
        if not 0.0 <= eps < 1.0:
            raise ValueError(f"eps must be in [0, 1), got {eps}")
        a = _signal(arr, "action")
        a2 = a[:, None] if a.ndim == 1 else a
        sat = np.any(np.abs(a2) >= 1.0 - eps, axis=1)
    else:
        raise ValueError(f"kind must be 'auto', 'flags' or 'action', got {kind!r}")
    return float(np.count_nonzero(sat) / sat.size)


def settling_time(t: npt.ArrayLike, err: npt.ArrayLike, band: float, *, allow_nan: bool = False) -> float:
    """First time after which the error norm stays inside ``band`` until the end of the log [s].

    Args:
        t: Sample times (N,) [s] (N >= 1 suffices here).
        err: Error (N,) or (N, d) [unit of e]; its Euclidean norm per sample is compared.
        band: Half-width of the band [unit of e], > 0; inside means ``|e[k]| <= band``.
        allow_nan: Accept NaN samples and count them as outside the band.

    Returns:
        ``t[k]`` for the smallest k with ``|e[j]| <= band`` for all j >= k; ``t[0]`` if always inside; ``inf``
        if the last sample is outside (never settled).
    """
    if not (math.isfinite(band) and band > 0.0):
        raise ValueError(f"band must be finite and > 0, got {band}")
    tt = _time(t, min_len=1)
    e = _signal(err, "err", n=tt.size, allow_nan=allow_nan)
    # "not <=" rather than ">" so that NaN counts as outside.
    outside = ~(_norm(e) <= band)
    if not outside.any():
        return float(tt[0])
    last = int(np.flatnonzero(outside)[-1])
    return math.inf if last == tt.size - 1 else float(tt[last + 1])


def crashed(termination: object) -> bool:
    """Whether an episode ended in a crash, from its termination reason.

    Args:
        termination: A reason string ("" or "none" when the episode was not terminated; any other text, e.g.
            "diverged", is a crash), None, a bool/int flag, or an array of these (a crash if any entry is one;
            a 0-d string array as written by ``np.savez`` works).
    """
    if termination is None:
        return False
    if isinstance(termination, bytes):
        termination = termination.decode()
    if isinstance(termination, str):
        return termination.strip().lower() not in _NO_CRASH
    arr = np.asarray(termination)
    if arr.dtype.kind in "US":
        return any(str(s).strip().lower() not in _NO_CRASH for s in arr.ravel().tolist())
    if arr.dtype.kind == "O":
        return any(crashed(x) for x in arr.ravel().tolist())
    if arr.dtype.kind in "biuf":
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise ValueError("termination flags contain NaN or inf")
        return bool(np.any(arr != 0))
    raise ValueError(f"cannot read a termination reason from {type(termination).__name__}")


# ------------------------------------------------------------------------------------------ summary


def summarize(
    log: Mapping[str, Any],
    *,
    wrench_scale: npt.ArrayLike | None = None,
    att_ref_key: str = "euler_ref",
    settle_band: float = 0.05,
    settle_after: float = SETTLE_AFTER_S,
    sat_eps: float = 1e-6,
    allow_nan: bool = False,
    strict: bool = False,
    drop_last: bool | None = None,
) -> dict[str, float]:
    """All scalar metrics of one episode log, as a flat dict of floats (keys :data:`SUMMARY_KEYS`).

    Args:
        log: The evaluation's episode log: "t" (N,) [s], "pos" (N, 3) [m], "ref_pos" (N, 3) [m],
            "euler" (N, 3) [rad], "wrench" (N, 4) [N, N·m, N·m, N·m], "termination" (str, "" if none;
            "terminated" (bool) is read if "termination" is absent); optional "euler_ref" (N, 3) [rad],
            "action" (N, 4) in [-1, 1], "sat_flags" (N,). Other keys are ignored.
        wrench_scale: (4,) divisor [N, N·m, N·m, N·m] for the effort when no "action" is logged.
        att_ref_key: Log key of the attitude reference: "euler_ref" (the filtered command) by default; pass
            the key of the raw command to measure against it (docs/conventions.md#metrics).
        settle_band: Band [m] on the 3-D position error norm for ``settling_time``.
        settle_after: Time [s] (same base as "t") that splits ``rmse_start`` from ``rmse_settled``; > 0.
        sat_eps: ``eps`` of :func:`saturation_fraction` when it is computed from the action.
        allow_nan: Propagate NaN/inf in the logged signals instead of raising.
        strict: Raise ``ValueError`` when an optional input a metric needs is missing, instead of NaN.
        drop_last: Ignore the last row of every array. None (default) drops it exactly when the log holds an
            int "steps" and N == steps + 1, the layout of ``agents.rollout.rollout`` (module docstring).

    Returns:
        ``rmse_x/y/z, rmse_3d, mean_err_3d, max_err_3d, rmse_start, rmse_settled`` [m]; ``iae_x/y/z`` [m·s],
        ``iae_phi/theta/psi`` [rad·s]; ``ise_*`` [m²·s, rad²·s]; ``itae_x/y/z`` [m·s²]; ``att_rmse`` [rad];
        ``effort`` [s]; ``tv_u1`` [N/s], ``tv_u2..4`` [N·m/s]; ``sat_frac`` [-] ("sat_flags" if logged, else
        the action); ``settling_time`` [s] (inf if never); ``crashed`` (0.0 or 1.0); ``duration`` [s].
        Not available, hence NaN (or ``ValueError`` with ``strict``): the attitude metrics without the
        attitude reference; ``effort`` without "action" and ``wrench_scale``; ``sat_frac`` without
        "sat_flags" and "action". ``rmse_start`` / ``rmse_settled`` are NaN (also with ``strict``: the log is
        complete, the episode is short) when no sample lies before / from ``settle_after``. Every other key is
        finite for finite input, except ``settling_time = inf``.
    """
    if not (isinstance(settle_after, (int, float)) and not isinstance(settle_after, bool)
            and math.isfinite(settle_after) and settle_after > 0):
        raise ValueError(f"settle_after must be a finite time > 0 [s], got {settle_after!r}")
    for key in ("t", "pos", "ref_pos", "euler", "wrench"):
        if key not in log:
            raise ValueError(f"log is missing required key {key!r}")
    t_all = _time(log["t"])
    n_all = t_all.size
    if drop_last is None:
        steps = log.get("steps")
        drop_last = (
            isinstance(steps, (int, np.integer)) and not isinstance(steps, bool) and n_all == int(steps) + 1
        )
    if drop_last and n_all < 3:
        raise ValueError(f"log has {n_all} samples; dropping the padded last row leaves fewer than 2")
    n = n_all - 1 if drop_last else n_all
    t = t_all[:n]

    def sig(key: str, width: int) -> Array:
        arr = np.asarray(log[key], dtype=np.float64)
        if arr.shape != (n_all, width):
            raise ValueError(f"log[{key!r}] must be ({n_all}, {width}) like t, got shape {arr.shape}")
        return _signal(arr[:n], key, n=n, allow_nan=allow_nan)

    def missing(what: str) -> float:
        if strict:
            raise ValueError(f"cannot compute {what}")
        return math.nan

    pos, ref, euler, wrench = sig("pos", 3), sig("ref_pos", 3), sig("euler", 3), sig("wrench", 4)
    action = sig("action", 4) if log.get("action") is not None else None
    e_pos = pos - ref
    out: dict[str, float] = {}

    r = _vec(rmse(e_pos, allow_nan=allow_nan))
    for i, a in enumerate(POS_AXES):
        out[f"rmse_{a}"] = float(r[i])
    out["rmse_3d"] = rmse_3d(pos, ref, allow_nan=allow_nan)
    out["mean_err_3d"] = float(mean_error(e_pos, allow_nan=allow_nan))
    out["max_err_3d"] = float(max_error(e_pos, allow_nan=allow_nan))
    late = t >= settle_after
    for key, rows in (("rmse_start", ~late), ("rmse_settled", late)):
        # An empty side is "not available" (NaN), not an error: a crash before settle_after has no settled part.
        out[key] = rmse_3d(pos[rows], ref[rows], allow_nan=allow_nan) if rows.any() else math.nan

    if log.get(att_ref_key) is not None:
        e_att: Array | None = attitude_error(euler, sig(att_ref_key, 3), allow_nan=allow_nan)
    else:
        e_att = None
        missing(f"attitude metrics: log has no {att_ref_key!r}")

    for name, fn in (("iae", iae), ("ise", ise)):
        v = _vec(fn(t, e_pos, allow_nan=allow_nan))
        for i, a in enumerate(POS_AXES):
            out[f"{name}_{a}"] = float(v[i])
        va = _vec(fn(t, e_att, allow_nan=allow_nan)) if e_att is not None else np.full(3, math.nan)
        for i, a in enumerate(ATT_AXES):
            out[f"{name}_{a}"] = float(va[i])
    v = _vec(itae(t, e_pos, allow_nan=allow_nan))
    for i, a in enumerate(POS_AXES):
        out[f"itae_{a}"] = float(v[i])
    out["att_rmse"] = float(np.sqrt(np.mean(_norm(e_att) ** 2))) if e_att is not None else math.nan

    if action is not None:
        out["effort"] = float(control_effort(t, action, allow_nan=allow_nan))
    elif wrench_scale is not None:
        out["effort"] = float(control_effort(t, wrench, scale=wrench_scale, allow_nan=allow_nan))
    else:
        out["effort"] = missing("effort: log has no 'action' and no wrench_scale was given")

    tv = _vec(total_variation_rate(t, wrench, allow_nan=allow_nan))
    for i in range(4):
        out[f"tv_u{i + 1}"] = float(tv[i])

    if log.get("sat_flags") is not None:
        flags = np.asarray(log["sat_flags"])
        if flags.shape != (n_all,):
            raise ValueError(f"log['sat_flags'] must be ({n_all},) like t, got shape {flags.shape}")
        out["sat_frac"] = saturation_fraction(flags[:n], kind="flags")
    elif action is not None:
        out["sat_frac"] = saturation_fraction(action, kind="action", eps=sat_eps)
    else:
        out["sat_frac"] = missing("sat_frac: log has neither 'sat_flags' nor 'action'")

    out["settling_time"] = settling_time(t, e_pos, settle_band, allow_nan=allow_nan)
    if "termination" in log:
        out["crashed"] = float(crashed(log["termination"]))
    elif "terminated" in log:
        out["crashed"] = float(crashed(log["terminated"]))
    else:
        raise ValueError("log is missing 'termination' (or 'terminated')")
    out["duration"] = duration(t)
    assert tuple(out) == SUMMARY_KEYS  # the key order is part of the contract
    return out
