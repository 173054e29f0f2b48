"""Book scenarios of Chapters 8-10: the fractional-order controllers' simulations (docs/tasks.md#book-scenarios).

Every scenario runs the ``book`` preset (ideal actuators, Table A.1 drag, no wind) with the nominal set
``BOOK_QUAV`` at ctrl_dt = sim_dt = 1 ms (docs/tasks.md#common-settings) and stops only on divergence
(docs/tasks.md#termination).

The random ingredients are drawn only from the generators the environment hands over
(docs/model.md#time-varying-plant-parameters, docs/conventions.md#randomness-streams):

* :class:`RandomDrag`: the "time-varying drag coefficients" of Figs. 8.1, 9.2 and 10.1, a
  :class:`~quav_gym.randomize.ParamSchedule` drawn from the schedule stream.
* :class:`Ch8LoadSchedule`: Ch. 8 Sim 3's mass and inertia profiles, on top of the random drag.
* Ch. 10 Scenario 2's Gaussian disturbance: a :class:`~quav_gym.disturbances.GaussianHold` on the
  disturbance stream.
* Ch. 10 Scenario 3's ``Random[0, 30 %]`` uncertainty: a fixed factor 1.15 times a per-episode uniform
  factor in [1 - 0.15/1.15, 1 + 0.15/1.15], i.e. exactly U[1, 1.3] on m, Ixx, Iyy, Izz, drawn from the
  parameter stream (so ``randomize=False`` leaves the mid value x1.15).

Ids (docs/tasks.md#scenario-ids): ``ch8-s1``, ``ch8-s2``, ``ch8-s2-nominal``, ``ch8-s3``, ``ch9-s1``, ``ch9-s2``,
``ch9-s3``, ``ch10-s1``, ``ch10-s2`` (alias ``ch10-random-gaussian``), ``ch10-s3``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from quav_gym import reference as ref
from quav_gym.disturbances import Disturbance, GaussianHold, GaussianPulse, SumDisturbance, Window, channels
from quav_gym.params import QuadParams
from quav_gym.randomize import ParamSchedule, RandomizationSpec
from quav_gym.reference import AxisFunction, Const, Exponential, Linear, Piecewise, Sinusoid, Sum, cosine
from quav_gym.scenarios.base import InitialState, Scenario, scenario
from quav_gym.scenarios.ch3 import book_piecewise_reference

Array = npt.NDArray[np.float64]

__all__ = [
    "CH8_CONTROLLERS",
    "CH9_CONTROLLERS",
    "CH10_CONTROLLERS",
    "Ch8LoadSchedule",
    "RandomDrag",
    "ch8_s1_reference",
    "ch9_reference",
    "ch10_circle_reference",
]

#: Controllers each chapter compares (registry ids, docs/controllers.md#registry-ids; Ch. 10's NFTSMC is ``ranftsmc``
#: "sharp").
CH8_CONTROLLERS = ("fo-st-pid-smc", "fo-bsmc", "nlimc")
CH9_CONTROLLERS = ("fogsmc", "fo-bsmc", "ib-smc", "b-smc")
CH10_CONTROLLERS = ("afonftsmc", "fl", "b-smc", "fo-bsmc", "ranftsmc")


class RandomDrag(ParamSchedule):
    """Random time-varying drag coefficients k1..k6 (Figs. 8.1, 9.2, 10.1; docs/tasks.md#ch8-s1).

    k_i(t) = k_i,plant + w_i(t), w_i ~ N(0, sigma^2) clipped to +-clip, held for ``hold`` seconds, independent
    per coefficient. The book's figures show only noise-like curves within +-0.015 over 0-80 s; the generator
    (Gaussian, sigma, hold) is reconstructed (docs/tasks.md#ch8-s1). Samples are drawn lazily, in blocks, from
    the generator handed to :meth:`reset`, so a seed repeats exactly for any duration.

    Deviation from the reconstruction: the translational coefficients are floored at 0, because the plant does not
    accept negative drag (QuadParams forbids it); at |k| <= 0.015 N s/m on 0.486 kg this term is below
    0.03 s^-1 either way. The rotational coefficients may go negative, as the book's curves suggest (with the book's
    -k eta_dot^2 this is anti-damping); ``rot_scale`` scales their noise (a fallback for the anti-damping book drag).

    Args:
        sigma: Standard deviation of each sample [N s/m for k1..k3, N m s^2/rad^2 for k4..k6].
        clip: Clipping bound of each sample (same units).
        hold: Zero-order-hold interval [s].
        rot_scale: Factor on the rotational (k4..k6) noise.
    """

    _BLOCK = 1024

    def __init__(self, sigma: float = 0.005, clip: float = 0.015, hold: float = 0.1,
                 rot_scale: float = 1.0) -> None:
        if not (sigma >= 0 and clip >= 0 and hold > 0 and rot_scale >= 0):
            raise ValueError("RandomDrag needs sigma >= 0, clip >= 0, hold > 0 s and rot_scale >= 0")
        self.sigma, self.clip, self.hold = float(sigma), float(clip), float(hold)
        self.rot_scale = float(rot_scale)
        self._rng: np.random.Generator | None = None
        self._samples = np.zeros((0, 6))
        self._cache: tuple[int, QuadParams] | None = None

    def reset(self, plant: QuadParams, rng: np.random.Generator) -> None:
        """Start a new episode around ``plant`` with noise from ``rng``."""
        self.plant = plant
        self._rng = rng
        self._samples = np.zeros((0, 6))
        self._cache = None

    def noise(self, t: float) -> Array:
        """The six held drag perturbations (w_1..w_6) at time t [s]."""
        if self._rng is None:
            raise RuntimeError("RandomDrag: call reset(plant, rng) before evaluating the schedule")
        k = max(0, math.floor(t / self.hold + 1e-9))
        while k >= self._samples.shape[0]:
            block = np.clip(self.sigma * self._rng.standard_normal((self._BLOCK, 6)), -self.clip, self.clip)
            self._samples = np.vstack([self._samples, block])
        return self._samples[k]

    def drag(self, t: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(k_trans, k_rot) at time t [s]."""
        w = self.noise(t)
        kt = tuple(max(0.0, float(k + dw)) for k, dw in zip(self.plant.k_trans, w[:3], strict=True))
        kr = tuple(float(k + self.rot_scale * dw) for k, dw in zip(self.plant.k_rot, w[3:], strict=True))
        return kt, kr  # type: ignore[return-value]

    def __call__(self, t: float) -> QuadParams:
        """The plant at time t [s]: the episode plant with the held random drag."""
        k = max(0, math.floor(t / self.hold + 1e-9))
        if self._cache is not None and self._cache[0] == k:
            return self._cache[1]
        kt, kr = self.drag(t)
        p = self.plant.replace(k_trans=kt, k_rot=kr)
        self._cache = (k, p)
        return p


class Ch8LoadSchedule(RandomDrag):
    """Ch. 8 Sim 3: load (mass) and inertia variation on top of the random drag (book section 8.3.3).

    The book shows the curves only as Figs. 8.13-8.14 (mass axis 0.6-1.8 kg; "sine waves at different
    frequencies are added to nominal values" of the inertia), whose traces were lost; the profiles are
    reconstructed (docs/tasks.md#ch8-s3): total mass 0.6 kg (t < 10 s), 1.0 (10-30),
    1.8 (30-50), 1.2 (50-65), 0.6 kg (t >= 65 s), absolute values; Ixx = Ixx_plant (1 + 0.5 sin 0.5t),
    Iyy = Iyy_plant (1 + 0.5 sin 0.7t), Izz = Izz_plant (1 + 0.5 sin 0.3t).

    Args:
        mass_times: Switching times of the mass profile [s].
        masses: Total mass on each interval [kg] (one more than ``mass_times``).
        **drag: Passed to :class:`RandomDrag`.
    """

    def __init__(self, mass_times: tuple[float, ...] = (10.0, 30.0, 50.0, 65.0),
                 masses: tuple[float, ...] = (0.6, 1.0, 1.8, 1.2, 0.6), **drag: float) -> None:
        super().__init__(**drag)
        if len(masses) != len(mass_times) + 1 or min(masses) <= 0:
            raise ValueError("Ch8LoadSchedule needs one positive mass per interval")
        self.mass_times, self.masses = tuple(mass_times), tuple(masses)

    def mass(self, t: float) -> float:
        """Total mass at time t [s] (kg)."""
        i = sum(1 for b in self.mass_times if t >= b)
        return self.masses[i]

    def __call__(self, t: float) -> QuadParams:
        """The plant at time t [s]: scheduled mass and inertia with the held random drag."""
        kt, kr = self.drag(t)
        p = self.plant
        return p.replace(m=self.mass(t), ixx=p.ixx * (1.0 + 0.5 * math.sin(0.5 * t)),
                         iyy=p.iyy * (1.0 + 0.5 * math.sin(0.7 * t)),
                         izz=p.izz * (1.0 + 0.5 * math.sin(0.3 * t)), k_trans=kt, k_rot=kr)


def _s(amp: float, omega: float, phase: float = 0.0, offset: float = 0.0) -> Sinusoid:
    return Sinusoid(amp, omega, phase, offset)


def _c(amp: float, omega: float, phase: float = 0.0, offset: float = 0.0) -> Sinusoid:
    return cosine(amp, omega, phase, offset)


def _sum(*terms: AxisFunction) -> Sum:
    return Sum(tuple(terms))


# ----------------------------------------------------------------------------------------------- Chapter 8

def ch8_s1_reference(yaw_zero: bool = False) -> ref.AxesTrajectory:
    """Table 8.2 waypoints, raw steps, psi_d = 0.5 rad before 50 s (``yaw_zero`` gives 0).

    See docs/tasks.md#ch8-s1.
    """
    times = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0)
    x = ref.steps(times, (0.6, 0.3, 0.3, 0.6, 0.6, 0.6))
    y = ref.steps(times, (0.6, 0.6, 0.3, 0.3, 0.6, 0.6))
    z = ref.steps(times, (0.6, 0.6, 0.6, 0.6, 0.6, 0.0))
    yaw: AxisFunction = Const(0.0) if yaw_zero else ref.steps((0.0, 50.0), (0.5, 0.0))
    return ref.AxesTrajectory(x, y, z, yaw)


