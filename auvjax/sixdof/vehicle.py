"""The 6-DOF vehicle: a pytree of rigid-body and hydrodynamic coefficients, REMUS 100 by
default (Prestero 2001), the 3-DOF Table 1 vehicle embedded in it, and its TOML section.

Notation of Fossen (2021), *Handbook of Marine Craft Hydrodynamics and Motion Control*,
2nd ed., Wiley (SNAME 1950): body axes x forward, y starboard, z down; velocities
``nu = (u, v, w, p, q, r)`` [m/s, rad/s]; the hydrodynamic derivative ``Y_uv`` is the
sway force per ``u v``, ``Y_vv`` per ``v |v|``, ``Y_vdot`` per ``v_dot``. The origin CO
of the body axes is REMUS's centre of buoyancy. The source of every default is
``docs/sixdof.md``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .._vehicle import VehicleParams

__all__ = ["Vehicle6", "remus100", "from_planar", "without_damping", "without_restoring",
           "check_vehicle6", "load_vehicle6", "vehicle6_from_dict", "G", "DAMPING_FIELDS",
           "LIFT_FIELDS"]

#: Acceleration of gravity [m/s^2] (the value Prestero's weight is converted with).
G = 9.81


class Vehicle6(NamedTuple):
    """Coefficients of the 6-DOF model (:mod:`auvjax.sixdof.kinetics`), SI units.

    The defaults are REMUS 100 (Prestero 2001, docs/sixdof.md lists each source).

    Attributes:
        m: mass [kg]. I_x, I_y, I_z: moments of inertia about CO [kg m^2] (products of
            inertia are taken as zero, as Prestero does).
        x_g, y_g, z_g: centre of gravity in body axes [m]; x_b, y_b, z_b: centre of
            buoyancy [m]. W, B: weight and buoyancy [N].
        X_udot ... N_rdot: diagonal added-mass derivatives [kg] (translation) and
            [kg m^2] (rotation); Y_rdot = N_vdot [kg m], Z_qdot = M_wdot [kg m]: the
            couplings of a body symmetric about its xz- and xy-planes (M_A symmetric).
        X_u ... N_r: linear damping [kg/s], [kg m^2/s] (0 for REMUS; the 3-DOF model's).
        X_uu ... N_rr: quadratic damping X_{u|u|} [kg/m], ..., N_{r|r|} [kg m^2];
            Y_rr, Z_qq [kg m], M_ww, N_vv [kg]: the cross-flow couplings Y_{r|r|} ...
        Y_uv, Y_ur, Z_uw, Z_uq, M_uw, M_uq, N_uv, N_ur: body and fin lift, linear in u
            [kg/m], [kg/rad] ...: Prestero's combined coefficients *less* their
            added-mass (Munk) parts, which the model takes from M_A through C_A(nu).
        L: hull length [m], for scale (look-ahead, drawing).
    """

    m: float = 30.48
    I_x: float = 0.177
    I_y: float = 3.45
    I_z: float = 3.45
    x_g: float = 0.0
    y_g: float = 0.0
    z_g: float = 0.0196
    x_b: float = 0.0
    y_b: float = 0.0
    z_b: float = 0.0
    W: float = 30.48 * G
    B: float = 306.0
    X_udot: float = -0.93
    Y_vdot: float = -35.5
    Z_wdot: float = -35.5
    K_pdot: float = -0.0704
    M_qdot: float = -4.88
    N_rdot: float = -4.88
    Y_rdot: float = 1.93
    Z_qdot: float = -1.93
    X_u: float = 0.0
    Y_v: float = 0.0
    Z_w: float = 0.0
    K_p: float = 0.0
    M_q: float = 0.0
    N_r: float = 0.0
    X_uu: float = -1.62
    Y_vv: float = -1310.0
    Z_ww: float = -131.0
    K_pp: float = -0.130
    M_qq: float = -188.0
    N_rr: float = -94.0
    Y_rr: float = 0.632
    Z_qq: float = -0.632
    M_ww: float = 3.18
    N_vv: float = -3.18
    Y_uv: float = -28.6
    Y_ur: float = 5.22 + 0.93
    Z_uw: float = -28.6
    Z_uq: float = -5.22 - 0.93
    M_uw: float = 24.0 + (-35.5 + 0.93)
    M_uq: float = -2.0 - 1.93
    N_uv: float = -24.0 + (-0.93 + 35.5)
    N_ur: float = -2.0 - 1.93
    L: float = 1.33


#: Linear and quadratic damping, including the cross-flow couplings.
DAMPING_FIELDS = ("X_u", "Y_v", "Z_w", "K_p", "M_q", "N_r", "X_uu", "Y_vv", "Z_ww", "K_pp",
                  "M_qq", "N_rr", "Y_rr", "Z_qq", "M_ww", "N_vv")
#: Body and fin lift, linear in the surge speed.
LIFT_FIELDS = ("Y_uv", "Y_ur", "Z_uw", "Z_uq", "M_uw", "M_uq", "N_uv", "N_ur")


def remus100() -> Vehicle6:
    """REMUS 100 (Prestero 2001, Appendix C, with his sea-trial adjustments; the source
    of each number in docs/sixdof.md): the defaults of :class:`Vehicle6`."""
    return Vehicle6()


def from_planar(vp: VehicleParams = VehicleParams()) -> Vehicle6:
    """The 3-DOF vehicle ``vp`` (Table 1, model (1)-(2)) as a 6-DOF vehicle.

    Surge, sway and yaw take Table 1; heave and pitch mirror sway and yaw (a body of
    revolution: ``Z_w = Y_v``, ``M_q = N_r`` ...), roll takes ``I_x = I_z`` and no added
    inertia or damping. CG = CB = CO and ``W = B = m g``: no restoring force, no lift.
    In the plane ``w = p = q = phi = theta = 0`` (invariant, then) the 6-DOF equations
    are (1)-(2) exactly.
    """
    zero = dict.fromkeys(Vehicle6._fields, 0.0)
    zero.update(
        m=vp.m, I_x=vp.I_z, I_y=vp.I_z, I_z=vp.I_z, W=vp.m * G, B=vp.m * G,
        X_udot=vp.X_udot, Y_vdot=vp.Y_vdot, Z_wdot=vp.Y_vdot, M_qdot=vp.N_rdot,
        N_rdot=vp.N_rdot, X_u=vp.X_u, Y_v=vp.Y_v, Z_w=vp.Y_v, M_q=vp.N_r, N_r=vp.N_r,
        X_uu=vp.X_uu, Y_vv=vp.Y_vv, Z_ww=vp.Y_vv, M_qq=vp.N_rr, N_rr=vp.N_rr, L=vp.L)
    return Vehicle6(**zero)


def without_damping(v: Vehicle6) -> Vehicle6:
    """``v`` with every damping and lift coefficient 0: a conservative body."""
    return v._replace(**dict.fromkeys(DAMPING_FIELDS + LIFT_FIELDS, 0.0))


def without_restoring(v: Vehicle6) -> Vehicle6:
    """``v`` with ``W = B = 0``: no weight, no buoyancy, no restoring moment."""
    return v._replace(W=0.0, B=0.0)


def _mass_matrix_np(v: Vehicle6) -> np.ndarray:
    """M = M_RB + M_A in NumPy, for checks before tracing (the traced one is
    :func:`auvjax.sixdof.kinetics.mass_matrix`; tests hold them equal)."""
    rg = np.array([v.x_g, v.y_g, v.z_g], float)
    S = np.array([[0, -rg[2], rg[1]], [rg[2], 0, -rg[0]], [-rg[1], rg[0], 0]])
    M = np.zeros((6, 6))
    M[:3, :3] = v.m * np.eye(3)
    M[:3, 3:] = -v.m * S
    M[3:, :3] = v.m * S
    M[3:, 3:] = np.diag([v.I_x, v.I_y, v.I_z])
    M -= np.diag([v.X_udot, v.Y_vdot, v.Z_wdot, v.K_pdot, v.M_qdot, v.N_rdot])
    M[1, 5] -= v.Y_rdot
    M[5, 1] -= v.Y_rdot
    M[2, 4] -= v.Z_qdot
    M[4, 2] -= v.Z_qdot
    return M


def check_vehicle6(v: Vehicle6, prefix: str = "vehicle6") -> None:
    """``ValueError`` naming ``<prefix>.<field>`` unless ``v`` is a valid vehicle:
    finite numbers, ``m, I_x, I_y, I_z, L > 0``, ``W, B >= 0``, and the mass matrix
    ``M = M_RB + M_A`` positive definite (an inconsistent mass matrix is refused)."""
    for name, value in zip(Vehicle6._fields, v):
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise ValueError(f"{prefix}.{name} must be a finite number, got {value!r}")
    for name in ("m", "I_x", "I_y", "I_z", "L"):
        if getattr(v, name) <= 0:
            raise ValueError(f"{prefix}.{name} must be > 0, got {getattr(v, name)}")
    for name in ("W", "B"):
        if getattr(v, name) < 0:
            raise ValueError(f"{prefix}.{name} must be >= 0, got {getattr(v, name)}")
    eig = np.linalg.eigvalsh(_mass_matrix_np(v))
    if eig.min() <= 0:
        raise ValueError(f"{prefix}: the mass matrix M_RB + M_A is not positive definite "
                         f"(smallest eigenvalue {eig.min():.4g}); check the added-mass "
                         f"derivatives (X_udot ... Z_qdot) and the inertias")


def vehicle6_from_dict(table: dict, prefix: str = "vehicle6") -> Vehicle6:
    """A checked :class:`Vehicle6` from a mapping of field names to numbers; fields not
    given keep their REMUS 100 default. An unknown key is a ``ValueError`` naming it."""
    unknown = sorted(set(table) - set(Vehicle6._fields))
    if unknown:
        raise ValueError(f"{prefix}.{unknown[0]}: unknown key; valid keys: "
                         f"{', '.join(Vehicle6._fields)}")
    values = {k: float(x) if isinstance(x, int) and not isinstance(x, bool) else x
              for k, x in table.items()}
    v = Vehicle6()._replace(**values)
    check_vehicle6(v, prefix)
    return v


def load_vehicle6(path) -> Vehicle6:
    """The ``[vehicle6]`` section of the TOML file ``path`` as a checked
    :class:`Vehicle6` (keys not given keep their REMUS 100 default)::

        [vehicle6]
        m = 30.48          # kg
        Y_vv = -1310.0     # kg/m
    """
    try:
        doc = tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"vehicle6: {path} is not valid TOML ({exc})") from None
    table = doc.get("vehicle6")
    if not isinstance(table, dict):
        raise ValueError(f"vehicle6: {path} has no [vehicle6] section")
    return vehicle6_from_dict(table)
