"""``ilos-pid``: the standard baseline an AUV engineer would use in a current.

Guidance: integral line-of-sight (ILOS) on the cross-track error ``y_e`` of the
paper's Frenet-Serret target (Børhaug, Pavlov & Pettersen 2008, with its anti-windup
integrator; on curved paths the path heading ``psi_F`` at the target, as in Lekkas &
Fossen 2014)::

    psi_d = psi_F - atan((y_e + sigma y_int) / Delta),
    y_int_dot = Delta y_e / ((y_e + sigma y_int)^2 + Delta^2).

The heading (not the course) is commanded: the integral supplies the crab angle a
current asks for. The target moves with ``s_dot = v_t cos(psi_e) + k_s x_e`` (the
paper's (9) with gain ``k_s``).

Heading: a second-order reference model driven by ``psi_d`` and its rate (the rate by
forward-mode autodiff of the guidance law along the motion, so a turning path is
followed without the lag of a filter),
``r_ref_dot = omega_ref^2 wrap(psi_d - psi_ref) + 2 zeta_ref omega_ref (psi_d_dot - r_ref)``,
and a PID autopilot with rate feedback and reference feedforward (Fossen 2021, Handbook
of Marine Craft Hydrodynamics and Motion Control, 2nd ed., Ch. 15)::

    tau_r = m_r r_ref_dot + d_r r_ref - K_p e_psi - K_d (r - r_ref) - K_i int e_psi,

``e_psi = wrap(psi - psi_ref)``, with the gains by pole placement on the linearised yaw
model ``m_r r_dot + d_r r = tau_r`` (Nomoto ``T = m_r / d_r``, ``K = 1 / d_r``,
``m_r = I_z - N_rdot``, ``d_r = -N_r`` of Table 1): ``K_p = m_r omega_n^2``,
``K_d = 2 zeta omega_n m_r - d_r``, ``K_i = omega_n K_p / 10`` (:func:`heading_gains`).

Surge: a first-order speed reference ``u_ref_dot = omega_ur (u_d - u_ref)`` and a PI
controller with model feedforward,
``tau_u = m_u u_ref_dot + d_u(u_ref) u_ref - K_pu (u - u_ref) - K_iu int (u - u_ref)``,
the gains by pole placement on the surge model linearised at ``u_d``,
``m_u e_dot + d_ul e = tau`` with ``d_ul = -X_u - 2 X_uu u_d``: ``K_pu = 2 zeta_u
omega_u m_u - d_ul``, ``K_iu = m_u omega_u^2`` (:func:`surge_gains`). Under-actuated:
``tau_v = 0``. The integrators and reference models are the controller state.
Default gains: ``docs/currents.md``.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import concrete
from .._guidance import frenet_errors_from_directions, los_angle
from .._numerics import wrap_angle
from .._path import path_point
from .._vehicle import VehicleParams, kinematics
from .base import Controller, ControllerOutput

__all__ = ["ILOSPIDController", "ILOSPIDParams", "ILOSPIDState", "ILOSPIDSignals",
           "heading_gains", "surge_gains"]


class ILOSPIDParams(NamedTuple):
    """Parameters of :class:`ILOSPIDController` (SI units, radians).

    Attributes:
        Delta: look-ahead distance of the ILOS law [m], > 0.
        sigma: integral gain of the ILOS law [-], >= 0 (0: plain LOS).
        k_s: along-track gain of the virtual target [1/s], >= 0.
        omega_n: natural frequency of the heading loop (PID pole placement) [rad/s].
        zeta: relative damping of the heading loop [-].
        omega_ref: natural frequency of the heading reference model [rad/s].
        zeta_ref: relative damping of the heading reference model [-].
        omega_u: natural frequency of the surge PI loop [rad/s].
        zeta_u: relative damping of the surge PI loop [-].
        omega_ur: rate of the first-order surge speed reference [1/s].
        u_d: desired surge speed [m/s] (in a configuration: ``reference.u_d``).
        vehicle: the controller's model (Table 1), for the gains and feedforward.
    """

    Delta: float = 4.0
    sigma: float = 2.0
    k_s: float = 0.1
    omega_n: float = 2.0
    zeta: float = 1.0
    omega_ref: float = 1.5
    zeta_ref: float = 1.0
    omega_u: float = 1.5
    zeta_u: float = 1.0
    omega_ur: float = 0.2
    u_d: float = 2.0
    vehicle: VehicleParams = VehicleParams()


class ILOSPIDState(NamedTuple):
    """Controller state: ILOS integral ``y_int`` [m], heading reference ``psi_ref``
    [rad] and its rate ``r_ref`` [rad/s], heading-error integral ``z_psi`` [rad s],
    speed reference ``u_ref`` [m/s] and speed-error integral ``z_u`` [m]."""

    y_int: Any
    psi_ref: Any
    r_ref: Any
    z_psi: Any
    u_ref: Any
    z_u: Any


class ILOSPIDSignals(NamedTuple):
    """Diagnostics: the ILOS heading ``psi_d`` [rad] and its rate [rad/s], the path
    heading ``psi_F`` [rad], the controller state, and the heading error [rad]."""

    psi_d: Any
    psi_d_dot: Any
    psi_F: Any
    state: ILOSPIDState
    e_psi: Any


def heading_gains(p: ILOSPIDParams):
    """``(K_p [N m/rad], K_d [N m s/rad], K_i [N m/(rad s)])`` by pole placement on
    ``m_r r_dot + d_r r = tau_r`` (Fossen 2021, Ch. 15): closed-loop poles near
    ``omega_n``, ``zeta`` and a slow integral pole at ``omega_n / 10``."""
    vp = p.vehicle
    d_r = -vp.N_r
    K_p = vp.m_r * p.omega_n ** 2
    return K_p, 2.0 * p.zeta * p.omega_n * vp.m_r - d_r, p.omega_n * K_p / 10.0


def surge_gains(p: ILOSPIDParams):
    """``(K_pu [N s/m], K_iu [N/m])`` by pole placement on the surge model linearised
    at ``u_d``: ``m_u s^2 + (d_ul + K_pu) s + K_iu = m_u (s^2 + 2 zeta_u omega_u s +
    omega_u^2)``, ``d_ul = -X_u - 2 X_uu u_d``."""
    vp = p.vehicle
    # the builtin abs: Python floats stay floats, so check() runs no JAX op (nothing
    # compiled before a bad config is refused); arrays and tracers get lax.abs
    d_ul = -vp.X_u - 2.0 * vp.X_uu * abs(p.u_d)
    return 2.0 * p.zeta_u * p.omega_u * vp.m_u - d_ul, vp.m_u * p.omega_u ** 2


def _guidance(path, p: ILOSPIDParams, x, y, eta, y_int):
    """The ILOS heading ``psi_d`` [rad] at a position, path parameter and integral."""
    geo = path_point(path, eta)
    y_e = -geo.sin_F * (x - geo.x) + geo.cos_F * (y - geo.y)
    return geo.psi_F + los_angle(y_e + p.sigma * y_int, p.Delta)


@dataclasses.dataclass(frozen=True)
class ILOSPIDController(Controller):
    """ILOS guidance + PID heading autopilot + PI surge speed, under-actuated (see the
    module docstring). Parameters :class:`ILOSPIDParams`; state :class:`ILOSPIDState`.
    ``V = 0`` (no Lyapunov function is claimed)."""

    def default_params(self, scenario) -> ILOSPIDParams:
        return ILOSPIDParams(vehicle=scenario.vehicle)

    def init(self, q, params):
        zero = jnp.zeros_like(q.u)
        return ILOSPIDState(y_int=zero, psi_ref=q.psi, r_ref=q.r, z_psi=zero, u_ref=q.u,
                            z_u=zero)

    def __call__(self, t, q, state, path, params, *, lateral_lost=None) -> ControllerOutput:
        p, st, vp = params, state, params.vehicle
        geo = path_point(path, q.eta)
        v_t = jnp.sqrt(q.u * q.u + q.v * q.v)
        e, (cos_e, _) = frenet_errors_from_directions(
            q.x, q.y, (jnp.cos(q.psi), jnp.sin(q.psi)), (q.u / v_t, q.v / v_t), geo.x, geo.y,
            (geo.cos_F, geo.sin_F))
        s_dot = v_t * cos_e + p.k_s * e.x_e
        eta_dot = s_dot / geo.sigma
        # ILOS (Børhaug et al. 2008): the integral with its anti-windup denominator
        w = e.y_e + p.sigma * st.y_int
        y_int_dot = p.Delta * e.y_e / (w * w + p.Delta * p.Delta)
        x_dot, y_dot, _ = kinematics(q.psi, q.u, q.v, q.r)
        psi_d, psi_d_dot = jax.jvp(partial(_guidance, path, p), (q.x, q.y, q.eta, st.y_int),
                                   (x_dot, y_dot, eta_dot, y_int_dot))
        # heading reference model and PID with rate feedback (Fossen 2021, Ch. 15)
        r_ref_dot = (p.omega_ref ** 2 * wrap_angle(psi_d - st.psi_ref)
                     + 2.0 * p.zeta_ref * p.omega_ref * (psi_d_dot - st.r_ref))
        e_psi = wrap_angle(q.psi - st.psi_ref)
        K_p, K_d, K_i = heading_gains(p)
        tau_r = (vp.m_r * r_ref_dot + vp.d_r(st.r_ref) * st.r_ref - K_p * e_psi
                 - K_d * (q.r - st.r_ref) - K_i * st.z_psi)
        # surge: speed reference and PI with model feedforward
        u_ref_dot = p.omega_ur * (p.u_d - st.u_ref)
        K_pu, K_iu = surge_gains(p)
        e_u = q.u - st.u_ref
        tau_u = (vp.m_u * u_ref_dot + vp.d_u(st.u_ref) * st.u_ref - K_pu * e_u
                 - K_iu * st.z_u)
        st_dot = ILOSPIDState(y_int=y_int_dot, psi_ref=st.r_ref, r_ref=r_ref_dot,
                              z_psi=e_psi, u_ref=u_ref_dot, z_u=e_u)
        zero = jnp.zeros_like(q.u)
        rate = jnp.maximum(2.0 * p.zeta * p.omega_n, 2.0 * p.zeta_ref * p.omega_ref)
        return ControllerOutput(
            tau_u=tau_u, tau_v=zero, tau_r=tau_r, s_dot=s_dot, eta_dot=eta_dot, x_e=e.x_e,
            y_e=e.y_e, psi_e=e.psi_e, beta=jnp.arctan2(q.v, q.u), V=zero, rate=rate,
            state_dot=st_dot,
            signals=ILOSPIDSignals(psi_d=psi_d, psi_d_dot=psi_d_dot, psi_F=geo.psi_F,
                                   state=st, e_psi=e_psi))

    def check(self, scenario, params, options) -> None:
        for key in ILOSPIDParams._fields[:-1]:
            a = concrete(getattr(params, key))
            positive = key not in ("sigma", "k_s")
            if a is not None and not np.all(np.isfinite(a) & ((a > 0) if positive else (a >= 0))):
                raise ValueError(f"controller.{key} must be {'> 0' if positive else '>= 0'}, "
                                 f"got {a}")
        for key, gain, val in (("omega_n", "K_d", heading_gains(params)[1]),
                               ("omega_u", "K_pu", surge_gains(params)[0])):
            a = concrete(val)
            if a is not None and not np.all(a >= 0):
                raise ValueError(f"controller.{key} = {getattr(params, key)} is too low for the "
                                 f"vehicle's damping: the pole placement gives {gain} = "
                                 f"{float(np.min(a)):.4g} < 0 (docs/currents.md)")
