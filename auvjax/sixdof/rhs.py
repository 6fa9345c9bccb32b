"""The 6-DOF equations of motion as an ODE, and fixed-step RK4 under ``lax.scan``.

State: ``eta = (x, y, z, phi, theta, psi)`` and ``nu = (u, v, w, p, q, r)``, 12 numbers
(:class:`State6`). ``eta_dot = J(eta) nu`` (:mod:`auvjax.sixdof.kinematics`) and
``M nu_dot = tau + tau_hyd(nu) - C(nu) nu - g(eta)`` (:mod:`auvjax.sixdof.kinetics`).
With actuators the fin angles are two more states (:class:`PlantState6`), moved by the
servo of :mod:`auvjax.sixdof.actuators`. Every function is pure: jit, vmap and grad
apply.

An ocean current, constant and irrotational, of NED velocity ``v_c`` [m/s] (optional
``current`` argument): the hydrodynamic, Coriolis and actuator terms act on the velocity
through the water ``nu_r = nu - nu_c``, ``nu_c = (R^T v_c, 0, 0, 0)``, and

    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau(nu_r),
    nu_dot = nu_r_dot + (-omega x R^T v_c, 0),

(Fossen 2021, Sec. 10.3: the rigid-body terms may be written in ``nu_r`` because
``d/dt (R^T v_c) + omega x R^T v_c = 0`` for a constant current; the 3-DOF form of
:class:`auvjax.RealisticPlant`). So a run in the current is the still-water run seen from
a frame drifting with it. Without ``current`` the equations are the still-water ones,
evaluated as before.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from .actuators import Actuators6, Controls6, actuator_forces, fin_rates
from .kinematics import eta_dot, pitch_singular, rotation
from .kinetics import coriolis, hydrodynamic_forces, mass_matrix, restoring
from .vehicle import Vehicle6

__all__ = ["State6", "PlantState6", "body_acceleration", "rhs", "plant_rhs", "rk4_step",
           "integrate", "STATUS6", "status6", "current_body", "relative_velocity"]

#: Status of a 6-DOF run: 0 ``ok``, 1 ``non_finite``, 2 ``pitch_singular`` (the Euler
#: angles reached ``|cos theta| < COS_THETA_MIN``).
STATUS6 = ("ok", "non_finite", "pitch_singular")


class State6(NamedTuple):
    """Pose ``eta`` (6,) [m, rad] in NED and body velocities ``nu`` (6,) [m/s, rad/s]."""

    eta: jnp.ndarray
    nu: jnp.ndarray


class PlantState6(NamedTuple):
    """The vehicle's :class:`State6` and the fin angles ``delta = (delta_r, delta_s)``
    [rad] that the servo has reached."""

    body: State6
    delta: tuple


def current_body(eta, current):
    """``nu_c``: the NED current ``current`` (3,) [m/s] in body axes, padded with zero
    angular velocity, (6,)."""
    R = rotation(eta[3], eta[4], eta[5])
    return jnp.concatenate([R.T @ jnp.asarray(current, eta.dtype), jnp.zeros(3, eta.dtype)])


def relative_velocity(state: State6, current=None):
    """``nu_r = nu - nu_c``, the velocity through the water (``nu`` without a current)."""
    return state.nu if current is None else state.nu - current_body(state.eta, current)


def body_acceleration(v: Vehicle6, state: State6, tau, current=None):
    """``nu_dot = M^{-1} (tau + tau_hyd(nu_r) - C(nu_r) nu_r - g(eta)) + nu_c_dot``
    [m/s^2, rad/s^2] (module docstring; ``nu_r = nu``, ``nu_c_dot = 0`` without a
    current); ``tau`` (6,) the external forces [N, N m], ``current`` the NED current
    (3,) [m/s] or ``None``."""
    M = mass_matrix(v, state.nu.dtype)
    nu_r = relative_velocity(state, current)
    f = tau + hydrodynamic_forces(v, nu_r) - coriolis(M, nu_r) @ nu_r - restoring(v, state.eta)
    acc = jnp.linalg.solve(M, f)
    if current is None:
        return acc
    nu_c = current_body(state.eta, current)
    return acc + jnp.concatenate([-jnp.cross(state.nu[3:], nu_c[:3]), jnp.zeros_like(nu_c[3:])])


def rhs(v: Vehicle6, state: State6, tau, current=None) -> State6:
    """The 12-state rates ``(J(eta) nu, nu_dot)`` under external forces ``tau`` (6,) and
    the NED current ``current`` (3,) [m/s] (``None``: still water)."""
    return State6(eta_dot(state.eta, state.nu), body_acceleration(v, state, tau, current))


def plant_rhs(v: Vehicle6, act: Actuators6, x: PlantState6, cmd: Controls6,
              current=None) -> PlantState6:
    """Rates of the vehicle with its actuators under the commands ``cmd`` (fin angles
    commanded to the servo, shaft speed and tunnel thrusts applied as given), in the NED
    current ``current`` (3,) [m/s] or still water (``None``); the actuators act on the
    velocity through the water."""
    applied = cmd._replace(delta_r=x.delta[0], delta_s=x.delta[1])
    tau = actuator_forces(act, relative_velocity(x.body, current), applied)
    return PlantState6(rhs(v, x.body, tau, current),
                       fin_rates(act.fins, x.delta, (cmd.delta_r, cmd.delta_s)))


def rk4_step(f: Callable, t, x, dt):
    """One classical RK4 step of ``x_dot = f(t, x)`` for a pytree ``x``."""
    add = lambda a, b, h: jax.tree_util.tree_map(lambda ai, bi: ai + h * bi, a, b)
    k1 = f(t, x)
    k2 = f(t + 0.5 * dt, add(x, k1, 0.5 * dt))
    k3 = f(t + 0.5 * dt, add(x, k2, 0.5 * dt))
    k4 = f(t + dt, add(x, k3, dt))
    return jax.tree_util.tree_map(
        lambda xi, a, b, c, d: xi + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d), x, k1, k2, k3, k4)


def integrate(f: Callable, x0, dt, n_steps: int, t0=0.0, save: bool = True):
    """``n_steps`` RK4 steps of ``x_dot = f(t, x)`` from ``x0`` at ``t0`` [s] in
    ``lax.scan``: ``(x_final, xs)``, ``xs`` the states after each step (stacked) if
    ``save``, else ``None``. ``n_steps`` is static."""
    def step(carry, _):
        t, x = carry
        x1 = rk4_step(f, t, x, dt)
        return (t + dt, x1), (x1 if save else None)

    (_, xf), xs = jax.lax.scan(step, (jnp.asarray(t0, jnp.result_type(dt)), x0), None,
                               length=n_steps)
    return xf, xs


def status6(state: State6):
    """The :data:`STATUS6` code of a state (int32): ``non_finite`` first."""
    finite = jnp.all(jnp.isfinite(state.eta)) & jnp.all(jnp.isfinite(state.nu))
    return jnp.where(~finite, 1, jnp.where(pitch_singular(state.eta[4]), 2, 0)).astype(jnp.int32)
