"""The parameters and signals of the paper's controller (Table 3, (12)-(16), (22)-(26)),
and the two sway-force pieces of the fully-actuated law: ``f_beta`` (22) and ``tau_v2`` (26).

The laws and their rates are :mod:`auvjax.controllers.paper.laws`.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp

from ..._numerics import sincos
from ..._vehicle import VehicleParams
from .schedule import scheduled_gains
from .transition import Transition

__all__ = ["Gains", "Reference", "PaperParams", "PaperSignals", "gains_at", "paper_params_in",
           "paper_params_path",
           "f_beta", "tau_v_full"]


class Gains(NamedTuple):
    """Control gains, Table 3. All must be positive.

    k0: curvature gain of the look-ahead (6) [m]; k1: virtual-target gain (9) [1/s];
    k2: course gain (9), (12) [1/s]; k3: yaw-rate gain (14) [1/s];
    k4: surge gain (14) [1/s]; k5: side-slip gain (24) [1/s];
    k_u: slack of the transition factor (29) [-].
    """

    k0: float = 1.0
    k1: float = 0.1
    k2: float = 10.0
    k3: float = 1.0
    k4: float = 0.1
    k5: float = 1.0
    k_u: float = 1.0


class Reference(NamedTuple):
    """Constant references: surge speed ``u_d`` [m/s] (Sec. 4.2) and side-slip
    ``beta_d`` [rad] (24), with ``u_d_dot = u_d_ddot = beta_d_dot = 0``. The paper does
    not give beta_d; 0 is our default (notes B5)."""

    u_d: float = 2.0
    beta_d: float = 0.0


class PaperParams(NamedTuple):
    """The parameters of the paper's controller: everything it knows.

    Attributes:
        gains: Table 3 (:class:`Gains`).
        transition: the thresholds u1, u2 of (29) and an optional spline shape
            (:class:`auvjax.Transition`).
        reference: u_d and beta_d (:class:`Reference`).
        vehicle: the controller's model of the vehicle (Table 1 and L); by default
            (:meth:`auvjax.PaperController.default_params`) the scenario's vehicle.
        abs_eps: smoothing of ``|c_c|`` in (6) [1/m]; 0 = the paper's law (notes B4).
        schedule: None (constant gains), or a speed schedule of some of k0-k5
            (:class:`auvjax.GainSchedule`, relative to ``gains``).
    """

    gains: Gains = Gains()
    transition: Transition = Transition()
    reference: Reference = Reference()
    vehicle: VehicleParams = VehicleParams()
    abs_eps: float = 0.0
    schedule: Any = None


def paper_params_path(params) -> str | None:
    """The leaf-path prefix of the :class:`PaperParams` in a controller's parameters:
    ``""`` for ``params`` itself, ``"paper."`` for ``PaperCurrentParams.paper`` (the
    first one among its NamedTuple fields, depth first); ``None`` for a controller that
    has none."""
    if isinstance(params, PaperParams):
        return ""
    for child in getattr(params, "_fields", ()):
        found = paper_params_path(getattr(params, child))
        if found is not None:
            return f"{child}.{found}"
    return None


def paper_params_in(params) -> PaperParams | None:
    """The :class:`PaperParams` in a controller's parameters (see
    :func:`paper_params_path`), or ``None``."""
    prefix = paper_params_path(params)
    if prefix is None:
        return None
    for step in prefix.split(".")[:-1]:
        params = getattr(params, step)
    return params


def gains_at(cp: PaperParams, u) -> Gains:
    """The gains at surge speed ``u`` [m/s]: ``cp.gains``, or with a speed schedule
    ``k_i(u)`` (:func:`auvjax.controllers.paper.schedule.scheduled_gains`)."""
    return scheduled_gains(cp.gains, cp.schedule, u)


class PaperSignals(NamedTuple):
    """Commands and the paper controller's internal signals at one state (the
    ``signals`` of its :class:`auvjax.ControllerOutput`).

    Commands: ``tau_u`` [N], ``tau_v`` [N], ``tau_r`` [N m], ``s_dot`` [m/s].
    Signals: the errors (4), ``psi_los`` (6) and its rate, ``beta`` and its rate along
    the nominal closed loop, ``Delta``, path heading and curvature at the target,
    ``f`` (29), ``tau_v2`` (26), ``r_d`` (12) and its rate, ``s_ddot``, ``V2`` (13) and
    ``V2_dot`` as given by (15), and ``eta_dot = s_dot / |p'(eta)|``.
    """

    tau_u: jnp.ndarray
    tau_v: jnp.ndarray
    tau_r: jnp.ndarray
    s_dot: jnp.ndarray
    x_e: jnp.ndarray
    y_e: jnp.ndarray
    psi_e: jnp.ndarray
    psi_los: jnp.ndarray
    psi_los_dot: jnp.ndarray
    beta: jnp.ndarray
    beta_dot: jnp.ndarray
    v_t: jnp.ndarray
    Delta: jnp.ndarray
    psi_F: jnp.ndarray
    c_c: jnp.ndarray
    f: jnp.ndarray
    tau_v2: jnp.ndarray
    r_d: jnp.ndarray
    r_d_dot: jnp.ndarray
    s_ddot: jnp.ndarray
    V2: jnp.ndarray
    V2_dot: jnp.ndarray
    eta_dot: jnp.ndarray


def f_beta(vp: VehicleParams, v_t, beta, r, *, cos_beta=None, sin_beta=None):
    """``f_beta`` of (22): the drift of ``beta_dot`` in the (v_t, beta, r) form (21).

    ``cos_beta, sin_beta`` may be passed when known (``(u, v) / v_t``) to save the
    transcendentals.
    """
    sb, cb = sincos(beta) if cos_beta is None else (sin_beta, cos_beta)
    u, v = v_t * cb, v_t * sb
    return -(vp.m_v / vp.m_u * r * sb * sb + vp.m_u / vp.m_v * r * cb * cb) + (
        vp.d_u(u) / vp.m_u - vp.d_v(v) / vp.m_v
    ) * sb * cb


def tau_v_full(vp: VehicleParams, v_t, beta, r, tau_u, beta_dot_fa, *, cos_beta=None,
               sin_beta=None):
    """``tau_v2`` of (26)/(30): the sway force giving ``beta_dot = beta_dot_fa`` (24).

    ``tau_v2 = m_v v_t / cos(beta) [sin(beta) tau_u / (m_u v_t) - f_beta + beta_dot_fa]``
    with ``beta_dot_fa = beta_d_dot - k5 (beta - beta_d)``. Singular at cos(beta) = 0,
    which ``u > 0`` excludes.
    """
    sb, cb = sincos(beta) if cos_beta is None else (sin_beta, cos_beta)
    fb = f_beta(vp, v_t, beta, r, cos_beta=cb, sin_beta=sb)
    return vp.m_v * v_t / cb * (sb * tau_u / (vp.m_u * v_t) - fb + beta_dot_fa)
