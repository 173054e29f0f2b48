"""Golden values of QuavWind-v0 (STYLE.md): SMC baselines on the default task at a fixed seed.

If one of these must change (a physics, reward or controller change that alters rollouts), bump the env to
``QuavWind-v1`` and add a Version History line to the env card, so published numbers stay attributable.
rtol = 1e-6 rather than exact equality: bit patterns may differ across numpy/numba versions.

The values changed twice before the v0 release (env card Version History): with the default turbulence
("mil"; trajectories and returns) and with the default reward (returns only: the trajectories did not change,
and the earlier reward is still reproduced with ``LEGACY_WEIGHTS``).
"""

import pytest

from quav_gym.reward import LEGACY_WEIGHTS
from tests.helpers import fly

#: The gain set the values were measured with, pinned: ControllerPolicy's default on the realistic preset is the
#: tuned set when its file exists (docs/controllers.md#tuning), and committing a tuned file must not move the
#: env's golden values.
GAINS = {"gains": "realistic"}

# controller: (return over 2 s, x position at 2 s [m], return under LEGACY_WEIGHTS), seed 10000, measured with
# numpy 2.4 / numba 0.68. Re-measured twice before the v0 release (env card Version History): the default
# turbulence became "mil" (calmer gusts: x at 2 s and both returns changed) and the default reward became the
# bounded proximity reward (returns only; LEGACY_WEIGHTS reproduces the returns of the earlier reward).
GOLDEN = {
    "st-smc": (132.87704280380194, -0.4165589361100883, 144.6219430927343),
    "fo-st-pid-smc": (155.70911474271506, -0.4222584535333883, 163.3735164885467),
    "ab-abftsmc": (98.09725314846028, -0.5512695516649921, 117.79579893696189),
}


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_default_task(name):
    log = fly(name, "default", seed=10000, episode_s=2.0, controller_kwargs=GAINS)
    ret, x_end, _ = GOLDEN[name]
    assert log["return"] == pytest.approx(ret, rel=1e-6)
    assert float(log["pos"][-1][0]) == pytest.approx(x_end, rel=1e-6)


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_default_task_legacy_reward(name):
    log = fly(name, "default", seed=10000, episode_s=2.0, reward_weights=LEGACY_WEIGHTS, controller_kwargs=GAINS)
    assert log["return"] == pytest.approx(GOLDEN[name][2], rel=1e-6)
