"""Wind: mean wind with power-law shear, 1-cosine gusts and Dryden turbulence (docs/model.md#wind).

Everything here is in the inertial East-North-Up frame E and in m/s unless stated otherwise.

* **Mean wind** (docs/model.md#mean-wind-and-shear): v_mean = W * [cos chi, sin chi, 0], chi the direction the wind
  blows *toward*, measured from +x counter-clockwise. An optional power-law shear scales it with height,
  v_mean(z) = v_mean * (max(z, 0.1 m) / z_ref)^alpha (alpha = 0: uniform).
* **Gusts**: discrete 1-cosine gusts v = A/2 (1 - cos(2 pi (t - t_start) / duration)) on
  [t_start, t_start + duration], zero outside (:class:`Gust`).
* **Dryden turbulence** (docs/model.md#dryden-turbulence, MIL-F-8785C low-altitude form, *not* the MIL-HDBK-1797 2L
  form): a 1st-order filter for the along-wind u and 2nd-order filters for the cross-wind v and vertical w, driven
  by independent white noise, length scales and intensities from the altitude and W20
  (:func:`dryden_scales`). The turbulence is frozen (a function of time only) and generated in the
  mean-wind frame R_w = [e_wind, e_z x e_wind, e_z] (identity without mean wind), then rotated to E.
  W20 is either fixed (a severity name or a number) or, with ``turbulence="mil"``, the episode's own mean wind
  referred to 20 ft through the shear law (:func:`episode_w20`, docs/model.md#mil-turbulence):
  one formula, :func:`dryden_scales`, serves both.

Discretisation (docs/model.md#dryden-discretisation): each filter is realised in state space and discretised
exactly with a zero-order hold on its input (closed form of the matrix exponential, see :func:`_zoh`); the input is
n_k ~ N(0, pi / dt), held over the step. This is white noise of two-sided PSD pi, for which the stationary
output standard deviation of the continuous MIL-F-8785C filters is exactly sigma; the discrete samples match
it to O((dt / tau)^2) (1e-5 relative for w at dt = 10 ms), whatever dt is. Two mistakes of
RotorPy's ``dryden_winds.py`` are avoided on purpose: the airspeed V is an argument (not fixed at 1 m/s), and
the noise variance scales with 1/dt, so the realised statistics do not depend on the simulation step.
The filter state starts from the stationary covariance of the discrete system, so the first seconds of an
episode are as turbulent as the rest.

Time grid and determinism: :meth:`WindField.reset` fixes the simulation step dt. Sample k of every
time-varying part (turbulence and gusts) is the wind at t_k = k dt and is held until t_{k+1} (ZOH); a time
within 1e-6 dt below a grid point is snapped to it, so accumulated float time (t += dt) hits the right
sample. Samples are generated in fixed chunks of :data:`CHUNK` steps by a compiled recursion and kept for
the episode, so they are bit-identical for a given generator however the episode is split into
:meth:`WindField.sample` / :meth:`WindField.__call__` calls, and the per-control-step cost is one slice.
The only randomness is the generator handed to ``reset``; every object here pickles (mid-episode too).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

Array = npt.NDArray[np.float64]

#: Dryden severities: W20, the mean wind speed 20 ft (6.1 m) above ground [m/s]; 15, 30, 45 kt
#: (docs/model.md#dryden-turbulence).
SEVERITY_W20: dict[str, float] = {"light": 7.72, "moderate": 15.43, "severe": 23.15}

#: Metres per foot (the MIL-F-8785C formulas are written in feet).
FT = 0.3048

#: Validity range of the low-altitude model [ft]; the altitude is clamped to it.
H_MIN_FT = 10.0
H_MAX_FT = 1000.0

#: Lowest height used by the shear law [m] (the power law is singular at z = 0).
SHEAR_Z_MIN = 0.1

#: Turbulence samples are generated in chunks of this many steps (fixed, so output never depends on requests).
CHUNK = 4096

#: Fraction of a step by which a time may fall short of a grid point and still map to it.
_SNAP = 1e-6


def _check_finite(name: str, value: float, *, low: float | None = None, strict: bool = False) -> float:
    """Return ``value`` as float, raising ValueError naming ``name`` if non-finite or below ``low``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if low is not None and (v <= low if strict else v < low):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low}, got {value!r}")
    return v


