"""Analytic checks of the full model (docs/model.md#parameters, docs/model.md#frames-and-conventions)."""

import math

import numpy as np
import pytest

from quav_gym import motors
from quav_gym.dynamics import N_STATE, derivative, divergence, initial_state, rk4_step, step_1, step_batch
from quav_gym.params import BOOK_QUAV, REALISTIC_QUAV, apply_preset, hover_rotor_speed, hover_thrust

Z3, Z6 = np.zeros(3), np.zeros(6)


def test_hover_rotor_speed_value():
    # sqrt(m g / (4 kp)) with the corrected kp (docs/model.md#parameters: 199.85 rad/s)
    assert hover_rotor_speed(BOOK_QUAV) == pytest.approx(math.sqrt(0.486 * 9.81 / (4 * 2.9842e-5)), rel=1e-12)
    assert hover_rotor_speed(BOOK_QUAV) == pytest.approx(199.85, abs=0.01)
    assert hover_thrust(BOOK_QUAV) == pytest.approx(4.76766, abs=1e-5)


@pytest.mark.parametrize("params", [BOOK_QUAV, REALISTIC_QUAV], ids=["book", "realistic"])
def test_hover_is_an_equilibrium(params):
    wh = hover_rotor_speed(params)
    x = initial_state(pos=(1.0, -2.0, 5.0), rotor_speeds=[wh] * 4)
    u = np.array([hover_thrust(params), 0, 0, 0]) if params.ideal_actuators else np.full(4, wh)
    dx = derivative(x, u, Z3, Z6, params)
    assert np.max(np.abs(dx)) < 1e-12
    # and it stays put for 10 s of RK4 at 1 ms
    xs = x.copy()
    for _ in range(100):
        step_1(xs, u, np.zeros((100, 3)), Z6, params.to_array(), 1e-3)
    assert np.max(np.abs(xs - x)) < 1e-9


def test_free_fall_is_exact_under_rk4():
    p = BOOK_QUAV.replace(k_trans=(0.0, 0.0, 0.0), k_rot=(0.0, 0.0, 0.0))
    x = initial_state(pos=(0, 0, 100.0))
    for _ in range(2000):
        x = rk4_step(x, np.zeros(4), Z3, Z6, p, 1e-3)
    t = 2.0
    # RK4 integrates a constant acceleration exactly: z(t) = z0 - g t^2 / 2 up to rounding.
    assert x[2] == pytest.approx(100.0 - 0.5 * 9.81 * t * t, abs=1e-9)
    assert x[5] == pytest.approx(-9.81 * t, abs=1e-9)
    assert np.allclose(x[[0, 1, 3, 4]], 0.0)


def test_pure_yaw_spin_up():
    p = BOOK_QUAV.replace(k_rot=(0.0, 0.0, 0.0))
    tau = 0.02  # N m
    x = initial_state(pos=(0, 0, 5))
    u = np.array([hover_thrust(p), 0.0, 0.0, tau])
    xs = x.copy()
    for _ in range(1000):
        step_1(xs, u, np.zeros((1, 3)), Z6, p.to_array(), 1e-3)
    assert xs[12] == pytest.approx(tau * 1.0 / p.izz, rel=1e-9)
    assert np.allclose(xs[10:12], 0.0, atol=1e-12)
    # yaw angle psi = tau t^2 / (2 Izz), read from the quaternion (w, 0, 0, sin(psi/2))
    psi = 2 * math.atan2(xs[9], xs[6])
    assert psi == pytest.approx(0.5 * tau / p.izz, rel=1e-6)


def test_motor_first_order_spin_up():
    p = REALISTIC_QUAV
    x = initial_state(pos=(0, 0, 5), rotor_speeds=[0.0] * 4)
    cmd = np.full(4, 300.0)
    n = 10  # 10 ms = one time constant
    step_1(x, cmd, np.zeros((n, 3)), Z6, p.to_array(), 1e-3)
    assert x[13:17] == pytest.approx(300.0 * (1 - math.exp(-0.01 / p.tau_m)), rel=1e-6)


