"""The only place that knows the observation and action layouts of ``QuavWind-v0``.

Observation (``float32``, fixed scaling so a value of order 1 is a typical magnitude; ``decode_obs`` inverts
``encode_obs`` up to float32 rounding):

=========  ==========================================  ==============
slice      quantity                                    scale (divide)
=========  ==========================================  ==============
0:3        position (x, y, z) [m]                      10
3:6        velocity [m/s]                              5
6:9        Euler angles (phi, theta, psi) [rad]        pi
9:12       Euler rates [rad/s]                         10
12:15      body rates (p, q, r) [rad/s]                10
15:19      measured rotor speeds Omega_1..4 [rad/s]    500
19:22      reference position [m]                      10
22:25      reference velocity [m/s]                    5
25:28      reference acceleration [m/s^2]              10
28:31      reference yaw [rad], rate, acceleration     pi, 5, 10
31:37      direct attitude reference (phi_d, theta_d,  1, 5, 50
           rates, accelerations) or zeros
37         1 if a direct attitude reference is given   1
38:41      position error (pos - ref) [m]              1   (redundant, for learning)
41:41+3K   reference position preview at t + k*dt_p    10
=========  ==========================================  ==============

The true wind and the true (randomised) parameters are never observed; they are reported in ``info``.

Actions (``"wrench"`` mode, a in [-1, 1]^4, a = 0 is hover with the **nominal** parameters, docs/model.md#action):
thrust u1 = T_h (1 + a0) for a0 < 0 and T_h + a0 (T_max - T_h) for a0 >= 0, so the box spans exactly
0..T_max; torques u_i = a_i tau_max_i. With real actuators T_max and tau_max are the rotors' limits; with ideal
actuators (``book`` preset) the box spans 0..60 N and +-10 N m so no book scenario is clipped.
``"rotor_speeds"`` mode maps each a_i the same piecewise-linear way to 0..Omega_h..Omega_max.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numba import njit

from quav_gym.dynamics import State
from quav_gym.motors import wrench_limits
from quav_gym.params import QuadParams, hover_rotor_speed, hover_thrust
from quav_gym.reference import RefPoint

Array = npt.NDArray[np.float64]

#: Number of preview points and their spacing [s].
PREVIEW_N = 3
PREVIEW_DT = 0.25

_SCALES = np.concatenate([
    np.full(3, 10.0), np.full(3, 5.0), np.full(3, math.pi), np.full(3, 10.0), np.full(3, 10.0), np.full(4, 500.0),
    np.full(3, 10.0), np.full(3, 5.0), np.full(3, 10.0), [math.pi, 5.0, 10.0],
    [1.0, 1.0, 5.0, 5.0, 50.0, 50.0], [1.0], np.full(3, 1.0), np.full(3 * PREVIEW_N, 10.0),
])
OBS_DIM = _SCALES.size
(S_POS, S_VEL, S_EULER, S_EULER_RATE, S_BODY_RATE, S_ROTORS, S_REF_POS, S_REF_VEL, S_REF_ACC, S_REF_YAW,
 S_ATT, S_ATT_FLAG, S_POS_ERR, S_PREVIEW) = (
    slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15), slice(15, 19), slice(19, 22),
    slice(22, 25), slice(25, 28), slice(28, 31), slice(31, 37), slice(37, 38), slice(38, 41),
    slice(41, 41 + 3 * PREVIEW_N))

#: Box of the ideal-actuator (book) action mapping: thrust 0..BOOK_T_MAX [N], torques +-BOOK_TAU_MAX [N m].
BOOK_T_MAX = 60.0
BOOK_TAU_MAX = 10.0
#: Rotor speed of a = +1 in rotor_speeds mode with ideal actuators [rad/s] (about 50 N of total thrust).
BOOK_OMEGA_MAX = 700.0


@dataclass(frozen=True)
class Observation:
    """A decoded observation: what the vehicle measures, the reference and its preview."""

    state: State
    ref: RefPoint
    preview: Array  # (PREVIEW_N, 3) or (n, PREVIEW_N, 3) reference positions at t + k * PREVIEW_DT [m]


#: Layout of a reference row (what the engine tabulates per control step): obs slices 19:38 unscaled, i.e.
#: position (3) [m], velocity (3), acceleration (3), yaw, yaw rate, yaw acceleration, direct attitude
#: reference (6) and its flag.
REF_DIM = 19
SCALES = _SCALES


def ref_row(ref: RefPoint) -> Array:
    """The :data:`REF_DIM` row of a reference point (zeros and flag 0 without a direct attitude reference)."""
    row = np.zeros(REF_DIM)
    row[0:3], row[3:6], row[6:9] = ref.pos, ref.vel, ref.acc
    row[9:12] = (ref.yaw, ref.yaw_rate, ref.yaw_acc)
    if ref.att is not None:
        row[12:18], row[18] = ref.att, 1.0
    return row


@njit(cache=True)
def encode_1(meas: Array, rotors: Array, ref: Array, preview: Array, scales: Array, out: npt.NDArray[np.float32]
             ) -> None:
    """Write one scaled float32 observation into ``out`` (the one encoder; :func:`encode_obs` wraps it).

    Args:
        meas: Measured position, velocity, Euler angles, Euler rates and body rates (15,), SI.
        rotors: Measured rotor speeds (4,) [rad/s].
        ref: Reference row (:data:`REF_DIM`,), see :func:`ref_row`.
        preview: Preview positions, flattened (3 * PREVIEW_N,) [m].
        scales: :data:`SCALES`.
        out: Output (OBS_DIM,) float32.
    """
    for i in range(15):
        out[i] = meas[i] / scales[i]
    for i in range(4):
        out[15 + i] = rotors[i] / scales[15 + i]
    for i in range(REF_DIM):
        out[19 + i] = ref[i] / scales[19 + i]
    for i in range(3):
        out[38 + i] = (meas[i] - ref[i]) / scales[38 + i]
    for i in range(preview.shape[0]):
        out[41 + i] = preview[i] / scales[41 + i]


def encode_obs(state: State, ref: RefPoint, preview: Array) -> npt.NDArray[np.float32]:
    """Pack a state, reference and preview (PREVIEW_N, 3) [m] into the scaled float32 observation."""
    meas = np.concatenate([state.pos, state.vel, state.euler, state.euler_rate, state.body_rate]).astype(np.float64)
    out = np.empty(OBS_DIM, np.float32)
    encode_1(meas, np.ascontiguousarray(state.rotor_speeds, np.float64), ref_row(ref),
             np.ascontiguousarray(preview, np.float64).ravel(), _SCALES, out)
    return out


def decode_obs(obs: npt.ArrayLike) -> Observation:
    """Exact inverse of :func:`encode_obs` (up to float32 rounding), for one observation or a batch.

    Args:
        obs: One observation (OBS_DIM,) or a batch (n, OBS_DIM).

    Returns:
        For one observation: state fields (3,)/(4,), reference yaw fields floats, att (6,) or None, preview
        (PREVIEW_N, 3). For a batch, the same with a leading axis n (yaw fields (n,)); ``ref.att`` is None iff
        the attitude-reference flag is 0 in every row (rows without the flag then carry their encoded zeros).
    """
    o = obs if type(obs) is np.ndarray and obs.dtype == np.float64 else np.asarray(obs, dtype=np.float64)
    if o.ndim not in (1, 2) or o.shape[-1] != OBS_DIM:
        raise ValueError(f"decode_obs expects an observation ({OBS_DIM},) or a batch (n, {OBS_DIM}), got {o.shape}")
    single = o.ndim == 1
    raw = o * _SCALES
    state = State(pos=raw[..., S_POS].copy(), vel=raw[..., S_VEL].copy(), euler=raw[..., S_EULER].copy(),
                  euler_rate=raw[..., S_EULER_RATE].copy(), body_rate=raw[..., S_BODY_RATE].copy(),
                  rotor_speeds=raw[..., S_ROTORS].copy())
    yaw = raw[..., S_REF_YAW]
    has_att = bool((raw[..., S_ATT_FLAG] > 0.5).any())
    att = raw[..., S_ATT].copy() if has_att else None
    if single:
        ref = RefPoint(pos=raw[S_REF_POS].copy(), vel=raw[S_REF_VEL].copy(), acc=raw[S_REF_ACC].copy(),
                       yaw=float(yaw[0]), yaw_rate=float(yaw[1]), yaw_acc=float(yaw[2]), att=att)
    else:
        ref = RefPoint(pos=raw[:, S_REF_POS].copy(), vel=raw[:, S_REF_VEL].copy(), acc=raw[:, S_REF_ACC].copy(),
                       yaw=yaw[:, 0].copy(), yaw_rate=yaw[:, 1].copy(), yaw_acc=yaw[:, 2].copy(), att=att)
    preview = raw[..., S_PREVIEW].reshape(*o.shape[:-1], PREVIEW_N, 3).copy()
    return Observation(state=state, ref=ref, preview=preview)


@functools.lru_cache(maxsize=1024)
def wrench_scale(p: QuadParams) -> tuple[float, float, Array]:
    """(hover thrust T_h [N], largest thrust T_max [N], torque scales (3,) [N m], read-only) of the action box.

    Cached per parameter set: it is called on every step by the env and by every policy.
    """
    if p.ideal_actuators:
        tau = np.full(3, BOOK_TAU_MAX)
        t_h, t_max = hover_thrust(p), BOOK_T_MAX
    else:
        t_max, tau_rp, tau_y = wrench_limits(p)
        t_h, tau = hover_thrust(p), np.array([tau_rp, tau_rp, tau_y])
    tau.setflags(write=False)
    return t_h, t_max, tau


def _pw_forward(a: Array, mid: float, top: float) -> Array:
    """Piecewise-linear map [-1, 0, 1] -> [0, mid, top]."""
    return np.where(a < 0.0, mid * (1.0 + a), mid + a * (top - mid))


def _pw_inverse(v: Array, mid: float, top: float) -> Array:
    return np.where(v < mid, v / mid - 1.0, (v - mid) / (top - mid))


def action_to_wrench(a: npt.ArrayLike, p: QuadParams) -> Array:
    """Normalised action [-1, 1]^4 -> wrench (u1 [N], u2, u3, u4 [N m]) with nominal parameters ``p``."""
    x = np.asarray(a, dtype=np.float64)
    t_h, t_max, tau = wrench_scale(p)
    out = np.empty(x.shape)
    out[..., 0] = _pw_forward(x[..., 0], t_h, t_max)
    out[..., 1:] = x[..., 1:] * tau
    return out


def wrench_to_action(u: npt.ArrayLike, p: QuadParams) -> Array:
    """Inverse of :func:`action_to_wrench` (not clipped: values beyond the box map outside [-1, 1])."""
    x = np.asarray(u, dtype=np.float64)
    t_h, t_max, tau = wrench_scale(p)
    out = np.empty(x.shape)
    out[..., 0] = _pw_inverse(x[..., 0], t_h, t_max)
    out[..., 1:] = x[..., 1:] / tau
    return out


def _omega_top(p: QuadParams) -> float:
    return BOOK_OMEGA_MAX if p.ideal_actuators else p.omega_max


def action_to_rotor_speeds(a: npt.ArrayLike, p: QuadParams) -> Array:
    """Normalised action [-1, 1]^4 -> rotor speed commands [rad/s]: -1 -> 0, 0 -> hover, +1 -> Omega_max."""
    return _pw_forward(np.asarray(a, dtype=np.float64), hover_rotor_speed(p), _omega_top(p))


def rotor_speeds_to_action(omega: npt.ArrayLike, p: QuadParams) -> Array:
    """Inverse of :func:`action_to_rotor_speeds`."""
    return _pw_inverse(np.asarray(omega, dtype=np.float64), hover_rotor_speed(p), _omega_top(p))