def _ch8_s1_disturbance() -> Disturbance:
    """Eq. 8.34 (phases reconstructed from the Ch. 6 version, docs/tasks.md#ch8-s1; the second "dy" read as dz)."""
    dx = _sum(_s(-0.8, 0.1, -0.97), _s(-0.4, 0.45, -4.3), _s(-0.08, 0.5 * math.pi, -15.0),
              _s(-0.056, math.pi / 11.0, -2.73))
    return channels(x=Window(dx, 10.0, 30.0),
                    y=Window(_sum(_s(0.5, 0.4), _c(0.7, 0.7)), 10.0, 50.0),
                    z=Window(_sum(_c(0.5, 0.7), _s(0.5, 0.3)), 0.0, 80.0),
                    phi=Window(_c(0.5, 0.4, offset=1.0), 0.0, 80.0),
                    theta=Window(_s(0.5, 0.5, offset=1.0), 0.0, 80.0),
                    psi=Window(_s(0.5, 0.7, offset=1.0), 0.0, 80.0))


@scenario("ch8-s1")
def ch8_s1() -> Scenario:
    """Ch. 8 Sim 1: Table 8.2 square path (raw steps), random drag and eq. 8.34, from rest at the origin."""
    return Scenario(name="ch8-s1", description="Ch.8 Sim 1: square waypoints (Table 8.2, raw steps), "
                    "psi_d 0.5 rad then 0 at 50 s, random drag + eq. 8.34, from (0,0,0), 80 s",
                    reference=ch8_s1_reference(), duration=80.0, disturbance=_ch8_s1_disturbance(),
                    param_schedule=RandomDrag(), init=InitialState(pos=(0.0, 0.0, 0.0)),
                    chapter=8, controllers=CH8_CONTROLLERS)


