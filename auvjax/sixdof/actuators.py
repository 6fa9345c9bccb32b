"""Actuators of the 6-DOF vehicle: propeller, rudder and stern planes, optional tunnel
thrusters, and the servo that moves the fins.

- Fins (Prestero 2001, Sec. 4.5): lift ``Y = Y_uudr u|u| delta_r`` at ``x_fin`` (yaw
  moment ``N = x_fin Y``) and ``Z = Z_uuds u|u| delta_s`` (pitch moment ``M = -x_fin Z``):
  a lift coefficient times the dynamic pressure on the fin area, linear in the angle up
  to its limit. ``u|u|`` (not ``u^2``) keeps the sign of the flow in reverse. The
  angle is saturated at ``max_angle`` with :func:`auvjax.sat` (derivative 1 inside, 0
  beyond, 1/2 at the limit); the servo is first order with time constant ``T_servo`` and
  a rate limit, ``delta_dot = max_rate sat((sat(delta_cmd) - delta) / (T_servo
  max_rate))``.
- Propeller (Fossen's MSS ``remus100.m``, after Allen, Vorus & Prestero 2000): thrust
  ``(1 - t_d) rho D^4 (K_T0 |n| n + (K_Tmax - K_T0)/J_max (V_a/D) |n|)`` for ``n > 0``
  (``rho D^4 K_T0 |n| n`` in reverse), ``V_a = (1 - w) U``, and the roll torque of
  ``K_Q`` likewise, scaled by ``torque_scale``; ``n`` [rev/s] saturated at ``n_max``.
- Tunnel thrusters (none on REMUS: ``max_lateral = max_vertical = 0``): a lateral force
  ``Y`` at ``x_lateral`` and a vertical force ``Z`` at ``x_vertical``, each saturated and
  scaled by the speed loss ``eta(|u|)`` of the 3-DOF plant's lateral thruster
  (:class:`auvjax.LateralThruster`, :func:`auvjax.plants.lateral_efficiency`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp

from .._numerics import sat
from ..plants import LateralThruster, lateral_efficiency

__all__ = ["Fins", "Propeller", "Tunnels", "Actuators6", "Controls6", "fin_angles",
           "fin_rates", "propeller_forces", "actuator_forces", "check_actuators6", "RHO"]

#: Density of sea water [kg/m^3] (Prestero 2001's value).
RHO = 1030.0


class Fins(NamedTuple):
    """Rudder and stern planes (Prestero 2001, Appendix C; limits: Fossen's MSS).

    Attributes:
        Y_uudr: rudder lift ``Y_{uu delta_r}`` [kg/(m rad)]; Z_uuds: stern-plane lift
            ``Z_{uu delta_s}`` [kg/(m rad)].
        x_fin: fin post position along x [m] (moments ``N = x Y``, ``M = -x Z``).
        max_angle: angle limit [rad], > 0. max_rate: rate limit [rad/s], > 0 (``inf``:
            none). T_servo: servo time constant [s], > 0.
    """

    Y_uudr: float = 9.64
    Z_uuds: float = -9.64
    x_fin: float = -0.638
    max_angle: float = math.radians(20.0)
    max_rate: float = math.inf
    T_servo: float = 1.0


class Propeller(NamedTuple):
    """Single-screw propeller (Fossen's MSS ``remus100.m``; Allen et al. 2000).

    Attributes:
        D: diameter [m]; t_d: thrust deduction [-]; wake: ``1 - w``, ``V_a = wake U`` [-].
        K_T0, K_Tmax: thrust coefficients at ``J = 0`` and ``J = J_max`` [-]; K_Q0,
        K_Qmax: torque coefficients [-]; J_max: advance number at full speed [-].
        torque_scale: factor on the roll torque [-] (MSS: 1/10 to match trials).
        n_max: shaft-speed limit [rev/s].
    """

    D: float = 0.14
    t_d: float = 0.1
    wake: float = 0.944
    K_T0: float = 0.4566
    K_Tmax: float = 0.1798
    K_Q0: float = 0.0700
    K_Qmax: float = 0.0312
    J_max: float = 0.6632
    torque_scale: float = 0.1
    n_max: float = 1525.0 / 60.0


class Tunnels(NamedTuple):
    """Optional tunnel thrusters [N, m]; ``efficiency``: their speed loss."""

    max_lateral: float = 0.0
    max_vertical: float = 0.0
    x_lateral: float = 0.0
    x_vertical: float = 0.0
    efficiency: LateralThruster = LateralThruster()


class Actuators6(NamedTuple):
    """The actuators of one vehicle (REMUS 100 by default)."""

    fins: Fins = Fins()
    propeller: Propeller = Propeller()
    tunnels: Tunnels = Tunnels()


class Controls6(NamedTuple):
    """Actuator inputs: rudder and stern-plane angles [rad], shaft speed [rev/s],
    tunnel thrust commands [N]."""

    delta_r: jnp.ndarray
    delta_s: jnp.ndarray
    n: jnp.ndarray
    y_tunnel: jnp.ndarray
    z_tunnel: jnp.ndarray


def _limit(x, limit):
    """``limit sat(x / limit)`` for a finite ``limit > 0``, ``x`` for ``limit = inf`` and
    0 for ``limit = 0`` (an absent actuator); finite derivatives in every case."""
    x = jnp.asarray(x)
    finite = jnp.isfinite(limit) & (limit > 0)
    lim = jnp.where(finite, limit, 1.0)
    return jnp.where(finite, lim * sat(x / lim), jnp.where(limit > 0, x, 0.0 * x))


def fin_angles(fins: Fins, delta_r, delta_s):
    """The fin angles saturated at ``max_angle`` [rad]."""
    return _limit(delta_r, fins.max_angle), _limit(delta_s, fins.max_angle)


def fin_rates(fins: Fins, delta, delta_cmd):
    """Servo rates ``(delta_r_dot, delta_s_dot)`` [rad/s] towards the saturated commands;
    ``delta, delta_cmd``: pairs ``(delta_r, delta_s)`` [rad]."""
    target = fin_angles(fins, *delta_cmd)
    return tuple(_limit((c - d) / fins.T_servo, fins.max_rate) for c, d in zip(target, delta))


def _safe_norm(x):
    """``|x|`` with the derivative 0 (not NaN) at ``x = 0``."""
    sq = jnp.sum(x * x)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def propeller_forces(prop: Propeller, n, U, rho=RHO):
    """``(X_prop, K_prop)``: thrust on the hull [N] and roll torque [N m] at shaft speed
    ``n`` [rev/s] (saturated at ``n_max``) and vehicle speed ``U`` [m/s]."""
    n = _limit(n, prop.n_max)
    va_d = prop.wake * U / prop.D
    fwd = n > 0
    kt = prop.K_T0 * jnp.abs(n) * n + jnp.where(
        fwd, (prop.K_Tmax - prop.K_T0) / prop.J_max * va_d * jnp.abs(n), 0.0)
    kq = prop.K_Q0 * jnp.abs(n) * n + jnp.where(
        fwd, (prop.K_Qmax - prop.K_Q0) / prop.J_max * va_d * jnp.abs(n), 0.0)
    return (1.0 - prop.t_d) * rho * prop.D ** 4 * kt, prop.torque_scale * rho * prop.D ** 5 * kq


def actuator_forces(act: Actuators6, nu, controls: Controls6, rho=RHO):
    """``tau`` (6,) [N, N m] of the actuators at the velocity through the water ``nu``
    under ``controls`` (fin angles are the servo's outputs; saturated here)."""
    u = nu[0]
    fins, tun = act.fins, act.tunnels
    d_r, d_s = fin_angles(fins, controls.delta_r, controls.delta_s)
    Y_f = fins.Y_uudr * u * jnp.abs(u) * d_r
    Z_f = fins.Z_uuds * u * jnp.abs(u) * d_s
    X_p, K_p = propeller_forces(act.propeller, controls.n, _safe_norm(nu[:3]), rho)
    eff = lateral_efficiency(u, tun.efficiency)
    Y_t = eff * _limit(controls.y_tunnel, tun.max_lateral)
    Z_t = eff * _limit(controls.z_tunnel, tun.max_vertical)
    Y, Z = Y_f + Y_t, Z_f + Z_t
    return jnp.stack([X_p, Y, Z, K_p, -fins.x_fin * Z_f - tun.x_vertical * Z_t,
                      fins.x_fin * Y_f + tun.x_lateral * Y_t])


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)


def check_actuators6(act: Actuators6, prefix: str = "actuators6") -> None:
    """``ValueError`` naming ``<prefix>.<group>.<field>`` unless ``act`` is valid, before
    any tracing: numbers (not NaN); fin ``max_angle``, ``max_rate``, ``T_servo`` > 0
    (``max_rate`` may be ``inf``); propeller ``D``, ``n_max``, ``J_max`` > 0; tunnel
    limits >= 0; the tunnels' efficiency ``exponent > 0``, ``eta_min`` in [0, 1]."""
    groups = (("fins", act.fins), ("propeller", act.propeller), ("tunnels", act.tunnels),
              ("tunnels.efficiency", act.tunnels.efficiency))
    for group, nt in groups:
        for name, value in zip(nt._fields, nt):
            if group == "tunnels" and name == "efficiency":
                continue
            if not _number(value):
                raise ValueError(f"{prefix}.{group}.{name} must be a number, got {value!r}")
    rules = (("fins", "max_angle", act.fins.max_angle, "> 0", lambda x: 0 < x < math.inf),
             ("fins", "max_rate", act.fins.max_rate, "> 0", lambda x: x > 0),
             ("fins", "T_servo", act.fins.T_servo, "> 0", lambda x: 0 < x < math.inf),
             ("propeller", "D", act.propeller.D, "> 0", lambda x: 0 < x < math.inf),
             ("propeller", "n_max", act.propeller.n_max, "> 0", lambda x: x > 0),
             ("propeller", "J_max", act.propeller.J_max, "> 0", lambda x: 0 < x < math.inf),
             ("tunnels", "max_lateral", act.tunnels.max_lateral, ">= 0", lambda x: x >= 0),
             ("tunnels", "max_vertical", act.tunnels.max_vertical, ">= 0", lambda x: x >= 0),
             ("tunnels.efficiency", "exponent", act.tunnels.efficiency.exponent, "> 0",
              lambda x: 0 < x < math.inf),
             ("tunnels.efficiency", "eta_min", act.tunnels.efficiency.eta_min, "in [0, 1]",
              lambda x: 0 <= x <= 1))
    for group, name, value, want, ok in rules:
        if not ok(value):
            raise ValueError(f"{prefix}.{group}.{name} must be {want}, got {value}")
