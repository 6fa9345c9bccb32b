"""Inner loops of the 6-DOF guidance laws: a heading PID on the rudder, a pitch PID on the
stern planes and a speed loop (trim feed-forward plus PI) on the shaft speed.

These are the autopilots of a torpedo AUV as a field engineer writes them (Fossen 2021,
Sec. 15.3, PID pole placement for heading and, successive-loop, pitch and depth; Fossen's
MSS ``remus100`` runs a heading and a depth autopilot of this kind): each loop is one
plane's PID, the planes decoupled. A guidance law (:mod:`auvjax.sixdof.alos3d`) gives the
references ``psi_d, theta_d, U_d`` and their rates; the integrators are the controller's
state, returned as rates so that the closed loop integrates them with the plant (pure
functions: jit, vmap, grad apply).

Signs come from the fins, not from a convention: the rudder's yaw moment per angle is
``x_fin Y_uudr u|u|`` and the stern planes' pitch moment ``-x_fin Z_uuds u|u|``
(:func:`auvjax.sixdof.actuator_forces`); each loop commands the angle whose moment
reduces its error, whichever sign the vehicle's coefficients give (both negative for
REMUS 100: positive rudder turns to port, positive stern plane pitches the nose down).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from .._numerics import wrap_angle
from .actuators import RHO, Actuators6, Controls6, Propeller
from .rhs import PlantState6
from .vehicle import Vehicle6

__all__ = ["AutopilotGains", "AutopilotState", "Reference6", "autopilot", "autopilot_init",
           "trim_shaft_speed"]


class AutopilotGains(NamedTuple):
    """PID gains of the three loops (REMUS 100 at 1.5 m/s by default; fin angle [rad] per
    error [rad], per rate error [rad/s] and per integral [rad s]; shaft speed [rev/s] per
    speed error [m/s] and per its integral [m]). The defaults make the straight run's
    linearised closed loop (plant, servos, loops) asymptotically stable (tests/test_sixdof.py).
    """

    kp_psi: float = 2.0
    kd_psi: float = 8.0
    ki_psi: float = 0.2
    kp_theta: float = 2.0
    kd_theta: float = 8.0
    ki_theta: float = 0.2
    kp_u: float = 10.0
    ki_u: float = 2.0


class AutopilotState(NamedTuple):
    """Integrals of the heading error [rad s], pitch error [rad s] and speed error [m]."""

    z_psi: jnp.ndarray
    z_theta: jnp.ndarray
    z_u: jnp.ndarray


class Reference6(NamedTuple):
    """What a guidance law asks of the autopilots: heading ``psi_d`` [rad] and yaw rate
    ``r_d`` [rad/s], pitch ``theta_d`` [rad] and pitch rate ``q_d`` [rad/s], surge speed
    ``U_d`` [m/s]."""

    psi_d: jnp.ndarray
    r_d: jnp.ndarray
    theta_d: jnp.ndarray
    q_d: jnp.ndarray
    U_d: jnp.ndarray


def autopilot_init(dtype=float) -> AutopilotState:
    """Integrators at zero."""
    z = jnp.zeros((), dtype)
    return AutopilotState(z, z, z)


def trim_shaft_speed(prop: Propeller, vehicle: Vehicle6, U, rho=RHO):
    """The shaft speed [rev/s] whose thrust balances the surge drag ``-X_u U - X_uu U|U|``
    at a straight run at ``U > 0`` [m/s] (positive root of the propeller's thrust
    quadratic in ``n``, :func:`auvjax.sixdof.propeller_forces`), not saturated."""
    drag = -(vehicle.X_u * U + vehicle.X_uu * U * jnp.abs(U))
    k = (1.0 - prop.t_d) * rho * prop.D ** 4
    a = k * prop.K_T0
    b = k * (prop.K_Tmax - prop.K_T0) / prop.J_max * prop.wake * U / prop.D
    return (-b + jnp.sqrt(b * b + 4.0 * a * drag)) / (2.0 * a)


def autopilot(gains: AutopilotGains, act: Actuators6, vehicle: Vehicle6, x: PlantState6,
              state: AutopilotState, ref: Reference6):
    """``(controls, state_dot)``: fin and shaft-speed commands (:class:`Controls6`, no
    tunnel thrust) for the references ``ref`` at the plant state ``x``, and the rates of
    the integrators."""
    eta, nu = x.body.eta, x.body.nu
    fins = act.fins
    s_r = jnp.sign(fins.x_fin * fins.Y_uudr)  # sign of the rudder angle that turns to starboard
    s_s = jnp.sign(-fins.x_fin * fins.Z_uuds)  # of the stern-plane angle that pitches nose up
    e_psi = wrap_angle(eta[5] - ref.psi_d)
    e_theta = eta[4] - ref.theta_d
    e_u = ref.U_d - nu[0]
    g = gains
    delta_r = -s_r * (g.kp_psi * e_psi + g.kd_psi * (nu[5] - ref.r_d) + g.ki_psi * state.z_psi)
    delta_s = -s_s * (g.kp_theta * e_theta + g.kd_theta * (nu[4] - ref.q_d)
                      + g.ki_theta * state.z_theta)
    n = trim_shaft_speed(act.propeller, vehicle, ref.U_d) + g.kp_u * e_u + g.ki_u * state.z_u
    z = jnp.zeros_like(n)
    return Controls6(delta_r, delta_s, n, z, z), AutopilotState(e_psi, e_theta, e_u)
