"""A realistic plant: ocean current, model error, actuator limits and lag, a lateral
tunnel thruster that loses thrust with forward speed, and its failure (issue 5).

The controller keeps its nominal model (Table 1 of the scenario) and the paper's laws;
:class:`RealisticPlant` is the vehicle it actually drives. Every effect is off by
default. With every effect off the plant computes the operations of
:class:`auvjax.NominalPlant` (the paper's perfect world) plus exact zeros; XLA may fuse
the two programs differently, so the paper run agrees to rounding (2e-13 measured over
150 s, tested to 1e-12), not bit for bit.

Chain from command to hull, per channel ``i`` in (u, v, r):

1. saturation ``sat_i(tau_cmd_i)`` at ``tau_max_i`` (clipped or ``tanh``-shaped),
2. optional first-order lag ``T_i d(tau_a_i)/dt = sat_i(tau_cmd_i) - tau_a_i``
   (plant state: ``tau_a``, the actuators' output forces),
3. sway only: the tunnel thruster's speed loss ``eta_v(u_r)`` and its failure:
   ``tau_v,act = 0 for t >= t_fail`` else ``eta_v(u_r) tau_a,v``.

The forces ``tau_act`` applied to the hull are what :class:`auvjax.Trajectory` records
as ``tau_*_act``, next to the commanded ``tau_*``.

Ocean current
-------------
Horizontal and irrotational, given in the inertial frame as
``V_c(x, y, t) = V_c (1 + a_t sin(2 pi t / T_t) + a_x sin(2 pi xi / lambda_x)) (cos beta_c,
sin beta_c)`` with ``xi = x cos beta_c + y sin beta_c``: a fixed direction ``beta_c`` and a
speed that varies slowly in time and along its own direction only, which makes
``curl V_c = 0`` exactly. ``a_t = a_x = 0`` is the constant current of Fossen (2011)
§10.3 (2-D current of speed ``V_c`` and direction ``beta_c``). Its body-frame components
are ``nu_c = (u_c, v_c) = R(psi)^T V_c``. The controller does not know the current: it
measures the ground velocities ``u, v`` (the state), as with a DVL locked on the bottom.

Equations of motion with current (which form, precisely)
--------------------------------------------------------
With ``nu = (u, v, r)`` the body velocity over ground and ``nu_r = nu - nu_c`` the
velocity through the water, we implement the form of Fossen (2011, Handbook of Marine
Craft Hydrodynamics and Motion Control, Wiley, §10.3 "Ocean currents"; also T. I. Fossen,
"How to incorporate wind, waves and ocean currents in the marine craft equations of
motion", IFAC MCMC 2012) in which the rigid-body terms use the ground velocity and the
hydrodynamic terms (added mass, its Coriolis-centripetal part, damping) the relative
velocity::

    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r = tau

with the paper's 3-DOF matrices (centre of gravity at the origin, as in (2)):
``M_RB = diag(m, m, I_z)``, ``C_RB(nu) nu = (-m v r, m u r, 0)``,
``M_A = -diag(X_udot, Y_vdot, N_rdot)``,
``C_A(nu_r) nu_r = (Y_vdot v_r r, -X_udot u_r r, (X_udot - Y_vdot) u_r v_r)`` and
``D(nu_r) nu_r = (d_u(u_r) u_r, d_v(v_r) v_r, d_r(r) r)`` of (3). ``nu_r_dot = nu_dot -
nu_c_dot``, where ``nu_c_dot`` is the exact rate of ``R(psi)^T V_c(x, y, t)`` along the
motion (forward-mode autodiff). Solved for ``nu_dot``, it is the paper's (2) evaluated
at ``nu_r`` plus two current terms::

    u_dot = [tau_u + m_v v_r r - d_u(u_r) u_r] / m_u + [m v_c r - X_udot u_c_dot] / m_u
    v_dot = [tau_v - m_u u_r r - d_v(v_r) v_r] / m_v + [-m u_c r - Y_vdot v_c_dot] / m_v
    r_dot = [tau_r + m_uv u_r v_r - d_r(r) r] / m_r

For a constant current ``nu_c_dot = (r v_c, -r u_c)`` and this reduces to (2) written in
``nu_r`` (the "irrotational constant current" property of Fossen's handbook). The
kinematics (1) use the ground velocity: ``x_dot = u cos psi - v sin psi`` etc. (The
equation numbers of the handbook are not quoted here because we could not check them
against the book; the form above is written out in full instead.)

Speed-dependent lateral thruster
--------------------------------
Through-body tunnel thrusters lose most of their side force once the vehicle moves
forward: the cross flow deflects the jet and a low-pressure region forms on the hull
downstream of the outlet. This was measured by Saunders & Nahon, "The effect of forward
vehicle velocity on through-body AUV tunnel thruster performance" (MTS/IEEE Oceans
2002), and is reviewed by Palmer, Hearn & Stevenson, "Modelling tunnel thrusters for
autonomous underwater vehicles" (IFAC NGCUV workshop, c. 2008), whose subject is
exactly the paper's: tunnel-thruster control in the transition from survey speed to
hovering. We had neither paper's data at hand (only the second one's abstract), so we
reproduce no measured curve: the shape is parameterised as a monotone fall from 1 at
rest::

    eta_v(u_r) = eta_min + (1 - eta_min) / (1 + (|u_r| / u_half)^n)

``u_half`` [m/s] is the speed through the water at which half the (excess) thrust is
left, ``n`` the steepness. The defaults of the ``thruster-limited`` scenario,
``u_half = 0.5 m/s, n = 2, eta_min = 0`` (eta_v = 0.2 at 1 m/s, 0.06 at 2 m/s), are an
ASSUMPTION chosen to match the qualitative statement "most of the thrust is lost near
1 m/s", not fitted numbers. ``u_half = inf`` (the default) is an ideal thruster.

Failure of the lateral thruster
-------------------------------
``t_fail`` [s]: from then on the sway force produced is exactly 0. Two cases:

* silent (``told=False``): the controller keeps commanding its (blended) ``tau_v``;
* told (``told=True``): the controller is informed and runs under-actuated (f = 1,
  ``tau_v = 0``) from ``t_fail`` on. The controller does not see time, so this is done
  through the plant protocol's :meth:`RealisticPlant.lateral_lost`, ``t >= t_fail``
  when ``told`` and ``None`` otherwise, which the simulator passes to the controller
  (the paper's controller then runs with f = 1).

All leaves may be traced: the plant works under ``jit``, ``vmap`` and ``grad`` like the
nominal one. ``saturation`` and ``told`` are static (changing them recompiles).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

import numpy as np

from .._checks import check_masses, concrete
from .._errors import ConfigError
from .._numerics import sincos
from .._vehicle import TABLE1, VehicleParams, body_accelerations, kinematics
from .base import Plant

__all__ = [
    "Current",
    "LateralThruster",
    "RealisticPlant",
    "saturate",
    "lateral_efficiency",
    "perturb_vehicle",
    "SATURATIONS",
]

INF = math.inf

SATURATIONS = ("clip", "tanh")


class Current(NamedTuple):
    """A horizontal, irrotational ocean current (Fossen 2011 §10.3), inertial frame.

    ``V(x, y, t) = speed (1 + time_amplitude sin(2 pi t / time_period)
    + space_amplitude sin(2 pi xi / space_wavelength)) (cos direction, sin direction)``,
    ``xi = x cos(direction) + y sin(direction)`` [m].

    Attributes:
        speed: mean current speed ``V_c`` [m/s]; 0 = no current.
        direction: ``beta_c``, the direction the water flows towards, from the x axis [rad].
        time_amplitude: relative amplitude ``a_t`` of the time variation [-].
        time_period: its period ``T_t`` [s], > 0.
        space_amplitude: relative amplitude ``a_x`` of the variation along ``beta_c`` [-].
        space_wavelength: its wavelength ``lambda_x`` [m], > 0.
    """

    speed: float = 0.0
    direction: float = 0.0
    time_amplitude: float = 0.0
    time_period: float = 600.0
    space_amplitude: float = 0.0
    space_wavelength: float = 200.0

    def velocity(self, x, y, t):
        """Inertial current velocity ``(V_x, V_y)`` [m/s] at position (x, y) [m], time t [s]."""
        sb, cb = sincos(jnp.asarray(self.direction, dtype=jnp.result_type(x, float)))
        xi = x * cb + y * sb
        two_pi = 2.0 * jnp.pi
        mag = self.speed * (1.0 + self.time_amplitude * sincos(two_pi * t / self.time_period)[0]
                            + self.space_amplitude * sincos(two_pi * xi / self.space_wavelength)[0])
        return mag * cb, mag * sb

    def body(self, x, y, psi, t):
        """Body-frame components ``(u_c, v_c) = R(psi)^T V`` [m/s]."""
        vx, vy = self.velocity(x, y, t)
        s, c = sincos(psi)
        return vx * c + vy * s, -vx * s + vy * c


class LateralThruster(NamedTuple):
    """Speed loss of the tunnel thruster: ``eta_v(u) = eta_min + (1 - eta_min) /
    (1 + (|u| / u_half)^n)`` (see the module docstring for the source of the shape).

    Attributes:
        u_half: speed through the water at which ``eta_v = (1 + eta_min) / 2`` [m/s];
            ``inf`` = ideal thruster, ``eta_v = 1``.
        exponent: ``n`` > 0, the steepness of the fall [-].
        eta_min: residual efficiency at high speed, in [0, 1] [-].
    """

    u_half: float = INF
    exponent: float = 2.0
    eta_min: float = 0.0


def lateral_efficiency(u, lt: LateralThruster):
    """``eta_v(u)`` in [eta_min, 1], 1 at ``u = 0`` and for ``u_half = inf``.

    Differentiable in ``u`` and in the parameters; at ``u = 0`` the (discarded) branch
    of the power is fed 1 (double where), so no NaN reaches a gradient.
    """
    x = (u / lt.u_half) ** 2
    pos = x > 0
    x_safe = jnp.where(pos, x, jnp.ones_like(x))
    p = jnp.where(pos, x_safe ** (0.5 * lt.exponent), jnp.zeros_like(x))
    return lt.eta_min + (1.0 - lt.eta_min) / (1.0 + p)


def saturate(tau, limit, kind: str = "clip"):
    """Limit ``tau`` to ``[-limit, limit]``; ``limit = inf`` leaves it unchanged exactly.

    ``kind = "clip"``: ``clip(tau, -limit, limit)``, gradient 1 inside and 0 beyond the
    limit. ``kind = "tanh"``: ``limit tanh(tau / limit)``, smooth, strictly inside the
    limit, but it also shrinks unsaturated forces (by 8 % at half the limit).
    """
    if kind == "clip":
        return jnp.clip(tau, -limit, limit)
    if kind == "tanh":
        finite = jnp.isfinite(limit)
        lim = jnp.where(finite, limit, jnp.ones_like(limit))
        return jnp.where(finite, lim * jnp.tanh(tau / lim), tau)
    raise ValueError(f"plant.saturation must be one of {', '.join(SATURATIONS)}; got {kind!r}")


def perturb_vehicle(vp: VehicleParams, rel) -> VehicleParams:
    """The plant's Table 1: ``p_plant = p (1 + rel_p)`` for each entry of :data:`TABLE1`.

    ``rel`` is a mapping ``{name: relative error}`` (missing names: 0) or a
    :class:`VehicleParams` of relative errors (its ``L`` is ignored). ``L`` is kept.
    Traceable in ``rel``: the Monte Carlo sampler may pass arrays.
    """
    if isinstance(rel, VehicleParams):
        rel = rel._asdict()
    unknown = set(rel) - set(TABLE1)
    if unknown:
        raise ValueError(f"perturb_vehicle: unknown Table 1 entries {sorted(unknown)}; "
                         f"valid: {', '.join(TABLE1)}")
    return vp._replace(**{k: getattr(vp, k) * (1.0 + rel[k]) for k in TABLE1 if k in rel})


@dataclasses.dataclass(frozen=True)
class RealisticPlant(Plant):
    """The vehicle the controller drives, with its own parameters and effects.

    Implements :class:`auvjax.Plant`. See the module docstring
    for the equations.

    Attributes:
        vehicle: the plant's Table 1 (model error: it may differ from the scenario's,
            which the controller uses; see :func:`perturb_vehicle`).
        current: the :class:`Current` (none by default).
        tau_max: limits of ``(tau_u [N], tau_v [N], tau_r [N m])``; ``inf`` = none.
        lag: actuator time constants ``(T_u, T_v, T_r)`` [s]; 0 = no lag. A lagged
            channel should have ``T >= dt`` (RK4 is unstable for ``dt / T > 2.78``).
        lateral: the :class:`LateralThruster` speed loss (ideal by default).
        t_fail: time from which the lateral thruster produces nothing [s]; inf = never.
        saturation: ``"clip"`` or ``"tanh"`` (static).
        told: whether the controller is told of the failure (static): from ``t_fail``
            it runs under-actuated, f = 1.

    Example:
        >>> import auvjax as aj
        >>> sc = aj.paper_scenario()
        >>> plant = aj.RealisticPlant(sc.vehicle, current=aj.Current(speed=0.2))
        >>> aj.simulate(sc, aj.SimOptions(horizon=5.0), plant).status_name()
        'ok'
    """

    vehicle: VehicleParams
    current: Current = Current()
    tau_max: tuple = (INF, INF, INF)
    lag: tuple = (0.0, 0.0, 0.0)
    lateral: LateralThruster = LateralThruster()
    t_fail: Any = INF
    saturation: str = dataclasses.field(default="clip", metadata=dict(static=True))
    told: bool = dataclasses.field(default=False, metadata=dict(static=True))

    replace = dataclasses.replace

    def lateral_lost(self, t):
        """Plant protocol: ``t >= t_fail`` if the controller is told of the failure,
        else ``None``."""
        return t >= self.t_fail if self.told else None

    def init(self, q):
        """Actuator outputs at rest: ``(0, 0, 0)`` [N, N, N m]."""
        zero = jnp.zeros_like(q.u)
        return (zero, zero, zero)

    def produced(self, t, q, plant_state, tau_cmd):
        """``(tau_act, plant_state_dot, u_r, v_r, nu_c_dot)`` -- the force chain and the
        relative velocity; :meth:`rhs` adds the accelerations."""
        sat = tuple(saturate(tc, tm, self.saturation) for tc, tm in zip(tau_cmd, self.tau_max))
        act, dot = [], []
        for s_i, a_i, T in zip(sat, plant_state, self.lag):
            lagged = T > 0
            T_safe = jnp.where(lagged, T, jnp.ones_like(T))
            act.append(jnp.where(lagged, a_i, s_i))
            dot.append(jnp.where(lagged, (s_i - a_i) / T_safe, jnp.zeros_like(a_i)))
        # current and its rate along the motion (over ground)
        x_dot, y_dot, _ = kinematics(q.psi, q.u, q.v, q.r)
        (u_c, v_c), (u_c_dot, v_c_dot) = jax.jvp(
            self.current.body, (q.x, q.y, q.psi, t),
            (x_dot, y_dot, q.r, jnp.ones_like(t)),
        )
        u_r, v_r = q.u - u_c, q.v - v_c
        tau_v = jnp.where(t >= self.t_fail, jnp.zeros_like(act[1]),
                          lateral_efficiency(u_r, self.lateral) * act[1])
        return (act[0], tau_v, act[2]), tuple(dot), (u_c, v_c, u_c_dot, v_c_dot, u_r, v_r)

    def rhs(self, t, q, plant_state, tau_cmd):
        """Plant protocol: ``(body_rates, plant_state_dot, tau_act)``; see the module
        docstring for the equations of motion with current."""
        tau_act, ps_dot, (u_c, v_c, u_c_dot, v_c_dot, u_r, v_r) = self.produced(
            t, q, plant_state, tau_cmd)
        vp = self.vehicle
        x_dot, y_dot, psi_dot = kinematics(q.psi, q.u, q.v, q.r)
        a_u, a_v, a_r = body_accelerations(vp, u_r, v_r, q.r, *tau_act)
        u_dot = a_u + (vp.m * v_c * q.r - vp.X_udot * u_c_dot) / vp.m_u
        v_dot = a_v + (-vp.m * u_c * q.r - vp.Y_vdot * v_c_dot) / vp.m_v
        return (x_dot, y_dot, psi_dot, u_dot, v_dot, a_r), ps_dot, tau_act

    def check(self, dt=None) -> None:
        """Plant protocol: raise :class:`auvjax.ConfigError` for invalid concrete
        parameters (names as ``plant.key``); ``dt``: the run's step, for the lags."""
        if self.saturation not in SATURATIONS:
            raise _err("saturation",
                       f"must be one of {', '.join(SATURATIONS)}; got {self.saturation!r}")
        for ch, tm, T in zip("uvr", self.tau_max, self.lag):
            tm_, T_ = concrete(tm), concrete(T)
            if tm_ is not None and not np.all(tm_ > 0):
                raise _err(f"tau_{ch}_max", f"must be > 0 (0 in a config = unlimited), got {tm_}")
            if T_ is not None and not (np.all(np.isfinite(T_)) and np.all(T_ >= 0)):
                raise _err(f"lag_{ch}", f"must be >= 0 [s], got {T_}")
            if T_ is not None and dt is not None and np.any((T_ > 0) & (T_ < dt)):
                raise _err(f"lag_{ch}", f"= {T_} s is shorter than sim.dt = {dt} s: RK4 would "
                           "be unstable; use 0 (no lag) or a time constant >= dt")
        lt = self.lateral
        for name, x, ok, what in (
            ("lateral_u_half", lt.u_half, lambda a: a > 0, "> 0 [m/s] (0 in a config = ideal)"),
            ("lateral_exponent", lt.exponent, lambda a: np.isfinite(a) & (a > 0), "> 0"),
            ("lateral_eta_min", lt.eta_min, lambda a: (a >= 0) & (a <= 1), "in [0, 1]"),
            ("current_time_period", self.current.time_period,
             lambda a: np.isfinite(a) & (a > 0), "> 0 [s]"),
            ("current_space_wavelength", self.current.space_wavelength,
             lambda a: np.isfinite(a) & (a > 0), "> 0 [m]"),
            ("current_speed", self.current.speed, lambda a: np.isfinite(a) & (a >= 0),
             ">= 0 [m/s]"),
            ("failure_time", self.t_fail, lambda a: a >= 0, ">= 0 [s]"),
        ):
            a = concrete(x)
            if a is not None and not np.all(ok(a)):
                raise _err(name, f"must be {what}, got {a}")
        for key in TABLE1:
            a = concrete(getattr(self.vehicle, key))
            if a is not None and not np.all(np.isfinite(a)):
                raise _err(f"error_{key}", f"gives a non-finite plant {key} = {a}")
        check_masses(self.vehicle, "plant", " (check the plant.error_* model errors)")


jax.tree_util.register_dataclass(RealisticPlant)


def _err(name, msg):
    return ConfigError(f"plant.{name} {msg}")