def test_quaternion_stays_unit():
    p = REALISTIC_QUAV
    x = initial_state(pos=(0, 0, 5), euler=(0.3, -0.2, 1.0), body_rate=(2.0, -1.0, 3.0),
                      rotor_speeds=[hover_rotor_speed(p)] * 4)
    for _ in range(50):
        step_1(x, np.array([210.0, 190.0, 205.0, 195.0]), np.zeros((10, 3)), Z6, p.to_array(), 1e-3)
    assert np.linalg.norm(x[6:10]) == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("wind", [(5.0, 0.0, 0.0), (0.0, -3.0, 1.0), (2.0, 2.0, -2.0)])
def test_drag_opposes_air_relative_velocity(wind):
    p = REALISTIC_QUAV.replace(cda=0.02)
    wh = hover_rotor_speed(p)
    vel = np.array([1.0, 0.5, -0.2])
    x = initial_state(pos=(0, 0, 5), vel=vel, rotor_speeds=[wh] * 4)
    # level attitude at hover thrust: thrust and gravity cancel, what is left is the drag
    drag = derivative(x, np.full(4, wh), wind, Z6, p)[3:6]
    v_rel = vel - np.asarray(wind)
    assert drag @ v_rel < 0
    assert np.allclose(np.cross(drag, v_rel), 0.0, atol=1e-12)  # linear drag is isotropic at level attitude


def test_steady_wind_pushes_realistic_vehicle_by_1p5_to_3():
    p = REALISTIC_QUAV
    wh = hover_rotor_speed(p)
    x = initial_state(pos=(0, 0, 5), rotor_speeds=[wh] * 4)
    acc = derivative(x, np.full(4, wh), (5.0, 0.0, 0.0), Z6, p)[3]
    assert 1.5 <= acc <= 3.0
    assert acc == pytest.approx(0.25 * 5.0 / 0.486, rel=1e-12)
    # the book's own drag makes wind invisible: 0.011 m/s^2 at 10 m/s
    xb = initial_state(pos=(0, 0, 5))
    acc_b = derivative(xb, [hover_thrust(BOOK_QUAV), 0, 0, 0], (10.0, 0.0, 0.0), Z6, BOOK_QUAV)[3]
    assert acc_b == pytest.approx(0.0115, abs=5e-4)


def test_sign_conventions():
    p = BOOK_QUAV
    th = hover_thrust(p)
    x = initial_state(pos=(0, 0, 5))
    # u2 > 0 gives Omega2 > Omega4 and phi_ddot > 0
    om = motors.unmix([th, 0.1, 0, 0], p)
    assert om[1] > om[3]
    assert derivative(x, [th, 0.1, 0, 0], Z3, Z6, p)[10] > 0
    # phi > 0 at hover thrust gives y_ddot < 0 ; theta > 0 gives x_ddot > 0
    assert derivative(initial_state(euler=(0.1, 0, 0)), [th, 0, 0, 0], Z3, Z6, p)[4] < 0
    assert derivative(initial_state(euler=(0, 0.1, 0)), [th, 0, 0, 0], Z3, Z6, p)[3] > 0
    # u4 > 0 gives psi_ddot > 0 and raises Omega2, Omega4
    om = motors.unmix([th, 0, 0, 0.01], p)
    assert om[1] > om[0] and om[3] > om[2]
    assert derivative(x, [th, 0, 0, 0.01], Z3, Z6, p)[12] > 0
    # gyro: p > 0, q = r = 0 and Omega_r > 0 give q_dot = +Ir p Omega_r / Iyy
    pr = REALISTIC_QUAV.replace(k_rot=(0.0, 0.0, 0.0))
    rotors = np.array([210.0, 190.0, 210.0, 190.0])
    xg = initial_state(pos=(0, 0, 5), body_rate=(1.0, 0, 0), rotor_speeds=rotors)
    qdot = derivative(xg, rotors, Z3, Z6, pr)[11]
    assert motors.omega_r(rotors) == pytest.approx(40.0)
    assert qdot == pytest.approx(pr.ir * 1.0 * 40.0 / pr.iyy, rel=1e-12)


