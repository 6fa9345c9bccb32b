"""Kinetics of the 6-DOF vehicle (Fossen 2021, Chs. 3, 4, 6-8):

    M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau,    M = M_RB + M_A,

with the rigid-body mass matrix about CO (Sec. 3.3), the added mass of a body with two
planes of symmetry (Sec. 6.2; REMUS's in Prestero 2001, Appendix C), the
Coriolis-centripetal matrix of M by Fossen's Theorem 3.2 (Sec. 3.3; it is skew-symmetric
for any nu, and linear in M, so ``C = C_RB + C_A``), the restoring forces of a submerged
body (Sec. 4.1) and Prestero's damping and lift (quadratic cross-flow drag, body and fin
lift linear in u; Fossen Sec. 6.4 and 8.4). Vectors are arrays of shape (6,) in the
order (surge, sway, heave, roll, pitch, yaw): [N] and [N m].
"""

from __future__ import annotations

import jax.numpy as jnp

from .kinematics import rotation, skew
from .vehicle import Vehicle6

__all__ = ["mass_rigid", "mass_added", "mass_matrix", "coriolis", "hydrodynamic_forces",
           "restoring", "potential_energy", "kinetic_energy"]


def _r_g(v: Vehicle6, dtype):
    return jnp.stack([jnp.asarray(c, dtype) for c in (v.x_g, v.y_g, v.z_g)])


def mass_rigid(v: Vehicle6, dtype=float):
    """``M_RB = [[m I, -m S(r_g)], [m S(r_g), I_o]]`` about CO (Fossen 2021, Sec. 3.3),
    with ``I_o = diag(I_x, I_y, I_z)`` about CO [kg, kg m, kg m^2]."""
    mS = v.m * skew(_r_g(v, dtype))
    top = jnp.concatenate([v.m * jnp.eye(3, dtype=dtype), -mS], axis=1)
    bottom = jnp.concatenate([mS, jnp.diag(jnp.asarray([v.I_x, v.I_y, v.I_z], dtype))], axis=1)
    return jnp.concatenate([top, bottom], axis=0)


def mass_added(v: Vehicle6, dtype=float):
    """``M_A = -[[X_udot, ...], ...]`` of a body symmetric about its xz- and xy-planes
    (Fossen 2021, Sec. 6.2): diagonal plus ``Y_rdot = N_vdot`` and ``Z_qdot = M_wdot``."""
    d = jnp.diag(-jnp.asarray([v.X_udot, v.Y_vdot, v.Z_wdot, v.K_pdot, v.M_qdot, v.N_rdot],
                              dtype))
    e = jnp.eye(6, dtype=dtype)
    yr = e[:, 1:2] * e[5] + e[:, 5:6] * e[1]
    zq = e[:, 2:3] * e[4] + e[:, 4:5] * e[2]
    return d - v.Y_rdot * yr - v.Z_qdot * zq


def mass_matrix(v: Vehicle6, dtype=float):
    """``M = M_RB + M_A``, symmetric positive definite for a valid vehicle (6, 6)."""
    return mass_rigid(v, dtype) + mass_added(v, dtype)


def coriolis(M, nu):
    """``C(nu) = [[0, -S(M11 nu1 + M12 nu2)], [-S(M11 nu1 + M12 nu2), -S(M21 nu1 + M22
    nu2)]]`` of a symmetric ``M`` (Fossen 2021, Theorem 3.2): skew-symmetric, so that
    ``nu^T C(nu) nu = 0``. For ``M_RB + M_A`` it is ``C_RB + C_A``, the added-mass part
    holding the Munk moments (Prestero's ``M_uwa``, ``N_uva``, ``X_vr`` ...)."""
    a = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    b = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    Sa, Sb = skew(a), skew(b)
    z = jnp.zeros_like(Sa)
    return jnp.concatenate([jnp.concatenate([z, -Sa], 1), jnp.concatenate([-Sa, -Sb], 1)], 0)


def hydrodynamic_forces(v: Vehicle6, nu):
    """``-D(nu) nu`` plus lift: the damping and lift forces of Prestero (2001, Sec. 4.2-4.4,
    with linear damping terms for the 3-DOF model) [N, N m]:

    ``X = X_u u + X_uu u|u|``; ``Y = Y_v v + Y_vv v|v| + Y_rr r|r| + Y_uv u v + Y_ur u r``;
    ``Z = Z_w w + Z_ww w|w| + Z_qq q|q| + Z_uw u w + Z_uq u q``; ``K = K_p p + K_pp p|p|``;
    ``M = M_q q + M_qq q|q| + M_ww w|w| + M_uw u w + M_uq u q``;
    ``N = N_r r + N_rr r|r| + N_vv v|v| + N_uv u v + N_ur u r``.
    """
    u, vv, w, p, q, r = (nu[i] for i in range(6))
    a = jnp.abs
    return jnp.stack([
        v.X_u * u + v.X_uu * u * a(u),
        v.Y_v * vv + v.Y_vv * vv * a(vv) + v.Y_rr * r * a(r) + v.Y_uv * u * vv + v.Y_ur * u * r,
        v.Z_w * w + v.Z_ww * w * a(w) + v.Z_qq * q * a(q) + v.Z_uw * u * w + v.Z_uq * u * q,
        v.K_p * p + v.K_pp * p * a(p),
        v.M_q * q + v.M_qq * q * a(q) + v.M_ww * w * a(w) + v.M_uw * u * w + v.M_uq * u * q,
        v.N_r * r + v.N_rr * r * a(r) + v.N_vv * vv * a(vv) + v.N_uv * u * vv + v.N_ur * u * r])


def restoring(v: Vehicle6, eta):
    """``g(eta)`` of a submerged body (Fossen 2021, Sec. 4.1): minus the weight ``W`` at
    ``r_g`` and the buoyancy ``B`` at ``r_b`` in body axes, ``f = R^T (0, 0, W - B)``
    [N], moments ``r_g x f_g + r_b x f_b`` [N m]."""
    R = rotation(eta[3], eta[4], eta[5])
    k = R[2]  # R^T e_z: the NED down axis in body axes
    f_g, f_b = v.W * k, -v.B * k
    r_g = jnp.stack([jnp.asarray(c, k.dtype) for c in (v.x_g, v.y_g, v.z_g)])
    r_b = jnp.stack([jnp.asarray(c, k.dtype) for c in (v.x_b, v.y_b, v.z_b)])
    return -jnp.concatenate([f_g + f_b, jnp.cross(r_g, f_g) + jnp.cross(r_b, f_b)])


def potential_energy(v: Vehicle6, eta):
    """The potential of :func:`restoring` [J]: ``-W z_G + B z_B``, with ``z_G, z_B`` the
    NED depths of CG and CB (``d/dt = nu^T g(eta)`` along ``eta_dot = J(eta) nu``)."""
    R = rotation(eta[3], eta[4], eta[5])
    z_G = eta[2] + R[2, 0] * v.x_g + R[2, 1] * v.y_g + R[2, 2] * v.z_g
    z_B = eta[2] + R[2, 0] * v.x_b + R[2, 1] * v.y_b + R[2, 2] * v.z_b
    return -v.W * z_G + v.B * z_B


def kinetic_energy(v: Vehicle6, nu):
    """``nu^T M nu / 2`` [J], rigid body and added mass."""
    return 0.5 * nu @ mass_matrix(v, nu.dtype) @ nu
