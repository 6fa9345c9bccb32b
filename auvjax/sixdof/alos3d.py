"""``alos3d-pid``: 3-D adaptive line-of-sight guidance (Fossen & Aguiar 2024, "A uniform
semiglobal exponential stable adaptive line-of-sight (ALOS) guidance law for 3-D path
following", Automatica 163:111556) over the heading and pitch PID autopilots and the
speed loop of :mod:`auvjax.sixdof.autopilots`: the baseline a field engineer would use.

In the target frame of the path at ``eta`` (:func:`auvjax.sixdof.target_frame`: azimuth
``pi_h``, climb ``pi_v``; errors ``x_e`` along, ``y_e`` cross, positive to starboard,
``z_e`` vertical, positive below), the ALOS laws are

    psi_d   = pi_h - beta_hat  - atan(y_e / Delta_h),
    theta_d = pi_v + alpha_hat + atan(z_e / Delta_v),
    beta_hat_dot  = gamma_h Delta_h / sqrt(Delta_h^2 + y_e^2) y_e,
    alpha_hat_dot = gamma_v Delta_v / sqrt(Delta_v^2 + z_e^2) z_e,

``beta_hat`` and ``alpha_hat`` the adaptive estimates of the crab angle (side-slip and
current) and of the angle of attack that the path needs (course = heading + side-slip,
flight path = pitch - angle of attack). Fossen and Aguiar state them for straight lines;
on a curved path the frame moves with ``eta``, driven here so that the along-track error
decays (``sigma eta_dot = U_t + k_s x_e``, ``U_t`` the vehicle's NED velocity along the
tangent), and the autopilots get the path's turn and pitch rates as feed-forward
(``r_d = sigma eta_dot dpi_h/ds``, ``q_d = sigma eta_dot dpi_v/ds``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax.numpy as jnp

from .._numerics import atan2
from .autopilots import (AutopilotGains, AutopilotState, Reference6, autopilot,
                         autopilot_init)
from .kinematics import rotation
from .loop import Output6
from .paths import errors3, target_frame

__all__ = ["ALOS3DParams", "ALOS3DState", "ALOS3DSignals", "ALOS3D", "check_alos3d"]


class ALOS3DParams(NamedTuple):
    """Guidance and autopilot parameters of :class:`ALOS3D`.

    Attributes:
        U_d: surge speed [m/s]. delta_h, delta_v: look-ahead distances [m], > 0.
        gamma_h, gamma_v: adaptation gains [1/(m s)], >= 0. k_s: gain of the path
            parameter on the along-track error [1/s]. autopilot: the inner loops' gains.
    """

    U_d: float = 1.5
    delta_h: float = 8.0
    delta_v: float = 8.0
    gamma_h: float = 0.002
    gamma_v: float = 0.002
    k_s: float = 1.0
    autopilot: AutopilotGains = AutopilotGains()


def check_alos3d(params: ALOS3DParams, prefix: str = "alos3d") -> None:
    """``ValueError`` naming ``<prefix>.<field>`` unless the guidance parameters are
    finite with ``U_d, delta_h, delta_v > 0`` and ``gamma_h, gamma_v, k_s >= 0``."""
    for name in ("U_d", "delta_h", "delta_v", "gamma_h", "gamma_v", "k_s"):
        value = getattr(params, name)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise ValueError(f"{prefix}.{name} must be a finite number, got {value!r}")
        positive = name in ("U_d", "delta_h", "delta_v")
        if (value <= 0) if positive else (value < 0):
            raise ValueError(f"{prefix}.{name} must be {'> 0' if positive else '>= 0'}, got {value}")


class ALOS3DState(NamedTuple):
    """Adaptive estimates ``beta_hat, alpha_hat`` [rad] and the autopilots' integrators."""

    beta_hat: jnp.ndarray
    alpha_hat: jnp.ndarray
    autopilot: AutopilotState


class ALOS3DSignals(NamedTuple):
    """The references the guidance gave: ``psi_d, theta_d`` [rad]."""

    psi_d: jnp.ndarray
    theta_d: jnp.ndarray


@dataclasses.dataclass(frozen=True)
class ALOS3D:
    """The ``alos3d-pid`` controller (module docstring), a 6-DOF controller of
    :func:`auvjax.sixdof.simulate6`."""

    name: str = "alos3d-pid"

    def default_params(self) -> ALOS3DParams:
        return ALOS3DParams()

    def init(self, params: ALOS3DParams, dtype=float) -> ALOS3DState:
        z = jnp.zeros((), dtype)
        return ALOS3DState(z, z, autopilot_init(dtype))

    def __call__(self, t, x, eta, state: ALOS3DState, path, params: ALOS3DParams, vehicle,
                 act) -> Output6:
        body = x.body
        frame = target_frame(path, eta)
        err = errors3(frame, body.eta[:3])
        v_ned = rotation(body.eta[3], body.eta[4], body.eta[5]) @ body.nu[:3]
        U_t = frame.R[:, 0] @ v_ned
        s_dot = U_t + params.k_s * err.along  # arc-length rate of the target point
        p = params
        psi_d = frame.heading - state.beta_hat - atan2(err.cross, jnp.asarray(p.delta_h, err.cross.dtype))
        theta_d = frame.climb + state.alpha_hat + atan2(err.vertical, jnp.asarray(p.delta_v, err.vertical.dtype))
        ref = Reference6(psi_d, s_dot * frame.dheading_ds, theta_d, s_dot * frame.dclimb_ds,
                         jnp.asarray(p.U_d, err.cross.dtype))
        controls, ap_dot = autopilot(p.autopilot, act, vehicle, x, state.autopilot, ref)
        beta_dot = p.gamma_h * p.delta_h * err.cross / jnp.sqrt(p.delta_h ** 2 + err.cross ** 2)
        alpha_dot = p.gamma_v * p.delta_v * err.vertical / jnp.sqrt(p.delta_v ** 2 + err.vertical ** 2)
        return Output6(controls, s_dot / frame.sigma, ALOS3DState(beta_dot, alpha_dot, ap_dot),
                       ALOS3DSignals(psi_d, theta_d))