#: The turbulence setting whose W20 is the episode's own mean wind at 20 ft (docs/model.md#mil-turbulence).
MIL = "mil"

#: Height at which MIL-F-8785C defines W20: 20 ft [m].
W20_HEIGHT = 20.0 * FT

#: Every accepted turbulence name (besides a W20 number), for messages and suggestions.
TURBULENCE_NAMES: tuple[str, ...] = (MIL, *SEVERITY_W20, "none")

_ACCEPTED = f"{', '.join(repr(n) for n in TURBULENCE_NAMES)}, or W20 >= 0 in m/s (a finite number)"


def turbulence_setting(turbulence: Any) -> str | float | None:
    """The one reading of a turbulence setting (env keyword, reset option, :class:`WindField`).

    Args:
        turbulence: ``"mil"`` (W20 from the episode's mean wind, :func:`episode_w20`), a severity
            ``"light"``/``"moderate"``/``"severe"``, ``"none"`` (case-insensitive, surrounding blanks ignored),
            or W20 itself [m/s], a finite real >= 0 (numpy scalars too).

    Returns:
        The normalised setting: a lower-case name, W20 as a float [m/s], or None for ``"none"``.

    Raises:
        ValueError: Anything else; the message names ``turbulence``, the accepted values and close matches.
    """
    if isinstance(turbulence, str):
        key = turbulence.strip().lower()
        if key == "none":
            return None
        if key == MIL or key in SEVERITY_W20:
            return key
        close = difflib.get_close_matches(key, list(TURBULENCE_NAMES), n=3, cutoff=0.5)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise ValueError(f"turbulence: unknown setting {turbulence!r}.{hint} Accepted: {_ACCEPTED}")
    if isinstance(turbulence, (bool, np.bool_)) or not isinstance(turbulence, (int, float, np.integer, np.floating)):
        raise ValueError(f"turbulence must be one of {_ACCEPTED}; got {turbulence!r}")
    value = float(turbulence)
    if not math.isfinite(value) or value < 0.0:
        raise ValueError(f"turbulence (W20) must be >= 0 and finite, got {turbulence!r}; accepted: {_ACCEPTED}")
    return value


def w20_of(turbulence: str | float) -> float:
    """Turbulence intensity W20 [m/s] of a fixed setting: a severity name or an explicit value.

    Args:
        turbulence: ``"light"``, ``"moderate"`` or ``"severe"`` (case-insensitive), or W20 itself [m/s], >= 0.
            ``"mil"`` has no fixed W20 (it depends on the mean wind): use :func:`episode_w20`.

    Returns:
        W20, the wind speed at 20 ft [m/s].

    Raises:
        ValueError: Unknown name (with the closest known names suggested), ``"mil"``, ``"none"``, or a
            negative/non-finite number.
    """
    setting = turbulence_setting(turbulence)
    if setting is None or setting == MIL:
        raise ValueError(f"turbulence {turbulence!r} has no fixed W20; use episode_w20 with the mean wind")
    return SEVERITY_W20[setting] if isinstance(setting, str) else setting


def _shear_scale(z: float, alpha: float, z_ref: float) -> float:
    """Power-law shear (max(z, SHEAR_Z_MIN) / z_ref)^alpha of the mean wind at height z [m] (1 without shear)."""
    if alpha == 0.0:
        return 1.0
    return float((max(z, SHEAR_Z_MIN) / z_ref) ** alpha)


