"""Aerosonde airframe parameters: one frozen, typed object, with each group's source named.

The seed paper (Yang et al., ICUAS 2013) builds its plant with the AeroSim blockset, whose
sample airframe is the Aerosonde; every number here comes from AeroSim's sample
configuration ``aerosondecfg`` (Unmanned Dynamics, 2002) unless a comment says otherwise.

All aerodynamic derivatives are per radian. Rates enter through the non-dimensional groups
``c / (2 Va)`` (pitch rate, alpha-dot) and ``b / (2 Va)`` (roll and yaw rate).

Sign convention (this package): positive effective aileron ``(left - right) / 2`` rolls the
aircraft right (positive roll acceleration); positive effective elevator ``(left + right)/2``
is trailing edge down and pitches the nose down. AeroSim defines positive aileron the other
way round, so its aileron derivatives ``CYda``, ``Clda``, ``Cnda`` appear here with their
signs flipped; the physics is unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from uasfault_env.param_checks import store_floats

#: Standard gravity (m/s^2), ISA.
GRAVITY = 9.80665


@dataclass(frozen=True)
class AerosondeParams:
    """Airframe, aerodynamics and propulsion of the Aerosonde (SI units, rad).

    Override any field with :func:`dataclasses.replace`, or pass the object to
    ``gym.make("UASFault-v0", airframe=...)``.
    """

    # --- Geometry (AeroSim aerosondecfg) ---
    wing_area: float = 0.55  #: S, m^2
    wing_span: float = 2.8956  #: b, m
    chord: float = 0.189941  #: mean aerodynamic chord c, m

    # --- Mass and inertia, gross (full tank) (AeroSim aerosondecfg) ---
    mass: float = 13.5  #: kg
    jx: float = 0.8244  #: kg m^2
    jy: float = 1.135  #: kg m^2
    jz: float = 1.759  #: kg m^2
    jxz: float = 0.1204  #: kg m^2
    cg: tuple[float, float, float] = (0.159, 0.0, 0.090)  #: CG location, body axes, m
    aero_centre: tuple[float, float, float] = (0.1425, 0.0, 0.0)  #: rAC, body axes, m
    prop_hub: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: rHub, body axes, m

    # --- Lift (AeroSim aerosondecfg) ---
    cl0: float = 0.23
    cl_alpha: float = 5.6106
    cl_q: float = 7.9543
    cl_alpha_dot: float = 1.9724
    cl_de: float = 0.13

    # --- Drag (AeroSim aerosondecfg): CDmin + (CL - CL_mind)^2 / (pi e AR) + |control| terms
    cd_min: float = 0.0434
    cl_mind: float = 0.23  #: lift coefficient at minimum drag
    oswald: float = 0.75  #: Oswald efficiency e
    cd_de: float = 0.0135  #: per rad of |elevator|
    cd_da: float = 0.0302  #: per rad of |aileron|

    # --- Side force (AeroSim; aileron sign flipped to this package's convention) ---
    cy_beta: float = -0.83
    cy_p: float = 0.0
    cy_r: float = 0.0
    cy_da: float = 0.075

    # --- Pitch moment (AeroSim aerosondecfg) ---
    cm0: float = 0.135
    cm_alpha: float = -2.7397
    cm_q: float = -38.2067
    cm_alpha_dot: float = -10.3796
    cm_de: float = -0.9918

    # --- Roll moment (AeroSim; aileron sign flipped) ---
    cl_beta: float = -0.13
    cl_p: float = -0.5051
    cl_r: float = 0.2519
    cl_da: float = 0.1695

    # --- Yaw moment (AeroSim; aileron sign flipped) ---
    cn_beta: float = 0.0726
    cn_p: float = -0.069
    cn_r: float = -0.0946
    cn_da: float = -0.0108

    # --- Propeller and engine (AeroSim aerosondecfg) ---
    prop_radius: float = 0.254  #: m
    prop_inertia: float = 0.002  #: kg m^2
    engine_inertia: float = 1e-4  #: kg m^2
    #: Manifold pressure at zero throttle, kPa (our choice: the lower edge of the power table).
    map_min_kpa: float = 60.0

    # --- Model validity box (AeroSim): outside it the env terminates ---
    airspeed_range: tuple[float, float] = (15.0, 50.0)  #: m/s
    alpha_range: tuple[float, float] = (-0.1, 0.3)  #: rad
    beta_range: tuple[float, float] = (-0.5, 0.5)  #: rad

    def __post_init__(self) -> None:
        store_floats(self)
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"AerosondeParams.{f.name} must be finite numbers, got {value!r}")
        for name in ("wing_area", "wing_span", "chord", "mass", "jx", "jy", "jz", "prop_radius",
                     "prop_inertia", "engine_inertia", "oswald"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"AerosondeParams.{name} must be > 0, got {getattr(self, name)}")
        if self.jx * self.jz - self.jxz**2 <= 0.0:
            raise ValueError("AerosondeParams.jxz: inertia tensor must be positive definite")

    def kernel(self) -> KernelParams:
        """Flatten into the numba-friendly :class:`KernelParams` with derived constants."""
        gamma = self.jx * self.jz - self.jxz**2
        arm_ac = np.subtract(self.aero_centre, self.cg)
        arm_hub = np.subtract(self.prop_hub, self.cg)
        return KernelParams(
            S=self.wing_area, b=self.wing_span, c=self.chord, mass=self.mass,
            jy=self.jy,
            k1=self.jxz * (self.jx - self.jy + self.jz) / gamma,
            k2=(self.jz * (self.jz - self.jy) + self.jxz**2) / gamma,
            k3=self.jz / gamma, k4=self.jxz / gamma,
            k5=(self.jz - self.jx) / self.jy, k6=self.jxz / self.jy, k7=1.0 / self.jy,
            k8=((self.jx - self.jy) * self.jx + self.jxz**2) / gamma, k9=self.jx / gamma,
            ac_x=float(arm_ac[0]), ac_y=float(arm_ac[1]), ac_z=float(arm_ac[2]),
            hub_x=float(arm_hub[0]), hub_y=float(arm_hub[1]), hub_z=float(arm_hub[2]),
            cl0=self.cl0, cl_alpha=self.cl_alpha, cl_q=self.cl_q,
            cl_alpha_dot=self.cl_alpha_dot, cl_de=self.cl_de,
            cd_min=self.cd_min, cl_mind=self.cl_mind,
            k_induced=1.0 / (math.pi * self.oswald * self.wing_span**2 / self.wing_area),
            cd_de=self.cd_de, cd_da=self.cd_da,
            cy_beta=self.cy_beta, cy_p=self.cy_p, cy_r=self.cy_r, cy_da=self.cy_da,
            cm0=self.cm0, cm_alpha=self.cm_alpha, cm_q=self.cm_q,
            cm_alpha_dot=self.cm_alpha_dot, cm_de=self.cm_de,
            cl_beta=self.cl_beta, cl_p=self.cl_p, cl_r=self.cl_r, cl_da=self.cl_da,
            cn_beta=self.cn_beta, cn_p=self.cn_p, cn_r=self.cn_r, cn_da=self.cn_da,
            g=GRAVITY,
            prop_diameter=2.0 * self.prop_radius,
            shaft_inertia=self.prop_inertia + self.engine_inertia,
            map_min_kpa=self.map_min_kpa,
        )


class KernelParams(NamedTuple):
    """Flat float record the compiled kernels read (derived from :class:`AerosondeParams`).

    ``k1`` .. ``k9`` are the inertia constants of the paper's eqs. (4)-(6) in the forms of
    Beard & McLain (Gamma_1 .. Gamma_8, with ``k7 = 1 / Jy``):
    ``p' = k1 p q - k2 q r + k3 l + k4 n``, ``q' = k5 p r - k6 (p^2 - r^2) + k7 m``,
    ``r' = k8 p q - k1 q r + k4 l + k9 n``. (The paper prints k1 and k2 garbled.)
    ``ac_*`` and ``hub_*`` are the moment arms from the CG to the aerodynamic centre and
    to the propeller hub (m).
    """

    S: float
    b: float
    c: float
    mass: float
    jy: float
    k1: float
    k2: float
    k3: float
    k4: float
    k5: float
    k6: float
    k7: float
    k8: float
    k9: float
    ac_x: float
    ac_y: float
    ac_z: float
    hub_x: float
    hub_y: float
    hub_z: float
    cl0: float
    cl_alpha: float
    cl_q: float
    cl_alpha_dot: float
    cl_de: float
    cd_min: float
    cl_mind: float
    k_induced: float
    cd_de: float
    cd_da: float
    cy_beta: float
    cy_p: float
    cy_r: float
    cy_da: float
    cm0: float
    cm_alpha: float
    cm_q: float
    cm_alpha_dot: float
    cm_de: float
    cl_beta: float
    cl_p: float
    cl_r: float
    cl_da: float
    cn_beta: float
    cn_p: float
    cn_r: float
    cn_da: float
    g: float
    prop_diameter: float
    shaft_inertia: float
    map_min_kpa: float


#: The dtype of every :func:`kernel_record`: one object, because numba's dispatch
#: recognises a structured dtype quickly only if it is the very object it saw before
#: (an equal copy costs about 2 us per call).
KERNEL_DTYPE = np.dtype([(name, np.float64) for name in KernelParams._fields])


def kernel_record(kp: KernelParams) -> np.ndarray:
    """``kp`` as a one-element structured array, for compiled entry points called every step.

    numba unboxes a tuple argument field by field (about 3 us per call for these 51
    fields), an array in about 0.2 us. An entry point takes the array and passes
    ``record[0]`` on: a numba record, whose fields read as the tuple's (``kp.mass``).
    """
    return np.array([tuple(kp)], dtype=KERNEL_DTYPE)
