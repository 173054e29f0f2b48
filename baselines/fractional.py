"""Streaming fractional-order operators at a fixed step: Oustaloup/CRONE filters (online) and Grünwald–Letnikov.

Specification: docs/controllers.md#fractional-operators (book section 2.7, eqs. 2.59-2.69); docs/controllers.md#frac-2
(numpy only, Tustin) and docs/controllers.md#frac-1 (meaning of ``order``).

* :class:`FractionalDerivative` ``D^alpha`` and :class:`FractionalIntegral` ``I^alpha``, ``alpha`` in (0, 2), lower
  terminal ``t = 0`` (the first call after :meth:`~FractionalDerivative.reset`), zero initial state. Each call
  advances one sample of period ``dt`` and returns the operator output at that sample.
* ``method="oustaloup"`` (default, the one controllers use): the recursive pole-zero approximation of ``s^r``,
  ``-1 < r < 1``, on a frequency band, as a cascade of first-order sections ``(s + z) / (s + p)``, each one
  discretised with Tustin (bilinear). O(number of sections) per call.
* ``method="gl"``: the Grünwald–Letnikov sum with recursive binomial weights and the short-memory principle
  (a ring buffer of ``memory`` seconds or samples; ``memory=None`` keeps the full history, O(k) per call). It
  approximates the Riemann–Liouville operator to first order in ``dt``; use it as a test reference
  (docs/controllers.md#fractional-operators).
* :class:`CaputoDerivative`: ``cD^alpha x = I^(n - alpha)[x^(n)]``, fed with a known derivative of the signal, the
  composition docs/controllers.md#frac-4 prescribes instead of a direct ``D^alpha`` filter on a signal with
  ``x(0) != 0``.
* :func:`fractional_operator`: ``D^q`` for any signed order ``q`` in (-2, 2) (``q < 0`` is ``I^|q|``, ``q = 0`` the
  identity), for expressions such as the book's ``D^(alpha - 1) e_dot`` (eq. 8.4).
* :func:`oustaloup_zpk`: the continuous-time corner frequencies and gain of the approximation.
* :class:`OperatorGroup`: several independent Oustaloup operators advanced in one call (per-element
  coefficients, one cascade over all their elements), bit for bit as calling each of them.

Batch axis: every operator keeps its state with a leading batch axis, one row per vehicle. ``reset(n)`` sizes it
(default 1), each call takes samples of shape ``(n, *shape)`` (``shape``, the per-row signal shape, is given at
construction; default ``()``), and ``reset_rows(rows)`` restarts the selected rows (their next call is their
lower terminal) while the others continue. Every element is an independent operator: the Oustaloup cascade
runs elementwise over the batch (numpy), so a row's outputs equal those of a separate scalar operator bit for
bit. With ``n = 1`` an input of shape ``shape`` (a plain float for ``shape = ()``) is a batch of one, the same
code. An optional ``hold`` mask leaves elements un-advanced (frozen integrators, anti-windup).

Orders above one (docs/controllers.md#frac-3): ``D^alpha = s * D^(alpha - 1)`` and
``I^alpha = (1/s) * I^(alpha - 1)``, where only the fractional part is approximated. The integer factor is
discretised with the Grünwald–Letnikov rule of that integer order, the backward difference ``(1 - z^-1)/dt`` and
the running sum ``dt / (1 - z^-1)``. A Tustin ``s`` would put a pole at ``z = -1`` (an undamped alternating mode);
the backward difference is that Tustin differentiator times the half-sample average ``(1 + z^-1)/2``, which removes
the pole at the price of a phase lag of ``w dt / 2`` (2.9 deg at 100 rad/s and 1 ms). Using the same rule for both
makes ``D^alpha I^alpha = 1`` exactly, as it already is for the fractional parts (their zeros and poles cancel).

Typical use (a controller step of 1 ms, the Ch. 8/10 settings of docs/controllers.md#frac-1)::

    d = FractionalDerivative(0.5, 1e-3, band=(0.01, 100.0), order=5)
    i = FractionalIntegral(0.9, 1e-3, band=(0.02, 50.0), order=2)      # Ch. 9 settings
    y = d(x_k)                       # once per control step
    bank = FractionalIntegral(0.1, 1e-3, shape=(3,))
    bank.reset(8)                    # 8 vehicles, 3 signals each
    y8 = bank(x)                     # x of shape (8, 3); bank.reset_rows(done) at episode ends
    cd = CaputoDerivative(0.99, 1e-3)
    v = cd(c1 * p * abs(e) ** (p - 1) * e_dot)   # = D^0.99 [c1 sig^p(e)] with the Caputo lower terminal
"""

from __future__ import annotations

import math
from numbers import Integral, Real
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.common import row_mask

Array = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "FORMS",
    "METHODS",
    "CaputoDerivative",
    "FractionalDerivative",
    "FractionalIntegral",
    "IdentityOperator",
    "OperatorGroup",
    "fractional_operator",
    "gl_weights",
    "oustaloup_zpk",
]

#: Accepted values of ``method``.
METHODS: tuple[str, ...] = ("oustaloup", "gl")
#: Accepted values of ``form`` (how ``order`` is read, docs/controllers.md#frac-1).
FORMS: tuple[str, ...] = ("standard", "crone")

# Full-memory GL buffers start with this many samples and double when full.
_GL_INITIAL_CAPACITY = 4096
def _is_real(x: object) -> bool:
    """True for a real number that is not a bool (numpy scalars included)."""
    return isinstance(x, Real) and not isinstance(x, bool)


def _is_int(x: object) -> bool:
    """True for an integer that is not a bool (numpy integers included)."""
    return isinstance(x, Integral) and not isinstance(x, bool)


def _check_shape(shape: tuple[int, ...], name: str) -> tuple[int, ...]:
    """Validate the per-row signal shape of an operator."""
    try:
        out = tuple(int(s) for s in shape)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: shape must be a tuple of non-negative integers, got {shape!r}") from exc
    if any(s < 0 for s in out):
        raise ValueError(f"{name}: shape must be a tuple of non-negative integers, got {shape!r}")
    return out