def episode_w20(turbulence: Any, mean_speed: float, shear_exponent: float = 0.0, shear_ref: float = 5.0) -> float:
    """W20 [m/s] of an episode's turbulence setting (0 for none).

    For ``"mil"``, W20 is the episode's own mean wind referred to 20 ft (6.096 m) with the shear law:
    W20 = mean_speed (6.096 / shear_ref)^shear_exponent, i.e. W20 = mean_speed without shear. MIL-F-8785C ties
    the low-altitude intensities to that wind (sigma_w = 0.1 W20), so the turbulence then matches the mean wind
    the episode drew instead of a fixed severity. Fixed settings return their own W20.

    Args:
        turbulence: Any setting :func:`turbulence_setting` accepts, or None (none).
        mean_speed: Mean wind speed at the shear reference height [m/s], >= 0.
        shear_exponent: Power-law shear exponent alpha, >= 0.
        shear_ref: Reference height of the shear law [m], > 0.

    Returns:
        W20 [m/s], >= 0.
    """
    setting = None if turbulence is None else turbulence_setting(turbulence)
    if setting is None:
        return 0.0
    if setting == MIL:
        return mean_speed * _shear_scale(W20_HEIGHT, shear_exponent, shear_ref)
    return w20_of(setting)


def dryden_scales(altitude_m: float, w20: float) -> tuple[Array, Array]:
    """MIL-F-8785C low-altitude turbulence intensities and length scales (docs/model.md#dryden-turbulence).

    With h the altitude in feet, clamped to [10, 1000] ft (the model's range):
    L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 [ft], sigma_w = 0.1 W20,
    sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4.

    Args:
        altitude_m: Height above ground [m], >= 0.
        w20: Wind speed at 20 ft [m/s], >= 0.

    Returns:
        ``(sigma, length)``: intensities (sigma_u, sigma_v, sigma_w) [m/s] and length scales
        (L_u, L_v, L_w) [m].
    """
    altitude_m = _check_finite("altitude", altitude_m, low=0.0)
    w20 = _check_finite("w20", w20, low=0.0)
    h = min(max(altitude_m / FT, H_MIN_FT), H_MAX_FT)  # ft
    base = 0.177 + 0.000823 * h
    l_uv = h / base**1.2 * FT  # m
    sigma_w = 0.1 * w20  # m/s
    sigma_uv = sigma_w / base**0.4  # m/s
    return np.array([sigma_uv, sigma_uv, sigma_w]), np.array([l_uv, l_uv, h * FT])


@dataclass(frozen=True)
class Gust:
    """A discrete 1-cosine gust in E.

    v(t) = A/2 (1 - cos(2 pi (t - t_start) / duration)) for t in [t_start, t_start + duration], else 0:
    it rises smoothly from 0 to the peak A at mid-gust and back.

    Attributes:
        t_start: Onset time [s].
        duration: Length of the gust [s], > 0.
        amplitude: Peak gust velocity A in E (x, y, z) [m/s].
    """

    t_start: float
    duration: float
    amplitude: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_start", _check_finite("Gust.t_start", self.t_start))
        duration = _check_finite("Gust.duration", self.duration, low=0.0, strict=True)
        object.__setattr__(self, "duration", duration)
        amp = tuple(float(a) for a in np.asarray(self.amplitude, dtype=np.float64).reshape(-1))
        if len(amp) != 3 or not all(math.isfinite(a) for a in amp):
            raise ValueError(f"Gust.amplitude must be 3 finite velocities [m/s], got {self.amplitude!r}")
        object.__setattr__(self, "amplitude", amp)

    def __call__(self, t: float) -> Array:
        """Gust velocity (3,) in E [m/s] at time t [s]."""
        return self.profile(np.array([t], dtype=np.float64))[0]

    def profile(self, t: npt.ArrayLike) -> Array:
        """Gust velocities (n, 3) in E [m/s] at the times t (n,) [s]."""
        t = np.asarray(t, dtype=np.float64)
        s = (t - self.t_start) / self.duration
        shape = np.where((s >= 0.0) & (s <= 1.0), 0.5 * (1.0 - np.cos(2.0 * np.pi * s)), 0.0)
        return shape[:, None] * np.asarray(self.amplitude)


@njit(cache=True)
def _filter_chunk(ad: Array, bd: Array, c: Array, x: Array, xi: Array, out: Array) -> None:
    """Run the three 2-state filters over a chunk: out[k] = C x_k, x_{k+1} = Ad x_k + Bd xi_k (x updated)."""
    for k in range(xi.shape[0]):
        for i in range(3):
            x0 = x[i, 0]
            x1 = x[i, 1]
            e = xi[k, i]
            out[k, i] = c[i, 0] * x0 + c[i, 1] * x1
            x[i, 0] = ad[i, 0, 0] * x0 + ad[i, 0, 1] * x1 + bd[i, 0] * e
            x[i, 1] = ad[i, 1, 0] * x0 + ad[i, 1, 1] * x1 + bd[i, 1] * e