def _ch8_s2_reference() -> ref.AxesTrajectory:
    """Eq. 8.35: x_d = cos t, y_d = sin t, z_d = 0.5 t [m], psi_d = sin(0.5 t) [rad]."""
    return ref.AxesTrajectory(_c(1.0, 1.0), _s(1.0, 1.0), Linear(0.5), _s(1.0, 0.5))


def _ch8_s2_disturbance() -> Disturbance:
    """Eq. 8.36: 0.2 sin(1.5t + 5) [m/s^2] / 0.2 sin(2t + 5) [rad/s^2] before 10 s, 1 after."""
    lin = Piecewise((10.0,), (_s(0.2, 1.5, 5.0), Const(1.0)))
    ang = Piecewise((10.0,), (_s(0.2, 2.0, 5.0), Const(1.0)))
    return channels(x=lin, y=lin, z=lin, phi=ang, theta=ang, psi=ang)


def _ch8_s2(name: str, factor: float) -> Scenario:
    factors = {} if factor == 1.0 else {"m": factor, "ixx": factor, "iyy": factor, "izz": factor}
    label = "nominal plant" if factor == 1.0 else f"plant m, I x{factor:g}"
    return Scenario(name=name, description=f"Ch.8 Sim 2: helix cos t, sin t, 0.5t, psi_d sin 0.5t, {label}, "
                    "eq. 8.36, from (0.5,0.5,0.5) m psi 0.5 rad, 20 s",
                    reference=_ch8_s2_reference(), duration=20.0, disturbance=_ch8_s2_disturbance(),
                    plant_factors=factors, init=InitialState(pos=(0.5, 0.5, 0.5), euler=(0.0, 0.0, 0.5)),
                    chapter=8, controllers=CH8_CONTROLLERS)