def _check_band(band: tuple[float, float], sigma: float) -> tuple[float, float]:
    """Validate ``band`` and ``sigma`` and return the widened band (wb, wh) [rad/s]."""
    try:
        lo, hi = (float(v) for v in band)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"band must be a pair (w_low, w_high) of frequencies in rad/s, got {band!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise ValueError(f"band must satisfy 0 < band[0] < band[1] < inf (rad/s), got {band!r}")
    if not _is_real(sigma) or not (math.isfinite(sigma) and sigma >= 1.0):
        raise ValueError(f"sigma must be a finite number >= 1, got {sigma!r}")
    return lo / float(sigma), hi * float(sigma)


def _check_order(order: int, form: str) -> int:
    """Validate ``form`` and ``order`` (N of the standard form, or Ns CRONE cells)."""
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    smallest = 0 if form == "standard" else 1
    if not _is_int(order) or order < smallest:
        raise ValueError(f"order must be an integer >= {smallest} for form={form!r}, got {order!r}")
    return int(order)


def oustaloup_zpk(
    r: float,
    band: tuple[float, float] = (0.01, 100.0),
    order: int = 5,
    form: str = "standard",
    sigma: float = 1.0,
) -> tuple[Array, Array, float]:
    """Corner frequencies and gain of the Oustaloup/CRONE approximation of ``s^r`` (book eqs. 2.64-2.69).

    See docs/controllers.md#frac-3.

    ``s^r ~ K * prod_k (s + z_k) / (s + p_k)`` on ``[wb, wh] = [band[0] / sigma, sigma * band[1]]``.

    * ``form="standard"`` (FOMCON ``oustapp``): ``2 * order + 1`` sections,
      ``z_k = wb (wh/wb)^((k + N + (1 - r)/2) / (2N + 1))``, ``p_k = wb (wh/wb)^((k + N + (1 + r)/2) / (2N + 1))``,
      ``k = -N..N``.
    * ``form="crone"`` (book eqs. 2.67-2.69): ``order`` = Ns cells, ``beta = (wh/wb)^(r/Ns)``,
      ``eta = (wh/wb)^((1 - r)/Ns)``, ``z_1 = wb sqrt(eta)``, ``p_k = beta z_k``, ``z_(k+1) = eta p_k``.

    Both distributions are symmetric in log-frequency about ``wc = sqrt(wb wh)``, so the approximations of ``s^r``
    and ``s^-r`` on the same band and order have swapped zeros and poles.

    Args:
        r: Order, ``-1 < r < 1`` (negative: integral). ``r = 0`` gives no sections and ``K = 1``.
        band: ``(w_A, w_B)``, the band where the approximation should hold [rad/s].
        order: N of the standard form, or Ns of the CRONE form (docs/controllers.md#frac-1).
        form: ``"standard"`` or ``"crone"``.
        sigma: Band widening factor of book eq. 2.66 (the book's "generally 10"); 1 (default,
            docs/controllers.md#frac-1) uses the band as given.

    Returns:
        ``(zeros, poles, gain)``: the corner frequencies z_k and p_k [rad/s] of the factors ``(s + z)`` and
        ``(s + p)``, ascending, and ``K`` [(rad/s)^r], set so that ``|H(j wc)| = wc^r`` exactly
        (docs/controllers.md#frac-3). The phase at ``wc`` is not adjustable by a real gain; its error there is the
        recursive-distribution ripple.

    Raises:
        ValueError: On an order ``r`` outside (-1, 1), a bad band, form, order or sigma.
    """
    if not _is_real(r) or not (math.isfinite(r) and -1.0 < r < 1.0):
        raise ValueError(f"r (the fractional order) must be in (-1, 1), got {r!r}")
    wb, wh = _check_band(band, sigma)
    n = _check_order(order, form)
    r = float(r)
    if r == 0.0:
        return np.zeros(0), np.zeros(0), 1.0
    ratio = wh / wb
    if form == "standard":
        m = 2 * n + 1
        idx = np.arange(m, dtype=np.float64)
        zeros = wb * ratio ** ((idx + 0.5 * (1.0 - r)) / m)
        poles = wb * ratio ** ((idx + 0.5 * (1.0 + r)) / m)
    else:
        beta = ratio ** (r / n)
        eta = ratio ** ((1.0 - r) / n)
        zeros = wb * math.sqrt(eta) * (beta * eta) ** np.arange(n, dtype=np.float64)
        poles = beta * zeros
    wc = math.sqrt(wb * wh)
    shape = np.prod((1j * wc + zeros) / (1j * wc + poles))
    gain = wc**r / float(abs(shape))
    return zeros, poles, gain


def gl_weights(q: float, n: int) -> Array:
    """Grünwald–Letnikov weights ``w_j = (-1)^j C(q, j)``, ``j = 0..n-1``, by ``w_j = w_(j-1) (1 - (q + 1)/j)``.

    Args:
        q: Signed order (negative for an integral).
        n: Number of weights.

    Returns:
        The weights, shape (n,).
    """
    w = np.empty(n, dtype=np.float64)
    if n == 0:
        return w
    w[0] = 1.0
    if n > 1:
        j = np.arange(1, n, dtype=np.float64)
        w[1:] = np.cumprod(1.0 - (q + 1.0) / j)
    return w


