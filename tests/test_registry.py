"""Conventions every registry controller must follow.

See docs/controllers.md#registry-ids, docs/controllers.md#controller-interface.
"""

import numpy as np
import pytest

import baselines
from baselines.base import Controller
from quav_gym.dynamics import State
from quav_gym.params import BOOK_QUAV, REALISTIC_QUAV
from quav_gym.reference import RefPoint

REGISTRY_IDS = {"ismc", "st-pid-ismc", "nsmc", "mstftsmc", "st-smc", "b-itsmc", "agnsmc", "ab-abftsmc", "smc", "b-smc",
              "ib-smc", "smc2", "ranftsmc", "nftsmc", "fl", "gtvsmc", "ragtvsmc", "fo-st-pid-smc", "fogsmc",
              "afonftsmc", "fo-bsmc", "nlimc"}


def test_registry_is_exactly_the_documented_list():
    assert set(baselines.names()) == REGISTRY_IDS


def _state(k):
    return State(pos=np.array([0.1 * np.sin(k), -0.05, 5.0 + 0.02 * k]), vel=np.array([0.01, 0.0, -0.01]),
                 euler=np.array([0.02, -0.01, 0.05]), euler_rate=np.zeros(3), body_rate=np.zeros(3),
                 rotor_speeds=np.full(4, 199.85))


REF = RefPoint(pos=np.array([0.0, 0.0, 5.0]), vel=np.zeros(3), acc=np.zeros(3), yaw=0.0)


@pytest.mark.parametrize("name", sorted(REGISTRY_IDS))
@pytest.mark.parametrize("params", [BOOK_QUAV, REALISTIC_QUAV], ids=["book", "realistic"])
def test_controller_contract(name, params):
    gains = "realistic" if not params.ideal_actuators else "book"
    ctrl = baselines.make(name, params, 0.01, gains=gains)
    assert isinstance(ctrl, Controller) and ctrl.name == name

    def run():
        ctrl.reset(params, 0.01)
        out, mem = [], []
        for k in range(20):
            u = ctrl(0.01 * k, _state(k), REF)
            assert u.shape == (4,) and np.all(np.isfinite(u))
            out.append(u)
            mem.append(ctrl.internal_state())
        return np.array(out), mem

    u1, m1 = run()
    u2, m2 = run()
    assert np.array_equal(u1, u2)  # reset() clears every internal state
    assert len({m.shape for m in m1}) == 1 and all(np.all(np.isfinite(m)) for m in m1)
    d = ctrl.diagnostics
    assert np.asarray(d["att_ref"]).shape[0] >= 3 and np.asarray(d["att_ref_raw"]).shape[0] >= 3
    assert 0.3 * params.m * params.g < u1[0, 0] < 3.0 * params.m * params.g  # near hover, thrust near m g


def test_make_errors():
    with pytest.raises(ValueError, match="Did you mean"):
        baselines.make("st-pid-ismd")
    with pytest.raises(RuntimeError, match="reset"):
        baselines.make("st-smc")(0.0, _state(0), REF)
