"""The 3-DOF horizontal AUV model, eqs. (1)-(3), with Table 1 as defaults."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ._numerics import sincos

__all__ = ["VehicleParams", "TABLE1", "kinematics", "body_accelerations", "current_forces",
           "hull_outline"]


class VehicleParams(NamedTuple):
    """Rigid-body and hydrodynamic parameters (Table 1) and the vehicle length L.

    Attributes (SI units):
        m: mass [kg].
        I_z: yaw moment of inertia [kg m^2].
        X_u, Y_v, N_r: linear damping derivatives [kg/s], [kg/s], [kg m^2/s].
        X_udot, Y_vdot, N_rdot: added-mass derivatives [kg], [kg], [kg m^2].
        X_uu, Y_vv, N_rr: quadratic damping derivatives X_{|u|u} [kg/m],
            Y_{|v|v} [kg/m], N_{|r|r} [kg m^2].
        L: longitudinal length [m], used by the look-ahead distance of (6). Not given
            by the paper (notes B3); default 2 m.

    The derived quantities of (3) are properties. Condition (20), ``m_u < m_v``, is a
    condition of the paper's controller on its model, checked by
    :func:`auvjax.controllers.paper.check_params`, not here, so that the tuple stays a
    plain pytree that JAX can rebuild with tracers.
    """

    m: float = 185.0
    I_z: float = 50.0
    X_u: float = -70.0
    Y_v: float = -100.0
    N_r: float = -50.0
    X_udot: float = -30.0
    Y_vdot: float = -80.0
    N_rdot: float = -30.0
    X_uu: float = -100.0
    Y_vv: float = -200.0
    N_rr: float = -100.0
    L: float = 2.0

    # --- eq. (3) ---------------------------------------------------------------
    @property
    def m_u(self):
        """Surge mass ``m - X_udot`` [kg], (3)."""
        return self.m - self.X_udot

    @property
    def m_v(self):
        """Sway mass ``m - Y_vdot`` [kg], (3)."""
        return self.m - self.Y_vdot

    @property
    def m_r(self):
        """Yaw inertia ``I_z - N_rdot`` [kg m^2], (3)."""
        return self.I_z - self.N_rdot

    @property
    def m_uv(self):
        """Munk coupling ``m_u - m_v`` [kg], (3)."""
        return self.m_u - self.m_v

    def d_u(self, u):
        """Surge damping ``-X_u - X_{|u|u}|u|`` [kg/s], (3)."""
        return -self.X_u - self.X_uu * jnp.abs(u)

    def d_v(self, v):
        """Sway damping ``-Y_v - Y_{|v|v}|v|`` [kg/s], (3)."""
        return -self.Y_v - self.Y_vv * jnp.abs(v)

    def d_r(self, r):
        """Yaw damping ``-N_r - N_{|r|r}|r|`` [kg m^2/s], (3)."""
        return -self.N_r - self.N_rr * jnp.abs(r)


#: The Table 1 entries: every field but ``L`` (the controller's look-ahead length, not a
#: hydrodynamic parameter). Model errors and Monte Carlo uncertainty perturb these.
TABLE1 = tuple(f for f in VehicleParams._fields if f != "L")


def kinematics(psi, u, v, r, *, sincos_psi=None):
    """Eq. (1): inertial rates ``(x_dot, y_dot, psi_dot)`` [m/s, m/s, rad/s].

    ``sincos_psi = (sin psi, cos psi)`` may be passed when already known.
    """
    s, c = sincos(psi) if sincos_psi is None else sincos_psi
    return u * c - v * s, u * s + v * c, r


def body_accelerations(vp: VehicleParams, u, v, r, tau_u, tau_v, tau_r):
    """Eq. (2) solved for ``(u_dot, v_dot, r_dot)`` [m/s^2, m/s^2, rad/s^2].

    ``tau_u, tau_v`` [N] and ``tau_r`` [N m] are the forces and torque acting on the
    vehicle; ``u, v`` [m/s] and ``r`` [rad/s] the body-fixed velocities.
    """
    u_dot = (tau_u + vp.m_v * v * r - vp.d_u(u) * u) / vp.m_u
    v_dot = (tau_v - vp.m_u * u * r - vp.d_v(v) * v) / vp.m_v
    r_dot = (tau_r + vp.m_uv * u * v - vp.d_r(r) * r) / vp.m_r
    return u_dot, v_dot, r_dot


def current_forces(vp: VehicleParams, u, v, r, u_c, v_c):
    """The forces a constant irrotational current ``(u_c, v_c)`` (body frame, [m/s]) adds
    to the model (2) written in the ground velocity ``(u, v, r)``: ``(Delta_u, Delta_v,
    Delta_r)`` [N, N, N m].

    With the current, the hydrodynamic terms act on ``nu_r = nu - nu_c`` and, for a
    constant current, ``nu_dot = (2)(nu_r) + (r v_c, -r u_c, 0)`` (Fossen 2011 §10.3; the
    form of :class:`auvjax.RealisticPlant`), which is (2) in ``nu`` under the force
    ``tau + Delta`` with ``Delta = M [(2)(nu_r, 0) + (r v_c, -r u_c, 0) - (2)(nu, 0)]``,
    ``M = diag(m_u, m_v, m_r)``. Exactly 0 for ``u_c = v_c = 0``.
    """
    zero = jnp.zeros_like(u)
    a_r = body_accelerations(vp, u - u_c, v - v_c, r, zero, zero, zero)
    a_0 = body_accelerations(vp, u, v, r, zero, zero, zero)
    return (vp.m_u * (a_r[0] + r * v_c - a_0[0]), vp.m_v * (a_r[1] - r * u_c - a_0[1]),
            vp.m_r * (a_r[2] - a_0[2]))


def hull_outline(L):
    """A torpedo-like outline of length L in the body frame (x forward) [m], for
    drawing: a closed ``(50, 2)`` polygon."""
    th = np.linspace(0.0, np.pi, 25)
    xs = 0.5 * L * np.cos(th)
    half = 0.09 * L * np.sin(th) ** 0.6
    nose = xs > 0.25 * L  # taper the bow to a point
    half = np.where(nose, half * np.sqrt(np.clip((0.5 * L - xs) / (0.25 * L), 0, 1)), half)
    return np.concatenate([np.stack([xs, half], 1), np.stack([xs[::-1], -half[::-1]], 1)])
