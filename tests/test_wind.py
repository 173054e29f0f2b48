"""Tests of quav_gym.wind: MIL-F-8785C scales, Dryden statistics, determinism, gusts, shear, validation, and the
``"mil"`` setting of the default task (W20 from each episode's mean wind)."""

from __future__ import annotations

import itertools
import math
import pickle

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch

from quav_gym import scenarios
from quav_gym.engine import Engine
from quav_gym.env import QuavWindEnv, settings_from_kwargs
from quav_gym.wind import (
    CHUNK,
    SEVERITY_W20,
    TURBULENCE_NAMES,
    W20_HEIGHT,
    DrydenTurbulence,
    Gust,
    WindField,
    dryden_filters,
    dryden_scales,
    episode_w20,
    turbulence_setting,
    w20_of,
)

# Example of docs/model.md#dryden-turbulence: light turbulence at 5 m, V = 5 m/s.
W20, H, V = 7.72, 5.0, 5.0
POS = np.array([0.3, -0.2, 5.0])

# Long runs for the statistics. The slowest process is u with tau_u = L_u / V = 7.31 s. Over T = 4000 s:
# * std: the variance estimate of an exponentially correlated process has relative std sqrt(2 tau / T) = 6 %,
#   so the std of u is good to ~3 % (v and w, with shorter correlation, better), and +-10 % is ~3.3 sigma.
# * PSD: a band of width B averaged over T has relative std ~ 1/sqrt(T B); the lowest band (0.05-0.158 Hz)
#   gives 1/sqrt(4000 * 0.108) = 4.8 % (a seed sweep measured 4-7 %), so +-20 % is ~3-4 sigma.
# * autocorrelation at lag tau: Bartlett's formula for a Gauss-Markov process gives
#   var(rho_hat) = (tau / T)(1 - 3 e^-2) -> standard error 0.033; the tolerance 0.1 is 3 standard errors.
T_LONG = 4000.0
BAND_EDGES = np.geomspace(0.05, 5.0, 5)  # Hz, four log-spaced bands (a factor sqrt(10) each)


# --------------------------------------------------------------------------- scales and severities
def test_spec_example_scales():
    sigma, length = dryden_scales(H, W20)
    np.testing.assert_allclose(length, [36.57, 36.57, 5.0], atol=0.005)
    np.testing.assert_allclose(sigma, [1.499, 1.499, 0.772], atol=0.0005)
    turb = DrydenTurbulence(W20, H, V, 0.001)
    np.testing.assert_array_equal(turb.sigma, sigma)
    np.testing.assert_array_equal(turb.length, length)
    np.testing.assert_allclose(turb.tau, length / V)


def test_scales_units_and_clamp():
    # 100 ft = 30.48 m: L_w = h, and the formulas in feet converted back to metres.
    sigma, length = dryden_scales(30.48, 10.0)
    base = 0.177 + 0.000823 * 100.0
    np.testing.assert_allclose(length, [100 / base**1.2 * 0.3048] * 2 + [30.48], rtol=1e-12)
    np.testing.assert_allclose(sigma, [1.0 / base**0.4] * 2 + [1.0], rtol=1e-12)
    # below 10 ft (3.048 m) the scales are those of 10 ft
    for h in (0.0, 1.0, 3.0):
        np.testing.assert_array_equal(dryden_scales(h, W20)[1], dryden_scales(3.048, W20)[1])
    assert dryden_scales(3.048, W20)[1][2] == pytest.approx(3.048)
    # sigma scales linearly with W20; sigma_w = 0.1 W20 at any height
    assert dryden_scales(H, 2 * W20)[0] == pytest.approx(2 * dryden_scales(H, W20)[0])
    assert dryden_scales(100.0, 15.43)[0][2] == pytest.approx(1.543)


def test_w20_of():
    assert SEVERITY_W20 == {"light": 7.72, "moderate": 15.43, "severe": 23.15}
    assert w20_of("moderate") == 15.43
    assert w20_of(" Severe ") == 23.15
    assert w20_of(3.5) == 3.5
    assert w20_of(0) == 0.0
    with pytest.raises(ValueError, match="moderate"):
        w20_of("moderat")
    with pytest.raises(ValueError, match="turbulence"):
        w20_of("hurricane")
    with pytest.raises(ValueError, match="turbulence"):
        w20_of(-1.0)


