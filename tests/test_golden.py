"""Golden values of QuavWind-v0 (STYLE.md): SMC baselines on the default task at a fixed seed.

If one of these must change (a physics, reward or controller change that alters rollouts), bump the env to
``QuavWind-v1`` and add a Version History line to the env card, so published numbers stay attributable.
rtol = 1e-6 rather than exact equality: bit patterns may differ across numpy/numba versions.

The returns changed once before the v0 release, with the default reward (env card Version History): the
trajectories (x at 2 s) did not, and the earlier returns are still reproduced with ``LEGACY_WEIGHTS``.
"""

import pytest

from quav_gym.reward import LEGACY_WEIGHTS
from tests.helpers import fly

GOLDEN = {  # controller: (return over 2 s, x position at 2 s [m], return under LEGACY_WEIGHTS), seed 10000,
    # measured with numpy 2.4 / numba 0.68
    "st-smc": (102.9356442769877, -0.42879337368547055, 116.49717967376401),
    "fo-st-pid-smc": (142.9313406957641, -0.45281590529974586, 149.98765800489642),
    "ab-abftsmc": (93.1514641472876, -0.5374614304623737, 108.82971782395711),
}


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_default_task(name):
    log = fly(name, "default", seed=10000, episode_s=2.0)
    ret, x_end, _ = GOLDEN[name]
    assert log["return"] == pytest.approx(ret, rel=1e-6)
    assert float(log["pos"][-1][0]) == pytest.approx(x_end, rel=1e-6)


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_default_task_legacy_reward(name):
    log = fly(name, "default", seed=10000, episode_s=2.0, reward_weights=LEGACY_WEIGHTS)
    assert log["return"] == pytest.approx(GOLDEN[name][2], rel=1e-6)
