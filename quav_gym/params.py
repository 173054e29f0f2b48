"""Physical parameters of the quadrotor and the two plant presets.

One frozen dataclass, :class:`QuadParams`, holds every coefficient the simulator uses, each with its unit.
The dynamics kernel reads a flat ``float64`` vector built by :meth:`QuadParams.to_array`; the index constants
(``P_M``, ``P_IXX``, ...) are the only place that layout is written down.

Sources (docs/model.md#parameters):

* Table A.1 of Labbadi, Boukal & Cherkaoui (2022) for m, I, I_r and the drag coefficients k1..k6.
* k_p and c_d: Table A.1 prints 2.9842e-3 and 3.2320e-2. Both are transcription errors (k_p is 100x off,
  c_d 1e5x off, docs/model.md#model-1, docs/model.md#model-2); the hover speed and the torque/thrust ratio only make
  sense with k_p = 2.9842e-5 N s^2 and c_d = 3.2320e-7 N m s^2 (docs/model.md#model-2). We use the corrected pair.
* Arm length l = 0.25 m is not in the book; it is the value of the same parameter lineage (docs/model.md#model-3).
* The ``realistic`` preset (environment default) replaces the book's translational drag k1..k3 = 5.567e-4 N s/m,
  with which a 10 m/s wind pushes with only 0.01 m/s^2, by k_t = 0.25 N s/m per body axis (the rotor
  H-force / induced drag, docs/model.md#aerodynamics). A steady 5 m/s wind then pushes the nominal hovering vehicle with
  0.25 * 5 / 0.486 = 2.6 m/s^2 (about 15 deg of tilt to hold position), inside the 1.5-3 m/s^2 of real
  quadrotors of this class. The quadratic parasitic drag 1/2 rho C_D A |v_rel| v_rel is implemented but off
  (C_D A = 0 m^2) by default, as in the reference measurements.
* Realistic actuators: Omega_max = 400 rad/s (thrust/weight 4.0, the ~20 N peak of the book's Fig. 3.17) and
  a motor time constant tau_m = 0.01 s (docs/model.md#model-9); rotational drag -k omega|omega| instead of the
  book's unsigned -k eta_dot^2.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

Preset = Literal["book", "realistic"]

#: Gravitational acceleration used throughout the book [m/s^2].
GRAVITY = 9.81

# Indices of the flat parameter vector read by the compiled dynamics (dynamics.py, motors.py).
P_M, P_IXX, P_IYY, P_IZZ, P_IR, P_KP, P_CD, P_L, P_G = range(9)
P_K1, P_K2, P_K3, P_K4, P_K5, P_K6 = range(9, 15)
P_CDA, P_RHO, P_TAU_M, P_OMEGA_MAX, P_IDEAL, P_ROTDRAG_BOOK = range(15, 21)
N_PARAMS = 21


@dataclass(frozen=True)
class QuadParams:
    """Physical parameters of a '+' quadrotor (rotor 1 front, 2 left, 3 rear, 4 right).

    Attributes:
        m: Total mass [kg].
        ixx: Moment of inertia about body x [kg m^2].
        iyy: Moment of inertia about body y [kg m^2].
        izz: Moment of inertia about body z [kg m^2].
        ir: Rotor (propeller + motor rotor) inertia about its spin axis [kg m^2].
        kp: Thrust coefficient, T_i = kp * Omega_i^2 [N s^2].
        cd: Rotor drag-torque coefficient, Q_i = cd * Omega_i^2 [N m s^2].
        arm: Arm length, centre of gravity to rotor hub [m].
        g: Gravitational acceleration [m/s^2].
        k_trans: Linear translational drag (k1, k2, k3) along the body axes, applied to the air-relative
            velocity [N s/m].
        k_rot: Rotational drag (k4, k5, k6) [N m s^2/rad^2].
        cda: Parasitic drag area C_D * A of the quadratic drag on the air-relative velocity [m^2].
        rho_air: Air density [kg/m^3].
        tau_m: First-order motor time constant [s]; 0 means the rotor speed follows its command instantly.
        omega_max: Rotor speed limit [rad/s]; ``inf`` with ideal actuators.
        ideal_actuators: If True the commanded wrench is applied directly (the book's assumption 2.2) and the
            rotor speeds are only reconstructed from it for the gyroscopic term and the observation.
        rot_drag_book: If True the rotational drag is the book's -k * eta_dot^2 (unsigned square of the
            Euler rates), else the physical -k * omega * |omega| on the body rates.
    """

    m: float = 0.486  # kg, Table A.1
    ixx: float = 3.827e-3  # kg m^2, Table A.1
    iyy: float = 3.827e-3  # kg m^2, Table A.1
    izz: float = 7.6566e-3  # kg m^2, Table A.1
    ir: float = 2.8385e-5  # kg m^2, Table A.1
    kp: float = 2.9842e-5  # N s^2, Table A.1 corrected (printed 2.9842e-3)
    cd: float = 3.2320e-7  # N m s^2, Table A.1 corrected (printed 3.2320e-2)
    arm: float = 0.25  # m, not in the book (docs/model.md#model-3)
    g: float = GRAVITY  # m/s^2
    k_trans: tuple[float, float, float] = (5.567e-4, 5.567e-4, 5.567e-4)  # N s/m, Table A.1 k1..k3
    k_rot: tuple[float, float, float] = (5.567e-4, 5.567e-4, 5.567e-4)  # N m s^2/rad^2, Table A.1 k4..k6
    cda: float = 0.0  # m^2, quadratic parasitic drag off by default (docs/model.md#aerodynamics)
    rho_air: float = 1.293  # kg/m^3, book value (chapter 2)
    tau_m: float = 0.0  # s, ideal in the book (assumption 2.2)
    omega_max: float = math.inf  # rad/s, unlimited in the book
    ideal_actuators: bool = True
    rot_drag_book: bool = True

    def __post_init__(self) -> None:
        """Validate every field so a wrong value fails here, not as a NaN deep in the integrator."""
        positive = {"m": self.m, "ixx": self.ixx, "iyy": self.iyy, "izz": self.izz, "kp": self.kp,
                    "cd": self.cd, "arm": self.arm, "g": self.g, "omega_max": self.omega_max}
        for name, value in positive.items():
            if not (isinstance(value, (int, float)) and value > 0 and not math.isnan(value)):
                raise ValueError(f"QuadParams.{name} must be a positive number, got {value!r}")
        nonneg = {"ir": self.ir, "cda": self.cda, "rho_air": self.rho_air, "tau_m": self.tau_m}
        for name, value in nonneg.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"QuadParams.{name} must be a finite number >= 0, got {value!r}")
        for name in ("k_trans", "k_rot"):
            value = getattr(self, name)
            if len(value) != 3 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"QuadParams.{name} must be three finite numbers, got {value!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value))
        if min(self.k_trans) < 0:
            raise ValueError(f"QuadParams.k_trans must be >= 0, got {self.k_trans!r}")
        if not self.ideal_actuators and not math.isfinite(self.omega_max):
            raise ValueError("QuadParams.omega_max must be finite when ideal_actuators is False")

    @property
    def inertia(self) -> npt.NDArray[np.float64]:
        """Diagonal of the inertia tensor (Ixx, Iyy, Izz) [kg m^2]."""
        return np.array([self.ixx, self.iyy, self.izz])

    def replace(self, **changes: Any) -> QuadParams:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def scaled(self, **factors: float) -> QuadParams:
        """Return a copy with fields multiplied by factors, e.g. ``p.scaled(m=1.3, ixx=1.3)``.

        ``k_trans`` and ``k_rot`` accept one factor for all three axes.
        """
        changes: dict[str, Any] = {}
        for name, f in factors.items():
            value = getattr(self, name)
            changes[name] = tuple(v * f for v in value) if isinstance(value, tuple) else value * f
        return self.replace(**changes)

    def to_array(self) -> npt.NDArray[np.float64]:
        """Flat float64 vector in the layout of the ``P_*`` indices, for the compiled dynamics."""
        a = np.empty(N_PARAMS)
        a[P_M], a[P_IXX], a[P_IYY], a[P_IZZ], a[P_IR] = self.m, self.ixx, self.iyy, self.izz, self.ir
        a[P_KP], a[P_CD], a[P_L], a[P_G] = self.kp, self.cd, self.arm, self.g
        a[P_K1:P_K3 + 1] = self.k_trans
        a[P_K4:P_K6 + 1] = self.k_rot
        a[P_CDA], a[P_RHO], a[P_TAU_M] = self.cda, self.rho_air, self.tau_m
        a[P_OMEGA_MAX] = self.omega_max
        a[P_IDEAL] = 1.0 if self.ideal_actuators else 0.0
        a[P_ROTDRAG_BOOK] = 1.0 if self.rot_drag_book else 0.0
        return a

    def as_array(self) -> npt.NDArray[np.float64]:
        """:meth:`to_array`, computed once per parameter set and read-only (for the per-step hot paths)."""
        return _cached_array(self)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data dict of every field (for ``info["params"]`` and saved configs)."""
        d = dataclasses.asdict(self)
        d["k_trans"] = list(self.k_trans)
        d["k_rot"] = list(self.k_rot)
        return d