# --------------------------------------------------------------------------- analytic filter properties
@pytest.mark.parametrize("airspeed", [1.0, 5.0, 12.0])
def test_psd_integrates_to_variance(airspeed):
    turb = DrydenTurbulence(W20, H, airspeed, 0.001)
    for axis in range(3):
        var, _ = quad(lambda f, a=axis: turb.psd(np.array([f]))[0, a], 0.0, np.inf, limit=200)
        assert var == pytest.approx(turb.sigma[axis] ** 2, rel=1e-6)


@pytest.mark.parametrize("dt", [0.001, 0.005, 0.01])
def test_discrete_stationary_std_is_sigma(dt):
    # The 1/sqrt(dt) noise scaling makes the exact stationary std of the discrete filters equal sigma up to
    # O((dt / tau)^2), independent of the step.
    turb = DrydenTurbulence(W20, H, V, dt)
    np.testing.assert_allclose(turb.stationary_std(), turb.sigma, rtol=1e-4)


def test_first_seconds_are_stationary():
    # The initial state is drawn from the stationary covariance: across many short realisations the std of
    # the first sample equals sigma (not 0 as with a zero initial state).
    first = []
    for seed in range(400):
        turb = DrydenTurbulence(W20, H, V, 0.005)
        turb.reset(np.random.default_rng(seed))
        first.append(turb.sample(1)[0])
    std = np.std(first, axis=0)
    # 400 draws: the std estimate has relative standard error 1/sqrt(800) = 3.5 %; allow 15 %.
    np.testing.assert_allclose(std, turb.sigma, rtol=0.15)


# --------------------------------------------------------------------------- long-run statistics
@pytest.fixture(scope="module", params=[0.001, 0.005], ids=["dt1ms", "dt5ms"])
def long_run(request):
    dt = request.param
    turb = DrydenTurbulence(W20, H, V, dt)
    turb.reset(np.random.default_rng(20240611))
    return turb, turb.sample(round(T_LONG / dt))


def test_realised_std(long_run):
    turb, x = long_run
    ratio = x.std(axis=0) / turb.sigma
    print(f"dt={turb.dt}: std / sigma (u, v, w) = {np.round(ratio, 4)}")
    np.testing.assert_allclose(ratio, 1.0, atol=0.10)
    assert np.all(np.abs(x.mean(axis=0)) < 0.1 * turb.sigma)


def test_psd_matches_analytic(long_run):
    turb, x = long_run
    fs = 1.0 / turb.dt
    nperseg = int(2 ** math.ceil(math.log2(100.0 * fs)))  # >= 100 s segments: 0.01 Hz resolution or finer
    f, pxx = welch(x, fs=fs, nperseg=nperseg, axis=0)
    g = turb.psd(f)
    ratios = []
    for lo, hi in itertools.pairwise(BAND_EDGES):
        band = (f >= lo) & (f < hi)
        assert band.sum() >= 5
        ratios.append(pxx[band].mean(axis=0) / g[band].mean(axis=0))
    ratios = np.array(ratios)
    print(f"dt={turb.dt}: band PSD ratio (rows: bands {np.round(BAND_EDGES, 3)} Hz, cols u v w)\n"
          f"{np.round(ratios, 3)}")
    np.testing.assert_allclose(ratios, 1.0, atol=0.20)


def test_autocorrelation_at_tau(long_run):
    turb, x = long_run
    u = x[:, 0] - x[:, 0].mean()
    lag = round(turb.length[0] / turb.airspeed / turb.dt)
    rho = np.mean(u[:-lag] * u[lag:]) / np.mean(u * u)
    print(f"dt={turb.dt}: rho_u(L_u / V) = {rho:.4f} (e^-1 = {math.exp(-1):.4f})")
    assert rho == pytest.approx(math.exp(-1.0), abs=0.1)


# --------------------------------------------------------------------------- WindField
def test_zero_turbulence_is_exactly_mean():
    for turbulence in (None, 0.0):
        wind = WindField(mean_speed=4.0, direction=0.7, turbulence=turbulence)
        wind.reset(np.random.default_rng(0), 0.001)
        mean = 4.0 * np.array([math.cos(0.7), math.sin(0.7), 0.0])
        block = wind.sample(0.0, 5000, POS)
        assert block.shape == (5000, 3)
        assert np.all(block == mean)
        assert np.all(wind(12.345, POS) == mean)
        assert np.all(wind.mean_vector(POS) == mean)
        assert wind.turbulence is None
    # with gusts but no turbulence: mean + gust exactly
    gust = Gust(1.0, 2.0, (1.0, -2.0, 0.5))
    wind = WindField(mean_speed=4.0, direction=0.7, gusts=(gust,))
    wind.reset(np.random.default_rng(0), 0.01)
    t = np.arange(400) * 0.01
    np.testing.assert_allclose(wind.sample(0.0, 400, POS), mean + gust.profile(t), rtol=0, atol=1e-15)


