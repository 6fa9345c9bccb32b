"""Attitude kinematics of the 6-DOF vehicle: zyx Euler angles (Fossen 2021, Sec. 2.2.1).

``eta = (x, y, z, phi, theta, psi)``: NED position [m] and roll, pitch, yaw [rad];
``eta_dot = J(eta) nu`` with ``J = diag(R(Theta), T(Theta))``. ``R`` is the rotation
body -> NED ``R_z(psi) R_y(theta) R_x(phi)``; ``T`` maps body rates to Euler-angle rates
and is singular at ``theta = +-pi/2``. Euler angles are the choice here (not unit
quaternions): they are the 3-DOF model's ``psi`` extended, the laws of the controllers
are written in heading and pitch, and a torpedo AUV whose CG lies below its CB stays far
from vertical. The singularity is reported, not hidden: :func:`pitch_singular` is the
status a simulator flags, and ``T`` uses a guarded ``cos theta`` so that a run that
reaches it stays finite (docs/sixdof.md).
"""

from __future__ import annotations

import jax.numpy as jnp

from .._numerics import sincos

__all__ = ["rotation", "euler_rate_matrix", "eta_dot", "pitch_singular", "skew",
           "COS_THETA_MIN"]

#: The smallest ``|cos theta|`` (|theta| < 88.85 deg) at which ``T(Theta)`` is used as
#: is; closer to the singularity :func:`pitch_singular` is true and ``cos theta`` is
#: held at this value (of its sign) [-].
COS_THETA_MIN = 0.02


def skew(a):
    """``S(a)`` with ``S(a) b = a x b`` (Fossen 2021, Sec. 2.1), for ``a`` of shape (3,)."""
    a1, a2, a3 = a[0], a[1], a[2]
    z = jnp.zeros_like(a1)
    return jnp.stack([jnp.stack([z, -a3, a2]), jnp.stack([a3, z, -a1]),
                      jnp.stack([-a2, a1, z])])


def rotation(phi, theta, psi):
    """``R(Theta) = R_z(psi) R_y(theta) R_x(phi)``, body -> NED, (3, 3) (Fossen 2021,
    Sec. 2.2.1); angles in rad."""
    (sf, cf), (st, ct), (sp, cp) = sincos(phi), sincos(theta), sincos(psi)
    return jnp.stack([
        jnp.stack([cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st]),
        jnp.stack([sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf]),
        jnp.stack([-st, ct * sf, ct * cf])])


def _guarded_cos(ct):
    small = jnp.abs(ct) < COS_THETA_MIN
    return jnp.where(small, jnp.where(ct < 0, -COS_THETA_MIN, COS_THETA_MIN), ct)


def euler_rate_matrix(phi, theta):
    """``T(Theta)``, with ``Theta_dot = T(Theta) (p, q, r)`` (Fossen 2021, Sec. 2.2.1),
    (3, 3); ``cos theta`` held at :data:`COS_THETA_MIN` near ``theta = +-pi/2``."""
    (sf, cf), (st, ct) = sincos(phi), sincos(theta)
    ct = _guarded_cos(ct)
    one, z = jnp.ones_like(sf), jnp.zeros_like(sf)
    return jnp.stack([jnp.stack([one, sf * st / ct, cf * st / ct]),
                      jnp.stack([z, cf, -sf]),
                      jnp.stack([z, sf / ct, cf / ct])])


def eta_dot(eta, nu):
    """``J(eta) nu``: NED velocity [m/s] and Euler-angle rates [rad/s], shape (6,)."""
    R = rotation(eta[3], eta[4], eta[5])
    T = euler_rate_matrix(eta[3], eta[4])
    return jnp.concatenate([R @ nu[:3], T @ nu[3:]])


def pitch_singular(theta):
    """Whether ``theta`` [rad] is within the guard of ``+-pi/2``, where the Euler
    angles lose a degree of freedom (``|cos theta| < COS_THETA_MIN``)."""
    return jnp.abs(jnp.cos(theta)) < COS_THETA_MIN
