"""Tests of baselines.fractional against closed forms.

See docs/controllers.md#fractional-operators, docs/controllers.md#frac-1.

Every tolerance below is derived, not tuned; the derivation sits next to it. Notation: q is the signed order
(q < 0 for I^|q|), r its fractional part (the Oustaloup part), n_int = q - r in {-1, 0, 1}, h = dt,
[wb, wh] = the Oustaloup band. Oracles: exact Riemann-Liouville (RL) operators with lower terminal 0, in closed form
for t^k and through scipy quad for sinusoids.

* GL (Grünwald-Letnikov, full memory). Its symbol is h^-q (1 - exp(-s h))^q = s^q (1 - q x/2 + c2 x^2 + c3 x^3 + ...),
  x = s h, c2 = q (1 + 3q)/24, c3 = -q^2 (1 + q)/48 (expand q ln((1 - e^-x)/x) = q (-x/2 + x^2/24 - ...)). Hence, for
  a smooth signal, GL f = D^q f - (q h/2) D^(q+1) f + c2 h^2 D^(q+2) f + c3 h^3 D^(q+3) f + O(h^4). A signal switched
  on at t = 0 adds start-up terms from its jump f(0) and kink f'(0) (see gl_bound). The test bound is the first
  term, plus twice the next two and the start-up terms, plus a rounding allowance.
* Oustaloup, frequency domain. The approximation error is (a) the band limitation of book eq. 2.64,
  B(s) = C ((1 + s/wb)/(1 + s/wh))^r, whose phase error r (atan(wb/w) + atan(w/wh)) is known in closed form and does
  not shrink with more sections, plus (b) the ripple of the recursive pole-zero distribution, which for N = 5 on
  (0.01, 100) is 0.05 dB / 0.2 deg (measured in ``test_ripple_is_small``). (a) is 45 deg * r at the band edges and
  5.8 deg * r one decade inside, which is why "accurate" means the sub-band [10 wb, wh/10].
* Oustaloup, power laws. For wb << 1/t << wh, B(s) ~ s^r (1 + wb/s)^r (1 + s/wh)^-r, so to first order the relative
  error of D^q t^k is |r| wb t/(k + 1 - q) (low cut) + |r| |k - q|/(wh t) (high cut) + |n_int| h |k - q|/(2 t) (the
  integer part's backward rule), plus second-order terms and the ripple. Tested on t in [0.1, 10] s, the time
  window matching the frequency sub-band [0.1, 10] rad/s.
* Oustaloup, sinusoids. With the input sin(w t) switched on at 0, the continuous filter's output is
  Im(H(jw) e^(jwt)) + sum_i c_i exp(-p_i t), c_i = Res_{-p_i}(H) w/(p_i^2 + w^2), and the exact RL output is
  w^q sin(wt + q pi/2) + tau(t). So |error| <= w^q |H(jw)/(jw)^q - 1| + sum_i |c_i| exp(-p_i t) + |tau(t)| +
  w^q |Hd/H - 1| (Tustin), all computed here from the filter's own poles and the oracle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import gamma, gammaln, rgamma

from baselines.fractional import (
    CaputoDerivative,
    FractionalDerivative,
    FractionalIntegral,
    IdentityOperator,
    fractional_operator,
    gl_weights,
    oustaloup_zpk,
)

DT = 1e-3  # s, the controllers' step (docs/tasks.md#common-settings)
BAND = (0.01, 100.0)  # rad/s, Ch. 8/10 setting (docs/controllers.md#frac-1)
INNER = (0.1, 10.0)  # rad/s, one decade inside each band edge
ALPHAS = (0.3, 0.5, 0.9, 1.5)
KINDS = {"D": FractionalDerivative, "I": FractionalIntegral}
RIPPLE_DB = 0.1  # dB, twice the measured 0.05 dB ripple of N = 5 (test_ripple_is_small)
RIPPLE_DEG = 0.5  # deg, 2.5 times the measured 0.2 deg


# ----------------------------------------------------------------------------------------------- oracles
def rl_power(beta: float, k: int, t: np.ndarray) -> np.ndarray:
    """Exact RL D^beta t^k (any real beta; I^|beta| for beta < 0), lower terminal 0."""
    return gamma(k + 1) * rgamma(k + 1 - beta) * t ** (k - beta)


def rl_sinusoid(beta: float, w: float, t: float, phi: float = 0.0) -> float:
    """Exact RL D^beta sin(w t + phi) switched on at 0, t > 0.

    D^beta f = sum_{j<n} f^(j)(0) t^(j-beta)/Gamma(j+1-beta) + I^(n-beta) f^(n), n = max(0, ceil(beta)).
    """
    n = max(0, math.ceil(beta))
    out = sum(w**j * math.sin(phi + j * math.pi / 2) * t ** (j - beta) * rgamma(j + 1 - beta) for j in range(n))
    g = n - beta
    if g == 0:
        return out + w**n * math.sin(w * t + phi + n * math.pi / 2)
    val, _ = quad(
        lambda u: math.sin(w * (t - u) + phi + n * math.pi / 2),
        0.0,
        t,
        weight="alg",
        wvar=(g - 1.0, 0.0),
        limit=500,
        epsabs=1e-13,
        epsrel=1e-12,
    )
    return out + w**n * val * rgamma(g)


def gl_bound(
    q: float, h: float, t: np.ndarray, d1: np.ndarray, d2: np.ndarray, d3: np.ndarray, f0: float = 0.0, df0: float = 0.0
) -> np.ndarray:
    """|GL - exact| bound: the smooth h-expansion (first term + twice the next two) + the start-up terms.

    The zero-extended signal has a jump f(0) and a kink f'(0) at t = 0. Like the end corrections of Euler-Maclaurin,
    they add (h/2) f(0) K(t) - (h^2/12) f'(0) K(t), K(t) = t^(-q-1)/Gamma(-q) the RL kernel (the h/2 one is derived
    from the exact GL sum of a step, h^-q Gamma(n+1-q)/(Gamma(1-q) Gamma(n+1)); the h^2/12 one from that of a ramp,
    h^(1-q) Gamma(n+1-q)/(Gamma(2-q) Gamma(n)), by the asymptotic series of the Gamma ratio).
    """
    c2 = q * (1 + 3 * q) / 24
    c3 = -(q**2) * (1 + q) / 48
    kernel = np.abs(t ** (-q - 1) * rgamma(-q))
    smooth = abs(q) * h / 2 * np.abs(d1) + 2 * (abs(c2) * h**2 * np.abs(d2) + abs(c3) * h**3 * np.abs(d3))
    return smooth + (h / 2 * abs(f0) + 2 * h**2 / 12 * abs(df0)) * kernel


def gl_rounding(q: float, h: float, n: np.ndarray, fmax: float | np.ndarray) -> np.ndarray:
    """Rounding of the GL sum at step n: 4 eps sqrt(n + 1) h^-q max|f| sum|w_j| (a 4-sigma random walk of the
    n + 1 products). Matters only for alpha = 1.5, where h^-1.5 = 3e4 multiplies samples of up to 1e3."""
    sum_w = np.sum(np.abs(gl_weights(q, int(np.max(n)) + 1)))
    return 4 * np.finfo(float).eps * np.sqrt(n + 1) * h ** (-q) * fmax * sum_w


def band_limited(w: np.ndarray, r: float, wb: float, wh: float) -> np.ndarray:
    """Book eq. 2.64, C ((1 + s/wb)/(1 + s/wh))^r at s = jw, normalised to |.| = wc^r at wc = sqrt(wb wh)."""
    wc = math.sqrt(wb * wh)
    shape = ((1 + 1j * w / wb) / (1 + 1j * w / wh)) ** r
    return shape * wc**r / abs(((1 + 1j * wc / wb) / (1 + 1j * wc / wh)) ** r)


def transient_coeffs(op: FractionalDerivative | FractionalIntegral, w: float) -> np.ndarray:
    """c_i of the continuous Oustaloup filter's response to sin(w t) switched on at 0 (residues at -p_i)."""
    out = []
    for i, p in enumerate(op.poles):
        res = op.gain * np.prod(op.zeros - p) / np.prod(np.delete(op.poles, i) - p)
        if op.n_int == 1:
            res *= -p  # s H_r(s): residue of s/(s + p) part
        out.append(res * w / (p * p + w * w))
    return np.array(out)


