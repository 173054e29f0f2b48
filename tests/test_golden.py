"""Golden values of QuavWind-v0 (STYLE.md): SMC baselines on the default task at a fixed seed.

If one of these must change (a physics, reward or controller change that alters rollouts), bump the env to
``QuavWind-v1`` and add a Version History line to the env card, so published numbers stay attributable.
rtol = 1e-6 rather than exact equality: bit patterns may differ across numpy/numba versions.
"""

import pytest

from tests.helpers import fly

GOLDEN = {  # controller: (return over 2 s, x position at 2 s [m]), seed 10000, measured with numpy 2.4 / numba 0.68
    "st-smc": (116.49717967376401, -0.42879337368547055),
    "fo-st-pid-smc": (149.98765800489642, -0.45281590529974586),
    "ab-abftsmc": (108.82971782395711, -0.5374614304623737),
}


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_default_task(name):
    log = fly(name, "default", seed=10000, episode_s=2.0)
    ret, x_end = GOLDEN[name]
    assert log["return"] == pytest.approx(ret, rel=1e-6)
    assert float(log["pos"][-1][0]) == pytest.approx(x_end, rel=1e-6)
