"""Book scenarios of Chapters 6 (RANFTSMC) and 7 (GTVSMC / RAGTVSMC), docs/tasks.md#book-scenarios.

All run the ``book`` preset with the Ch. 6-7 nominal set ``CH67_QUAV`` (m = 0.74 kg, I = 0.004/0.004/0.0084
kg m^2; docs/model.md#nominal-parameter-sets) at ctrl_dt = sim_dt = 1 ms, and stop only on divergence
(docs/tasks.md#termination).

==========  =====================================================================================
id          content
==========  =====================================================================================
ch6-s1      Table 4.1 square of steps [ours], nominal, 60 s
ch6-s2      circle (6.49) with 1 m/s^2 / 1 rad/s^2 steps (6.50)-(6.52), 40 s (Table 6.1)
ch6-s3      the shared piecewise reference with the wind-gust profile (6.53), 80 s
ch6-s4      ch6-s3 with sensor noise sigma = 0.005 [ours], 80 s
ch6-s5      plant 0.5 x nominal (6.55), steps + circle (6.56), 120 s (Table 6.2)
ch7-s1      direct attitude/altitude references [ours], Gaussian disturbances and drag held 0.1 s, 20 s
ch7-s2      ch7-s1 with sensor noise sigma = 0.001 [ours], 20 s
==========  =====================================================================================
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from quav_gym import reference as ref
from quav_gym.disturbances import GaussianHold, Window, channels
from quav_gym.params import CH67_QUAV, QuadParams
from quav_gym.randomize import ParamSchedule
from quav_gym.scenarios.base import InitialState, Scenario, scenario
from quav_gym.scenarios.ch3 import book_piecewise_reference

#: Comparison sets of the book (registry ids).
CH6_CONTROLLERS = ("ranftsmc", "fl", "b-smc")
CH6_S5_CONTROLLERS = ("ranftsmc", "ib-smc")
CH7_S1_CONTROLLERS = ("ragtvsmc", "gtvsmc")
CH7_S2_CONTROLLERS = ("ragtvsmc", "gtvsmc", "smc", "b-smc")

#: Initial state "[0, 0, 0.5] rad and [0.5, 0.5, 0.5] m" of Scenarios 3-5 (French decimals).
_INIT_S345 = InitialState(pos=(0.5, 0.5, 0.5), euler=(0.0, 0.0, 0.5))


def _book(name: str, description: str, reference: ref.Trajectory, duration: float, **fields: object) -> Scenario:
    return Scenario(name=name, description=description, reference=reference, duration=duration, preset="book",
                    nominal=CH67_QUAV, ctrl_dt=0.001, sim_dt=0.001, **fields)  # type: ignore[arg-type]


def gust_x() -> ref.Sum:
    """The x wind-gust profile of (6.53) [m/s^2]: minus a sum of four sinusoids whose phases all align at 30 s."""
    parts = ((0.8, 0.1013, -3.0403), (0.4, 0.4488, -13.464), (0.08, 1.5708, -15.0 * math.pi),
             (0.056, 0.2856, -8.568))
    return ref.Sum(tuple(ref.Sinusoid(-a, w, phase) for a, w, phase in parts))


def _step(t_on: float, value: float = 1.0) -> ref.Piecewise:
    return ref.steps((0.0, t_on), (0.0, value))


@scenario("ch6-s1")
def ch6_s1() -> Scenario:
    """Ch. 6 Scenario 1: the Table 4.1 square of steps [ours, docs/tasks.md#ch6-s1], nominal, 60 s.

    Waypoints (x, y, z) [m] (0.6, 0.6, 0.6) at 0 s, (0.3, 0.6, 0.6) at 10 s, (0.3, 0.3, 0.6) at 20 s,
    (0.6, 0.3, 0.6) at 30 s, (0.6, 0.6, 0.6) at 40 s, (0.6, 0.6, 0) at 50 s; psi_d = 0.5 rad before 50 s, 0 after.
    Starts at rest at the origin, level.
    """
    x = ref.steps((0.0, 10.0, 30.0), (0.6, 0.3, 0.6))
    y = ref.steps((0.0, 20.0, 40.0), (0.6, 0.3, 0.6))
    z = ref.steps((0.0, 50.0), (0.6, 0.0))
    yaw = ref.steps((0.0, 50.0), (0.5, 0.0))
    return _book("ch6-s1", "Ch. 6 S1: Table 4.1 square of steps, psi_d 0.5 -> 0 at 50 s, nominal, 60 s",
                 ref.AxesTrajectory(x, y, z, yaw), 60.0, init=InitialState(pos=(0.0, 0.0, 0.0)), chapter=6,
                 controllers=CH6_CONTROLLERS)


@scenario("ch6-s2")
def ch6_s2() -> Scenario:
    """Ch. 6 Scenario 2 (6.49)-(6.52), Table 6.1: circle with constant step disturbances, 40 s.

    x_d = 0.5 cos(pi t / 20), y_d = 0.5 sin(pi t / 20), z_d = 2 - 0.5 cos(pi t / 20) [m], psi_d = 0. Steps of
    1 m/s^2 on x, y, z from 5, 15, 25 s and of 1 rad/s^2 on phi, theta, psi from 10, 20, 30 s (held to the end).
    Initial attitude (0, 0, 0.5) rad and position (0, 0, 1.5) m: the book prints z(0) = 0, but its ISE_z of
    5.8e-7 needs z(0) = z_d(0) (docs/tasks.md#ch6-s2), so the start is on the z reference [RECON].
    """
    w = math.pi / 20.0  # rad/s
    traj = ref.AxesTrajectory(ref.cosine(0.5, w), ref.Sinusoid(0.5, w), ref.cosine(-0.5, w, offset=2.0),
                              ref.Const(0.0))
    dist = channels(x=_step(5.0), phi=_step(10.0), y=_step(15.0), theta=_step(20.0), z=_step(25.0),
                    psi=_step(30.0))
    return _book("ch6-s2", "Ch. 6 S2: circle r=0.5 m, z_d = 2 - 0.5 cos, 1 m/s^2 and 1 rad/s^2 steps every 5 s "
                 "from 5 s, start z = z_d(0), 40 s", traj, 40.0, disturbance=dist,
                 init=InitialState(pos=(0.0, 0.0, 1.5), euler=(0.0, 0.0, 0.5)), chapter=6,
                 controllers=CH6_CONTROLLERS)


def _s3_disturbance() -> object:
    return channels(x=Window(gust_x(), 10.0, 30.0),
                    y=Window(ref.Sum((ref.Sinusoid(0.5, 0.4), ref.cosine(0.5, 0.7))), 10.0, 50.0),
                    z=Window(ref.cosine(0.5, 0.7), 0.0, 80.0),
                    phi=Window(ref.cosine(0.5, 0.4), 0.0, 80.0),
                    theta=Window(ref.Sinusoid(0.5, 0.5), 0.0, 80.0),
                    psi=Window(ref.Sinusoid(0.5, 0.7), 0.0, 80.0))


@scenario("ch6-s3")
def ch6_s3() -> Scenario:
    """Ch. 6 Scenario 3 (6.53)-(6.54): time-varying wind disturbance on the shared piecewise reference, 80 s.

    Reference: :func:`quav_gym.scenarios.ch3.book_piecewise_reference` with psi_d = 0
    (docs/tasks.md#shared-piecewise-reference: the book's x_d/y_d labels). Disturbances: the x gust sum on [10, 30] s,
    d_y = 0.5 sin(0.4 t) + 0.5 cos(0.7 t) on [10, 50] s, d_z = 0.5 cos(0.7 t), d_phi = 0.5 cos(0.4 t), d_theta = 0.5
    sin(0.5 t), d_psi = 0.5 sin(0.7 t) on [0, 80] s. Start (0, 0, 0.5) rad, (0.5, 0.5, 0.5) m.
    """
    return _book("ch6-s3", "Ch. 6 S3: piecewise reference, x gust + sinusoidal disturbances, 80 s",
                 book_piecewise_reference(0.0), 80.0, disturbance=_s3_disturbance(), init=_INIT_S345,
                 chapter=6, controllers=CH6_CONTROLLERS)


@scenario("ch6-s4")
def ch6_s4() -> Scenario:
    """Ch. 6 Scenario 4: Scenario 3 plus white Gaussian sensor noise on every measured state.

    The book states neither the reference, the disturbances nor the noise level: Scenario 3's reference and
    disturbances and sigma = 0.005 (SI units of each state, new sample every 1 ms step) [ours, docs/tasks.md#ch6-s4].
    """
    return _book("ch6-s4", "Ch. 6 S4: ch6-s3 plus sensor noise sigma = 0.005 on every state, 80 s",
                 book_piecewise_reference(0.0), 80.0, disturbance=_s3_disturbance(), obs_noise=0.005,
                 init=_INIT_S345, chapter=6, controllers=CH6_CONTROLLERS)


@scenario("ch6-s5")
def ch6_s5() -> Scenario:
    """Ch. 6 Scenario 5 (6.55)-(6.56), Table 6.2: parametric uncertainty, 120 s.

    The plant's mass, inertias and drag coefficients are 0.5 x nominal, the controllers keep the nominal set
    (docs/tasks.md#ch6-s5: "underestimated by 50 %" read as plant = 0.5 x nominal). d_x: the x gust on [10, 30] s;
    d_y = 0.5 sin(0.4 t) + 0.5 cos(0.7 t) on [10, 50] s; d_z = 0.5 cos(0.7 t) + 0.7 sin(0.3 t); d_phi =
    0.5 cos(0.4 t) + 1, d_theta = 0.5 sin(0.5 t) + 1, d_psi = 0.5 sin(0.7 t) + 1 on [0, 120] s. Reference:
    x_d, y_d = 0 before 55 s and 0.3 cos / 0.3 sin(pi t / 6) after (a jump at 55 s, kept), z_d = 0.5, 0.7 from
    42 s, 0.8 from 87 s; psi_d = 0. Start (0, 0, 0.5) rad, (0.5, 0.5, 0.5) m.
    """
    w = math.pi / 6.0  # rad/s
    x = ref.Piecewise((55.0,), (ref.Const(0.0), ref.cosine(0.3, w)))
    y = ref.Piecewise((55.0,), (ref.Const(0.0), ref.Sinusoid(0.3, w)))
    z = ref.steps((0.0, 42.0, 87.0), (0.5, 0.7, 0.8))
    dist = channels(x=Window(gust_x(), 10.0, 30.0),
                    y=Window(ref.Sum((ref.Sinusoid(0.5, 0.4), ref.cosine(0.5, 0.7))), 10.0, 50.0),
                    z=Window(ref.Sum((ref.cosine(0.5, 0.7), ref.Sinusoid(0.7, 0.3))), 0.0, 120.0),
                    phi=Window(ref.cosine(0.5, 0.4, offset=1.0), 0.0, 120.0),
                    theta=Window(ref.Sinusoid(0.5, 0.5, offset=1.0), 0.0, 120.0),
                    psi=Window(ref.Sinusoid(0.5, 0.7, offset=1.0), 0.0, 120.0))
    factors = {"m": 0.5, "ixx": 0.5, "iyy": 0.5, "izz": 0.5, "k_trans": 0.5, "k_rot": 0.5}
    return _book("ch6-s5", "Ch. 6 S5: plant mass/inertia/drag 0.5 x nominal, steps + circle after 55 s, "
                 "sinusoidal + constant disturbances, 120 s", ref.AxesTrajectory(x, y, z, ref.Const(0.0)), 120.0,
                 disturbance=dist, plant_factors=factors, init=_INIT_S345, chapter=6,
                 controllers=CH6_S5_CONTROLLERS)


class RandomDragSchedule(ParamSchedule):
    """Drag coefficients drawn from a Gaussian and held (Ch. 7, Fig. 7.2) [statistics ours].

    See docs/model.md#time-varying-plant-parameters.

    k_i(t) = k_i,plant * max(0, 1 + rel_sigma xi_i[floor(t / hold)]), xi ~ N(0, 1) i.i.d. for each of the six
    coefficients k1..k6 and each hold interval; drawn lazily in blocks so any duration works and a seed repeats.

    Args:
        rel_sigma: Relative standard deviation of each coefficient.
        hold: Hold interval [s].
    """

    _BLOCK = 256

    def __init__(self, rel_sigma: float = 0.3, hold: float = 0.1) -> None:
        if not (rel_sigma >= 0 and hold > 0):
            raise ValueError(f"RandomDragSchedule needs rel_sigma >= 0 and hold > 0 s, got {rel_sigma}, {hold}")
        self.rel_sigma, self.hold = float(rel_sigma), float(hold)
        self._rng: np.random.Generator | None = None
        self._xi = np.zeros((0, 6))
        self._cache: tuple[int, QuadParams] | None = None

    def reset(self, plant: QuadParams, rng: np.random.Generator) -> None:
        """Start a new episode around ``plant`` with draws from ``rng`` (the disturbance stream)."""
        self.plant = plant
        self._rng = rng
        self._xi = np.zeros((0, 6))
        self._cache = None

    def __call__(self, t: float) -> QuadParams:
        """The plant with the drag coefficients of the hold interval containing t [s]."""
        if self._rng is None:
            raise RuntimeError("RandomDragSchedule: call reset(plant, rng) before use")
        k = max(0, math.floor(t / self.hold + 1e-9))
        if self._cache is not None and self._cache[0] == k:
            return self._cache[1]
        while k >= self._xi.shape[0]:
            self._xi = np.vstack([self._xi, self._rng.standard_normal((self._BLOCK, 6))])
        f = np.maximum(0.0, 1.0 + self.rel_sigma * self._xi[k])
        p = self.plant
        out = p.replace(k_trans=tuple(float(v) for v in np.asarray(p.k_trans) * f[:3]),
                        k_rot=tuple(float(v) for v in np.asarray(p.k_rot) * f[3:]))
        self._cache = (k, out)
        return out


def ch7_reference() -> ref.AxesTrajectory:
    """The Ch. 7 references [ours, docs/tasks.md#ch7-s1].

    phi_d = 0.1 sin(0.5 t), theta_d = 0.1 cos(0.5 t) [rad], given directly to the controllers through
    ``RefPoint.att`` (docs/tasks.md#ch7-s1); psi_d = 0.5 rad; z_d = 1 m; x_d = y_d = 0 are placeholders (x and y are
    free in Ch. 7).
    """
    return ref.AxesTrajectory(ref.Const(0.0), ref.Const(0.0), ref.Const(1.0), ref.Const(0.5),
                              roll=ref.Sinusoid(0.1, 0.5), pitch=ref.cosine(0.1, 0.5))


def _ch7(name: str, description: str, noise: float, controllers: tuple[str, ...]) -> Scenario:
    dist = GaussianHold(sigma=(0.0, 0.0, 0.5, 0.5, 0.5, 0.5), hold=0.1)
    # Ch. 7 compares against Xiong & Zheng's SMC with the ch7 gain set (docs/controllers.md#registry-ids); with sensor
    # noise the time-varying surfaces use delta_frac = 0.5 (docs/tasks.md#ch7-s2).
    config: dict[str, dict[str, Any]] = {"smc": {"gains": "ch7"}}
    if noise > 0:
        config.update({"gtvsmc": {"delta_frac": 0.5}, "ragtvsmc": {"delta_frac": 0.5}})
    sc = _book(name, description, ch7_reference(), 20.0, disturbance=dist, param_schedule=RandomDragSchedule(),
               obs_noise=noise, init=InitialState(pos=(0.0, 0.0, 0.0)), chapter=7, controllers=controllers)
    return dataclasses.replace(sc, controller_config={k: v for k, v in config.items() if k in controllers})


@scenario("ch7-s1")
def ch7_s1() -> Scenario:
    """Ch. 7 Scenario 1: random drag and Gaussian random disturbances, 20 s [statistics ours].

    Gaussian disturbances N(0, 0.5^2) (m/s^2, rad/s^2) on z, phi, theta, psi held 0.1 s; every drag coefficient
    k_i(t) = k_nom max(0, 1 + 0.3 xi) held 0.1 s; references of :func:`ch7_reference`; start level at rest at
    the origin (docs/tasks.md#ch7-s1). The book states none of these numbers.
    """
    return _ch7("ch7-s1", "Ch. 7 S1: direct attitude + z refs, N(0, 0.5) disturbances and +-30 % random drag held "
                "0.1 s, 20 s", 0.0, CH7_S1_CONTROLLERS)


@scenario("ch7-s2")
def ch7_s2() -> Scenario:
    """Ch. 7 Scenario 2: Scenario 1 plus Gaussian sensor noise sigma = 0.001 [ours, docs/tasks.md#ch7-s2].

    The controllers use delta_frac = 0.5 here; the scenario's ``controller_config`` sets it
    for ``gtvsmc``/``ragtvsmc`` when they are built by id through ControllerPolicy.
    """
    return _ch7("ch7-s2", "Ch. 7 S2: ch7-s1 plus sensor noise sigma = 0.001 on every state, 20 s", 0.001,
                CH7_S2_CONTROLLERS)


__all__ = ["RandomDragSchedule", "ch7_reference", "gust_x"]
