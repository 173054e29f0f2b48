"""Golden values of QuavWind-v0 (STYLE.md): SMC baselines on the default task at a fixed seed.

If one of these must change (a physics, reward or controller change that alters rollouts), bump the env to
``QuavWind-v1`` and add a Version History line to the env card, so published numbers stay attributable.
rtol = 1e-6 rather than exact equality: bit patterns may differ across numpy/numba versions.
"""

import pytest

from tests.helpers import fly

# controller: (return over 2 s, x position at 2 s [m]), seed 10000, measured with numpy 2.4 / numba 0.68.
# Re-measured when the default task's turbulence became "mil" (W20 = the episode's mean wind instead of
# moderate's 15.43 m/s; a Version History entry of the unreleased v0): same seed, same draws, calmer gusts,
# so every return rose (st-smc 116.50 -> 144.62, fo-st-pid-smc 149.99 -> 163.37, ab-abftsmc 108.83 -> 117.80).
GOLDEN = {
    "st-smc": (144.6219430927343, -0.4165589361100883),
    "fo-st-pid-smc": (163.3735164885467, -0.4222584535333883),
    "ab-abftsmc": (117.79579893696189, -0.5512695516649921),
}


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_default_task(name):
    log = fly(name, "default", seed=10000, episode_s=2.0)
    ret, x_end = GOLDEN[name]
    assert log["return"] == pytest.approx(ret, rel=1e-6)
    assert float(log["pos"][-1][0]) == pytest.approx(x_end, rel=1e-6)