def test_static_wind_needs_no_reset():
    wind = WindField(mean_speed=3.0, direction=math.pi)
    np.testing.assert_allclose(wind(1.0, POS), [-3.0, 0.0, 0.0], atol=1e-15)
    turb = WindField(mean_speed=3.0, turbulence="light")
    with pytest.raises(RuntimeError, match="reset"):
        turb(0.0, POS)
    with pytest.raises(RuntimeError, match="reset"):
        DrydenTurbulence(W20, H, V, 0.01).sample(3)


def test_mean_direction_and_frame():
    for direction, expect in [(0.0, (5, 0, 0)), (math.pi / 2, (0, 5, 0)), (math.pi, (-5, 0, 0)),
                              (-math.pi / 2, (0, -5, 0))]:
        wind = WindField(mean_speed=5.0, direction=direction)
        np.testing.assert_allclose(wind.mean_vector(POS), expect, atol=1e-12)
        np.testing.assert_allclose(wind.frame[:, 0], np.array(expect) / 5.0, atol=1e-12)  # e_wind
        np.testing.assert_allclose(wind.frame[:, 1], np.cross([0, 0, 1], wind.frame[:, 0]), atol=1e-12)
        np.testing.assert_allclose(wind.frame[:, 2], [0, 0, 1])
    np.testing.assert_array_equal(WindField(mean_speed=0.0, direction=1.0).frame, np.eye(3))


def test_turbulence_rotated_into_wind_frame():
    # The E-frame turbulence is R_w (u, v, w) of the same Dryden realisation, with V = max(mean, 1).
    dt, n = 0.002, 3 * CHUNK + 17
    for mean, direction in [(5.0, 2.0), (0.4, 1.0)]:
        wind = WindField(mean_speed=mean, direction=direction, turbulence="moderate", altitude=H)
        wind.reset(np.random.default_rng(7), dt)
        assert wind.turbulence is not None
        assert wind.turbulence.airspeed == max(mean, 1.0)
        ref = DrydenTurbulence(SEVERITY_W20["moderate"], H, max(mean, 1.0), dt)
        ref.reset(np.random.default_rng(7))
        expected = ref.sample(n) @ wind.frame.T + wind.mean_vector(POS)
        np.testing.assert_allclose(wind.sample(0.0, n, POS), expected, rtol=0, atol=1e-12)
    # along-wind component of the realised field carries sigma_u: toward +y, E-frame y is u.
    wind = WindField(mean_speed=5.0, direction=math.pi / 2, turbulence=W20, altitude=H)
    wind.reset(np.random.default_rng(3), 0.01)
    dev = wind.sample(0.0, 100_000, POS) - wind.mean_vector(POS)
    sigma = wind.turbulence.sigma
    np.testing.assert_allclose(dev.std(axis=0), [sigma[1], sigma[0], sigma[2]], rtol=0.15)


def test_same_seed_same_samples_different_seed_different():
    def run(seed):
        wind = WindField(mean_speed=4.0, direction=0.3, turbulence="moderate")
        wind.reset(np.random.default_rng(seed), 0.001)
        return wind.sample(0.0, 5000, POS)

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.allclose(run(1), run(2))
    # a new reset with a new generator starts a new realisation
    wind = WindField(mean_speed=4.0, direction=0.3, turbulence="moderate")
    wind.reset(np.random.default_rng(1), 0.001)
    first = wind.sample(0.0, 100, POS)
    wind.reset(np.random.default_rng(1), 0.001)
    np.testing.assert_array_equal(wind.sample(0.0, 100, POS), first)