@scenario("ch8-s2")
def ch8_s2() -> Scenario:
    """Ch. 8 Sim 2: helix with +45 % mass and inertia (docs/tasks.md#ch8-s2: fixed increase) and eq. 8.36, 20 s."""
    return _ch8_s2("ch8-s2", 1.45)


@scenario("ch8-s2-nominal")
def ch8_s2_nominal() -> Scenario:
    """Ch. 8 Sim 2 with the nominal plant (the book's "FOSTPIDSMC-Nominal Parameter" curve)."""
    return _ch8_s2("ch8-s2-nominal", 1.0)


def _ch8_s3_disturbance() -> Disturbance:
    """Eq. 8.37: 0.2 sin(2t + 5) plus 12 m/s^2 Gaussian pulses (sigma 0.1 s) at 15, 20 and 41 s.

    The third printed "dy" is read as dz.
    """

    def lin(t_pulse: float, t0: float, t1: float) -> Window:
        return Window(_sum(_s(0.2, 2.0, 5.0), GaussianPulse(12.0, t_pulse, 0.1)), t0, t1)

    ang = _s(0.5, 1.5, 5.0)
    return channels(x=lin(15.0, 5.0, 80.0), y=lin(20.0, 0.0, 70.0), z=lin(41.0, 0.0, 60.0),
                    phi=ang, theta=ang, psi=ang)


@scenario("ch8-s3")
def ch8_s3() -> Scenario:
    """Ch. 8 Sim 3: the shared piecewise path, load and inertia variation, random drag and eq. 8.37, 80 s.

    The path is :func:`~quav_gym.scenarios.ch3.book_piecewise_reference` (docs/tasks.md#shared-piecewise-reference) with
    psi_d = pi/4 before 50 s and 0 after.
    """
    yaw = ref.steps((0.0, 50.0), (0.25 * math.pi, 0.0))
    return Scenario(name="ch8-s3", description="Ch.8 Sim 3: piecewise circle/line/exp path (eqs. 8.38-8.41), "
                    "psi_d pi/4 then 0 at 50 s, mass 0.6-1.8 kg, sinusoidal inertia, random drag, eq. 8.37, "
                    "from (0.5,0.5,0.5) m psi 0.5 rad, 80 s",
                    reference=book_piecewise_reference(yaw), duration=80.0, disturbance=_ch8_s3_disturbance(),
                    param_schedule=Ch8LoadSchedule(),
                    init=InitialState(pos=(0.5, 0.5, 0.5), euler=(0.0, 0.0, 0.5)),
                    chapter=8, controllers=CH8_CONTROLLERS)


# ----------------------------------------------------------------------------------------------- Chapter 9

def ch9_reference() -> ref.AxesTrajectory:
    """The eq. 9.33 reference of Ch. 9 Sim 2, also used for Sims 1 and 3 (docs/tasks.md#ch9-s1).

    x_d = 10 [1 - cos(2 pi (t - 7)/23)], y_d = 5 sin(4 pi (t - 7)/23) from 7 s (0 before),
    z_d = 7 (1 - exp(-0.3 t)) [m], psi_d = 0.5 sin t [rad].
    The book defines it on [0, 155] s (Ch. 10 Scenario 3 reuses the position part on [0, 50] s); the last
    pieces simply continue past the end.
    """
    w1, w2 = 2.0 * math.pi / 23.0, 4.0 * math.pi / 23.0
    x = Piecewise((7.0,), (Const(0.0), Sinusoid(-10.0, w1, 0.5 * math.pi, 10.0, t0=7.0)))
    y = Piecewise((7.0,), (Const(0.0), Sinusoid(5.0, w2, 0.0, 0.0, t0=7.0)))
    z = Exponential(-7.0, -0.3, offset=7.0)
    return ref.AxesTrajectory(x, y, z, _s(0.5, 1.0))


