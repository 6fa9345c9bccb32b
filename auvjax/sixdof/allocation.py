"""Helpers of ``paper-3d`` (:mod:`auvjax.sixdof.paper3d`): the course and flight-path
angles of the NED velocity and their rates, the inverse of the propeller's thrust curve,
and the allocation of the surge force and the tunnel thrusters' fully-actuated forces.

Everything here is a closed form or a small affine solve of the plant's own equations
(:func:`auvjax.sixdof.plant_rhs`), so that the controller's model of the closed loop is
the plant itself (in still water; the controller is not told of a current).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._numerics import atan2
from .actuators import RHO, Actuators6, Controls6, Propeller, actuator_forces
from .kinematics import euler_rate_matrix, rotation
from .kinetics import coriolis, hydrodynamic_forces, mass_matrix, restoring
from .rhs import PlantState6, current_body, relative_velocity
from .vehicle import Vehicle6, _mass_matrix_np

__all__ = ["Course", "course", "course_rates", "shaft_speed_for", "Allocation", "allocate",
           "model_acceleration", "free_acceleration", "inverse_mass"]


class Course(NamedTuple):
    """The NED velocity ``v_ned`` (3,) [m/s], its horizontal speed ``v_H`` and speed
    ``U`` [m/s], course ``chi`` (azimuth) and flight-path angle ``gamma`` (positive up)
    [rad], the horizontal side-slip ``beta = chi - psi`` and the angle of attack
    ``alpha = theta - gamma`` [rad]."""

    v_ned: jnp.ndarray
    v_H: jnp.ndarray
    U: jnp.ndarray
    chi: jnp.ndarray
    gamma: jnp.ndarray
    beta: jnp.ndarray
    alpha: jnp.ndarray


def _safe_sqrt(x):
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def course(eta, nu) -> Course:
    """:class:`Course` of the pose ``eta`` and body velocity ``nu`` (the velocity over
    ground, the only one a controller that is not told of a current can know).
    ``beta`` is wrapped to ``(-pi, pi]`` by construction (``atan2`` of the body-frame
    direction of the horizontal velocity relative to the heading)."""
    R = rotation(eta[3], eta[4], eta[5])
    v = R @ nu[:3]
    v_H = _safe_sqrt(v[0] ** 2 + v[1] ** 2)
    U = _safe_sqrt(v @ v)
    chi = atan2(v[1], v[0])
    gamma = atan2(-v[2], v_H)
    s, c = jnp.sin(eta[5]), jnp.cos(eta[5])
    beta = atan2(-s * v[0] + c * v[1], c * v[0] + s * v[1])  # chi - psi, wrapped
    return Course(v, v_H, U, chi, gamma, beta, eta[4] - gamma)


def course_rates(eta, nu, nu_dot):
    """``(chi_dot, gamma_dot, psi_dot, theta_dot)`` [rad/s] at the pose ``eta``, body
    velocity ``nu`` and body acceleration ``nu_dot``: ``v_ned_dot = R (nu_dot[:3] +
    omega x nu[:3])``; affine in ``nu_dot``."""
    R = rotation(eta[3], eta[4], eta[5])
    v = R @ nu[:3]
    a = R @ (nu_dot[:3] + jnp.cross(nu[3:], nu[:3]))
    h2 = v[0] ** 2 + v[1] ** 2
    h = _safe_sqrt(h2)
    h2s = jnp.where(h2 > 0, h2, 1.0)
    chi_dot = jnp.where(h2 > 0, (v[0] * a[1] - v[1] * a[0]) / h2s, 0.0)
    h_dot = jnp.where(h2 > 0, (v[0] * a[0] + v[1] * a[1]) / jnp.sqrt(h2s), 0.0)
    U2 = jnp.where(h2 + v[2] ** 2 > 0, h2 + v[2] ** 2, 1.0)
    gamma_dot = (-a[2] * h + v[2] * h_dot) / U2
    rates = euler_rate_matrix(eta[3], eta[4]) @ nu[3:]
    return chi_dot, gamma_dot, rates[2], rates[1]


def shaft_speed_for(prop: Propeller, thrust, U, rho=RHO):
    """The shaft speed [rev/s] whose thrust (:func:`auvjax.sixdof.propeller_forces`,
    before its ``n_max`` limit) is ``thrust`` [N] at the speed ``U`` [m/s]: the positive
    root of ``a n^2 + b n = thrust`` forward, ``-sqrt(-thrust / a)`` in reverse."""
    k = (1.0 - prop.t_d) * rho * prop.D ** 4
    a = k * prop.K_T0
    b = k * (prop.K_Tmax - prop.K_T0) / prop.J_max * prop.wake * U / prop.D
    fwd = thrust >= 0
    disc = b * b + 4.0 * a * jnp.where(fwd, thrust, 0.0)
    n_fwd = 2.0 * jnp.where(fwd, thrust, 0.0) / (b + _safe_sqrt(disc) + 1e-12)
    return jnp.where(fwd, n_fwd, -_safe_sqrt(-jnp.where(fwd, 0.0, thrust) / a))


class Allocation(NamedTuple):
    """The commands besides the fins: ``controls`` (shaft speed and tunnel commands;
    the fin commands are the servo's present angles, replaced by the caller), the
    fully-actuated tunnel forces ``y2, z2`` [N] before the blend, the blend factor ``f``
    and the body acceleration ``nu_dot`` under these commands (still water)."""

    controls: Controls6
    y2: jnp.ndarray
    z2: jnp.ndarray
    f: jnp.ndarray
    nu_dot: jnp.ndarray


def _solve3(A, b):
    """``A^{-1} b`` of a 3 x 3 ``A`` by its adjugate (a closed form, small to compile)."""
    c0, c1, c2 = jnp.cross(A[1], A[2]), jnp.cross(A[2], A[0]), jnp.cross(A[0], A[1])
    adj = jnp.stack([c0, c1, c2], axis=1)
    return adj @ b / (A[0] @ c0)


def _lstsq(J, r, eps=1e-12):
    """``(J^T J + eps I)^{-1} J^T r`` for a 3 x 3 ``J``: a column of an absent or
    saturated actuator (zero) gets a zero command, the others the exact solve."""
    JtJ = J.T @ J
    scale = jnp.maximum(jnp.max(jnp.abs(jnp.diag(JtJ))), 1e-30)
    return _solve3(JtJ + eps * scale * jnp.eye(3, dtype=J.dtype), J.T @ r)


def inverse_mass(vehicle: Vehicle6, dtype=float):
    """``M^{-1}`` of ``M = M_RB + M_A``: in NumPy when the coefficients are numbers
    (a constant of the compiled program), else by :func:`jax.numpy.linalg.inv`."""
    try:
        return jnp.asarray(np.linalg.inv(_mass_matrix_np(vehicle)), dtype)
    except (TypeError, jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        return jnp.linalg.inv(mass_matrix(vehicle, dtype))


def free_acceleration(vehicle: Vehicle6, Minv, x: PlantState6, current=None):
    """The part of :func:`auvjax.sixdof.plant_rhs`'s ``nu_dot`` without the actuators'
    forces, in the NED current ``current`` (3,) [m/s] (``None``: still water), from a
    given ``Minv = M^{-1}`` (the plant solves with ``M`` itself, equal to round-off):
    ``nu_dot = free + Minv tau_act(nu_r)``."""
    body = x.body
    nu_r = relative_velocity(body, current)
    M = mass_matrix(vehicle, nu_r.dtype)
    acc = Minv @ (hydrodynamic_forces(vehicle, nu_r) - coriolis(M, nu_r) @ nu_r
                  - restoring(vehicle, body.eta))
    if current is None:
        return acc
    nu_c = current_body(body.eta, current)
    return acc + jnp.concatenate([-jnp.cross(body.nu[3:], nu_c[:3]), jnp.zeros(3, acc.dtype)])


def model_acceleration(vehicle: Vehicle6, act: Actuators6, Minv, x: PlantState6,
                       cmd: Controls6, current=None):
    """``nu_dot`` of :func:`auvjax.sixdof.plant_rhs` under ``cmd`` with the fins at
    ``x.delta`` (:func:`free_acceleration` plus the actuators)."""
    nu_r = relative_velocity(x.body, current)
    applied = cmd._replace(delta_r=x.delta[0], delta_s=x.delta[1])
    return (free_acceleration(vehicle, Minv, x, current)
            + Minv @ actuator_forces(act, nu_r, applied))


def allocate(vehicle: Vehicle6, act: Actuators6, Minv, x: PlantState6, u_dot_d,
             beta_dot_fa, alpha_dot_fa, f, current=None) -> Allocation:
    """Surge force and tunnel commands at the plant state ``x``, fins at the servo's
    present angles ``x.delta``; ``Minv = M^{-1}``; ``current``: the NED current the
    model assumes (``None``: still water). ``u_dot_d`` is the rate of the surge speed
    through the water.

    1. The fully-actuated stage (the paper's (21)-(26) in each plane): the thrust and
       the two tunnel commands ``w = (X_p, y_t, z_t)`` for which the plant gives
       ``u_dot = u_dot_d``, ``beta_dot = beta_dot_fa``, ``alpha_dot = alpha_dot_fa``.
       ``w -> nu_dot`` is affine (inside the tunnels' limits; the thrust is ``X_p``
       exactly through :func:`shaft_speed_for`), and so is ``nu_dot -> (u_dot, beta_dot,
       alpha_dot)`` (:func:`course_rates`): one solve (:func:`_lstsq`, an absent
       tunnel gets 0) about a forward thrust.
    2. The blend (31): tunnel commands ``(1 - f)`` of those, and the thrust re-solved
       for ``u_dot = u_dot_d`` with them.
    """
    body = x.body
    eta, nu = body.eta, body.nu
    dtype = nu.dtype
    zero, one = jnp.zeros((), dtype), jnp.ones((), dtype)
    nu_r = relative_velocity(body, current)
    U = _safe_sqrt(nu_r[:3] @ nu_r[:3])
    # the thrust curve is affine in X_p > 0 only: linearise about a forward thrust
    T0 = jnp.maximum(-(vehicle.X_u * nu_r[0] + vehicle.X_uu * nu_r[0] * jnp.abs(nu_r[0])), 1.0)

    def command(w):
        return Controls6(x.delta[0], x.delta[1], shaft_speed_for(act.propeller, w[0], U),
                         w[1], w[2])

    w0 = jnp.stack([T0, zero, zero])
    cmd0 = command(w0)
    free = free_acceleration(vehicle, Minv, x, current)
    acc = lambda c: free + Minv @ actuator_forces(act, nu_r, c)
    a0 = acc(cmd0)
    # columns of nu_dot in (X_p, y_t, z_t): M^{-1} times the force per command
    tun = lambda y, z: actuator_forces(act, nu_r, cmd0._replace(y_tunnel=y, z_tunnel=z))
    _, f_y = jax.jvp(lambda y: tun(y, zero), (zero,), (one,))
    _, f_z = jax.jvp(lambda z: tun(zero, z), (zero,), (one,))
    e_x = jnp.zeros(6, dtype).at[0].set(1.0)
    B = Minv @ jnp.stack([e_x, f_y, f_z], axis=1)  # (6, 3)

    def outputs(nu_dot):
        chi_dot, gamma_dot, psi_dot, theta_dot = course_rates(eta, nu, nu_dot)
        u_r_dot = nu_dot[0] - _surge_current_rate(body, current, nu_dot)
        return jnp.stack([u_r_dot, chi_dot - psi_dot, theta_dot - gamma_dot])

    g0, Dg = jax.linearize(outputs, a0)
    J = jax.vmap(Dg, in_axes=1, out_axes=1)(B)
    w_fa = w0 + _lstsq(J, jnp.stack([u_dot_d, beta_dot_fa, alpha_dot_fa]) - g0)
    w_bl = jnp.stack([T0, (1.0 - f) * w_fa[1], (1.0 - f) * w_fa[2]])
    u_dot_bl = g0[0] + J[0] @ (w_bl - w0)
    safe = jnp.where(J[0, 0] != 0, J[0, 0], 1.0)
    w_bl = w_bl.at[0].add(jnp.where(J[0, 0] != 0, (u_dot_d - u_dot_bl) / safe, 0.0))
    cmd = command(w_bl)
    return Allocation(cmd, w_fa[1], w_fa[2], f, acc(cmd))


def _surge_current_rate(body, current, nu_dot):
    """``d/dt`` of the current's surge component ``(R^T v_c)_x`` [m/s^2] (0 without a
    current): ``-(omega x R^T v_c)_x``, the body turning in a constant current."""
    if current is None:
        return jnp.zeros((), nu_dot.dtype)
    nu_c = current_body(body.eta, current)
    return -jnp.cross(body.nu[3:], nu_c[:3])[0]