class _CascadeViews:
    """Pickling of the row views into an Oustaloup work array (shared by single operators and groups).

    The views (``_VIEWS``) are not part of the pickled or copied state: a copy rebuilds its own from its own
    work array (views of a copied array would still point into the original).
    """

    _VIEWS = ("_plan", "_head", "_tail", "_x0", "_last")

    def _make_views(self) -> None:
        raise NotImplementedError

    def _set_views(self, coeffs: Any) -> None:
        """Views of the work array: section inputs, outputs, the first and the last row, and the step plan."""
        w = self._work  # type: ignore[attr-defined]
        self._head, self._tail, self._x0, self._last = w[:-1], w[1:], w[0], w[-1]
        self._plan = list(zip(w[:-1], w[1:], self._s, coeffs, strict=True))  # type: ignore[attr-defined]

    def _run_sections(self, b1: Array, a1: Array, h: npt.NDArray[np.bool_] | None) -> None:
        """One step of the section cascade (transposed direct form II), input already in the first work row.

        Section j: y = b0 x + s, then s <- b1 x - a1 y for the elements not held by ``h``.
        """
        for xin, xout, si, b0 in self._plan:  # type: ignore[attr-defined]
            np.multiply(xin, b0, out=xout)
            xout += si
        s, tmp = self._s, self._tmp  # type: ignore[attr-defined]
        if h is None:
            np.multiply(b1, self._head, out=s)
            np.multiply(a1, self._tail, out=tmp)
            s -= tmp
        else:
            new = b1 * self._head
            new -= a1 * self._tail
            np.copyto(s, new, where=~h)

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._make_views()


