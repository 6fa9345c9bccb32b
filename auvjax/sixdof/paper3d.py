"""``paper-3d``: the path-following law of Xiang, Lapierre & Jouvencel (2015) extended to
6 DOF as its Sec. 1 says, with the side-slip in the horizontal plane and the heave speed
and angle of attack in the vertical plane (derivation: docs/sixdof.md, "paper-3d").

In the target frame of the path (:func:`auvjax.sixdof.target_frame`: azimuth ``pi_h``,
climb ``c``; errors ``e = (x_e, y_e, z_e)``), with the course ``chi`` and flight-path angle
``gamma`` of the NED velocity, ``beta = chi - psi`` and ``alpha = theta - gamma``:

- virtual target (9): ``s_dot = k1 x_e + e1 . v_ned``;
- LOS (6) in each plane: ``psi_los = -atan(y_e / Delta_h)``, ``gamma_los = atan(z_e /
  Delta_v)``, errors ``psi_e = chi - pi_h``, ``gamma_e = gamma - c``, ``psi_t = psi_e -
  psi_los``, ``theta_t = gamma_e - gamma_los``;
- course and flight-path laws (the paper's (12) before its yaw-rate step):
  ``chi_dot_d = pi_h_dot + psi_los_dot - k2 psi_t - y_e v_H S_h``,
  ``gamma_dot_d = c_dot + gamma_los_dot - k2v theta_t - z_e U S_v`` (``S_h, S_v`` the
  difference quotients of the errors' rates, so ``V1 = |e|^2/2 + psi_t^2/2 +
  theta_t^2/2`` has ``V1_dot = -k1 x_e^2 - v_H y_e^2/sqrt(y_e^2 + Delta_h^2) - U z_e^2 /
  sqrt(z_e^2 + Delta_v^2) - k2 psi_t^2 - k2v theta_t^2`` + the rate errors' terms + a
  cross-plane term that vanishes on a level path or for ``psi_e = 0``);
- rate references (12): ``psi_dot_d = chi_dot_d - beta_dot``, ``theta_dot_d =
  gamma_dot_d + alpha_dot`` with the plant's own ``beta_dot, alpha_dot``, and ``(r_d,
  q_d)`` from the Euler-angle kinematics at the present roll and pitch;
- dynamic laws (14), (16): ``u_dot = -k4 (u - U_d)``, ``r_dot = r_d_dot - k3 (r - r_d) -
  psi_t cos(phi)/cos(theta) + theta_t sin(phi)``, ``q_dot = q_d_dot - k3v (q - q_d) -
  psi_t sin(phi)/cos(theta) - theta_t cos(phi)``; ``r_d_dot, q_d_dot`` by
  :func:`jax.linearize` of the reference law along the plant's vector field (the fin
  angles held, condition C3 of the docs);
- fully actuated (21)-(26) in each plane, blended by (29)-(31): the lateral and vertical
  tunnel forces that would give ``beta_dot = -k5 (beta - beta_d)`` and ``alpha_dot = -k5v
  (alpha - alpha_d)``, times ``1 - f(u)`` (:func:`auvjax.sixdof.allocation.allocate`);
- fins: the angles ``delta*`` at which the plant's ``(r_dot, q_dot)`` are the laws',
  reached through the servo by ``delta_cmd = delta + (T_servo / tau_fin) (delta* -
  delta)`` (a servo of time constant ``tau_fin`` within the angle limit).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._numerics import atan2, sinc, wrap_angle
from ..controllers.paper.transition import Transition, transition_factor
from .actuators import actuator_forces
from .allocation import allocate, course, course_rates, inverse_mass
from .kinematics import eta_dot
from .loop import Output6
from .paths import errors3, target_frame
from .rhs import PlantState6, State6, relative_velocity

__all__ = ["Paper3DParams", "Paper3DSignals", "Paper3D", "check_paper3d", "paper3d_signals"]


class Paper3DParams(NamedTuple):
    """Gains and references of :class:`Paper3D`.

    Attributes:
        U_d: surge speed [m/s]. delta_h, delta_v: look-ahead distances of the LOS [m].
        k1: virtual target [1/s]; k2, k2v: course and flight-path [1/s]; k3, k3v: yaw-
            and pitch-rate [1/s]; k4: surge [1/s]; k5, k5v: side-slip and angle of
            attack in the fully-actuated stage [1/s]; k_u: slack of (29) [-].
        beta_d, alpha_d: side-slip and angle of attack of the fully-actuated stage [rad].
        tau_fin: time constant the fins are driven with through their servo [s].
        mu_h, mu_v: weights of the cross-track and vertical errors in ``V1`` [1/m^2 ...
            -]: ``V1 = (x_e^2 mu_h + y_e^2 mu_h + z_e^2 mu_v + psi_t^2 + theta_t^2) / 2``;
            the cross terms of the course and flight-path laws scale with them.
        transition: the thresholds ``u1 < u2`` of (28)-(29) [m/s].
        current: ``None`` (the controller is not told of a current: its model is the
            still-water plant) or the NED current (3,) [m/s] its model assumes (told;
            certainty equivalence, as the 3-DOF ``paper-current``).
    """

    U_d: float = 1.5
    delta_h: float = 6.0
    delta_v: float = 6.0
    k1: float = 0.5
    k2: float = 0.5
    k2v: float = 0.5
    k3: float = 2.0
    k3v: float = 2.0
    k4: float = 0.5
    k5: float = 1.0
    k5v: float = 1.0
    k_u: float = 1.0
    beta_d: float = 0.0
    alpha_d: float = 0.0
    tau_fin: float = 0.05
    mu_h: float = 0.05
    mu_v: float = 0.05
    transition: Transition = Transition(0.5, 1.5)
    current: tuple | None = None


def check_paper3d(params: Paper3DParams, prefix: str = "paper3d") -> None:
    """``ValueError`` naming ``<prefix>.<field>`` unless the parameters are finite, the
    gains, look-aheads, ``U_d`` and ``tau_fin`` > 0 and ``0 < u1 < u2``."""
    for name in Paper3DParams._fields[:-2]:
        value = getattr(params, name)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise ValueError(f"{prefix}.{name} must be a finite number, got {value!r}")
        if name not in ("beta_d", "alpha_d") and value <= 0:
            raise ValueError(f"{prefix}.{name} must be > 0, got {value}")
    u1, u2 = params.transition.u1, params.transition.u2
    if not (0 < u1 < u2 < math.inf):
        raise ValueError(f"{prefix}.transition must have 0 < u1 < u2, got u1={u1}, u2={u2}")


class Paper3DSignals(NamedTuple):
    """What the law computed: the errors, LOS angles and their errors, side-slip and angle
    of attack, the blend ``f``, the rate references, the virtual fin angles, the
    fully-actuated tunnel forces ``y2, z2`` [N] and the blended commands ``y_tunnel,
    z_tunnel`` [N], ``V1, V2`` and ``V2_dot_design`` (the
    negative part of ``V2_dot`` the design guarantees)."""

    x_e: jnp.ndarray
    y_e: jnp.ndarray
    z_e: jnp.ndarray
    psi_e: jnp.ndarray
    psi_los: jnp.ndarray
    gamma_e: jnp.ndarray
    gamma_los: jnp.ndarray
    beta: jnp.ndarray
    alpha: jnp.ndarray
    f: jnp.ndarray
    r_d: jnp.ndarray
    q_d: jnp.ndarray
    delta_r_star: jnp.ndarray
    delta_s_star: jnp.ndarray
    y2: jnp.ndarray
    z2: jnp.ndarray
    y_tunnel: jnp.ndarray
    z_tunnel: jnp.ndarray
    V1: jnp.ndarray
    V2: jnp.ndarray
    V2_dot_design: jnp.ndarray


def _los_rates(p: Paper3DParams, frame, err, v_ned, s_dot):
    """``(psi_los_dot, gamma_los_dot)``: the rates of (6) in each plane from those of the
    errors, ``e_dot = R^T v_ned - s_dot e_1 - Omega x e`` with the target frame's angular
    velocity ``Omega = pi_h_dot (-sin c, 0, cos c) + c_dot (0, 1, 0)`` in its own axes
    (``R = R_z(pi_h) R_y(c)``)."""
    h_dot, c_dot = frame.dheading_ds * s_dot, frame.dclimb_ds * s_dot
    sc, cc = jnp.sin(frame.climb), jnp.cos(frame.climb)
    Omega = jnp.stack([-h_dot * sc, c_dot, h_dot * cc])
    e = jnp.stack([err.along, err.cross, err.vertical])
    e_dot = frame.R.T @ v_ned - s_dot * jnp.eye(3, dtype=e.dtype)[0] - jnp.cross(Omega, e)
    y, z = err.cross, err.vertical
    return (-p.delta_h * e_dot[1] / (y * y + p.delta_h ** 2),
            p.delta_v * e_dot[2] / (z * z + p.delta_v ** 2))


def _quotients(psi_e, psi_los, gamma_e, gamma_los, climb):
    """``S_h = (sin psi_e - sin psi_los) / (psi_e - psi_los)`` and ``S_v = (G(gamma_e) -
    G(gamma_los)) / (gamma_e - gamma_los)``, ``G(x) = sin c cos(c + x) cos psi_e - cos c
    sin(c + x)`` (so that ``e3 . v_ned = U G(gamma_e)``), free of 0/0."""
    d_h = 0.5 * (psi_e - psi_los)
    S_h = jnp.cos(0.5 * (psi_e + psi_los)) * sinc(d_h)
    d_v, m_v = 0.5 * (gamma_e - gamma_los), climb + 0.5 * (gamma_e + gamma_los)
    A, B = jnp.sin(climb) * jnp.cos(psi_e), jnp.cos(climb)
    S_v = -(A * jnp.sin(m_v) + B * jnp.cos(m_v)) * sinc(d_v)
    return S_h, S_v


class _Aux(NamedTuple):
    sig: tuple
    flow: tuple  # the tangent of (eta, nu, delta, eta_path)
    alloc: object
    psi_t: jnp.ndarray
    theta_t: jnp.ndarray
    neg: jnp.ndarray  # the negative-definite part of V1_dot


def _reference(p: Paper3DParams, path, vehicle, act, Minv, z):
    """``(r_d, q_d)`` at ``z = (eta, nu, delta, eta_path)``, and what the law needs."""
    eta, nu, delta, eta_p = z
    x = PlantState6(State6(eta, nu), delta)
    frame = target_frame(path, eta_p)
    err = errors3(frame, eta[:3])
    crs = course(eta, nu)
    dt = err.cross.dtype
    psi_los = atan2(-err.cross, jnp.asarray(p.delta_h, dt))
    gamma_los = atan2(err.vertical, jnp.asarray(p.delta_v, dt))
    psi_e = wrap_angle(crs.chi - frame.heading)
    gamma_e = crs.gamma - frame.climb
    psi_t, theta_t = psi_e - psi_los, gamma_e - gamma_los
    s_dot = p.k1 * err.along + frame.R[:, 0] @ crs.v_ned
    u = relative_velocity(x.body, p.current)[0]  # surge speed through the water
    f = transition_factor(jnp.maximum(u, 1e-3), p.transition, p.k_u)
    alloc = allocate(vehicle, act, Minv, x, -p.k4 * (u - p.U_d), -p.k5 * (crs.beta - p.beta_d),
                     -p.k5v * (crs.alpha - p.alpha_d), f, p.current)
    nu_dot = alloc.nu_dot
    chi_dot, gamma_dot, psi_dot, theta_dot = course_rates(eta, nu, nu_dot)
    eta_p_dot = s_dot / frame.sigma
    psi_los_dot, gamma_los_dot = _los_rates(p, frame, err, crs.v_ned, s_dot)
    S_h, S_v = _quotients(psi_e, psi_los, gamma_e, gamma_los, frame.climb)
    chi_dot_d = frame.dheading_ds * s_dot + psi_los_dot - p.k2 * psi_t - p.mu_h * err.cross * crs.v_H * S_h
    gamma_dot_d = (frame.dclimb_ds * s_dot + gamma_los_dot - p.k2v * theta_t
                   - p.mu_v * err.vertical * crs.U * S_v)
    psi_dot_d = chi_dot_d - (chi_dot - psi_dot)  # - beta_dot
    theta_dot_d = gamma_dot_d + (theta_dot - gamma_dot)  # + alpha_dot
    sf, cf, ct = jnp.sin(eta[3]), jnp.cos(eta[3]), jnp.cos(eta[4])
    r_d = ct * cf * psi_dot_d - sf * theta_dot_d
    q_d = ct * sf * psi_dot_d + cf * theta_dot_d
    neg = -(p.mu_h * p.k1 * err.along ** 2
            + p.mu_h * crs.v_H * err.cross ** 2 / jnp.sqrt(err.cross ** 2 + p.delta_h ** 2)
            + p.mu_v * crs.U * err.vertical ** 2 / jnp.sqrt(err.vertical ** 2 + p.delta_v ** 2)
            + p.k2 * psi_t ** 2 + p.k2v * theta_t ** 2)
    zero = jnp.zeros_like(delta[0])
    flow = (eta_dot(eta, nu), nu_dot, (zero, zero), eta_p_dot)
    sig = (err, psi_e, psi_los, gamma_e, gamma_los, crs.beta, crs.alpha, f)
    return (r_d, q_d), _Aux(sig, flow, alloc, psi_t, theta_t, neg)


@dataclasses.dataclass(frozen=True)
class Paper3D:
    """The ``paper-3d`` controller (module docstring), a 6-DOF controller of
    :func:`auvjax.sixdof.simulate6`. No controller state."""

    name: str = "paper-3d"

    def default_params(self) -> Paper3DParams:
        return Paper3DParams()

    def init(self, params: Paper3DParams, dtype=float):
        return ()

    def __call__(self, t, x, eta, state, path, params: Paper3DParams, vehicle, act) -> Output6:
        p = params
        body = x.body
        z = (body.eta, body.nu, x.delta, jnp.asarray(eta, body.eta.dtype))
        Minv = inverse_mass(vehicle, body.nu.dtype)
        (r_d, q_d), lin, aux = jax.linearize(
            lambda z_: _reference(p, path, vehicle, act, Minv, z_), z, has_aux=True)
        r_d_dot, q_d_dot = lin(aux.flow)
        phi, theta = body.eta[3], body.eta[4]
        sf, cf, ct = jnp.sin(phi), jnp.cos(phi), jnp.cos(theta)
        e_r, e_q = body.nu[5] - r_d, body.nu[4] - q_d
        e_u = relative_velocity(body, p.current)[0] - p.U_d
        r_dot_d = r_d_dot - p.k3 * e_r - aux.psi_t * cf / ct + aux.theta_t * sf
        q_dot_d = q_d_dot - p.k3v * e_q - aux.psi_t * sf / ct - aux.theta_t * cf
        cmd = aux.alloc.controls
        delta = jnp.stack(x.delta)

        # (r_dot, q_dot) are affine in the fin angles: columns Minv d(tau_act)/d(delta)
        nu_r = relative_velocity(body, p.current)
        fin_tau = lambda d: actuator_forces(act, nu_r, cmd._replace(delta_r=d[0], delta_s=d[1]))
        D = jax.vmap(lambda e: jax.jvp(fin_tau, (delta,), (e,))[1], out_axes=1)(
            jnp.eye(2, dtype=delta.dtype))
        J = (Minv @ D)[jnp.array([5, 4])]
        a0 = aux.alloc.nu_dot[jnp.array([5, 4])]
        det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
        scale = jnp.maximum(jnp.abs(J).max(), 1e-12) ** 2
        det = jnp.where(jnp.abs(det) > 1e-9 * scale, det, 1e-9 * scale)
        rhs = jnp.stack([r_dot_d, q_dot_d]) - a0
        step = jnp.stack([J[1, 1] * rhs[0] - J[0, 1] * rhs[1],
                          -J[1, 0] * rhs[0] + J[0, 0] * rhs[1]]) / det
        star = delta + step
        gain = act.fins.T_servo / p.tau_fin
        fins = delta + gain * (star - delta)
        controls = cmd._replace(delta_r=fins[0], delta_s=fins[1])
        err, psi_e, psi_los, gamma_e, gamma_los, beta, alpha, f = aux.sig
        V1 = 0.5 * (p.mu_h * (err.along ** 2 + err.cross ** 2) + p.mu_v * err.vertical ** 2
                    + aux.psi_t ** 2 + aux.theta_t ** 2)
        V2 = V1 + 0.5 * (e_u ** 2 + e_r ** 2 + e_q ** 2)
        V2_dot = aux.neg - p.k3 * e_r ** 2 - p.k3v * e_q ** 2 - p.k4 * e_u ** 2
        sig = Paper3DSignals(err.along, err.cross, err.vertical, psi_e, psi_los, gamma_e,
                             gamma_los, beta, alpha, f, r_d, q_d, star[0], star[1],
                             aux.alloc.y2, aux.alloc.z2, cmd.y_tunnel, cmd.z_tunnel, V1, V2,
                             V2_dot)
        return Output6(controls, aux.flow[3], (), sig)


def paper3d_signals(controller: Paper3D, params, path, vehicle, act, run):
    """The :class:`Paper3DSignals` at every saved state of ``run`` (a
    :class:`auvjax.sixdof.Run6` of this controller)."""
    st = run.state
    return jax.vmap(lambda t, x, e: controller(t, x, e, (), path, params, vehicle, act).signals)(
        run.t, st.plant, st.eta)