def time_grid(t_end: float, h: float = DT) -> np.ndarray:
    return np.arange(round(t_end / h) + 1) * h


# ----------------------------------------------------------------------------------------------- power laws
def _power_cases():
    for alpha in ALPHAS:
        for kind in KINDS:
            # For alpha in (1, 2), RL and Caputo of t^k agree only for k >= 2 (t has a zero Caputo D^1.5).
            for k in (1, 2) if alpha < 1 else (2, 3):
                yield alpha, kind, k


@pytest.mark.parametrize(("alpha", "kind", "k"), list(_power_cases()))
def test_power_law_gl(alpha, kind, k):
    op = KINDS[kind](alpha, DT, method="gl")
    t = time_grid(10.0)
    y = op.process(t**k)
    sel = t >= 0.1  # 100 samples: the h-expansion is asymptotic in h/t
    ts, q = t[sel], op.q
    exact = rl_power(q, k, ts)
    err = np.abs(y[sel] - exact)
    tol = gl_bound(q, DT, ts, *(rl_power(q + j, k, ts) for j in (1, 2, 3)), df0=float(k == 1))
    assert np.all(err <= tol + gl_rounding(q, DT, np.flatnonzero(sel), ts**k))
    # "Tight": the first-order error is a few 1e-3 relative at worst on this window.
    assert np.max(err / np.abs(exact)) < 0.05


@pytest.mark.parametrize(("alpha", "kind", "k"), list(_power_cases()))
def test_power_law_oustaloup(alpha, kind, k):
    op = KINDS[kind](alpha, DT, band=BAND, order=5)
    t = time_grid(10.0)
    y = op.process(t**k)
    sel = (t >= 1 / INNER[1]) & (t <= 1 / INNER[0])
    ts, q, r = t[sel], op.q, op.r
    wb, wh = BAND
    exact = rl_power(q, k, ts)
    rel = np.abs(y[sel] - exact) / np.abs(exact)
    first = (
        abs(r) * wb * ts / (k + 1 - q) + abs(r) * abs(k - q) / (wh * ts) + abs(op.n_int) * DT * abs(k - q) / (2 * ts)
    )
    second = (
        abs(r * (r - 1) / 2) * (wb * ts) ** 2 / ((k + 1 - q) * (k + 2 - q))
        + abs(r * (r + 1) / 2) * abs((k - q) * (k - q - 1)) / (wh * ts) ** 2
    )
    ripple = 10 ** (RIPPLE_DB / 20) - 1
    assert np.all(rel <= first + 2 * second + ripple)
    # The prediction is not vacuous: the error does reach most of its first-order value somewhere.
    assert np.max(rel / first) > 0.5