_CH9_INIT = InitialState(pos=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.1))


@scenario("ch9-s1")
def ch9_s1() -> Scenario:
    """Ch. 9 Sim 1: random drag, step disturbances (eq. 9.31), from (0, 4.6, 0) m (docs/tasks.md#ch9-s1), 155 s."""
    dist = channels(x=ref.steps((0.0, 10.0), (0.0, 0.5)), y=ref.steps((0.0, 20.0, 50.0), (0.4, -0.2, 0.2)),
                    z=ref.steps((0.0, 10.0, 40.0), (0.0, -0.2, 0.3)),
                    phi=_s(0.5, 0.5), theta=_c(0.5, 1.0), psi=_s(0.5, 0.7))
    return Scenario(name="ch9-s1", description="Ch.9 Sim 1: eq. 9.33 path (assumed), random drag, "
                    "eq. 9.31 steps, from (0,4.6,0) m psi 0.1 rad, 155 s",
                    reference=ch9_reference(), duration=155.0, disturbance=dist, param_schedule=RandomDrag(),
                    init=InitialState(pos=(0.0, 4.6, 0.0), euler=(0.0, 0.0, 0.1)),
                    chapter=9, controllers=CH9_CONTROLLERS)


@scenario("ch9-s2")
def ch9_s2() -> Scenario:
    """Ch. 9 Sim 2: +30 % on m, I and all drag coefficients (docs/tasks.md#ch8-s2), eq. 9.32 disturbances, 155 s."""
    dist = channels(x=_s(1.0, 1.0), y=_c(1.0, 1.0), z=_s(0.5, 2.0),  # sin t cos t = 0.5 sin 2t
                    phi=_c(0.5, 0.5), theta=_s(0.5, 1.0), psi=_s(0.25, 1.4))  # 0.5 sin 0.7t cos 0.7t
    f = 1.3
    return Scenario(name="ch9-s2", description="Ch.9 Sim 2: eq. 9.33 path, plant m, I, k1..k6 x1.3, "
                    "eq. 9.32, from the origin psi 0.1 rad, 155 s",
                    reference=ch9_reference(), duration=155.0, disturbance=dist,
                    plant_factors={"m": f, "ixx": f, "iyy": f, "izz": f, "k_trans": f, "k_rot": f},
                    init=_CH9_INIT, chapter=9, controllers=CH9_CONTROLLERS)


@scenario("ch9-s3")
def ch9_s3() -> Scenario:
    """Ch. 9 Sim 3: multi-sine disturbances (eq. 9.34) on the eq. 9.33 path, nominal plant, 155 s.

    See docs/tasks.md#ch9-s1.
    """
    dist = channels(x=_sum(_s(0.15, 2.5), _c(0.1, 4.0)), y=_sum(_s(0.15, 1.0), _c(0.1, 2.5)),
                    z=_sum(_s(0.5, 1.5), _c(0.3, 2.0)),
                    phi=_sum(_s(0.8, 2.0), _c(1.5, 3.0)), theta=_sum(_c(2.0, 2.5), _s(0.9, 1.5)),
                    psi=_sum(_c(1.3, 2.0), _s(2.0, 3.0)))
    return Scenario(name="ch9-s3", description="Ch.9 Sim 3: eq. 9.33 path (assumed), eq. 9.34 multi-sine "
                    "disturbances, from the origin psi 0.1 rad, 155 s",
                    reference=ch9_reference(), duration=155.0, disturbance=dist, init=_CH9_INIT,
                    chapter=9, controllers=CH9_CONTROLLERS)


# ---------------------------------------------------------------------------------------------- Chapter 10

_CH10_INIT = InitialState(pos=(0.05, 0.01, 0.0), euler=(0.01, 0.01, 0.1))


def ch10_circle_reference() -> ref.AxesTrajectory:
    """The circle of eqs. 10.37-10.38 (every t was lost in the print; docs/tasks.md#ch10-s1).

    x_d = 0.5 cos(pi t/20), y_d = 0.5 sin(pi t/20), z_d = 2 - 2 cos(pi t/20) [m], psi_d = 0.5 rad.
    """
    w = math.pi / 20.0
    return ref.AxesTrajectory(_c(0.5, w), _s(0.5, w), _c(-2.0, w, offset=2.0), Const(0.5))