class _FractionalOperator(_CascadeViews):
    """Shared implementation of ``D^q``, ``q = sign * alpha``, streaming at a fixed step ``dt``.

    The state has a leading batch axis: after ``reset(n)`` each call takes ``x`` of shape ``(n, *shape)`` (one
    row per vehicle, ``shape`` the per-row signal shape given at construction) and advances every element by one
    sample. With ``n = 1`` an input of shape ``shape`` (a plain float for ``shape = ()``) is a batch of one and
    the output has the input's shape. Every element is an independent operator with its own lower terminal.
    """

    _sign: float = 1.0
    _name: str = "operator"

    def __init__(
        self,
        alpha: float,
        dt: float,
        method: str = "oustaloup",
        band: tuple[float, float] = (0.01, 100.0),
        order: int = 5,
        form: str = "standard",
        memory: float | int | None = None,
        *,
        prewarp: float | None = None,
        sigma: float = 1.0,
        shape: tuple[int, ...] = (),
    ) -> None:
        if not _is_real(alpha) or not (math.isfinite(alpha) and 0 < alpha < 2):
            raise ValueError(f"{self._name}: alpha must be in the open interval (0, 2), got {alpha!r}")
        if not _is_real(dt) or not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"{self._name}: dt must be a positive finite step in seconds, got {dt!r}")
        if method not in METHODS:
            raise ValueError(f"{self._name}: method must be one of {METHODS}, got {method!r}")
        _, wh = _check_band(band, sigma)
        self.order_n = _check_order(order, form)
        self.alpha = float(alpha)
        self.dt = float(dt)
        self.method = method
        self.band = (float(band[0]), float(band[1]))
        self.form = form
        self.sigma = float(sigma)
        #: Shape of one row's signal (``()``: one scalar signal per vehicle).
        self.shape = _check_shape(shape, self._name)
        if prewarp is not None and (
            not _is_real(prewarp) or not (math.isfinite(prewarp) and 0 < prewarp < math.pi / self.dt)
        ):
            raise ValueError(f"{self._name}: prewarp must be None or a frequency in (0, pi/dt) rad/s, got {prewarp!r}")
        #: Pre-warping frequency of the Tustin map [rad/s], or None.
        self.prewarp = None if prewarp is None else float(prewarp)
        #: Signed order q (negative for an integral).
        self.q = self._sign * self.alpha
        # Integer part n_int in {-1, 0, 1} and fractional part r in (-1, 1): q = n_int + r (docs/controllers.md#frac-3).
        n_int = 1 if self.alpha >= 1.0 else 0
        self.n_int = int(self._sign) * n_int
        self.r = self.q - self.n_int
        self.memory_samples: int | None = None
        if method == "gl":
            self._init_gl(memory)
        else:
            if wh >= math.pi / self.dt:
                raise ValueError(
                    f"{self._name}: band upper edge {wh:g} rad/s (after sigma) must lie below the Nyquist "
                    f"frequency pi/dt = {math.pi / self.dt:g} rad/s"
                )
            self._init_oustaloup()
        self.reset()

    # ------------------------------------------------------------------ construction
    def _init_oustaloup(self) -> None:
        self.zeros, self.poles, self.gain = oustaloup_zpk(self.r, self.band, self.order_n, self.form, self.sigma)
        # Tustin s = c (1 - z^-1)/(1 + z^-1); c = 2/dt, or w0 / tan(w0 dt/2) so that the discrete response equals
        # the continuous one exactly at w0. Either way it is a substitution, so zero/pole cancellations survive.
        c = 2.0 / self.dt if self.prewarp is None else self.prewarp / math.tan(self.prewarp * self.dt / 2.0)
        z, p = self.zeros, self.poles
        den = c + p
        self._b0 = (c + z) / den
        self._b1 = (z - c) / den
        self._a1 = (p - c) / den
        self._m = int(self._b0.size)
        self._b0_list = self._b0.tolist()
        self._b1_col = self._b1[:, None]
        self._a1_col = self._a1[:, None]

    def _init_gl(self, memory: float | int | None) -> None:
        if memory is None:
            self.memory_samples = None
        else:
            if not _is_real(memory) or not math.isfinite(memory):
                raise ValueError(f"{self._name}: memory must be seconds (float), samples (int) or None")
            n = int(memory) if _is_int(memory) else round(float(memory) / self.dt)
            if n < 1:
                raise ValueError(f"{self._name}: memory must be at least one sample, got {memory!r}")
            self.memory_samples = n
            # Weights already scaled by dt^-q and reversed (oldest sample first) for the ring-buffer window.
            self._wrev = (gl_weights(self.q, n + 1) * self.dt ** (-self.q))[::-1].copy()
        self.zeros, self.poles, self.gain = np.zeros(0), np.zeros(0), 1.0

    # ------------------------------------------------------------------ streaming
    def reset(self, n: int = 1) -> None:
        """Zero initial state for a batch of ``n`` rows; each element's next call is its ``t = 0`` (lower terminal).

        Args:
            n: Batch size (number of vehicles); calls then take inputs of shape ``(n, *shape)``.
        """
        if not _is_int(n) or n < 1:
            raise ValueError(f"{self._name}: the batch size n must be an integer >= 1, got {n!r}")
        self.n = int(n)
        self._full = (self.n, *self.shape)
        size = self.n * math.prod(self.shape)
        self._cols = np.arange(size)
        self._x_last = np.zeros(size)
        self._y_last = np.zeros(size)
        if self.method == "gl":
            #: Samples seen per element since its reset.
            self._k = np.zeros(size, dtype=np.int64)
            if self.memory_samples is None:
                cap = _GL_INITIAL_CAPACITY
                self._w = gl_weights(self.q, cap) * self.dt ** (-self.q)
                # Element i's sample k is written at row cap - 1 - k, so rows cap - 1 - k .. are newest-first,
                # matching w[:k + 1]; rows cap .. 2 cap - 1 stay zero (before every element's lower terminal).
                self._buf = np.zeros((2 * cap, size))
            else:
                m = self.memory_samples + 1
                # Each sample is written twice, so rows pos + 1 .. pos + m are always the contiguous window.
                self._buf = np.zeros((2 * m, size))
                self._pos = np.zeros(size, dtype=np.int64)
        else:
            self._s = np.zeros((self._m, size))
            # Section inputs of the current sample (row 0 = x, row i + 1 = output of section i); scratch only.
            self._work = np.zeros((self._m + 1, size))
            self._tmp = np.zeros((self._m, size))
            self._v_prev = np.zeros(size)
            self._acc = np.zeros(size)
        self._make_views()

    # Views into the Oustaloup arrays, cached because building them costs as much as a section's arithmetic.
    # They are not part of the pickled/copied state: a copy rebuilds its own (views of a copied array would
    # still point into the original).
    def _make_views(self) -> None:
        if self.method == "oustaloup":
            self._set_views(self._b0_list)

    def reset_rows(self, rows: npt.ArrayLike) -> None:
        """Return the selected rows to the state just after :meth:`reset` (their next call is their ``t = 0``).

        Args:
            rows: Boolean mask of shape (n,) or integer row indices.
        """
        sel = np.repeat(row_mask(rows, self.n), math.prod(self.shape))
        # New arrays, not in-place writes: the last outputs were handed to the caller.
        self._x_last = np.where(sel, 0.0, self._x_last)
        self._y_last = np.where(sel, 0.0, self._y_last)
        if self.method == "gl":
            self._k[sel] = 0
            self._buf[:, sel] = 0.0
            if self.memory_samples is not None:
                self._pos[sel] = 0
        else:
            self._s[:, sel] = 0.0
            self._v_prev[sel] = 0.0
            self._acc[sel] = 0.0

    def __call__(self, x: npt.ArrayLike, hold: npt.ArrayLike | None = None) -> Any:
        """Advance one sample.

        Args:
            x: Input samples at ``t_k = k dt`` (the k-th call since the element's reset), in the signal's unit
                ``[u]``: shape ``(n, *shape)``, or ``shape`` (a float for ``shape = ()``) when ``n = 1``.
            hold: Optional boolean mask broadcastable to ``x``'s shape: where True the element is not advanced
                (its state and sample count stay) and returns its last output (a frozen integrator).

        Returns:
            The operator output at ``t_k`` [u / s^alpha] for a derivative, [u s^alpha] for an integral, with the
            shape of ``x`` (a float for a scalar ``x``).
        """
        xa = np.asarray(x, dtype=np.float64)
        shape = xa.shape
        if shape != self._full and not (self.n == 1 and shape == self.shape):
            raise ValueError(f"{self._name}: input shape {shape} does not match the batch ({self.n}, *{self.shape})")
        xf = xa.reshape(-1)
        h = None
        if hold is not None:
            hm = np.asarray(hold, dtype=bool)
            if np.count_nonzero(hm):  # an all-False mask gives the same result as no mask, without the masking
                h = np.broadcast_to(hm, shape).reshape(-1)
        if self.method == "oustaloup":
            y = self._step_oustaloup(xf, h)
        else:
            y = self._step_gl_full(xf, h) if self.memory_samples is None else self._step_gl_short(xf, h)
            self._x_last = xf.copy() if h is None else np.where(h, self._x_last, xf)
        if h is not None:
            y = np.where(h, self._y_last, y)
        self._y_last = y
        if not shape:
            return float(y[0])
        return y.reshape(shape)

    def process(self, x: npt.ArrayLike) -> Array:
        """Feed a whole sequence sample by sample (continuing from the current state) and return the outputs.

        ``x`` is a sequence of samples, i.e. of shape ``(T, n, *shape)``, or ``(T, *shape)`` with ``n = 1`` (any
        array of floats is raveled when the operator is one scalar signal, ``n = 1`` and ``shape = ()``).
        """
        xs = np.asarray(x, dtype=np.float64)
        if self.n == 1 and not self.shape:
            return np.array([self(v) for v in xs.ravel().tolist()], dtype=np.float64)
        return np.array([self(v) for v in xs], dtype=np.float64)

    def _step_oustaloup(self, x: Array, h: BoolArray | None) -> Array:
        # Transposed direct form II per section: y = b0 x + s, s <- b1 x - a1 y (section inputs in work rows).
        np.copyto(self._x0, x)
        if self._m:
            self._run_sections(self._b1_col, self._a1_col, h)
        v = self.gain * self._last
        if self.n_int == 1:
            y = (v - self._v_prev) / self.dt
            self._v_prev = v if h is None else np.where(h, self._v_prev, v)
            return y
        if self.n_int == -1:
            acc = self._acc + self.dt * v
            self._acc = acc if h is None else np.where(h, self._acc, acc)
            return acc.copy()
        return v

    def _step_gl_short(self, x: Array, h: BoolArray | None) -> Array:
        m = self.memory_samples + 1  # type: ignore[operator]
        p, buf, cols = self._pos, self._buf, self._cols
        adv = slice(None) if h is None else ~h
        buf[p[adv], cols[adv]] = x[adv]
        buf[p[adv] + m, cols[adv]] = x[adv]
        window = np.lib.stride_tricks.sliding_window_view(buf, m, axis=0)[p + 1, cols]
        y = np.einsum("ij,j->i", window, self._wrev)
        nxt = np.where(p + 1 < m, p + 1, 0)
        self._pos = nxt if h is None else np.where(h, p, nxt)
        return y

    def _step_gl_full(self, x: Array, h: BoolArray | None) -> Array:
        k = self._k
        cap = self._buf.shape[0] // 2
        kmax = int(np.max(k, initial=0) if h is None else np.max(k, initial=0, where=~h))
        if kmax >= cap:
            new = np.zeros((4 * cap, k.size))
            new[cap : 3 * cap] = self._buf
            self._buf = new
            self._w = gl_weights(self.q, 2 * cap) * self.dt ** (-self.q)
            cap *= 2
        buf, cols = self._buf, self._cols
        p = cap - 1 - k
        adv = slice(None) if h is None else ~h
        buf[p[adv], cols[adv]] = x[adv]
        window = np.lib.stride_tricks.sliding_window_view(buf, kmax + 1, axis=0)[p, cols]
        y = np.einsum("ij,j->i", window, self._w[: kmax + 1])
        self._k = k + 1 if h is None else np.where(h, k, k + 1)
        return y

    # ------------------------------------------------------------------ analysis
    def frequency_response(self, w: npt.ArrayLike, discrete: bool = False) -> ComplexArray:
        """Complex frequency response of the approximation.

        Args:
            w: Angular frequencies [rad/s].
            discrete: False: the continuous-time approximation (``K prod (jw + z)/(jw + p)`` times ``(jw)^n_int``
                for Oustaloup; the exact ``(jw)^q`` for GL, which has no continuous realisation of its own).
                True: the implemented discrete filter at ``z = exp(j w dt)`` (same as :meth:`discrete_response`).

        Returns:
            ``H`` at each ``w``, complex, same shape as ``w``.
        """
        if discrete:
            return self.discrete_response(w)
        wa = np.asarray(w, dtype=np.float64)
        jw = 1j * wa
        if self.method == "gl":
            return np.asarray(jw**self.q, dtype=np.complex128)
        h = self.gain * np.prod((jw[..., None] + self.zeros) / (jw[..., None] + self.poles), axis=-1)
        return np.asarray(h * jw ** float(self.n_int), dtype=np.complex128)

    def discrete_response(self, w: npt.ArrayLike) -> ComplexArray:
        """Frequency response of the implemented discrete operator, ``H(exp(j w dt))``, at ``w`` [rad/s]."""
        wa = np.asarray(w, dtype=np.float64)
        zi = np.exp(-1j * wa * self.dt)  # z^-1
        if self.method == "gl":
            if self.memory_samples is None:
                return np.asarray(((1.0 - zi) / self.dt) ** self.q, dtype=np.complex128)
            weights = self._wrev[::-1]
            powers = zi[..., None] ** np.arange(weights.size)
            return np.asarray(powers @ weights, dtype=np.complex128)
        h = self.gain * np.prod((self._b0 + self._b1 * zi[..., None]) / (1.0 + self._a1 * zi[..., None]), axis=-1)
        if self.n_int == 1:
            h = h * (1.0 - zi) / self.dt
        elif self.n_int == -1:
            h = h * self.dt / (1.0 - zi)
        return np.asarray(h, dtype=np.complex128)

    @property
    def n_sections(self) -> int:
        """Number of first-order sections of the Oustaloup cascade (0 for GL or a zero fractional part)."""
        return int(self.zeros.size)

    def internal_state(self) -> Array:
        """Fixed-size summary of the operator's memory, shape ``(n, *shape, k)``.

        Returns:
            Oustaloup: per element the section states and the integer part's state (k = 2N + 2 values); GL: the
            last input and output (k = 2; its buffer is too long to expose).
        """
        lead = (self.n, *self.shape)
        if self.method == "gl":
            return np.stack([self._x_last, self._y_last], axis=-1).reshape(*lead, 2)
        extra = self._v_prev if self.n_int == 1 else self._acc
        return np.concatenate([self._s, extra[None]], axis=0).T.reshape(*lead, self._m + 1)

    def __repr__(self) -> str:
        extra = (
            f"memory_samples={self.memory_samples}"
            if self.method == "gl"
            else f"band={self.band}, order={self.order_n}, form={self.form!r}, sigma={self.sigma:g}"
        )
        return f"{type(self).__name__}(alpha={self.alpha:g}, dt={self.dt:g}, method={self.method!r}, {extra})"