# ----------------------------------------------------------------------------------------------- sinusoids
@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("w", [1.0, 3.0])
def test_sine_gl(alpha, w):
    op = FractionalDerivative(alpha, DT, method="gl")
    t = time_grid(8.0)
    y = op.process(np.sin(w * t))
    idx = np.arange(100, t.size, 97)  # from t = 0.1 s
    ts = t[idx]
    exact = np.array([rl_sinusoid(alpha, w, s) for s in ts])
    d = [np.array([rl_sinusoid(alpha + j, w, s) for s in ts]) for j in (1, 2, 3)]
    tol = gl_bound(alpha, DT, ts, *d, df0=w) + gl_rounding(alpha, DT, idx, 1.0)
    assert np.all(np.abs(y[idx] - exact) <= tol)
    assert np.max(np.abs(y[idx] - exact)) < 0.01 * w**alpha


@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("w", [1.0, 3.0])
def test_sine_oustaloup(alpha, w):
    op = FractionalDerivative(alpha, DT, band=BAND, order=5)
    t = time_grid(20.0)
    y = op.process(np.sin(w * t))
    idx = np.arange(int(5.0 / DT), t.size, 211)  # t >= 5 s: the RL tail tau(t) ~ t^(-1-alpha) is small
    ts = t[idx]
    exact = np.array([rl_sinusoid(alpha, w, s) for s in ts])
    steady = w**alpha * np.sin(w * ts + alpha * math.pi / 2)
    hc = op.frequency_response(np.array([w]))[0]
    hd = op.discrete_response(np.array([w]))[0]
    c = transient_coeffs(op, w)
    bound = (
        w**alpha * abs(hc / (1j * w) ** alpha - 1)
        + np.abs(c) @ np.exp(-np.outer(op.poles, ts))
        + np.abs(exact - steady)
        + w**alpha * abs(hd / hc - 1)
    )
    err = np.abs(y[idx] - exact)
    # 1 % + 1e-6 for what the continuous-time bound leaves out: Tustin's effect on the transient terms.
    assert np.all(err <= 1.01 * bound + 1e-6)
    # Inside the band the whole error stays below 3.5 % of the amplitude w^alpha (5.8 deg * r at 0.1 and 10 rad/s).
    assert np.max(err) < 0.035 * w**alpha


# ----------------------------------------------------------------------------------------------- inverse pair
@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize(
    "kwargs",
    [
        {"method": "oustaloup"},
        {"method": "oustaloup", "form": "crone", "order": 4, "band": (0.02, 50.0)},
        {"method": "oustaloup", "prewarp": 100.0},
        {"method": "gl"},
    ],
    ids=["standard", "crone", "prewarp", "gl"],
)
def test_integral_then_derivative_returns_signal(alpha, kwargs):
    # Exact in exact arithmetic: the Oustaloup zeros/poles of s^r and s^-r swap and the gains multiply to 1,
    # Tustin is a substitution, the integer rules are inverse, and the GL weights of (1 - z^-1)^q and
    # (1 - z^-1)^-q convolve to a unit impulse. What remains is rounding, ~ 1e-16 times the gain spread.
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(size=3000)) * 0.05 + np.sin(np.arange(3000) * DT * 4.0)
    i_op = FractionalIntegral(alpha, DT, **kwargs)
    d_op = FractionalDerivative(alpha, DT, **kwargs)
    back = d_op.process(i_op.process(x))
    assert np.max(np.abs(back - x)) <= 1e-9 * np.max(np.abs(x))


# ----------------------------------------------------------------------------------------------- alpha -> 1
def test_alpha_one_is_backward_difference():
    rng = np.random.default_rng(2)
    x = rng.normal(size=500)
    bd = np.diff(np.concatenate(([0.0], x))) / DT
    for method in ("gl", "oustaloup"):
        assert np.allclose(FractionalDerivative(1.0, DT, method=method).process(x), bd, rtol=1e-12, atol=1e-9)
        assert np.allclose(FractionalIntegral(1.0, DT, method=method).process(bd), x, rtol=1e-12, atol=1e-9)
    assert FractionalDerivative(1.0, DT).n_sections == 0


def test_alpha_to_one_gl_approaches_derivative():
    # D^alpha sin t -> cos t. With w = 1, |e^(j alpha pi/2) - e^(j pi/2)| = 2 sin((1 - alpha) pi/4) is the steady-state
    # gap; the RL tail tau(t) is alpha t^(-1-alpha)/Gamma(1-alpha) ~ (1 - alpha) t^-2 to first order (taken from the
    # oracle); GL adds (alpha h/2) max |D^(alpha+1) sin| (oracle) plus O(h^2).
    t = time_grid(10.0)
    x = np.sin(t)
    idx = np.arange(int(5.0 / DT), t.size, 173)
    errs = []
    for alpha in (0.9, 0.99, 0.999, 1.0, 1.001, 1.01):
        y = FractionalDerivative(alpha, DT, method="gl").process(x)[idx]
        err = np.max(np.abs(y - np.cos(t[idx])))
        tail = max(abs(rl_sinusoid(alpha, 1.0, s) - math.sin(s + alpha * math.pi / 2)) for s in t[idx])
        d1 = max(abs(rl_sinusoid(alpha + 1, 1.0, s)) for s in t[idx])
        bound = 2 * math.sin(abs(1 - alpha) * math.pi / 4) + tail + alpha * DT / 2 * d1 + 1e-6
        assert err <= bound
        errs.append(err)
    assert errs[0] > errs[1] > errs[2] > errs[3] < errs[4] < errs[5]
    assert errs[3] <= DT / 2 + DT**2 / 6  # alpha = 1: backward difference, error (h/2) |sin t| + (h^2/6) |cos t|