def test_chunk_invariance():
    dt = 0.001
    n_total = 2 * CHUNK + 3333
    gusts = (Gust(0.5, 1.5, (2.0, 0.0, -1.0)), {"t_start": 4.0, "duration": 2.0, "amplitude": (0, 1, 0)})

    def make():
        wind = WindField(mean_speed=6.0, direction=-1.1, turbulence="severe", altitude=8.0, gusts=gusts,
                         shear_exponent=0.2, shear_ref=5.0)
        wind.reset(np.random.default_rng(42), dt)
        return wind

    whole = make().sample(0.0, n_total, POS)
    # random-sized blocks at t0 = k dt
    wind, rng, k, parts = make(), np.random.default_rng(0), 0, []
    while k < n_total:
        m = min(int(rng.integers(1, 12)), n_total - k)
        parts.append(wind.sample(k * dt, m, POS))
        k += m
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    # per-step calls with accumulated float time (t += dt), as a simulator loop would do
    wind, t, rows = make(), 0.0, []
    for _ in range(n_total):
        rows.append(wind(t, POS))
        t += dt
    np.testing.assert_array_equal(np.array(rows), whole)
    # going back in time returns the stored samples
    np.testing.assert_array_equal(wind.sample(100 * dt, 10, POS), whole[100:110])
    # DrydenTurbulence itself: the split of sample(n) calls does not matter
    a = DrydenTurbulence(W20, H, V, dt)
    a.reset(np.random.default_rng(5))
    b = DrydenTurbulence(W20, H, V, dt)
    b.reset(np.random.default_rng(5))
    ref = a.sample(3 * CHUNK + 10)
    got = np.concatenate([b.sample(m) for m in (1, 0, 4095, 5000, 7, 3 * CHUNK + 10 - 9103)])
    np.testing.assert_array_equal(got, ref)


def test_pickle_mid_episode():
    wind = WindField(mean_speed=5.0, direction=0.2, turbulence="light", gusts=(Gust(1.0, 1.0, (1, 1, 1)),))
    restored = pickle.loads(pickle.dumps(wind))  # before reset
    assert restored.w20 == wind.w20 and restored.gusts == wind.gusts
    wind.reset(np.random.default_rng(9), 0.005)
    wind.sample(0.0, CHUNK + 5, POS)
    clone = pickle.loads(pickle.dumps(wind))
    np.testing.assert_array_equal(clone.sample(0.0, 4 * CHUNK, POS), wind.sample(0.0, 4 * CHUNK, POS))


def test_gust_shape():
    amp = np.array([3.0, -1.0, 0.5])
    gust = Gust(t_start=1.0, duration=2.0, amplitude=(3.0, -1.0, 0.5))
    np.testing.assert_allclose(gust(2.0), amp, atol=1e-15)  # peak A at mid-gust
    np.testing.assert_allclose(gust(1.5), amp / 2, atol=1e-12)
    np.testing.assert_allclose(gust(1.25), amp / 2 * (1 - math.cos(math.pi / 4)), atol=1e-12)
    for t in (0.0, 0.999, 1.0, 3.0, 3.001, 10.0):
        np.testing.assert_allclose(gust(t), 0.0, atol=1e-15)
    t = np.linspace(1.0, 3.0, 201)
    prof = gust.profile(t)
    np.testing.assert_allclose(prof, prof[::-1], atol=1e-12)  # symmetric about mid-gust
    assert np.all(np.abs(prof) <= np.abs(amp) + 1e-15)
    # through the wind field, on the dt grid
    wind = WindField(mean_speed=2.0, gusts=(gust,))
    wind.reset(np.random.default_rng(0), 0.001)
    block = wind.sample(0.0, 4000, POS)
    np.testing.assert_allclose(block[2000], np.array([2.0, 0.0, 0.0]) + amp, atol=1e-12)
    np.testing.assert_array_equal(block[:1000], np.tile([2.0, 0.0, 0.0], (1000, 1)))
    np.testing.assert_array_equal(block[3001:], np.tile([2.0, 0.0, 0.0], (999, 1)))
    np.testing.assert_allclose(wind(2.0, POS), [5.0, -1.0, 0.5], atol=1e-12)