class OperatorGroup(_CascadeViews):
    """Advance several independent Oustaloup operators in one call, bit for bit as calling each of them.

    The members (same batch size, section count and integer part; ``method="oustaloup"``) keep their own
    objects and interface, but their section states (and the integer part's state) become views into one
    array of the group, and one call runs the cascade over every member's elements at once with per-element
    coefficients: each element sees the same floating-point operations, in the same order, as in its own
    operator's call. Members that cannot share a cascade (Grünwald-Letnikov, different section counts or
    integer parts) are simply called one after the other.

    A member may still be called, reset or restarted on its own: the group re-binds a member whose state arrays
    were replaced (after :meth:`_FractionalOperator.reset`, a copy or a pickle round trip), taking that state
    over, before it advances.

    Args:
        ops: The operators, in the order of the inputs of :meth:`__call__`.
    """

    def __init__(self, ops: list[Any] | tuple[Any, ...]) -> None:
        self.ops = list(ops)
        first: Any = self.ops[0] if self.ops else None
        self.fused = bool(self.ops) and all(
            isinstance(op, _FractionalOperator) and op.method == "oustaloup" and op.n == first.n
            and op._m == first._m and op.n_int == first.n_int and op.dt == first.dt and op._m > 0
            for op in self.ops
        )
        if not self.fused:
            return
        sizes = [op._x_last.size for op in self.ops]
        self._bounds = np.cumsum([0, *sizes]).tolist()
        size, m = self._bounds[-1], first._m
        self._m, self._n_int, self._dt = m, first.n_int, first.dt
        # Per-element coefficients: column j holds the coefficients of the member that owns element j.
        owner = np.repeat(np.arange(len(self.ops)), sizes)
        self._b0 = np.stack([op._b0 for op in self.ops], axis=1)[:, owner]
        self._b1 = np.stack([op._b1 for op in self.ops], axis=1)[:, owner]
        self._a1 = np.stack([op._a1 for op in self.ops], axis=1)[:, owner]
        self._gain = np.array([op.gain for op in self.ops], dtype=np.float64)[owner]
        self._s = np.zeros((m, size))
        self._extra = np.zeros(size)  # _v_prev (n_int = 1) or _acc (n_int = -1) of every member
        self._work = np.zeros((m + 1, size))
        self._tmp = np.zeros((m, size))
        self._make_views()

    def _make_views(self) -> None:
        if self.fused:
            self._set_views(self._b0)

    def reset_rows(self, rows: npt.ArrayLike) -> None:
        """Nothing to do: the members restart their own rows (in place, in the group's storage)."""

    def _extra_name(self) -> str | None:
        return "_v_prev" if self._n_int == 1 else "_acc" if self._n_int == -1 else None

    def _bind(self) -> None:
        """Make every member's state arrays views of the group's, taking over any state it holds on its own."""
        extra = self._extra_name()
        for i, op in enumerate(self.ops):
            lo, hi = self._bounds[i], self._bounds[i + 1]
            if op._s.base is self._s and (extra is None or getattr(op, extra).base is self._extra):
                continue
            self._s[:, lo:hi] = op._s
            op._s = self._s[:, lo:hi]
            if extra is not None:
                self._extra[lo:hi] = getattr(op, extra)
                setattr(op, extra, self._extra[lo:hi])
            op._make_views()

    def __call__(self, xs: list[Any] | tuple[Any, ...], holds: list[Any] | tuple[Any, ...] | None = None) -> list[Any]:
        """Advance every member one sample: ``[op(x, hold) for op, x, hold in zip(ops, xs, holds)]``.

        Args:
            xs: One input per member, as for the member's own call.
            holds: One hold mask (or None) per member; None: no holds.

        Returns:
            The members' outputs, each with the shape of its input.
        """
        ops = self.ops
        if holds is None:
            holds = [None] * len(ops)
        if not self.fused:
            return [op(x, h) for op, x, h in zip(ops, xs, holds, strict=True)]
        self._bind()
        bounds = self._bounds
        shapes = []
        for op, x in zip(ops, xs, strict=True):
            shape = x.shape if isinstance(x, np.ndarray) else np.shape(x)
            if shape != op._full and not (op.n == 1 and shape == op.shape):
                raise ValueError(f"{op._name}: input shape {shape} does not match the batch ({op.n}, *{op.shape})")
            shapes.append(shape)
        h = None
        for i, hold in enumerate(holds):
            if hold is None:
                continue
            hm = hold if isinstance(hold, np.ndarray) and hold.dtype == np.bool_ else np.asarray(hold, dtype=bool)
            if np.count_nonzero(hm):  # an all-False mask gives the same result as no mask, as in the member's call
                if h is None:
                    h = np.zeros(bounds[-1], dtype=bool)
                h[bounds[i]:bounds[i + 1]] = np.broadcast_to(hm, shapes[i]).reshape(-1)
        # The member's _step_oustaloup on the concatenated elements, with per-element coefficients.
        x0 = self._x0
        for i, x in enumerate(xs):
            x0[bounds[i]:bounds[i + 1]] = x.reshape(-1) if isinstance(x, np.ndarray) else np.reshape(x, -1)
        self._run_sections(self._b1, self._a1, h)
        v = self._gain * self._last
        if self._n_int == 1:
            y = (v - self._extra) / self._dt
            np.copyto(self._extra, v, where=True if h is None else ~h)
        elif self._n_int == -1:
            acc = self._extra + self._dt * v
            np.copyto(self._extra, acc, where=True if h is None else ~h)
            y = acc
        else:
            y = v
        if h is not None:
            y = np.where(h, np.concatenate([op._y_last for op in ops]), y)
        out = []
        for i, op in enumerate(ops):
            yi = y[bounds[i]:bounds[i + 1]]
            op._y_last = yi
            shape = shapes[i]
            out.append(float(yi[0]) if not shape else yi.reshape(shape))
        return out