def test_alpha_to_one_oustaloup_band_limited_derivative():
    # As r -> 1, eta = (wh/wb)^((1-r)/N') -> 1: every inner pole cancels the next zero and H -> the lead-lag
    # wh (s + wb)/(s + wh) (normalised at wc). So D^alpha approaches the derivative only up to the band limitation,
    # |H(jw) - jw| / w ~ (1 - alpha) pi/2 + wb/w + w/wh; alpha = 1 itself is the exact backward difference.
    w = np.logspace(-1, 1, 41)
    wb, wh = BAND
    lead_lag = wh * (1j * w + wb) / (1j * w + wh)
    lead_lag *= math.sqrt(wb * wh) / abs(wh * (1j * math.sqrt(wb * wh) + wb) / (1j * math.sqrt(wb * wh) + wh))
    prev = np.inf
    for alpha in (0.9, 0.99, 0.999, 0.9999):
        op = FractionalDerivative(alpha, DT, band=BAND)
        h = op.frequency_response(w)
        gap = np.max(np.abs(h / lead_lag - 1))
        assert gap < prev
        prev = gap
        rel = np.abs(h / (1j * w) - 1)
        # + 0.01: the ripple (0.2 deg = 0.0035 rad, 0.05 dB = 0.006) and the second-order terms of the expansion.
        assert np.all(rel <= (1 - alpha) * (np.pi / 2 + np.abs(np.log(w))) + wb / w + w / wh + 0.01)
    assert prev < 1e-3
    # Time domain at alpha = 0.999 on sin t: error vs cos t within |H(j) - j| + transients (as in test_sine_oustaloup).
    op = FractionalDerivative(0.999, DT, band=BAND)
    t = time_grid(15.0)
    y = op.process(np.sin(t))
    idx = np.arange(int(5.0 / DT), t.size, 131)
    c = transient_coeffs(op, 1.0)
    bound = abs(op.discrete_response(np.array([1.0]))[0] - 1j) + np.abs(c) @ np.exp(-np.outer(op.poles, t[idx]))
    assert np.all(np.abs(y[idx] - np.cos(t[idx])) <= 1.01 * bound + 1e-6)
    assert np.max(bound) < 0.03  # ~ wb/w + w/wh = 0.02 rad


# ----------------------------------------------------------------------------------------------- frequency domain
@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize(("form", "order"), [("standard", 5), ("crone", 10)])
def test_frequency_response_inner_band(alpha, kind, form, order):
    op = KINDS[kind](alpha, DT, band=BAND, order=order, form=form)
    q, r = op.q, op.r
    wb, wh = BAND
    w = np.logspace(math.log10(INNER[0]), math.log10(INNER[1]), 801)
    e = op.frequency_response(w) / (1j * w) ** q
    db = 20 * np.log10(np.abs(e))
    deg = np.degrees(np.angle(e))
    eb = band_limited(w, r, wb, wh) / (1j * w) ** r
    assert np.all(np.abs(db) <= np.abs(20 * np.log10(np.abs(eb))) + RIPPLE_DB)
    assert np.all(np.abs(deg) <= np.degrees(abs(r) * (np.arctan(wb / w) + np.arctan(w / wh))) + RIPPLE_DEG)
    # The acceptance numbers on the inner band: 1 dB and "a few degrees" (5.8 deg * |r| + ripple <= 5.7 deg).
    assert np.max(np.abs(db)) < 1.0
    assert np.max(np.abs(deg)) < 6.0
    # Why the edges are excluded: there the band limitation alone costs |r| * 45 deg (minus the other edge's
    # atan(1e-4)), whatever N is.
    e_edges = op.frequency_response(np.array(BAND)) / (1j * np.array(BAND)) ** q
    assert np.allclose(np.abs(np.degrees(np.angle(e_edges))), 45.0 * abs(r), atol=RIPPLE_DEG + 0.01)


def test_ripple_is_small():
    # The numbers RIPPLE_DB / RIPPLE_DEG stand on: the recursive distribution vs the band-limited operator B(s).
    wb, wh = BAND
    w = np.logspace(math.log10(wb), math.log10(wh), 2001)
    for r in (0.3, 0.5, 0.9, -0.5):
        z, p, k = oustaloup_zpk(r, BAND, 5)
        h = k * np.prod((1j * w[:, None] + z) / (1j * w[:, None] + p), axis=1)
        ratio = h / band_limited(w, r, wb, wh)
        assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < RIPPLE_DB / 2
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < RIPPLE_DEG / 2


