import numpy as np
import pytest

from quav_gym import scenarios
from quav_gym.params import BOOK_QUAV
from quav_gym.randomize import RandomizationSpec, sample_params

BOOK_IDS = ["ch3-s1", "ch3-s2", "ch3-s3", "ch3-wind-hover", "ch4-s1", "ch4-s1-pulse", "ch4-s2", "ch5-s1",
            "ch5-s2-plus", "ch5-s2-minus", "ch6-s1", "ch6-s2", "ch6-s3", "ch6-s4", "ch6-s5", "ch7-s1", "ch7-s2",
            "ch8-s1", "ch8-s2", "ch8-s2-nominal", "ch8-s3", "ch9-s1", "ch9-s2", "ch9-s3", "ch10-s1", "ch10-s2",
            "ch10-s3"]


@pytest.mark.parametrize("name", [*BOOK_IDS, "default"])
def test_canonical_ids_exist(name):
    sc = scenarios.get(name)
    assert sc.name == name
    ref = sc.reference(0.0)
    assert ref.pos.shape == (3,) and np.all(np.isfinite(ref.pos))
    assert sc.duration > 0


def test_aliases_and_unknown_names():
    assert scenarios.get("ch10-random-gaussian").name == "ch10-s2"
    with pytest.raises(ValueError, match="Did you mean"):
        scenarios.get("ch6-s9")


def test_factories_give_fresh_objects():
    assert scenarios.get("default") is not scenarios.get("default")


def test_sample_params_ranges_and_determinism():
    spec = RandomizationSpec()
    draws = [sample_params(BOOK_QUAV, spec, np.random.default_rng(s)) for s in range(50)]
    ms = np.array([d.m for d in draws])
    assert np.all((ms >= 0.7 * 0.486) & (ms <= 1.3 * 0.486))
    assert ms.std() > 0.05 * 0.486
    assert len({d.ixx for d in draws}) == 50 and len({d.k_trans[1] for d in draws}) == 50
    assert sample_params(BOOK_QUAV, spec, np.random.default_rng(3)) == sample_params(BOOK_QUAV, spec,
                                                                                     np.random.default_rng(3))
    with pytest.raises(ValueError):
        RandomizationSpec({"m": 1.5})
