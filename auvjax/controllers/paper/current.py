"""``paper-current``: the paper's controller made robust to an unknown ocean current.

The controller measures what an AUV measures -- position and heading (navigation), yaw
rate, and the body-frame velocity over ground ``(u, v)`` (a DVL locked on the bottom) --
and not the current. It keeps the paper's kinematic part unchanged: the errors (4), LOS
(6), the target law (9), the course law (12) all work with the velocity over ground
(``v_t``, ``beta`` are the speed and side-slip over ground, ``psi + beta`` the course).
Its dynamic laws (16), (26) use the model with the current, in which drag and added
mass act on the velocity through the water, the current replaced by an estimate
(:func:`auvjax.controllers.paper.laws.control` with ``current=``, which cancels the
current's forces ``current_forces`` of :mod:`auvjax._vehicle` and differentiates (12)
along the model's flow with the current).

Current estimate: an immersion-and-invariance estimator (Astolfi & Ortega 2003) of the
body-frame current ``nu_c_hat = zeta + gamma M nu`` (``M = diag(m_u, m_v)``,
``nu = (u, v)``) with the controller state ``zeta`` and

    zeta_dot = -gamma M nu_dot_model + r (v_c_hat, -u_c_hat),

``nu_dot_model`` the model's accelerations with the estimate under the commanded forces.
For a constant irrotational current the estimation error ``nu_c_tilde`` obeys
``d/dt |nu_c_tilde|^2 / 2 = -gamma nu_c_tilde^T Phi nu_c_tilde`` with ``Phi`` the
symmetric Jacobian of the current's forces (drag slopes on the diagonal, ``m_uv r`` off
it), positive definite for ``|r| < sqrt(X_u Y_v) / |m_uv|``: the estimate converges
exponentially whatever the control does, and the closed loop is the paper's loop driven
by a vanishing perturbation (``docs/currents.md``: the augmented Lyapunov function and
the conditions on the gains).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from ..._checks import concrete
from ..._vehicle import VehicleParams, body_accelerations, current_forces
from ..base import Controller, ControllerOutput
from .controller import check_params, check_stiffness
from .laws import check_choices, control
from .params import PaperParams, PaperSignals

__all__ = ["PaperCurrentController", "PaperCurrentParams", "PaperCurrentSignals",
           "current_estimate"]


class PaperCurrentParams(NamedTuple):
    """Parameters of :class:`PaperCurrentController`.

    Attributes:
        gamma: gain of the current estimator [1/kg]; its rate is ``gamma`` times the
            drag slopes (about ``gamma (-X_u - 2 X_uu |u_r|)`` [1/s] in surge). > 0.
        paper: the paper's :class:`auvjax.PaperParams` (Table 3 gains, transition,
            references, the model of the vehicle), by default with the scenario's vehicle.
    """

    gamma: float = 0.05
    paper: PaperParams = PaperParams()


class PaperCurrentSignals(NamedTuple):
    """Diagnostics of one evaluation: the paper's :class:`auvjax.PaperSignals` (with the
    compensated forces) and the current estimate in the body frame ``(u_c, v_c)`` and
    the inertial frame ``(V_x, V_y)`` [m/s]."""

    paper: PaperSignals
    u_c: Any
    v_c: Any
    V_x: Any
    V_y: Any


def current_estimate(zeta, q, params: PaperCurrentParams):
    """``(u_c, v_c), (V_x, V_y)``: the body-frame estimate ``zeta + gamma M nu`` and its
    inertial components ``R(psi) (u_c, v_c)`` [m/s]."""
    vp, g = params.paper.vehicle, params.gamma
    u_c, v_c = zeta[0] + g * vp.m_u * q.u, zeta[1] + g * vp.m_v * q.v
    c, s = jnp.cos(q.psi), jnp.sin(q.psi)
    return (u_c, v_c), (u_c * c - v_c * s, u_c * s + v_c * c)


@dataclasses.dataclass(frozen=True)
class PaperCurrentController(Controller):
    """The paper's law (:class:`auvjax.PaperController`) with an estimated current.

    Attributes:
        mode: as :class:`auvjax.PaperController` (``"transition"``: the paper's blend
            (29)-(31), unchanged).

    The rates of (12) come from ``jax.linearize`` of the law (the paper controller's
    ``derivatives="autodiff"``; the hand-derived ones are for the model without current).
    Controller state: ``zeta`` (2,) [m/s], the estimator's; the estimate starts at 0.
    ``V``: V2 (13) of the certainty-equivalent loop (the augmented function adds
    ``kappa |V_c - V_c_hat|^2 / 2``, which needs the true current: docs/currents.md).
    With no current and ``zeta`` consistent with a zero estimate the run is the paper's
    ``mode``/``"autodiff"`` run (tested to 1e-9).
    """

    mode: str = "transition"

    def __post_init__(self):
        check_choices(self.mode, "autodiff")

    def default_params(self, scenario) -> PaperCurrentParams:
        return PaperCurrentParams(paper=PaperParams(vehicle=scenario.vehicle))

    def ordered_params(self) -> tuple:
        return (("paper.transition.u1", "paper.transition.u2"),)

    def init(self, q, params):
        vp, g = params.paper.vehicle, params.gamma
        return jnp.stack([-g * vp.m_u * q.u, -g * vp.m_v * q.v])

    def __call__(self, t, q, state, path, params, *, lateral_lost=None) -> ControllerOutput:
        cp = params.paper
        vp = cp.vehicle
        under = None if lateral_lost is None or self.mode == "under" else lateral_lost
        (u_c, v_c), (V_x, V_y) = current_estimate(state, q, params)
        out = control(q, cp, path, self.mode, "autodiff", under, current=(V_x, V_y))
        # the model's accelerations under the commanded forces, with the estimate
        nu_dot = _model_accelerations(vp, q, out.tau_u, out.tau_v, u_c, v_c)
        g = params.gamma
        zeta_dot = jnp.stack([-g * vp.m_u * nu_dot[0] + q.r * v_c,
                              -g * vp.m_v * nu_dot[1] - q.r * u_c])
        slope = vp.d_u(q.u - u_c) - vp.X_uu * jnp.abs(q.u - u_c)  # d/du_r of d_u(u_r) u_r
        rate = jnp.maximum(cp.gains.k2 + jnp.abs(out.y_e) * out.v_t,
                           g * (slope + jnp.abs(vp.m_uv * q.r)))
        return ControllerOutput(
            tau_u=out.tau_u, tau_v=out.tau_v, tau_r=out.tau_r, s_dot=out.s_dot,
            eta_dot=out.eta_dot, x_e=out.x_e, y_e=out.y_e, psi_e=out.psi_e, beta=out.beta,
            V=out.V2, rate=rate, state_dot=zeta_dot,
            signals=PaperCurrentSignals(paper=out, u_c=u_c, v_c=v_c, V_x=V_x, V_y=V_y))

    def check(self, scenario, params, options) -> None:
        a = concrete(params.gamma)
        if a is not None and not np.all(np.isfinite(a) & (a > 0)):
            raise ValueError(f"controller.gamma must be > 0, got {a}")
        check_params(params.paper)  # the paper's checks, on the parameters given
        check_stiffness(scenario, params.paper, options.dt)


def _model_accelerations(vp: VehicleParams, q, tau_u, tau_v, u_c, v_c):
    """``(u_dot, v_dot)`` of the model with the constant current ``(u_c, v_c)``: (2) in
    ``nu`` under ``tau + Delta`` (:func:`auvjax._vehicle.current_forces`)."""
    d_u, d_v, _ = current_forces(vp, q.u, q.v, q.r, u_c, v_c)
    u_dot, v_dot, _ = body_accelerations(vp, q.u, q.v, q.r, tau_u + d_u, tau_v + d_v,
                                         jnp.zeros_like(q.r))
    return u_dot, v_dot