def test_crone_book_settings_match_spec():
    # docs/controllers.md#frac-3, for r = 0.9: the book's CRONE form with sigma = 10 gives <= 0.05 dB and <= 5.1 deg on
    # all of [wA, wB] = [0.01, 100] with Ns = 10, and 1.4 dB / 10.5 deg with Ns = 2 (cells too sparse: ripple
    # dominates).
    w = np.logspace(-2, 2, 2001)
    for ns, db_max, deg_max in ((10, 0.05, 5.1), (2, 1.4, 10.5)):
        op = FractionalDerivative(0.9, DT, form="crone", order=ns, sigma=10.0)
        e = op.frequency_response(w) / (1j * w) ** 0.9
        assert op.n_sections == ns
        assert np.max(np.abs(20 * np.log10(np.abs(e)))) == pytest.approx(db_max, abs=0.05)
        assert np.max(np.abs(np.degrees(np.angle(e)))) == pytest.approx(deg_max, abs=0.1)


def test_sections_count_and_symmetry():
    for n in (0, 1, 2, 5):
        z, p, _ = oustaloup_zpk(0.4, BAND, n)
        assert z.size == p.size == 2 * n + 1
        z2, p2, _ = oustaloup_zpk(-0.4, BAND, n)
        assert np.array_equal(z, p2) and np.array_equal(p, z2)
    z, p, _ = oustaloup_zpk(0.4, BAND, 7, form="crone")
    assert z.size == 7
    beta, eta = 1e4 ** (0.4 / 7), 1e4 ** (0.6 / 7)
    assert np.allclose(p / z, beta) and np.allclose(z[1:] / p[:-1], eta)  # book eqs. 2.68b, 2.68c
    assert math.isclose(z[0], 0.01 * math.sqrt(eta)) and math.isclose(p[-1], 100 / math.sqrt(eta))
    # Gain: |H(j wc)| = wc^r at wc = sqrt(wb wh) (docs/controllers.md#frac-3).
    for form in ("standard", "crone"):
        op = FractionalDerivative(0.4, DT, band=(0.02, 50.0), order=3, form=form)
        assert math.isclose(abs(op.frequency_response(np.array([1.0]))[0]), 1.0, rel_tol=1e-12)


@pytest.mark.parametrize(("kind", "alpha"), [("D", 0.5), ("D", 0.9), ("D", 1.5), ("I", 0.5), ("I", 0.9)])
def test_discrete_response_is_the_implemented_filter(kind, alpha):
    # DFT of the impulse response = discrete_response on the DFT grid. Band (1, 100) so the slowest pole
    # (~1.1 rad/s) has decayed by exp(-70) over the 65.5 s record (no wrap-around).
    op = KINDS[kind](alpha, DT, band=(1.0, 100.0), order=3)
    n = 2**16
    imp = np.zeros(n)
    imp[0] = 1.0
    g = op.process(imp)
    w = 2 * np.pi * np.fft.rfftfreq(n, DT)[1:2000]
    fft = np.fft.rfft(g)[1:2000]
    hd = op.discrete_response(w)
    assert np.max(np.abs(fft - hd) / np.abs(hd)) < 1e-8
    # Same for GL with a short memory: the impulse response is the scaled weights.
    gl = KINDS[kind](alpha, DT, method="gl", memory=200)
    g = gl.process(imp[:4096])
    assert np.allclose(g[:201], gl_weights(gl.q, 201) * DT ** (-gl.q)) and np.all(g[201:] == 0)
    assert np.allclose(np.fft.rfft(g)[1:50], gl.discrete_response(2 * np.pi * np.fft.rfftfreq(4096, DT)[1:50]))


@pytest.mark.parametrize("alpha", ALPHAS)
def test_discretisation_error(alpha):
    # Tustin is a substitution: Hd(e^(jwh)) = H(j w_a), w_a = (2/h) tan(w h/2) = w (1 + (w h)^2/12 + ...), so
    # |Hd/H - 1| <= |d ln H / d ln w| (w h)^2/12 with |d ln H/d ln w| <= |r| (gain slope) + |r|/2 (max phase slope,
    # at a band edge) < 1.5 |r|; the backward rule of the integer part adds |(1 - e^-jwh)/(jwh) - 1| <= w h/2.
    # Evaluating b0 + b1 e^(-jwh) at low w cancels to ~2 z/(c + p) ~ 1e-5 of its terms: a rounding floor
    # ~ eps (2/h)/z_min * sections ~ 5e-10.
    for kind in KINDS:
        op = KINDS[kind](alpha, DT, band=BAND)
        w = np.logspace(-2, 2, 401)
        rel = np.abs(op.discrete_response(w) / op.frequency_response(w) - 1)
        assert np.all(rel <= 1.5 * abs(op.r) * (w * DT) ** 2 / 12 + abs(op.n_int) * w * DT / 2 * 1.001 + 1e-9)
    # Pre-warping at w0 makes the fractional part exact at w0 (what remains is the integer part's backward rule).
    w0 = np.array([100.0])
    warped = FractionalDerivative(alpha, DT, prewarp=100.0)
    plain = FractionalDerivative(alpha, DT)
    integer = ((1 - np.exp(-1j * w0 * DT)) / (1j * w0 * DT)) ** warped.n_int
    ratio = warped.discrete_response(w0) / warped.frequency_response(w0) / integer
    assert (
        abs(ratio[0] - 1)
        < 1e-9
        < abs(plain.discrete_response(w0)[0] / plain.frequency_response(w0)[0] / integer[0] - 1)
    )


