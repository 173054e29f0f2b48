"""Book scenarios of chapters 4 and 5.

See docs/tasks.md#book-scenarios, docs/tasks.md#scenario-ids, docs/model.md#time-varying-plant-parameters.

All fly the ``book`` preset (ideal actuators, Table A.1 drag, no wind) with the corrected Table A.1 set
``BOOK_QUAV`` at ctrl_dt = sim_dt = 1 ms, and stop only on divergence (docs/tasks.md#termination). Disturbances are
accelerations added to the model (docs/tasks.md#common-settings).

* ``ch4-s1`` (S4.3): Table 4.1 step square from the origin, persistent 1 m/s^2 steps on x, y, z at 5, 15, 25 s
  (amplitude and duration [ASSUMED], docs/tasks.md#ch4-s1), 80 s; B-ITSMC against SMC and B-SMC.
* ``ch4-s1-pulse``: the same with 1 s pulses instead of persistent steps (the docs/tasks.md#ch4-s1 variant).
* ``ch4-s2`` (S4.5): the eq. (4.40)-(4.42) square with psi_d = 0.5 rad, sinusoidal disturbances and the drag
  variation k_i (1 + 0.5 sin 0.2 t) of :class:`DragVariation` (profiles [ASSUMED], docs/tasks.md#ch4-s2), 60 s; AGNSMC
  against ST-PID-ISMC.
* ``ch5-s1``: Table 4.1 square, no disturbance, 60 s (docs/tasks.md#ch5-s1); AB-ABFTSMC against B-SMC and SMC.
* ``ch5-s2-plus`` / ``ch5-s2-minus``: as ch5-s1 plus d_i = 0.01 cos(0.1 t) m/s^2, d_j = 0.5 cos(0.7 t)
  rad/s^2, and m, Ixx, Iyy, Izz of the plant +30 % / -30 % (docs/tasks.md#ch5-s2-plus); AB-ABFTSMC against SMC-2 and the
  full (integral) backstepping.

The comparators' Ch. 4-5 gain sets are ``gains="ch4"`` for ``b-smc`` and ``ib-smc`` (their default sets are
the Ch. 6 ones); ``smc`` and ``smc2`` default to theirs (docs/controllers.md#registry-ids). ST-PID-ISMC's ch4 variant
(the printed "sign" variant of S4.5) is ``st_placement="control", sw="sign"`` (docs/controllers.md#st-pid-ismc-3).
``controllers`` holds registry ids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quav_gym import reference as ref
from quav_gym.disturbances import Disturbance, NoDisturbance, Window, channels
from quav_gym.params import BOOK_QUAV, QuadParams
from quav_gym.randomize import ParamSchedule
from quav_gym.scenarios.base import InitialState, Scenario, scenario

__all__ = ["DragVariation", "table_4_1_reference"]

#: Plant factors of the +-30 % runs of Ch. 5 Scenario 2 (mass and the three inertias, plant only).
_CH5_FIELDS = ("m", "ixx", "iyy", "izz")


def table_4_1_reference(yaw_switch: bool = True) -> ref.AxesTrajectory:
    """The step square of Table 4.1 (also eqs. 4.40-4.42 and Ch. 5, 6 S1), all derivatives zero.

    x_d = 0.6 m before 10 s and from 30 s on, else 0.3; y_d = 0.6 before 20 s and from 40 s on, else 0.3;
    z_d = 0.6 before 50 s, then 0 (a landing).

    Args:
        yaw_switch: True: psi_d = 0.5 rad before 50 s, then 0 (Table 4.1); False: 0.5 rad throughout
            (eq. 4.42, docs/tasks.md#ch4-s2).

    Returns:
        The trajectory.
    """
    x = ref.steps((0.0, 10.0, 30.0), (0.6, 0.3, 0.6))
    y = ref.steps((0.0, 20.0, 40.0), (0.6, 0.3, 0.6))
    z = ref.steps((0.0, 50.0), (0.6, 0.0))
    yaw = ref.steps((0.0, 50.0), (0.5, 0.0)) if yaw_switch else ref.Const(0.5)
    return ref.AxesTrajectory(x, y, z, yaw)


@dataclass
class DragVariation(ParamSchedule):
    """Drag coefficients varying as k_i(t) = k_i0 (1 + amp sin(omega t)), i = 1..6 (S4.5, Fig. 4.9 [ASSUMED]).

    The controllers keep the nominal k_i; the variation is part of the disturbance.

    Attributes:
        amp: Relative amplitude of the variation.
        omega: Angular frequency [rad/s].
    """

    amp: float = 0.5
    omega: float = 0.2  # rad/s

    def reset(self, plant: QuadParams, rng: np.random.Generator) -> None:
        """Start an episode around ``plant`` (deterministic: ``rng`` is not used)."""
        self.plant = plant

    def __call__(self, t: float) -> QuadParams:
        """The plant at time t [s] with both drag triples scaled by 1 + amp sin(omega t)."""
        f = 1.0 + self.amp * math.sin(self.omega * t)
        return self.plant.scaled(k_trans=f, k_rot=f)


def _step_on(t0: float, amp: float = 1.0) -> Window:
    return Window(ref.Const(amp), t_start=t0)


def _pulse(t0: float, width: float = 1.0, amp: float = 1.0) -> Window:
    return Window(ref.Const(amp), t_start=t0, t_end=t0 + width)


def _ch4(name: str, description: str, reference: ref.Trajectory, duration: float, chapter: int,
         controllers: tuple[str, ...], disturbance: Disturbance | None = None,
         init: InitialState | None = None, plant_factors: dict[str, float] | None = None,
         param_schedule: ParamSchedule | None = None) -> Scenario:
    # The Ch. 4-5 comparisons use the Ch. 4 gain sets of the shared comparators (docs/controllers.md#registry-ids), and
    # S4.5's ST-PID-ISMC row is the printed placement with sign switching (docs/controllers.md#st-pid-ismc-3).
    config = {cid: CH45_CONTROLLER_CONFIG[cid] for cid in controllers if cid in CH45_CONTROLLER_CONFIG}
    return Scenario(name=name, description=description, reference=reference, duration=duration, preset="book",
                    nominal=BOOK_QUAV, disturbance=disturbance or NoDisturbance(),
                    plant_factors=plant_factors or {}, param_schedule=param_schedule,
                    init=init or InitialState(pos=(0.0, 0.0, 0.0)), ctrl_dt=0.001, sim_dt=0.001,
                    chapter=chapter, controllers=controllers, controller_config=config)


#: Options of the comparators in the Ch. 4-5 scenarios (applied by ControllerPolicy when built by id).
CH45_CONTROLLER_CONFIG: dict[str, dict[str, str]] = {
    "smc": {"gains": "ch4"},
    "b-smc": {"gains": "ch4"},
    "ib-smc": {"gains": "ch4"},
    "st-pid-ismc": {"st_placement": "control", "sw": "sign"},
}


@scenario("ch4-s1")
def ch4_s1() -> Scenario:
    """S4.3 (Ch. 4.3): Table 4.1 square from the origin, persistent 1 m/s^2 steps on x, y, z at 5/15/25 s."""
    d = channels(x=_step_on(5.0), y=_step_on(15.0), z=_step_on(25.0))
    return _ch4("ch4-s1", "S4.3: Table 4.1 step square from the origin, psi_d 0.5 -> 0 at 50 s; persistent "
                "1 m/s^2 steps on x, y, z at 5, 15, 25 s; 80 s", table_4_1_reference(), 80.0, chapter=4,
                controllers=("b-itsmc", "smc", "b-smc"), disturbance=d)


@scenario("ch4-s1-pulse")
def ch4_s1_pulse() -> Scenario:
    """S4.3 with 1 s pulses of 1 m/s^2 on x, y, z starting at 5, 15, 25 s (docs/tasks.md#ch4-s1 variant)."""
    d = channels(x=_pulse(5.0), y=_pulse(15.0), z=_pulse(25.0))
    return _ch4("ch4-s1-pulse", "S4.3 variant: Table 4.1 square, 1 s pulses of 1 m/s^2 on x, y, z at 5, 15, "
                "25 s; 80 s", table_4_1_reference(), 80.0, chapter=4, controllers=("b-itsmc", "smc", "b-smc"),
                disturbance=d)


@scenario("ch4-s2")
def ch4_s2() -> Scenario:
    """S4.5 (Ch. 4.5): square of eqs. 4.40-4.42, psi_d = 0.5 rad, sinusoidal disturbances, drag variation."""
    d = channels(x=ref.Sinusoid(0.5, 0.5), y=ref.cosine(0.5, 0.5), z=ref.Sinusoid(0.5, 0.3),
                 phi=ref.Sinusoid(0.2, 1.0), theta=ref.cosine(0.2, 1.0), psi=ref.Sinusoid(0.2, 0.5))
    return _ch4("ch4-s2", "S4.5: square, psi_d = 0.5 rad; d = 0.5 sin(0.5t), 0.5 cos(0.5t), 0.5 sin(0.3t) "
                "m/s^2, 0.2 sin t, 0.2 cos t, 0.2 sin(0.5t) rad/s^2; drag k(1 + 0.5 sin 0.2t); 60 s",
                table_4_1_reference(yaw_switch=False), 60.0, chapter=4, controllers=("agnsmc", "st-pid-ismc"),
                disturbance=d, init=InitialState(pos=(0.05, 0.05, 0.01), euler=(0.01, 0.01, 0.01)),
                param_schedule=DragVariation())


@scenario("ch5-s1")
def ch5_s1() -> Scenario:
    """Ch. 5 Scenario 1: Table 4.1 square from the origin, no disturbance, nominal plant, 60 s."""
    return _ch4("ch5-s1", "Ch. 5 S1: Table 4.1 step square from the origin, no disturbance, 60 s",
                table_4_1_reference(), 60.0, chapter=5, controllers=("ab-abftsmc", "b-smc", "smc"))


def _ch5_s2(name: str, factor: float) -> Scenario:
    d = channels(x=ref.cosine(0.01, 0.1), y=ref.cosine(0.01, 0.1), z=ref.cosine(0.01, 0.1),
                 phi=ref.cosine(0.5, 0.7), theta=ref.cosine(0.5, 0.7), psi=ref.cosine(0.5, 0.7))
    pct = round(100 * (factor - 1.0))
    return _ch4(name, f"Ch. 5 S2: Table 4.1 square, d = 0.01 cos(0.1t) m/s^2 and 0.5 cos(0.7t) rad/s^2, "
                f"plant m, Ixx, Iyy, Izz {pct:+d} %; 60 s", table_4_1_reference(), 60.0, chapter=5,
                controllers=("ab-abftsmc", "smc2", "ib-smc"), disturbance=d,
                plant_factors={f: factor for f in _CH5_FIELDS})


@scenario("ch5-s2-plus")
def ch5_s2_plus() -> Scenario:
    """Ch. 5 Scenario 2 with the plant's mass and inertias 30 % above nominal."""
    return _ch5_s2("ch5-s2-plus", 1.3)


@scenario("ch5-s2-minus")
def ch5_s2_minus() -> Scenario:
    """Ch. 5 Scenario 2 with the plant's mass and inertias 30 % below nominal."""
    return _ch5_s2("ch5-s2-minus", 0.7)