def _ch10_s1_disturbance() -> Disturbance:
    """Eq. 10.36 ("0.07 sin(0.3)" read as sin(0.3 t))."""
    dx = _sum(_s(-0.08, 0.11, -3.0403), _s(-0.04, 0.5, -13.5), _s(-0.008, 1.6, -15.0 * math.pi),
              _s(-0.006, 0.3, -8.6))
    return channels(x=Window(dx, 10.0, 30.0), y=Window(_sum(_s(0.05, 0.4), _c(0.05, 0.7)), 10.0, 50.0),
                    z=Window(_sum(_c(0.05, 0.7), _s(0.07, 0.3)), 0.0, 80.0),
                    phi=Window(_c(0.5, 0.4, offset=1.0), 0.0, 80.0),
                    theta=Window(_s(0.5, 0.5, offset=1.0), 0.0, 80.0),
                    psi=Window(_s(0.05, 0.7, offset=0.1), 0.0, 80.0))


#: Ch. 10 Scenario 2's Gaussian disturbance [ASSUMED, docs/tasks.md#ch10-s2]: sigma 0.1 m/s^2 and 0.1 rad/s^2,
#: held 10 ms.
CH10_GAUSSIAN_SIGMA = 0.1


@scenario("ch10-s1")
def ch10_s1() -> Scenario:
    """Ch. 10 Scenario 1: slow circle with a 2 m climb, random drag and eq. 10.36, 80 s."""
    return Scenario(name="ch10-s1", description="Ch.10 Scn 1: circle r 0.5 m, z 0-4 m, period 40 s, "
                    "psi_d 0.5, random drag + eq. 10.36, 80 s",
                    reference=ch10_circle_reference(), duration=80.0, disturbance=_ch10_s1_disturbance(),
                    param_schedule=RandomDrag(), init=_CH10_INIT, chapter=10, controllers=CH10_CONTROLLERS)


@scenario("ch10-s2", aliases=("ch10-random-gaussian",))
def ch10_s2() -> Scenario:
    """Ch. 10 Scenario 2: Scenario 1 plus Gaussian random disturbances (sigma 0.1, 10 ms hold), 80 s.

    See docs/tasks.md#ch10-s2.
    """
    gauss = GaussianHold(sigma=(CH10_GAUSSIAN_SIGMA,) * 6, hold=0.01)
    return Scenario(name="ch10-s2", description="Ch.10 Scn 2: Scenario 1 + Gaussian disturbances sigma 0.1 "
                    "(m/s^2, rad/s^2) held 10 ms, random drag, 80 s",
                    reference=ch10_circle_reference(), duration=80.0,
                    disturbance=SumDisturbance((_ch10_s1_disturbance(), gauss)),
                    param_schedule=RandomDrag(), init=_CH10_INIT, chapter=10, controllers=CH10_CONTROLLERS)


@scenario("ch10-s3")
def ch10_s3() -> Scenario:
    """Ch. 10 Scenario 3: Random[0, 30 %] on m and I, random drag, eq. 10.39, eq. 10.40 path, 50 s.

    See docs/tasks.md#ch10-s3.
    """
    dist = channels(x=_sum(_s(0.3, 2.0), _s(0.1, 3.0)), y=_sum(_c(0.2, 2.0), _s(0.2, 2.0)),
                    z=_sum(_c(0.5, 2.0), _s(0.7, 3.0)),
                    phi=_sum(_c(0.9, 0.4), _s(2.2, 2.0)), theta=_sum(_s(0.8, 1.0), _c(1.4, 2.0)),
                    psi=_sum(_s(1.3, 5.0), _c(1.5, 3.0)))
    base = ch9_reference()
    path = ref.AxesTrajectory(base.x, base.y, base.z, Const(0.5))
    mid, half = 1.15, 0.15 / 1.15  # 1.15 x U[1 - half, 1 + half] = U[1.0, 1.3]
    fields = ("m", "ixx", "iyy", "izz")
    return Scenario(name="ch10-s3", description="Ch.10 Scn 3: eq. 10.40 path to 50 s, psi_d 0.5, "
                    "m and I x U[1, 1.3] per episode, random drag, eq. 10.39, 50 s",
                    reference=path, duration=50.0, disturbance=dist,
                    plant_factors=dict.fromkeys(fields, mid),
                    randomization=RandomizationSpec(dict.fromkeys(fields, half)),
                    param_schedule=RandomDrag(), init=_CH10_INIT, chapter=10, controllers=CH10_CONTROLLERS)