# ----------------------------------------------------------------------------------------------- GL vs Oustaloup
@pytest.mark.parametrize("alpha", ALPHAS)
def test_gl_and_oustaloup_agree_on_smooth_signal(alpha):
    # x = exp(-((t - t0)/s)^2) sin(w0 t): smooth, ~0 (e^-16) at both ends, spectrum inside the inner band:
    # |X(w)| <= (s sqrt(pi)/2)(exp(-s^2 (w - w0)^2/4) + exp(-s^2 (w + w0)^2/4)). For a system that starts at rest
    # before the signal, |y_H(t) - y_exact(t)| <= (1/pi) int_0^inf |H(e^(jwh)) - (jw)^q| |X(w)| dw, for both
    # implementations, so |oustaloup - gl| <= the sum (+1e-6 for the e^-16 of signal before t = 0).
    t0, s, w0 = 10.0, 2.5, 2.0
    t = time_grid(20.0)
    x = np.exp(-(((t - t0) / s) ** 2)) * np.sin(w0 * t)
    oust = FractionalDerivative(alpha, DT, band=BAND)
    gl = FractionalDerivative(alpha, DT, method="gl")
    y_gl = gl.process(x)
    diff = np.abs(oust.process(x) - y_gl)
    w = np.linspace(1e-4, 20.0, 40001)
    xw = s * math.sqrt(math.pi) / 2 * (np.exp(-(s**2) * (w - w0) ** 2 / 4) + np.exp(-(s**2) * (w + w0) ** 2 / 4))
    ideal = (1j * w) ** alpha
    b_oust = np.trapezoid(np.abs(oust.discrete_response(w) - ideal) * xw, w) / math.pi
    b_gl = np.trapezoid(np.abs(gl.discrete_response(w) - ideal) * xw, w) / math.pi
    assert np.max(diff) <= b_oust + b_gl + 1e-6
    assert np.max(diff) < 0.03 * np.max(np.abs(y_gl))  # they agree to a few percent of the output's peak


# ----------------------------------------------------------------------------------------------- GL memory
@pytest.mark.parametrize("alpha", [0.3, 0.9])
def test_gl_short_memory_truncation(alpha):
    # Constant input 1, memory L samples, t_k > L h: the sum is h^-alpha sum_{j<=L} w_j = h^-alpha w_L(alpha - 1)
    # = h^-alpha Gamma(L + 1 - alpha)/(Gamma(1 - alpha) Gamma(L + 1)) ~ T_mem^-alpha / Gamma(1 - alpha): the derivative
    # "forgets" everything older than T_mem. The error vs the exact t^-alpha/Gamma(1-alpha) is below Podlubny's bound
    # M T_mem^-alpha / |Gamma(1 - alpha)| (docs/controllers.md#fractional-operators).
    n_mem = 1000
    op = FractionalDerivative(alpha, DT, method="gl", memory=1.0)
    assert op.memory_samples == n_mem
    y = op.process(np.ones(5001))
    held = DT**-alpha * np.exp(gammaln(n_mem + 1 - alpha) - gammaln(n_mem + 1)) / gamma(1 - alpha)
    assert np.allclose(y[n_mem:], held, rtol=1e-12)
    t = np.arange(5001) * DT
    exact = t[n_mem:] ** -alpha / gamma(1 - alpha)
    assert np.all(np.abs(y[n_mem:] - exact) <= (n_mem * DT) ** -alpha / gamma(1 - alpha))
    # int memory = samples, float = seconds; before the buffer fills it equals full-memory GL exactly.
    same = FractionalDerivative(alpha, DT, method="gl", memory=n_mem).process(np.ones(5001))
    assert np.array_equal(same, y)
    full = FractionalDerivative(alpha, DT, method="gl").process(np.ones(n_mem + 1))
    assert np.allclose(full, y[: n_mem + 1], rtol=1e-13)


# ----------------------------------------------------------------------------------------------- Caputo
# (docs/controllers.md#frac-4)
@pytest.mark.parametrize("alpha", [0.5, 0.99, 1.5])
def test_caputo_composition(alpha):
    # e(t) = cos t, e(0) = 1. Caputo D^alpha e = I^(n - alpha) e^(n): compare with the oracle (GL of the integral,
    # bound gl_bound with q = alpha - n), and with RL minus the start-up terms, so that the RL/Caputo relation holds.
    n = math.ceil(alpha)
    t = time_grid(5.0)
    dn = np.cos(t + n * math.pi / 2)  # n-th derivative of cos
    cap = CaputoDerivative(alpha, DT, method="gl")
    assert cap.n == n
    y = cap.process(dn)
    idx = np.arange(100, t.size, 61)
    ts = t[idx]
    q = alpha - n
    exact = np.array([rl_sinusoid(q, 1.0, s, phi=math.pi / 2 + n * math.pi / 2) for s in ts])
    d = [np.array([rl_sinusoid(q + j, 1.0, s, phi=math.pi / 2 + n * math.pi / 2) for s in ts]) for j in (1, 2, 3)]
    # The fed derivative -sin t (n = 1) or -cos t (n = 2) has f(0) = 0, f'(0) = -1 or f(0) = -1, f'(0) = 0.
    f0, df0 = (0.0, -1.0) if n == 1 else (-1.0, 0.0)
    tol = gl_bound(q, DT, ts, *d, f0=f0, df0=df0) + gl_rounding(q, DT, idx, 1.0)
    assert np.all(np.abs(y[idx] - exact) <= tol)
    # RL D^alpha cos = Caputo + sum_{j<n} e^(j)(0) t^(j - alpha)/Gamma(j + 1 - alpha); e'(0) = 0, so one term.
    rl = np.array([rl_sinusoid(alpha, 1.0, s, phi=math.pi / 2) for s in ts])
    assert np.allclose(rl - ts**-alpha * rgamma(1 - alpha), exact, atol=1e-8)