def test_shear_law():
    wind = WindField(mean_speed=4.0, direction=0.0, shear_exponent=0.25, shear_ref=5.0)
    for z, factor in [(5.0, 1.0), (10.0, 2**0.25), (1.25, 0.25**0.25), (0.0, (0.1 / 5) ** 0.25),
                      (-3.0, (0.1 / 5) ** 0.25)]:
        np.testing.assert_allclose(wind.mean_vector([1.0, 2.0, z]), [4.0 * factor, 0, 0], rtol=1e-12)
        np.testing.assert_allclose(wind(0.0, np.array([0.0, 0.0, z])), [4.0 * factor, 0, 0], rtol=1e-12)
    # turbulence is not sheared: the deviation from the local mean is the same at every height
    wind = WindField(mean_speed=4.0, turbulence="light", shear_exponent=0.25)
    wind.reset(np.random.default_rng(0), 0.01)
    lo = wind.sample(0.0, 50, [0, 0, 1.0]) - wind.mean_vector([0, 0, 1.0])
    hi = wind.sample(0.0, 50, [0, 0, 20.0]) - wind.mean_vector([0, 0, 20.0])
    np.testing.assert_allclose(lo, hi, atol=1e-12)
    # exponent 0: no height dependence at all
    flat = WindField(mean_speed=4.0)
    assert np.all(flat.mean_vector([0, 0, 0.0]) == flat.mean_vector([0, 0, 100.0]))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mean_speed": -1.0}, "mean_speed"),
        ({"mean_speed": float("nan")}, "mean_speed"),
        ({"turbulence": "sever"}, "severe"),
        ({"turbulence": -2.0}, "turbulence"),
        ({"altitude": -1.0}, "altitude"),
        ({"shear_exponent": -0.1}, "shear_exponent"),
        ({"shear_ref": 0.0}, "shear_ref"),
        ({"gusts": ({"t_start": 1.0, "duration": 0.0, "amplitude": (1, 0, 0)},)}, "duration"),
        ({"gusts": (Gust(1.0, 1.0, (1, 0, 0)), {"t_start": 1.0, "duration": 1.0, "amplitude": (1, 0)})},
         "amplitude"),
    ],
)
def test_bad_wind_field_inputs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        WindField(**kwargs)


def test_bad_runtime_inputs():
    wind = WindField(mean_speed=1.0, turbulence="light")
    for dt in (0.0, -0.001, float("inf")):
        with pytest.raises(ValueError, match="dt"):
            wind.reset(np.random.default_rng(0), dt)
    wind.reset(np.random.default_rng(0), 0.01)
    with pytest.raises(ValueError, match="t must be"):
        wind(-0.5, POS)
    with pytest.raises(ValueError, match="n must be"):
        wind.sample(0.0, -1, POS)
    assert wind.sample(0.0, 0, POS).shape == (0, 3)
    with pytest.raises(ValueError, match="dt"):
        DrydenTurbulence(W20, H, V, 0.0)
    with pytest.raises(ValueError, match="airspeed"):
        DrydenTurbulence(W20, H, 0.0, 0.01)
    with pytest.raises(ValueError, match="w20"):
        DrydenTurbulence(-1.0, H, V, 0.01)
    with pytest.raises(ValueError, match="rng"):
        DrydenTurbulence(W20, H, V, 0.01).reset(np.random.RandomState(0))


# --------------------------------------------------------------------------- "mil": turbulence of the mean wind
def _mil_sigma(w20, h_m):
    """MIL-F-8785C low-altitude intensities written out here (h in ft), independent of quav_gym.wind."""
    h = max(h_m / 0.3048, 10.0)
    sigma_w = 0.1 * w20
    return np.array([sigma_w / (0.177 + 0.000823 * h) ** 0.4] * 2 + [sigma_w])


def _mil_lengths(h_m):
    h = max(h_m / 0.3048, 10.0)
    return np.array([h / (0.177 + 0.000823 * h) ** 1.2] * 2 + [h]) * 0.3048


def _dryden_psd(f, sigma, length, airspeed):
    """One-sided Dryden PSD [(m/s)^2/Hz] of the MIL-F-8785C filters (u first order, v and w second order)."""
    tau = length / airspeed
    x = (2.0 * np.pi * f[:, None] * tau[None, :]) ** 2
    out = 2.0 * sigma**2 * tau * (1.0 + 3.0 * x) / (1.0 + x) ** 2
    out[:, 0] = 4.0 * sigma[0] ** 2 * tau[0] / (1.0 + x[:, 0])
    return out


@pytest.mark.parametrize(("value", "expected"), [
    ("mil", "mil"), (" MIL ", "mil"), ("Moderate", "moderate"), ("light", "light"), ("severe", "severe"),
    ("none", None), ("NONE", None), (3, 3.0), (0.0, 0.0), (np.float32(2.5), 2.5), (np.int64(7), 7.0),
    (np.float64(15.43), 15.43),
])
def test_turbulence_setting_accepts(value, expected):
    got = turbulence_setting(value)
    assert got == expected and type(got) is type(expected)