def _one_minus_e1x(x: Array) -> Array:
    """1 - e^-x (1 + x), elementwise, without cancellation for small x (series below 0.1)."""
    direct = 1.0 - np.exp(-x) * (1.0 + x)
    # sum_{n>=2} (-1)^n (n-1) x^n / n!: 14 terms are exact to rounding for x < 0.1.
    term, series = x.copy(), np.zeros_like(x)
    for n in range(2, 16):
        term = term * (-x / n)  # (-1)^(n-1) x^n / n!
        series = series - (n - 1) * term
    return np.where(x >= 0.1, direct, series)


class DrydenFilters(NamedTuple):
    """Discrete Dryden filters of M episodes (u padded to two states so one recursion runs all three axes).

    Sample k is ``C x_k`` and ``x_{k+1} = Ad x_k + Bd xi_k`` with xi_k ~ N(0, 1).

    Attributes:
        ad: (M, 3, 2, 2) state transition over one step.
        bd: (M, 3, 2) input vector, scaled for standard-normal input.
        c: (M, 3, 2) output vector [m/s].
        p0: (M, 3, 2, 2) stationary state covariance, P = Ad P Ad^T + Bd Bd^T.
        p0_sqrt: (M, 3, 2, 2) a square root of p0 (eigen-decomposition), for the stationary initial draw.
    """

    ad: Array
    bd: Array
    c: Array
    p0: Array
    p0_sqrt: Array


def dryden_filters(sigma: Array, length: Array, airspeed: npt.ArrayLike, dt: float) -> DrydenFilters:
    """Exact ZOH discretisation of the MIL-F-8785C filters for M airspeeds at once, in closed form.

    With tau = L / V and h = dt / tau, for unit-PSD-pi input held over dt (noise n_k ~ N(0, pi / dt)):

    * u, H_u = sigma sqrt(2 L / (pi V)) / (1 + tau s), state x' = -x / tau + n, output (gain / tau) x:
      Ad = e^-h, Bd = tau (1 - e^-h).
    * v, w, H = sigma sqrt(L / (pi V)) (1 + sqrt(3) tau s) / (1 + tau s)^2 in companion form (double pole at
      -1 / tau): with a = 1 / tau and E = e^-h, Ad = E [[1 + h, dt], [-a^2 dt, 1 - h]],
      Bd = [(1 - E (1 + h)) tau^2, E dt], C = gain / tau^2 [1, sqrt(3) tau].

    The stationary covariance solves the discrete Lyapunov equation (Kronecker form, batched).

    Args:
        sigma: Intensities (3,) shared by every row, or (M, 3) one row per episode [m/s] (e.g. ``"mil"``
            turbulence, whose W20 follows each episode's mean wind).
        length: Length scales (3,) or (M, 3) [m].
        airspeed: Airspeeds V (M,) [m/s], > 0.
        dt: Sample period [s].

    Returns:
        The filters of every row.
    """
    v = np.atleast_1d(np.asarray(airspeed, dtype=np.float64))
    m = v.shape[0]
    sig = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (m, 3))
    lng = np.broadcast_to(np.asarray(length, dtype=np.float64), (m, 3))
    tau = lng / v[:, None]  # (M, 3) s
    h = dt / tau
    e = np.exp(-h)
    ad = np.zeros((m, 3, 2, 2))
    bd = np.zeros((m, 3, 2))
    c = np.zeros((m, 3, 2))
    gain_u = sig[:, 0] * np.sqrt(2.0 * lng[:, 0] / (math.pi * v))
    ad[:, 0, 0, 0] = e[:, 0]
    bd[:, 0, 0] = -tau[:, 0] * np.expm1(-h[:, 0])
    c[:, 0, 0] = gain_u / tau[:, 0]
    for i in (1, 2):
        ti, hi, ei = tau[:, i], h[:, i], e[:, i]
        ad[:, i, 0, 0] = ei * (1.0 + hi)
        ad[:, i, 0, 1] = ei * dt
        ad[:, i, 1, 0] = -ei * dt / ti**2
        ad[:, i, 1, 1] = ei * (1.0 - hi)
        bd[:, i, 0] = _one_minus_e1x(hi) * ti * ti
        bd[:, i, 1] = ei * dt
        gain = sig[:, i] * np.sqrt(lng[:, i] / (math.pi * v))
        c[:, i, 0] = gain / ti**2
        c[:, i, 1] = gain / ti**2 * math.sqrt(3.0) * ti
    bd *= math.sqrt(math.pi / dt)  # std of n_k: two-sided PSD pi over a hold of dt
    # P = Ad P Ad^T + Bd Bd^T  <=>  (I - Ad (x) Ad) vec(P) = vec(Bd Bd^T).
    kron = np.einsum("...ij,...kl->...ikjl", ad, ad).reshape(m, 3, 4, 4)
    q = np.einsum("...i,...j->...ij", bd, bd).reshape(m, 3, 4, 1)
    p0 = np.linalg.solve(np.eye(4) - kron, q).reshape(m, 3, 2, 2)
    w, vec = np.linalg.eigh(0.5 * (p0 + np.swapaxes(p0, -1, -2)))
    p0_sqrt = vec * np.sqrt(np.clip(w, 0.0, None))[..., None, :]
    return DrydenFilters(ad=ad, bd=bd, c=c, p0=p0, p0_sqrt=p0_sqrt)