def test_caputo_avoids_startup_spike():
    # Direct Oustaloup D^0.99 of cos t: first output = K prod(b0) * e(0) ~ wh^0.99 (the high-frequency gain,
    # docs/controllers.md#frac-4); the Caputo form I^0.01[-sin t] starts at -sin(0) = 0 and stays below max |I^0.01 sin|
    # ~ 1.
    direct = FractionalDerivative(0.99, DT, band=BAND)
    y0 = direct(1.0)
    assert math.isclose(y0, direct.gain * np.prod(direct._b0), rel_tol=1e-12)
    assert y0 > 0.5 * 100.0**0.99
    t = time_grid(1.0)
    cap = CaputoDerivative(0.99, DT, band=BAND).process(-np.sin(t))
    assert np.max(np.abs(cap)) < 1.0


def test_fractional_operator_signed_order():
    assert isinstance(fractional_operator(0.4, DT), FractionalDerivative)
    neg = fractional_operator(-0.01, DT, band=(0.02, 50.0), order=2)
    assert isinstance(neg, FractionalIntegral) and neg.alpha == pytest.approx(0.01) and neg.order_n == 2
    ident = fractional_operator(0.0, DT)
    assert isinstance(ident, IdentityOperator) and ident(3.5) == 3.5
    with pytest.raises(ValueError, match="q"):
        fractional_operator(2.0, DT)


# ----------------------------------------------------------------------------------------------- state, inputs
@pytest.mark.parametrize(
    "make",
    [
        lambda: FractionalDerivative(0.7, DT),
        lambda: FractionalDerivative(1.5, DT, form="crone", order=4),
        lambda: FractionalIntegral(1.2, DT, band=(0.02, 50.0), order=2),
        lambda: FractionalDerivative(0.7, DT, method="gl", memory=50),  # the ring buffer wraps 8 times
        lambda: FractionalIntegral(0.7, DT, method="gl"),
        lambda: CaputoDerivative(0.9, DT),
    ],
)
def test_reset_restores_identical_outputs(make):
    rng = np.random.default_rng(3)
    x = rng.normal(size=400)
    op = make()
    first = op.process(x)
    op.process(rng.normal(size=123))
    op.reset()
    again = op.process(x)
    assert np.array_equal(first, again)
    assert np.array_equal(first, make().process(x))
    assert np.all(np.isfinite(op.internal_state()))
    assert isinstance(make()(0.5), float)