@pytest.mark.parametrize("value", ["moderat", "off", "", "hurricane", True, np.bool_(False), None, -0.5,
                                   float("nan"), float("inf"), np.float64(-1.0), [3.0], {"w20": 3.0}, 1 + 2j])
def test_turbulence_setting_rejects(value):
    with pytest.raises(ValueError, match=r"turbulence") as exc:
        turbulence_setting(value)
    msg = str(exc.value)
    assert all(name in msg for name in ("'mil'", "'light'", "'moderate'", "'severe'", "'none'", "W20"))


def test_mil_w20_is_the_mean_wind_at_20_ft():
    assert TURBULENCE_NAMES == ("mil", "light", "moderate", "severe", "none")
    assert W20_HEIGHT == pytest.approx(6.096)
    # no shear: W20 is the mean speed itself; fixed settings keep their W20; none is 0
    assert episode_w20("mil", 4.2) == 4.2
    assert episode_w20("moderate", 4.2) == 15.43 and episode_w20(3.0, 4.2) == 3.0
    assert episode_w20(None, 4.2) == 0.0 and episode_w20("none", 4.2) == 0.0
    # shear on: the mean wind at 20 ft through the same power law the field uses
    wind = WindField(mean_speed=4.0, direction=0.3, turbulence="mil", shear_exponent=0.2, shear_ref=5.0)
    assert wind.w20 == pytest.approx(4.0 * (6.096 / 5.0) ** 0.2, rel=1e-15)
    assert wind.w20 == pytest.approx(np.linalg.norm(wind.mean_vector([0.0, 0.0, 6.096])), rel=1e-15)
    with pytest.raises(ValueError, match="no fixed W20"):
        w20_of("mil")


@pytest.mark.parametrize("mean", [0.0, 0.6, 3.0, 4.5, 6.0])
def test_mil_field_intensities_and_summary(mean):
    wind = WindField(mean_speed=mean, direction=1.0, turbulence="mil", altitude=H)
    assert wind.setting == "mil" and wind.w20 == mean
    np.testing.assert_allclose(wind.sigma, _mil_sigma(mean, H), rtol=1e-12)
    np.testing.assert_allclose(wind.length, _mil_lengths(H), rtol=1e-12)
    # the one formula: a fixed W20 equal to the mean gives the same field
    fixed = WindField(mean_speed=mean, direction=1.0, turbulence=mean, altitude=H)
    np.testing.assert_array_equal(wind.sigma, fixed.sigma)
    summary = wind.turbulence_summary()
    assert summary == {"setting": "mil", "w20": mean, "sigma": wind.sigma.tolist(), "length": wind.length.tolist(),
                       "airspeed": max(mean, 1.0)}
    wind.reset(np.random.default_rng(0), 0.01)
    assert (wind.turbulence is None) == (mean == 0.0)  # calm air has no turbulence under "mil"
    assert WindField(mean_speed=mean).turbulence_summary()["setting"] == "none"


def test_batched_filters_take_one_sigma_per_row():
    sig = np.stack([_mil_sigma(w, H) for w in (3.0, 4.5, 6.0)])
    length = _mil_lengths(H)
    v = np.array([3.0, 4.5, 6.0])
    batched = dryden_filters(sig, length, v, 0.001)
    for j in range(3):
        one = dryden_filters(sig[j], length, v[j:j + 1], 0.001)
        for a, b in zip(batched, one, strict=True):
            np.testing.assert_array_equal(a[j], b[0])


def _default_engine(seeds):
    cfg = settings_from_kwargs().config  # the default task, as gym.make("QuavWind-v0") builds it
    eng = Engine(cfg, len(seeds))
    eng.reset(list(range(len(seeds))), [np.random.default_rng(s) for s in seeds])
    return cfg, eng


def test_default_task_turbulence_follows_each_episodes_mean_wind():
    assert scenarios.get("default").wind.turbulence == "mil"
    cfg, eng = _default_engine([0, 1, 2, 3, 4])
    means = np.array([w.mean_speed for w in eng.winds])
    assert np.all((means >= 3.0) & (means <= 6.0)) and means.std() > 0.3
    for b, wind in enumerate(eng.winds):
        assert wind.w20 == wind.mean_speed  # no shear in the default task
        np.testing.assert_allclose(wind.sigma, _mil_sigma(wind.mean_speed, 5.0), rtol=1e-12)
        # the engine's per-vehicle discretisation is the field's own filter at sim_dt
        ref = DrydenTurbulence(wind.w20, wind.altitude, wind.airspeed, cfg.sim_dt)
        for got, want in zip((eng._ad[b], eng._bd[b], eng._c[b]), ref.filters, strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-14, atol=0)
    # the single env reports the same numbers at reset
    env = QuavWindEnv()
    _, info = env.reset(seed=3)
    assert info["turbulence"] == eng.winds[3].turbulence_summary()
    assert info["turbulence"]["w20"] == pytest.approx(np.linalg.norm(info["wind_mean"]), rel=1e-15)