class FractionalDerivative(_FractionalOperator):
    """Streaming fractional derivative ``D^alpha``, ``0 < alpha < 2``, lower terminal at the first call after reset.

    Implements docs/controllers.md#fractional-operators (book section 2.7, eqs. 2.61, 2.63-2.69). With zero initial
    state both methods approximate the Riemann–Liouville derivative of the signal extended by zero before ``t = 0`` (the
    book's Simulink/CRONE blocks); for a Caputo derivative of a signal with ``x(0) != 0`` use :class:`CaputoDerivative`
    (docs/controllers.md#frac-4).

    Args:
        alpha: Order, in (0, 2). ``alpha >= 1`` is computed as ``s * D^(alpha - 1)`` (docs/controllers.md#frac-1);
            ``alpha = 1`` is exactly the backward difference.
        dt: Sample period [s].
        method: ``"oustaloup"`` (Tustin-discretised pole-zero cascade, O(sections) per call) or ``"gl"``
            (Grünwald–Letnikov, O(memory) per call, a reference).
        band: ``(w_A, w_B)`` [rad/s], the band of the Oustaloup approximation (Ch. 8/10: (0.01, 100); Ch. 9:
            (0.02, 50)). ``sigma * w_B`` must be below the Nyquist frequency ``pi / dt``.
        order: N of the standard form (2N + 1 sections; Ch. 8/10: 5, Ch. 9: 2), or Ns with ``form="crone"``.
        form: ``"standard"`` or ``"crone"`` (docs/controllers.md#frac-1).
        memory: GL memory length: seconds if a float, samples if an int, ``None`` = full history. Ignored by
            Oustaloup.
        prewarp: Oustaloup only: a frequency w0 [rad/s] in (0, pi/dt) at which the Tustin map is pre-warped
            (``s = w0 / tan(w0 dt/2) (1 - z^-1)/(1 + z^-1)``), making the discrete response of the fractional part
            exact at w0 (e.g. the band's upper edge, where plain Tustin's frequency warping is largest).
            ``None`` (default, docs/controllers.md#frac-3): plain Tustin, ``s = (2/dt)(1 - z^-1)/(1 + z^-1)``.
        sigma: Oustaloup band widening of book eq. 2.66 (``wb = w_A / sigma``, ``wh = sigma w_B``); 1 = none
            (docs/controllers.md#frac-1).
        shape: Shape of one row's signal (default ``()``); after ``reset(n)`` calls take ``(n, *shape)``.

    Raises:
        ValueError: Naming the argument, for alpha outside (0, 2), dt <= 0, a reversed or non-positive band,
            a band above Nyquist, an unknown method or form, a bad order, memory or sigma.

    Accuracy (docs/controllers.md#frac-3, checked in ``tests/test_fractional.py``): the error is the band limitation of
    book eq. 2.64, whose phase error ``|r| (atan(w_A/w) + atan(w/w_B))`` does not shrink with more sections, plus the
    ripple of the recursive distribution (N = 5 on (0.01, 100): 0.05 dB, 0.2 deg; N = 2 on (0.02, 50): 0.2 dB, 0.8 deg).
    Inside ``[10 w_A, w_B / 10]`` that is at most ``5.8 deg * |r|`` + ripple and 0.04 dB + ripple; at the band edges
    the phase error reaches ``45 deg * |r|``. Below ``w_A`` the gain flattens (finite DC gain, a leaky integral).
    Tustin adds a relative error ``~ (w dt)^2 / 12`` and the integer part's backward rule ``w dt / 2``.
    As ``alpha -> 1`` from below the Oustaloup filter tends to the band-limited derivative
    ``wh (s + wb)/(s + wh)`` (inner poles cancel the next zeros), not to ``s``, while ``alpha = 1`` is the exact
    backward difference: in band the operator jumps by about ``wb/w + w/wh`` (relative) at ``alpha = 1``.

    Deviations from the book:
        * The book's CRONE block with "order 10" is replaced by the standard form with N = 5
          (docs/controllers.md#frac-1); the book's "modified" Oustaloup filter is not implemented
          (docs/controllers.md#frac-1).
        * ``alpha >= 1`` uses the backward difference for the integer factor (see the module docstring).
        * The gain is set numerically so that ``|H(j wc)| = wc^r`` at ``wc = sqrt(wb wh)`` (docs/controllers.md#frac-3).
          For the standard form this equals FOMCON's ``K = wh^r`` (the distribution is symmetric about wc).
    """

    _sign = 1.0
    _name = "FractionalDerivative"


