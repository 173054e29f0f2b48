"""Book scenarios of chapter 3 (docs/tasks.md#book-scenarios).

All three fly the ``book`` preset (ideal actuators, Table A.1 drag, no wind) with the corrected Table A.1 set
``BOOK_QUAV``, at ctrl_dt = sim_dt = 1 ms, start at rest, and stop only on divergence (docs/tasks.md#termination). The
disturbances are accelerations in the channels of ``quav_gym.disturbances`` (docs/model.md#additive-disturbances).

* ``ch3-s1`` (alias ``ch3-constant-steps``): section 3.4.1, staggered unit step disturbances and the piecewise
  reference :func:`book_piecewise_reference`, 80 s; ST-PID-ISMC against ISMC.
* ``ch3-s2``: section 3.4.2, 0.5 cos t on every channel, a climbing circle, 40 s; ST-PID-ISMC against ISMC.
* ``ch3-s3``: section 3.8, 0.4 cos t on every channel, x_d = cos t, y_d = cos t + 2 (as printed), 40 s;
  MSTFTSMC against ST-SMC.

The wind hover of docs/tasks.md#ch3-wind-hover (``ch3-wind-hover``) is a task, defined in
:mod:`quav_gym.scenarios.tasks`.
"""

from __future__ import annotations

import math

from quav_gym import reference as ref
from quav_gym.disturbances import channels
from quav_gym.params import BOOK_QUAV
from quav_gym.scenarios.base import InitialState, Scenario, scenario

__all__ = ["book_piecewise_reference"]


def book_piecewise_reference(yaw: ref.AxisFunction | float = 0.0) -> ref.AxesTrajectory:
    """The piecewise position reference of Ch. 3 Scenario 1 (eqs. 3.45-3.46), shared by ch6-s3/s4 and ch8-s3.

    The pieces join continuously (C0 only; each piece's analytic derivatives are used,
    docs/tasks.md#shared-piecewise-reference):

    * x_d [m]: 0.5 cos(0.5 t) on [0, 4 pi), 0.5 on [4 pi, 20), 0.25 t - 4.5 on [20, 30), 3 from 30 s on.
    * y_d [m]: 0.5 sin(0.5 t) on [0, 4 pi), 0.25 t - 3.14 on [4 pi, 20), 5 - pi on [20, 30),
      -0.2358 t + 8.94 on [30, 40), -0.5 from 40 s on.
    * z_d [m]: 0.125 t + 1 on [0, 4 pi), pi/2 + 1 on [4 pi, 40), exp(-0.2 t + 8.944) from 40 s on (a landing).

    Args:
        yaw: Desired yaw psi_d as an axis function of time, or a constant [rad]. Ch. 3 uses
            pi/4 before 50 s and 0 after; Ch. 6 and Ch. 8 use their own.

    Returns:
        The trajectory.
    """
    t1 = 4.0 * math.pi  # s, end of the circular arc
    x = ref.Piecewise((t1, 20.0, 30.0), (ref.cosine(0.5, 0.5), ref.Const(0.5), ref.Linear(0.25, -4.5),
                                         ref.Const(3.0)))
    y = ref.Piecewise((t1, 20.0, 30.0, 40.0), (ref.Sinusoid(0.5, 0.5), ref.Linear(0.25, -3.14),
                                               ref.Const(5.0 - math.pi), ref.Linear(-0.2358, 8.94),
                                               ref.Const(-0.5)))
    z = ref.Piecewise((t1, 40.0), (ref.Linear(0.125, 1.0), ref.Const(0.5 * math.pi + 1.0),
                                   ref.Exponential(1.0, -0.2, 8.944)))
    yaw_f = ref.Const(float(yaw)) if isinstance(yaw, (int, float)) else yaw
    return ref.AxesTrajectory(x, y, z, yaw_f)