#: Table A.1 with the documented corrections (k_p, c_d, arm length): the nominal set of Ch. 3-5 and 8-10.
BOOK_QUAV = QuadParams()

#: The nominal set of Ch. 6-7 (docs/model.md#nominal-parameter-sets): m = 0.74 kg, Ixx = Iyy = 0.004,
#: Izz = 0.0084 kg m^2; everything else as BOOK_QUAV.
CH67_QUAV = BOOK_QUAV.replace(m=0.74, ixx=0.004, iyy=0.004, izz=0.0084)

#: Realistic-preset plant coefficients (see the module docstring for each source).
REALISTIC_K_TRANS = 0.25  # N s/m per body axis, rotor H-force drag replacing k1..k3 (docs/model.md#aerodynamics)
REALISTIC_OMEGA_MAX = 400.0  # rad/s, thrust/weight 4.0 (docs/model.md#model-9)
REALISTIC_TAU_M = 0.01  # s, motor time constant (docs/model.md#model-9)


def apply_preset(p: QuadParams, preset: Preset) -> QuadParams:
    """Return the plant of a preset built on the inertial set ``p`` (mass, inertia, rotor constants).

    Args:
        p: Parameter set supplying mass, inertia, rotor inertia, k_p, c_d, arm length and k4..k6.
        preset: ``"book"``: Table A.1 drag, ideal actuators, book rotational drag (wind nearly invisible).
            ``"realistic"``: k_t = 0.25 N s/m on the air-relative velocity, priority-mixed rotors limited to
            400 rad/s with a 10 ms lag, and physical rotational drag.

    Returns:
        The preset's parameters.
    """
    if preset == "book":
        return p.replace(k_trans=BOOK_QUAV.k_trans, cda=0.0, tau_m=0.0, omega_max=math.inf,
                         ideal_actuators=True, rot_drag_book=True)
    if preset == "realistic":
        return p.replace(k_trans=(REALISTIC_K_TRANS,) * 3, tau_m=REALISTIC_TAU_M, omega_max=REALISTIC_OMEGA_MAX,
                         ideal_actuators=False, rot_drag_book=False)
    raise ValueError(f"preset must be 'book' or 'realistic', got {preset!r}")


#: The environment's default plant: Table A.1 inertias in the realistic preset.
REALISTIC_QUAV = apply_preset(BOOK_QUAV, "realistic")


def hover_thrust(p: QuadParams) -> float:
    """Total thrust that balances gravity, m g [N]."""
    return p.m * p.g


def hover_rotor_speed(p: QuadParams) -> float:
    """Rotor speed at which four equal rotors balance gravity, sqrt(m g / (4 k_p)) [rad/s]."""
    return math.sqrt(p.m * p.g / (4.0 * p.kp))


def max_thrust(p: QuadParams) -> float:
    """Largest total thrust the rotors can produce, 4 k_p Omega_max^2 [N] (inf with ideal actuators)."""
    return 4.0 * p.kp * p.omega_max**2


@functools.lru_cache(maxsize=1024)
def _cached_array(p: QuadParams) -> npt.NDArray[np.float64]:
    a = p.to_array()
    a.setflags(write=False)
    return a