class FractionalIntegral(_FractionalOperator):
    """Streaming Riemann–Liouville fractional integral ``I^alpha``, ``0 < alpha < 2`` (book eq. 2.60).

    Same arguments, methods and accuracy statements as :class:`FractionalDerivative` with ``r = -alpha``:
    ``alpha >= 1`` is computed as ``(1/s) * I^(alpha - 1)`` with the running sum ``dt / (1 - z^-1)`` for ``1/s``,
    and with equal settings ``FractionalDerivative(alpha, ...)`` is its exact inverse. The Oustaloup integral is
    leaky below ``w_A``: its DC gain is about ``w_A^-alpha`` (docs/controllers.md#fractional-operators).

    Deviations from the book:
        See :class:`FractionalDerivative`.
    """

    _sign = -1.0
    _name = "FractionalIntegral"


class IdentityOperator:
    """``D^0``: passes the input through, with the (batched) streaming interface of the fractional operators.

    Args:
        shape: Shape of one row's signal, as for :class:`FractionalDerivative`.
    """

    q: float = 0.0
    _y_last: Array

    def __init__(self, shape: tuple[int, ...] = ()) -> None:
        self.shape = _check_shape(shape, "IdentityOperator")
        self.reset()

    def __call__(self, x: npt.ArrayLike, hold: npt.ArrayLike | None = None) -> Any:
        """Return ``x`` (a float for a scalar ``x``); held elements return their last output."""
        xa = np.asarray(x, dtype=np.float64)
        if xa.shape != (self.n, *self.shape) and not (self.n == 1 and xa.shape == self.shape):
            raise ValueError(
                f"IdentityOperator: input shape {xa.shape} does not match the batch ({self.n}, *{self.shape})"
            )
        xf = xa.reshape(-1)
        y = xf.copy() if hold is None else np.where(
            np.broadcast_to(np.asarray(hold, dtype=bool), xa.shape).reshape(-1), self._y_last, xf
        )
        self._y_last = y
        if xa.ndim == 0:
            return float(y[0])
        return y.reshape(xa.shape)

    def reset(self, n: int = 1) -> None:
        """Set the batch size ``n``; there is no memory to clear."""
        if not _is_int(n) or n < 1:
            raise ValueError(f"IdentityOperator: the batch size n must be an integer >= 1, got {n!r}")
        self.n = int(n)
        self._y_last = np.zeros(self.n * math.prod(self.shape))

    def reset_rows(self, rows: npt.ArrayLike) -> None:
        """Nothing to clear but the last outputs of the selected rows."""
        self._y_last = np.where(np.repeat(row_mask(rows, self.n), math.prod(self.shape)), 0.0, self._y_last)

    def process(self, x: npt.ArrayLike) -> Array:
        """Return the sequence ``x`` as floats."""
        xs = np.asarray(x, dtype=np.float64)
        if self.n == 1 and not self.shape:
            return xs.ravel().copy()
        return xs.copy()

    def frequency_response(self, w: npt.ArrayLike, discrete: bool = False) -> ComplexArray:
        """Unit response at every ``w`` [rad/s]."""
        return np.ones(np.shape(w), dtype=np.complex128)

    def discrete_response(self, w: npt.ArrayLike) -> ComplexArray:
        """Unit response at every ``w`` [rad/s]."""
        return np.ones(np.shape(w), dtype=np.complex128)

    def internal_state(self) -> Array:
        """No memory: shape ``(n, *shape, 0)``."""
        return np.zeros((self.n, *self.shape, 0))