@scenario("ch3-s1", aliases=("ch3-constant-steps",))
def ch3_s1() -> Scenario:
    """Ch. 3 Scenario 1 (section 3.4.1, eqs. 3.42-3.46): constant step disturbances, piecewise path, 80 s.

    d_x, d_phi, d_y, d_theta, d_z, d_psi step from 0 to 1 (m/s^2 or rad/s^2) at 5, 10, 15, 20, 25, 30 s and
    stay at 1 to the end (the book defines them on [0, 40] s, the references run to 80 s: docs/tasks.md#ch3-s1). Start
    at the origin with psi = 0.5 rad; psi_d = pi/4 until 50 s, then 0.
    """
    d = channels(x=ref.steps((0.0, 5.0), (0.0, 1.0)), phi=ref.steps((0.0, 10.0), (0.0, 1.0)),
                 y=ref.steps((0.0, 15.0), (0.0, 1.0)), theta=ref.steps((0.0, 20.0), (0.0, 1.0)),
                 z=ref.steps((0.0, 25.0), (0.0, 1.0)), psi=ref.steps((0.0, 30.0), (0.0, 1.0)))
    yaw = ref.steps((0.0, 50.0), (0.25 * math.pi, 0.0))
    return Scenario(name="ch3-s1",
                    description="Ch. 3 S1: unit step disturbances every 5 s on x, phi, y, theta, z, psi; "
                    "piecewise reference with a landing; 80 s", reference=book_piecewise_reference(yaw),
                    duration=80.0, preset="book", nominal=BOOK_QUAV, disturbance=d,
                    init=InitialState(pos=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.5)),
                    ctrl_dt=0.001, sim_dt=0.001, chapter=3, controllers=("st-pid-ismc", "ismc"))


@scenario("ch3-s2")
def ch3_s2() -> Scenario:
    """Ch. 3 Scenario 2 (section 3.4.2, eq. 3.47): d_i = 0.5 cos t on all six channels, 40 s (docs/tasks.md#ch3-s2).

    x_d = cos t + 1, y_d = sin t + 1, z_d = 0.5 t + 1 [m], psi_d = 0.5 sin t [rad]; start at (0.5, 0.5, 1) m
    with psi = 0.5 rad.
    """
    dist = ref.cosine(0.5, 1.0)
    d = channels(x=dist, y=dist, z=dist, phi=dist, theta=dist, psi=dist)
    traj = ref.AxesTrajectory(ref.cosine(1.0, 1.0, offset=1.0), ref.Sinusoid(1.0, 1.0, offset=1.0),
                              ref.Linear(0.5, 1.0), ref.Sinusoid(0.5, 1.0))
    return Scenario(name="ch3-s2", description="Ch. 3 S2: 0.5 cos t on every channel, climbing circle, 40 s",
                    reference=traj, duration=40.0, preset="book", nominal=BOOK_QUAV, disturbance=d,
                    init=InitialState(pos=(0.5, 0.5, 1.0), euler=(0.0, 0.0, 0.5)),
                    ctrl_dt=0.001, sim_dt=0.001, chapter=3, controllers=("st-pid-ismc", "ismc"))


@scenario("ch3-s3")
def ch3_s3() -> Scenario:
    """Ch. 3 Scenario 3 (section 3.8, eq. 3.75): d_i = 0.4 cos t on all six channels, 40 s.

    x_d = cos t, y_d = cos t + 2 (printed so, docs/tasks.md#ch3-s3), z_d = 0.5 t + 5 [m], psi_d = 0.5 rad; start at
    (0, -2, -2) m, level, psi = 0.
    """
    dist = ref.cosine(0.4, 1.0)
    d = channels(x=dist, y=dist, z=dist, phi=dist, theta=dist, psi=dist)
    traj = ref.AxesTrajectory(ref.cosine(1.0, 1.0), ref.cosine(1.0, 1.0, offset=2.0), ref.Linear(0.5, 5.0),
                              ref.Const(0.5))
    return Scenario(name="ch3-s3", description="Ch. 3 S3: 0.4 cos t on every channel, start 7 m below the "
                    "reference, 40 s", reference=traj, duration=40.0, preset="book", nominal=BOOK_QUAV,
                    disturbance=d, init=InitialState(pos=(0.0, -2.0, -2.0), euler=(0.0, 0.0, 0.0)),
                    ctrl_dt=0.001, sim_dt=0.001, chapter=3, controllers=("mstftsmc", "st-smc"))