@pytest.mark.parametrize("cls", [FractionalDerivative, FractionalIntegral, CaputoDerivative])
def test_bad_inputs_raise_naming_the_argument(cls):
    for alpha in (0.0, 2.0, -0.5, 2.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="alpha"):
            cls(alpha, DT)
    for dt in (0.0, -1e-3, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt"):
            cls(0.5, dt)
    for band in ((100.0, 0.01), (1.0, 1.0), (-1.0, 10.0), (0.0, 10.0), (0.01, float("inf")), (1.0,)):
        with pytest.raises(ValueError, match="band"):
            cls(0.5, DT, band=band)
    with pytest.raises(ValueError, match="band"):  # above Nyquist pi/dt = 314 rad/s
        cls(0.5, 1e-2, band=(0.01, 400.0))
    with pytest.raises(ValueError, match="method"):
        cls(0.5, DT, method="crone")
    with pytest.raises(ValueError, match="form"):
        cls(0.5, DT, form="modified")
    for order in (-1, 1.5, True):
        with pytest.raises(ValueError, match="order"):
            cls(0.5, DT, order=order)
    with pytest.raises(ValueError, match="order"):
        cls(0.5, DT, form="crone", order=0)
    for memory in (0, -1, 0.0, -0.5, 1e-5, float("nan"), True):
        with pytest.raises(ValueError, match="memory"):
            cls(0.5, DT, method="gl", memory=memory)
    with pytest.raises(ValueError, match="sigma"):
        cls(0.5, DT, sigma=0.5)
    for w0 in (True, 0.0, -1.0, 4000.0):  # pi/dt = 3142 rad/s
        with pytest.raises(ValueError, match="prewarp"):
            cls(0.5, DT, prewarp=w0)


# ----------------------------------------------------------------------------------------------- batch axis
BATCH_MAKERS = {
    "oustaloup-D": lambda **kw: FractionalDerivative(0.7, DT, **kw),
    "crone-D1.5": lambda **kw: FractionalDerivative(1.5, DT, form="crone", order=4, **kw),
    "oustaloup-I1.2": lambda **kw: FractionalIntegral(1.2, DT, band=(0.02, 50.0), order=2, **kw),
    "gl-short": lambda **kw: FractionalDerivative(0.7, DT, method="gl", memory=50, **kw),
    "gl-full": lambda **kw: FractionalIntegral(0.7, DT, method="gl", **kw),
    "caputo": lambda **kw: CaputoDerivative(0.9, DT, **kw),
    "caputo-identity": lambda **kw: CaputoDerivative(1.0, DT, **kw),
}


def _singles(make, xs, hold=None):
    """Feed each element of xs (T, n, *shape) to its own scalar operator; held samples are skipped."""
    out = np.zeros_like(xs)
    for idx in np.ndindex(xs.shape[1:]):
        op, last = make(), 0.0
        for k in range(xs.shape[0]):
            if hold is None or not hold[(k, *idx)]:
                last = op(xs[(k, *idx)])
            out[(k, *idx)] = last
    return out


@pytest.mark.parametrize("name", list(BATCH_MAKERS))
def test_batch_rows_equal_single_operators(name):
    # Every element of an (n, *shape) operator is an independent copy of the scalar one, through reset_rows (a
    # row's new lower terminal) and hold. Oustaloup is bit for bit (the operations are elementwise and in the same
    # order); the GL sum is taken over the longest history in the batch, zero-padded, whose different SIMD
    # grouping changes the rounding: ~1e-16 of sum |w_j x_j|.
    make = BATCH_MAKERS[name]
    if "gl" in name:
        def check(a, b):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-13)
    else:
        check = np.testing.assert_array_equal
    rng = np.random.default_rng(4)
    steps, cut = 600, 250
    xs = rng.normal(size=(steps, 3, 2))
    hold = rng.random(size=xs.shape) < 0.2
    op = make(shape=(2,))
    op.reset(3)
    ys = np.array([op(xs[k], hold[k]) for k in range(cut)])
    op.reset_rows(np.array([False, True, False]))
    ys2 = np.array([op(xs[k], hold[k]) for k in range(cut, steps)])
    assert ys.shape == (cut, 3, 2)
    whole = _singles(make, xs, hold)
    check(ys, whole[:cut])
    check(ys2[:, [0, 2]], whole[cut:, [0, 2]])
    check(ys2[:, 1], _singles(make, xs[cut:, 1:2], hold[cut:, 1:2])[:, 0])
    op.reset_rows([0, 2])  # integer rows: those rows restart, row 1 does not
    y0 = op(xs[0])
    check(y0[[0, 2]], np.array([[make()(v) for v in row] for row in xs[0, [0, 2]]]))
    assert op.internal_state().shape[:2] == (3, 2) and np.all(np.isfinite(op.internal_state()))


def test_batch_gl_full_memory_grows_with_rows_at_different_ages():
    # The full-memory buffer doubles at 4096 samples; rows reset at different times keep their own lengths.
    rng = np.random.default_rng(5)
    xs = rng.normal(size=(4200, 2))
    op = FractionalDerivative(0.4, DT, method="gl")
    op.reset(2)
    first = np.array([op(xs[k]) for k in range(100)])
    op.reset_rows([1])
    rest = np.array([op(xs[k]) for k in range(100, 4200)])
    y = np.concatenate([first, rest])
    ref0 = FractionalDerivative(0.4, DT, method="gl").process(xs[:, 0])
    ref1 = FractionalDerivative(0.4, DT, method="gl").process(xs[100:, 1])
    np.testing.assert_allclose(y[:, 0], ref0, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(y[100:, 1], ref1, rtol=1e-13, atol=1e-12)


def test_batch_shapes_and_errors():
    op = FractionalIntegral(0.5, DT, shape=(3,))
    assert op(np.ones(3)).shape == (3,)  # n = 1: an unbatched (3,) input is a batch of one
    op.reset(4)
    assert op(np.ones((4, 3))).shape == (4, 3)
    with pytest.raises(ValueError, match="shape"):
        op(np.ones(3))
    with pytest.raises(ValueError, match="batch size"):
        op.reset(0)
    with pytest.raises(ValueError, match="mask"):
        op.reset_rows(np.ones(3, dtype=bool))
    scalar = FractionalDerivative(0.5, DT)
    assert isinstance(scalar(1.0), float) and scalar(np.ones(1)).shape == (1,)
    assert IdentityOperator(shape=(2,))(np.ones(2)).shape == (2,)


def test_copies_are_independent_operators():
    # A deep copy (controllers are copied for per-env policies and row snapshots) continues exactly like the
    # original and shares no state with it.
    import copy
    import pickle

    rng = np.random.default_rng(6)
    xs = rng.normal(size=(300, 2, 3))
    op = FractionalIntegral(0.9, DT, shape=(3,))
    op.reset(2)
    for k in range(100):
        op(xs[k])
    twin, pickled = copy.deepcopy(op), pickle.loads(pickle.dumps(op))
    a = np.array([op(xs[k]) for k in range(100, 300)])
    np.testing.assert_array_equal(np.array([twin(xs[k]) for k in range(100, 300)]), a)
    np.testing.assert_array_equal(np.array([pickled(xs[k]) for k in range(100, 300)]), a)


def test_reset_rows_leaves_returned_outputs_alone():
    op = FractionalIntegral(0.5, DT, shape=(2,))
    op.reset(3)
    y = op(np.ones((3, 2)))
    kept = y.copy()
    op.reset_rows([0, 2])
    np.testing.assert_array_equal(y, kept)
    np.testing.assert_array_equal(op(np.ones((3, 2)), hold=np.ones((3, 2), dtype=bool)), [[0, 0], kept[1], [0, 0]])
