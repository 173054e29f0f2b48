import numpy as np
import pytest

from quav_gym import rotation as rot


def book_R(phi, th, psi):
    c, s = np.cos, np.sin
    return np.array([
        [c(th) * c(psi), s(phi) * s(th) * c(psi) - c(phi) * s(psi), c(phi) * s(th) * c(psi) + s(phi) * s(psi)],
        [c(th) * s(psi), s(phi) * s(th) * s(psi) + c(phi) * c(psi), c(phi) * s(th) * s(psi) - s(phi) * c(psi)],
        [-s(th), s(phi) * c(th), c(phi) * c(th)]])


def test_rotation_matrix_is_book_eq_2_1():
    rng = np.random.default_rng(1)
    for eta in rng.uniform([-1.5, -1.4, -3.1], [1.5, 1.4, 3.1], (50, 3)):
        assert rot.euler_to_rotmat(eta) == pytest.approx(book_R(*eta), abs=1e-12)


def test_round_trips():
    rng = np.random.default_rng(2)
    eta = rng.uniform([-3.0, -1.5, -3.1], [3.0, 1.5, 3.1], (200, 3))
    assert rot.quat_to_euler(rot.euler_to_quat(eta)) == pytest.approx(eta, abs=1e-10)
    assert rot.rotmat_to_euler(rot.euler_to_rotmat(eta)) == pytest.approx(eta, abs=1e-10)
    q = rot.euler_to_quat(eta)
    assert np.linalg.norm(q, axis=1) == pytest.approx(np.ones(200), abs=1e-14)
    om = rng.normal(size=(200, 3))
    assert rot.euler_to_body_rates(eta, rot.body_to_euler_rates(eta, om)) == pytest.approx(om, abs=1e-9)
    w = rot.euler_rate_matrix(eta)
    assert np.einsum("nij,nj->ni", w, om) == pytest.approx(rot.body_to_euler_rates(eta, om), abs=1e-12)


def test_quaternion_product_matches_matrices():
    rng = np.random.default_rng(3)
    a, b = rot.euler_to_quat(rng.uniform(-1, 1, 3)), rot.euler_to_quat(rng.uniform(-1, 1, 3))
    assert rot.quat_to_rotmat(rot.quat_multiply(a, b)) == pytest.approx(rot.quat_to_rotmat(a) @ rot.quat_to_rotmat(b),
                                                                       abs=1e-12)


def test_tilt_and_wrap():
    assert rot.tilt_angle(rot.euler_to_quat([0.3, 0.0, 2.0])) == pytest.approx(0.3)
    assert rot.wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi / 2, 0.1])) == pytest.approx(
        [np.pi, np.pi, -np.pi / 2, 0.1])