def stationary_state(p0_sqrt: Array, rng: np.random.Generator) -> Array:
    """A filter state (3, 2) drawn from the stationary distribution (square root ``p0_sqrt`` (3, 2, 2))."""
    z = rng.standard_normal((3, 2))
    return np.einsum("ijk,ik->ij", p0_sqrt, z)


class DrydenTurbulence:
    """Dryden turbulence (u, v, w) in the mean-wind frame, MIL-F-8785C low-altitude form.

    See docs/model.md#dryden-turbulence.

    Filters (tau = L / V [s]):

    * H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + tau_u s)
    * H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) tau_v s) / (1 + tau_v s)^2, and H_w likewise,

    driven by white noise of two-sided PSD pi, realised as n_k ~ N(0, pi / dt) held over each step and
    discretised exactly (ZOH, in closed form). The stationary standard deviations are sigma (to
    O((dt / tau)^2)), and :meth:`psd` is the one-sided PSD of the continuous filters.

    Args:
        w20: Wind speed at 20 ft [m/s] (see :func:`w20_of`).
        altitude: Altitude at which the scales are evaluated [m] (clamped to 10-1000 ft).
        airspeed: Airspeed V through the frozen turbulence [m/s], > 0 (callers pass max(|mean wind|, 1)).
        dt: Sample period [s], > 0.

    Attributes:
        sigma: Intensities (sigma_u, sigma_v, sigma_w) [m/s].
        length: Length scales (L_u, L_v, L_w) [m].
        airspeed: V [m/s].
        dt: Sample period [s].
    """

    def __init__(self, w20: float, altitude: float, airspeed: float, dt: float) -> None:
        self.w20 = _check_finite("w20", w20, low=0.0)
        self.altitude = _check_finite("altitude", altitude, low=0.0)
        self.airspeed = _check_finite("airspeed", airspeed, low=0.0, strict=True)
        self.dt = _check_finite("dt", dt, low=0.0, strict=True)
        self.sigma, self.length = dryden_scales(self.altitude, self.w20)
        self.tau = self.length / self.airspeed  # s, time constants of the frozen turbulence
        f = dryden_filters(self.sigma, self.length, self.airspeed, self.dt)
        self._ad, self._bd, self._c, self._p0, self._p0_sqrt = f.ad[0], f.bd[0], f.c[0], f.p0[0], f.p0_sqrt[0]
        self._rng: np.random.Generator | None = None
        self._x = np.zeros((3, 2))
        self._chunk = np.zeros((CHUNK, 3))
        self._pos = CHUNK  # next unread row of _chunk; CHUNK means "generate a new chunk"

    @property
    def filters(self) -> tuple[Array, Array, Array]:
        """Discrete filters (Ad (3, 2, 2), Bd (3, 2) scaled for standard-normal input, C (3, 2)).

        Sample k is ``C x_k`` and ``x_{k+1} = Ad x_k + Bd xi_k`` with xi_k ~ N(0, 1) (the u filter uses only
        its first state). The batched engine runs the same recursion in compiled code.
        """
        return self._ad, self._bd, self._c

    @property
    def state(self) -> Array:
        """Current filter state (3, 2) (after :meth:`reset`: the stationary draw)."""
        return self._x.copy()

    def stationary_std(self) -> Array:
        """Exact stationary standard deviation (3,) [m/s] of the discrete-time samples (≈ sigma)."""
        return np.sqrt(np.einsum("ij,ijk,ik->i", self._c, self._p0, self._c))

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new realisation: draw the filter state from its stationary distribution using ``rng``.

        The generator is kept and consumed as samples are produced (in fixed chunks).
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._rng = rng
        self._x = stationary_state(self._p0_sqrt, rng)
        self._pos = CHUNK

    def _refill(self) -> None:
        assert self._rng is not None
        xi = self._rng.standard_normal((CHUNK, 3))
        _filter_chunk(self._ad, self._bd, self._c, self._x, xi, self._chunk)
        self._pos = 0

    def sample(self, n: int) -> Array:
        """The next ``n`` samples (n, 3) of (u, v, w) [m/s], sample k at t = k dt after the previous ones.

        The result depends only on the generator given to :meth:`reset` and on how many samples were
        drawn before, never on how they are split into calls.
        """
        if self._rng is None:
            raise RuntimeError("DrydenTurbulence.sample: call reset(rng) first")
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        out = np.empty((n, 3))
        filled = 0
        while filled < n:
            if self._pos >= CHUNK:
                self._refill()
            m = min(n - filled, CHUNK - self._pos)
            out[filled:filled + m] = self._chunk[self._pos:self._pos + m]
            self._pos += m
            filled += m
        return out

    def psd(self, f_hz: npt.ArrayLike) -> Array:
        """Analytic one-sided PSD (len(f), 3) [(m/s)^2/Hz] of the continuous filters at f [Hz].

        G(f) = 2 pi |H(j 2 pi f)|^2 for unit-PSD-pi input, so that the integral over 0..inf is sigma^2:
        G_u = 4 sigma_u^2 tau_u / (1 + (tau_u w)^2) and
        G_v,w = 2 sigma^2 tau (1 + 3 (tau w)^2) / (1 + (tau w)^2)^2, with w = 2 pi f [rad/s].
        """
        f = np.asarray(f_hz, dtype=np.float64).reshape(-1)
        x = (2.0 * np.pi * f[:, None]) * self.tau[None, :]  # tau * omega, (n, 3)
        s2t = self.sigma**2 * self.tau
        out = 2.0 * s2t * (1.0 + 3.0 * x**2) / (1.0 + x**2) ** 2
        out[:, 0] = 4.0 * s2t[0] / (1.0 + x[:, 0] ** 2)
        return out

    def __repr__(self) -> str:
        return (f"DrydenTurbulence(w20={self.w20}, altitude={self.altitude}, airspeed={self.airspeed}, "
                f"dt={self.dt})")