def fractional_operator(
    q: float,
    dt: float,
    method: str = "oustaloup",
    band: tuple[float, float] = (0.01, 100.0),
    order: int = 5,
    form: str = "standard",
    memory: float | int | None = None,
    *,
    prewarp: float | None = None,
    sigma: float = 1.0,
    shape: tuple[int, ...] = (),
) -> FractionalDerivative | FractionalIntegral | IdentityOperator:
    """``D^q`` for a signed order ``q`` in (-2, 2): a derivative for ``q > 0``, ``I^|q|`` for ``q < 0``, identity at 0.

    For the book's ``D^(alpha - 1) e_dot`` (eq. 8.4) and similar terms whose order may have either sign. The
    other arguments are those of :class:`FractionalDerivative`.

    Raises:
        ValueError: For ``|q| >= 2`` (named ``q``) or any invalid other argument.
    """
    if not _is_real(q) or not (math.isfinite(q) and -2.0 < q < 2.0):
        raise ValueError(f"fractional_operator: q must be in (-2, 2), got {q!r}")
    if q == 0:
        return IdentityOperator(shape)
    cls = FractionalDerivative if q > 0 else FractionalIntegral
    return cls(abs(float(q)), dt, method, band, order, form, memory, prewarp=prewarp, sigma=sigma, shape=shape)


class CaputoDerivative:
    """Caputo derivative ``cD^alpha x = I^(n - alpha)[x^(n)]``, ``n = ceil(alpha)``, fed with ``x^(n)``.

    See docs/controllers.md#frac-4.

    docs/controllers.md#frac-4: never differentiate a signal numerically inside an FO operator when its derivative is
    known. ``D^r g(e)``, 0 < r < 1, is ``I^(1 - r)[g'(e) e_dot]``, for example
    ``D^0.99 [c1 sig^(p/q)(e)] = I^0.01 [c1 (p/q) |e|^(p/q - 1) e_dot]``, and ``D^alpha e = D^(alpha - 1) e_dot``
    (book eq. 8.4). Unlike a direct ``D^alpha`` filter, this has no ``x(0) t^-alpha / Gamma(1 - alpha)`` start-up term
    (the Riemann–Liouville derivative is the Caputo one plus that term), so ``e(0) != 0`` causes no spike; the
    direct ``D^0.99`` filter's high-frequency gain ``~ wh^0.99`` produced 28 N m torque spikes
    (docs/controllers.md#frac-4).

    Args:
        alpha: Order in (0, 2); ``n = 1`` for ``alpha <= 1`` (feed ``x_dot``), ``n = 2`` above (feed ``x_ddot``).
            ``alpha = 1`` returns the fed derivative unchanged.
        dt: Sample period [s].
        method, band, order, form, memory, prewarp, sigma, shape: As for :class:`FractionalIntegral` (of order
            ``n - alpha``); the batch works as there (:meth:`reset` with ``n`` rows, inputs ``(n, *shape)``).

    Raises:
        ValueError: As :class:`FractionalIntegral`, naming ``alpha`` when it is outside (0, 2).
    """

    def __init__(
        self,
        alpha: float,
        dt: float,
        method: str = "oustaloup",
        band: tuple[float, float] = (0.01, 100.0),
        order: int = 5,
        form: str = "standard",
        memory: float | int | None = None,
        *,
        prewarp: float | None = None,
        sigma: float = 1.0,
        shape: tuple[int, ...] = (),
    ) -> None:
        if not _is_real(alpha) or not (math.isfinite(alpha) and 0 < alpha < 2):
            raise ValueError(f"CaputoDerivative: alpha must be in the open interval (0, 2), got {alpha!r}")
        self.alpha = float(alpha)
        #: Which derivative of the signal must be fed (1 or 2).
        self.n = math.ceil(self.alpha)
        self._op: FractionalIntegral | IdentityOperator
        if self.n - self.alpha > 0:
            self._op = FractionalIntegral(
                self.n - self.alpha, dt, method, band, order, form, memory, prewarp=prewarp, sigma=sigma,
                shape=shape,
            )
        else:
            # Validate dt and the rest even though D^1 needs no filter.
            FractionalIntegral(0.5, dt, method, band, order, form, memory, prewarp=prewarp, sigma=sigma, shape=shape)
            self._op = IdentityOperator(shape)
        self.shape = self._op.shape

    @property
    def batch(self) -> int:
        """The batch size (rows) set by :meth:`reset` (:attr:`n` is the derivative order)."""
        return self._op.n

    def __call__(self, dnx: npt.ArrayLike, hold: npt.ArrayLike | None = None) -> Any:
        """Advance one sample.

        Args:
            dnx: The n-th time derivative of the signal at this sample [u / s^n] (``n`` = :attr:`n`), shape
                ``(batch, *shape)`` or, for a batch of one, ``shape`` (a float for ``shape = ()``).
            hold: As for :class:`FractionalIntegral`.

        Returns:
            ``cD^alpha x`` at this sample [u / s^alpha], with the shape of ``dnx``.
        """
        return self._op(dnx, hold)

    def reset(self, n: int = 1) -> None:
        """Zero initial state for ``n`` rows; each element's next call is its lower terminal ``t = 0``."""
        self._op.reset(n)

    def reset_rows(self, rows: npt.ArrayLike) -> None:
        """Return the selected rows (mask (batch,) or indices) to the state just after :meth:`reset`."""
        self._op.reset_rows(rows)

    def process(self, dnx: npt.ArrayLike) -> Array:
        """Feed a whole sequence of n-th derivatives and return the outputs."""
        return self._op.process(dnx)

    def frequency_response(self, w: npt.ArrayLike, discrete: bool = False) -> ComplexArray:
        """Response from ``x`` to the output, i.e. ``(jw)^n`` times that of ``I^(n - alpha)``, at ``w`` [rad/s]."""
        wa = np.asarray(w, dtype=np.float64)
        return np.asarray((1j * wa) ** self.n * self._op.frequency_response(wa, discrete), dtype=np.complex128)

    def internal_state(self) -> Array:
        """The inner integral's state summary."""
        return self._op.internal_state()