def test_mixer_round_trip_and_spec_values():
    p = BOOK_QUAV
    u = np.array([4.77, 0.3, -0.2, 0.02])
    om = motors.unmix(u, p)
    assert om == pytest.approx([194.7, 274.8, 105.3, 187.9], abs=0.05)
    assert motors.mix(om, p) == pytest.approx(u, abs=1e-9)


def test_priority_allocation():
    p = REALISTIC_QUAV
    th = hover_thrust(p)
    # feasible: exact
    om, ur, flags = motors.allocate([th, 0.1, -0.1, 0.01], p)
    assert flags == 0 and ur == pytest.approx([th, 0.1, -0.1, 0.01], abs=1e-9)
    # yaw authority at hover is c_d u1 / k_p = 0.0517 N m; beyond it only yaw is cut
    om, ur, flags = motors.allocate([th, 0.0, 0.0, 0.5], p)
    assert flags == motors.SAT_YAW
    assert ur[3] == pytest.approx(p.cd * th / p.kp, rel=1e-9) and ur[3] == pytest.approx(0.0517, abs=1e-4)
    assert ur[0] == pytest.approx(th, rel=1e-12)
    # roll/pitch kept before thrust: a huge roll demand at low thrust raises the collective
    om, ur, flags = motors.allocate([0.2, 0.5, 0.0, 0.0], p)
    assert flags & motors.SAT_THRUST and ur[1] == pytest.approx(0.5, rel=1e-9)
    assert np.all(om >= 0) and np.all(om <= p.omega_max + 1e-9)
    assert motors.wrench_limits(p)[1] == pytest.approx(p.arm * p.kp * 400.0**2)


def test_batch_equals_single():
    p = REALISTIC_QUAV
    rng = np.random.default_rng(0)
    xs = np.stack([initial_state(pos=(0, 0, 5), euler=rng.uniform(-0.3, 0.3, 3),
                                 rotor_speeds=[200.0] * 4) for _ in range(4)])
    us = rng.uniform(150, 250, (4, 4))
    winds = rng.normal(0, 2, (4, 10, 3))
    dists = rng.normal(0, 0.5, (4, 6))
    ps = np.tile(p.to_array(), (4, 1))
    singles = xs.copy()
    for b in range(4):
        step_1(singles[b], us[b], winds[b], dists[b], ps[b], 1e-3)
    step_batch(xs, us, winds, dists, ps, 1e-3)
    assert np.array_equal(xs, singles)
    assert derivative(xs, us, winds[:, 0], dists, p).shape == (4, N_STATE)


def test_divergence_reasons():
    x = initial_state(pos=(0, 0, 5))
    assert divergence(x) is None
    bad = x.copy()
    bad[3] = np.nan
    assert divergence(bad) == "non_finite"
    assert divergence(initial_state(euler=(1.6, 0, 0))) == "tilt"
    assert divergence(initial_state(pos=(2000.0, 0, 0))) == "out_of_bounds"


def test_book_preset_rotational_drag_uses_euler_rates():
    p = apply_preset(BOOK_QUAV, "book")
    x = initial_state(pos=(0, 0, 5), body_rate=(-2.0, 0, 0))
    dx = derivative(x, [hover_thrust(p), 0, 0, 0], Z3, Z6, p)
    # the book's unsigned -k phi_dot^2 is negative for either sign of the rate
    assert dx[10] == pytest.approx(-p.k_rot[0] * 4.0 / p.ixx, rel=1e-12)