class WindField:
    """Mean wind (+ optional power-law shear) + 1-cosine gusts + Dryden turbulence, in E [m/s].

    v_w(t, p) = v_mean(p_z) + sum_gusts g(t) + R_w [u, v, w](t), with the time-varying parts sampled on
    the simulation grid t_k = k dt and held (ZOH). The turbulence is frozen (time only) with the airspeed
    fixed per episode at V = max(mean_speed, 1 m/s) (docs/model.md#dryden-airspeed; the shear does not change V).

    Args:
        mean_speed: Mean wind speed W at the shear reference height [m/s], >= 0.
        direction: Direction the mean wind blows toward, from +x counter-clockwise [rad].
        turbulence: ``"mil"`` (W20 = this field's mean wind at 20 ft, :func:`episode_w20`), a Dryden severity
            (``"light"``, ``"moderate"``, ``"severe"``), W20 [m/s], ``"none"`` or None (none); read by
            :func:`turbulence_setting`.
        altitude: Altitude at which the Dryden scales are evaluated, fixed per episode [m].
        gusts: 1-cosine gusts (:class:`Gust` or mappings of its fields).
        shear_exponent: Power-law exponent alpha, >= 0 (0: no shear; ~0.14-0.3 over open terrain).
        shear_ref: Height z_ref at which the mean wind equals ``mean_speed`` [m], > 0.

    Attributes:
        setting: The normalised turbulence setting (None: no turbulence).
        w20: The episode's W20 [m/s] (0 without turbulence).
        sigma: Intensities (sigma_u, sigma_v, sigma_w) [m/s] at ``altitude`` (zeros without turbulence).
        length: Length scales (L_u, L_v, L_w) [m] at ``altitude``.
        airspeed: Dryden airspeed V [m/s], max(mean_speed, 1).

    Call :meth:`reset` once per episode before sampling (a field with neither turbulence nor gusts also
    works without it).
    """

    def __init__(
        self,
        mean_speed: float = 0.0,
        direction: float = 0.0,
        turbulence: str | float | None = None,
        altitude: float = 5.0,
        gusts: Iterable[Gust | Mapping[str, Any]] = (),
        shear_exponent: float = 0.0,
        shear_ref: float = 5.0,
    ) -> None:
        self.mean_speed = _check_finite("mean_speed", mean_speed, low=0.0)
        self.direction = _check_finite("direction", direction)
        self.setting = None if turbulence is None else turbulence_setting(turbulence)
        self.altitude = _check_finite("altitude", altitude, low=0.0)
        self.gusts: tuple[Gust, ...] = tuple(
            g if isinstance(g, Gust) else Gust(**g) for g in gusts
        )
        self.shear_exponent = _check_finite("shear_exponent", shear_exponent, low=0.0)
        self.shear_ref = _check_finite("shear_ref", shear_ref, low=0.0, strict=True)
        self.w20 = episode_w20(self.setting, self.mean_speed, self.shear_exponent, self.shear_ref)  # m/s
        self.sigma, self.length = dryden_scales(self.altitude, self.w20)
        c, s = math.cos(self.direction), math.sin(self.direction)
        self._mean = self.mean_speed * np.array([c, s, 0.0])  # m/s, at the reference height
        # Turbulence frame: x along the mean wind, y = e_z x e_wind, z up (identity without mean wind).
        self.frame = np.eye(3)
        if self.mean_speed > 0.0:
            self.frame = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self.airspeed = max(self.mean_speed, 1.0)  # m/s, Dryden V held for the episode
        self.turbulence: DrydenTurbulence | None = None
        self.dt: float | None = None
        self._inv_dt = 0.0
        self._varying = self.w20 > 0.0 or bool(self.gusts)
        self._buf: Array | None = None  # time-varying part in E, rows k = 0.._n-1
        self._n = 0

    # ------------------------------------------------------------------ episode
    def reset(self, rng: np.random.Generator, dt: float) -> None:
        """Start an episode: fix the step ``dt`` [s] and draw a new turbulence realisation from ``rng``."""
        self.dt = _check_finite("dt", dt, low=0.0, strict=True)
        self._inv_dt = 1.0 / self.dt
        self.turbulence = self.turbulence_filter(rng, self.dt)
        self._buf = np.empty((2 * CHUNK, 3)) if self._varying else None
        self._n = 0

    def turbulence_filter(self, rng: np.random.Generator, dt: float) -> DrydenTurbulence | None:
        """The episode's Dryden filters at sample period ``dt`` [s], reset from ``rng`` (None without turbulence).

        Both :meth:`reset` and the batched engine (which runs the filter recursion itself) start here, so
        they draw the same stationary initial state from the same stream.
        """
        if self.w20 <= 0.0:
            return None
        old = self.turbulence
        # Reuse the discretised filters when nothing changed.
        if old is None or (old.w20, old.altitude, old.airspeed, old.dt) != (self.w20, self.altitude, self.airspeed, dt):
            old = DrydenTurbulence(self.w20, self.altitude, self.airspeed, dt)
        old.reset(rng)
        return old

    def _extend(self, k_end: int) -> None:
        """Generate the time-varying rows up to k_end (exclusive), rounded up to whole chunks."""
        assert self._buf is not None and self.dt is not None
        new_n = -(-k_end // CHUNK) * CHUNK
        if new_n > self._buf.shape[0]:
            grown = np.empty((max(new_n, 2 * self._buf.shape[0]), 3))
            grown[: self._n] = self._buf[: self._n]
            self._buf = grown
        # One chunk at a time: every operation then has the same shape and alignment whatever the
        # requests were, so not even a BLAS kernel choice can change a bit of the result.
        while self._n < new_n:
            k = self._n
            rows = self._buf[k:k + CHUNK]
            if self.turbulence is not None:
                np.matmul(self.turbulence.sample(CHUNK), self.frame.T, out=rows)
            else:
                rows[:] = 0.0
            if self.gusts:
                t = np.arange(k, k + CHUNK, dtype=np.float64) * self.dt
                for g in self.gusts:
                    rows += g.profile(t)
            self._n = k + CHUNK

    def _index(self, t: float) -> int:
        if self._buf is None:
            raise RuntimeError("WindField: call reset(rng, dt) before sampling a time-varying wind")
        if not t >= 0.0:
            raise ValueError(f"t must be >= 0, got {t!r}")
        return int(t * self._inv_dt + _SNAP)

    # ------------------------------------------------------------------ queries
    def mean_vector(self, position: npt.ArrayLike | None = None) -> Array:
        """Mean wind (3,) in E [m/s] at ``position`` [m], including the shear (position only needs z)."""
        if self.shear_exponent == 0.0 or position is None:
            return self._mean.copy()
        z = float(np.asarray(position, dtype=np.float64).reshape(-1)[2])
        return self._mean * _shear_scale(z, self.shear_exponent, self.shear_ref)

    def __call__(self, t: float, position: npt.ArrayLike, velocity: npt.ArrayLike | None = None) -> Array:
        """Wind velocity (3,) in E [m/s] at time t >= 0 [s] and position [m].

        ``velocity`` (the vehicle's, [m/s]) is accepted for the common wind interface; the frozen
        turbulence with V fixed per episode does not use it.
        """
        mean = self._mean if self.shear_exponent == 0.0 else self.mean_vector(position)
        if not self._varying:
            return mean.copy()
        k = self._index(t)
        if k >= self._n:
            self._extend(k + 1)
        assert self._buf is not None
        return self._buf[k] + mean

    def sample(self, t0: float, n: int, position: npt.ArrayLike) -> Array:
        """Wind (n, 3) in E [m/s] at t0 + k dt, k = 0..n-1, with ``position`` [m] held for the block.

        This is the per-control-step hot path: one slice of the pregenerated block plus the mean.
        """
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        mean = self._mean if self.shear_exponent == 0.0 else self.mean_vector(position)
        if not self._varying:
            out = np.empty((n, 3))
            out[:] = mean
            return out
        k0 = self._index(t0)
        k1 = k0 + n
        if k1 > self._n:
            self._extend(k1)
        assert self._buf is not None
        return self._buf[k0:k1] + mean

    def turbulence_summary(self) -> dict[str, Any]:
        """The episode's turbulence as plain data: setting, W20 [m/s], sigma (u, v, w) [m/s], L (u, v, w) [m], V [m/s].

        What the env reports in its reset ``info["turbulence"]``, so the realised intensities can be checked.
        """
        return {"setting": "none" if self.setting is None else self.setting, "w20": self.w20,
                "sigma": self.sigma.tolist(), "length": self.length.tolist(), "airspeed": self.airspeed}

    def __repr__(self) -> str:
        return (f"WindField(mean_speed={self.mean_speed}, direction={self.direction}, turbulence={self.setting!r}, "
                f"w20={self.w20}, "
                f"altitude={self.altitude}, gusts={self.gusts}, shear_exponent={self.shear_exponent}, "
                f"shear_ref={self.shear_ref})")