# Long series of the default task's turbulence at three drawn winds. dt = 10 ms (the filters are exact at any
# dt, test_discrete_stationary_std_is_sigma) lets T = 20 000 s run in about a second per wind. The slowest
# process is u at the lowest wind (tau_u = L_u / V ~ 12 s at 3 m/s): the variance estimate has relative std
# sqrt(2 tau / T) = 3.5 %, so the std is good to ~1.8 % and 10 % is more than 5 standard errors. PSD: the
# lowest band (0.01-0.047 Hz) averaged over T has relative std 1 / sqrt(T B) = 3.7 %, and 1 dB (-21 %/+26 %)
# is more than 5 of them.
MIL_T, MIL_DT = 20_000.0, 0.01
MIL_BANDS = np.geomspace(0.01, 5.0, 5)  # Hz


def test_mil_dryden_statistics_match_mil_f_8785c():
    _, eng = _default_engine([0, 1, 2])
    fields = eng.winds
    print("drawn mean winds [m/s]:", [round(w.mean_speed, 3) for w in fields])
    # the batched discretisation with one sigma per row, as the engine runs it at reset
    f = dryden_filters(np.stack([w.sigma for w in fields]), np.stack([w.length for w in fields]),
                       [w.airspeed for w in fields], MIL_DT)
    for j, wind in enumerate(fields):
        turb = wind.turbulence_filter(np.random.default_rng(1000 + j), MIL_DT)
        assert turb is not None
        np.testing.assert_allclose(turb.filters[0], f.ad[j], rtol=1e-14, atol=0)
        np.testing.assert_allclose(turb.filters[1], f.bd[j], rtol=1e-14, atol=0)
        np.testing.assert_allclose(turb.filters[2], f.c[j], rtol=1e-14, atol=0)
        x = turb.sample(round(MIL_T / MIL_DT))
        sigma = _mil_sigma(wind.mean_speed, wind.altitude)
        ratio = x.std(axis=0) / sigma
        freq, pxx = welch(x, fs=1.0 / MIL_DT, nperseg=2**17, axis=0)  # 1311 s segments
        g = _dryden_psd(freq, sigma, _mil_lengths(wind.altitude), wind.airspeed)
        db = []
        for lo, hi in itertools.pairwise(MIL_BANDS):
            band = (freq >= lo) & (freq < hi)
            assert band.sum() >= 10
            db.append(10.0 * np.log10(pxx[band].mean(axis=0) / g[band].mean(axis=0)))
        db = np.array(db)
        print(f"W = {wind.mean_speed:.3f} m/s: std / sigma (u, v, w) = {np.round(ratio, 4)}; band PSD error [dB] "
              f"(rows: bands from {np.round(MIL_BANDS, 3)} Hz)\n{np.round(db, 3)}")
        np.testing.assert_allclose(ratio, 1.0, atol=0.10)
        assert np.abs(db).max() < 1.0


def test_mil_intensities_depend_only_on_the_vehicles_own_draws():
    # A vehicle's W20, sigma and discrete filters are the same alone or in any batch (bit for bit), and a reset
    # option of the mean wind moves its turbulence with it.
    _, batch = _default_engine([5, 6, 7, 8])
    _, alone = _default_engine([7])
    assert batch.winds[2].turbulence_summary() == alone.winds[0].turbulence_summary()
    for a, b in ((batch._ad, alone._ad), (batch._bd, alone._bd), (batch._c, alone._c), (batch._xf, alone._xf)):
        np.testing.assert_array_equal(a[2], b[0])
    alone.reset([0], [np.random.default_rng(7)], {"wind_mean": 2.0})
    assert alone.winds[0].w20 == 2.0
    np.testing.assert_allclose(alone.winds[0].sigma, _mil_sigma(2.0, 5.0), rtol=1e-12)
