import numpy as np
import pytest

from quav_gym import interface
from quav_gym.dynamics import State
from quav_gym.params import BOOK_QUAV, REALISTIC_QUAV, hover_rotor_speed, hover_thrust
from quav_gym.reference import RefPoint


def test_decode_inverts_encode():
    rng = np.random.default_rng(0)
    st = State(pos=rng.normal(size=3) * 5, vel=rng.normal(size=3), euler=rng.uniform(-1, 1, 3),
               euler_rate=rng.normal(size=3), body_rate=rng.normal(size=3), rotor_speeds=rng.uniform(0, 400, 4))
    ref = RefPoint(pos=rng.normal(size=3), vel=rng.normal(size=3), acc=rng.normal(size=3), yaw=0.3, yaw_rate=-0.1,
                   yaw_acc=0.2, att=rng.normal(size=6) * 0.1)
    preview = rng.normal(size=(interface.PREVIEW_N, 3))
    obs = interface.encode_obs(st, ref, preview)
    assert obs.dtype == np.float32 and obs.shape == (interface.OBS_DIM,)
    o = interface.decode_obs(obs)
    for name in ("pos", "vel", "euler", "euler_rate", "body_rate", "rotor_speeds"):
        assert getattr(o.state, name) == pytest.approx(getattr(st, name), rel=1e-6, abs=1e-6)
    assert o.ref.att == pytest.approx(ref.att, abs=1e-6)
    assert o.ref.yaw_acc == pytest.approx(0.2, abs=1e-6)
    assert o.preview == pytest.approx(preview, abs=1e-5)
    assert interface.decode_obs(interface.encode_obs(st, RefPoint(ref.pos, ref.vel, ref.acc), preview)).ref.att is None
    with pytest.raises(ValueError):
        interface.decode_obs(obs[:-1])


@pytest.mark.parametrize("p", [BOOK_QUAV, REALISTIC_QUAV], ids=["book", "realistic"])
def test_action_mapping(p):
    assert interface.action_to_wrench(np.zeros(4), p) == pytest.approx([hover_thrust(p), 0, 0, 0])
    a = np.array([[-1, -1, -1, -1], [1, 1, 1, 1], [0.3, -0.2, 0.5, -0.7]])
    u = interface.action_to_wrench(a, p)
    assert interface.wrench_to_action(u, p) == pytest.approx(a)
    assert u[0, 0] == 0.0
    t_h, t_max, tau = interface.wrench_scale(p)
    assert u[1, 0] == pytest.approx(t_max)
    if p.ideal_actuators:  # the book box must not clip any book scenario (docs/model.md#action)
        assert t_max >= 50 and np.all(tau >= 10)
    assert interface.action_to_rotor_speeds(np.zeros(4), p) == pytest.approx([hover_rotor_speed(p)] * 4)
    om = interface.action_to_rotor_speeds(a, p)
    assert interface.rotor_speeds_to_action(om, p) == pytest.approx(a)


def test_decode_batch_matches_rows():
    rng = np.random.default_rng(1)
    obs = []
    for k in range(3):
        st = State(pos=rng.normal(size=3), vel=rng.normal(size=3), euler=rng.uniform(-1, 1, 3),
                   euler_rate=rng.normal(size=3), body_rate=rng.normal(size=3), rotor_speeds=rng.uniform(0, 400, 4))
        ref = RefPoint(pos=rng.normal(size=3), vel=rng.normal(size=3), acc=rng.normal(size=3), yaw=0.1 * k,
                       att=rng.normal(size=6) * 0.1 if k == 1 else None)
        obs.append(interface.encode_obs(st, ref, rng.normal(size=(interface.PREVIEW_N, 3))))
    batch = np.stack(obs)
    o = interface.decode_obs(batch)
    assert o.state.pos.shape == (3, 3) and o.state.rotor_speeds.shape == (3, 4) and o.ref.yaw.shape == (3,)
    assert o.preview.shape == (3, interface.PREVIEW_N, 3) and o.ref.att.shape == (3, 6)
    for k in range(3):
        r = interface.decode_obs(batch[k])
        for name in ("pos", "vel", "euler", "euler_rate", "body_rate", "rotor_speeds"):
            np.testing.assert_array_equal(getattr(o.state, name)[k], getattr(r.state, name))
        assert o.ref.yaw[k] == r.ref.yaw and o.ref.yaw_acc[k] == r.ref.yaw_acc
        np.testing.assert_array_equal(o.preview[k], r.preview)
        np.testing.assert_array_equal(o.ref.att[k], r.ref.att if r.ref.att is not None else np.zeros(6))
    assert interface.decode_obs(batch[[0, 2]]).ref.att is None
    with pytest.raises(ValueError):
        interface.decode_obs(batch[None])
