"""The paper's controller (9)-(31) as an implementation of :class:`auvjax.Controller`.

The laws are in :mod:`auvjax.controllers.paper.laws`; this module adds what the
protocol asks for: its parameters (:class:`auvjax.PaperParams`, by default the
scenario's vehicle with the paper's Tables 2-3) and their checks, the four modes, the
monitored signals (V2 (13) as the Lyapunov function, ``k2 + |y_e| v_t`` as the fastest
rate), the paper's :class:`PaperTrajectory` record and the RK4 step check.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

import numpy as np

from ..._checks import check_masses, concrete, fmt_array, require_finite, require_positive
from ..._guidance import frenet_errors
from ..._path import path_point
from ..._status import RK4_STABILITY
from ..base import Controller, ControllerOutput
from .laws import check_choices, control
from .params import PaperParams, gains_at
from .schedule import SCHEDULABLE, peak_gains

__all__ = ["PaperController", "PaperTrajectory", "check_params", "stiffness_limit",
           "check_stiffness"]


class PaperTrajectory(NamedTuple):
    """Saved samples of a run of the paper's controller (leading axis: time). SI
    units, radians: the state, the errors (4), ``psi_los`` (6), the commands, the
    controller's internal signals and their rates, and the forces actually applied by
    the plant (``*_act``)."""

    t: Any
    x: Any
    y: Any
    psi: Any
    u: Any
    v: Any
    r: Any
    s: Any
    eta: Any
    x_e: Any
    y_e: Any
    psi_e: Any
    psi_los: Any
    beta: Any
    s_dot: Any
    r_d: Any
    tau_u: Any
    tau_v: Any
    tau_r: Any
    f: Any
    V2: Any
    psi_los_dot: Any
    beta_dot: Any
    r_d_dot: Any
    s_ddot: Any
    V2_dot: Any
    tau_u_act: Any
    tau_v_act: Any
    tau_r_act: Any


@dataclasses.dataclass(frozen=True)
class PaperController(Controller):
    """Xiang, Lapierre & Jouvencel (2015): kinematic laws (9), yaw reference (12),
    dynamic laws (16), fully-actuated sway force (21)-(26), blended by (29)-(31).

    Attributes:
        mode: ``"transition"`` (the paper's smooth blend), ``"under"`` (f = 1),
            ``"full"`` (f = 0) or ``"switch"`` (a hard switch at ``sqrt(u1 u2)``).
        derivatives: ``"analytic"`` (hand-derived rates of (12), fast) or
            ``"autodiff"`` (``jax.linearize`` of the law: the definition).

    Parameters: :class:`auvjax.PaperParams` (Table 3 gains, transition thresholds,
    references, the model of the vehicle, |c_c| smoothing, an optional speed schedule
    of the gains); by default the paper's values with the scenario's vehicle as the
    model. No controller state. ``lateral_lost`` forces f = 1 (under-actuated).
    """

    mode: str = "transition"
    derivatives: str = "analytic"

    def __post_init__(self):
        check_choices(self.mode, self.derivatives)

    def default_params(self, scenario) -> PaperParams:
        return PaperParams(vehicle=scenario.vehicle)

    def ordered_params(self) -> tuple:
        return (("transition.u1", "transition.u2"),)

    def __call__(self, t, q, state, path, params, *, lateral_lost=None) -> ControllerOutput:
        under = None if lateral_lost is None or self.mode == "under" else lateral_lost
        out = control(q, params, path, self.mode, self.derivatives, under)
        return ControllerOutput(
            tau_u=out.tau_u, tau_v=out.tau_v, tau_r=out.tau_r, s_dot=out.s_dot,
            eta_dot=out.eta_dot, x_e=out.x_e, y_e=out.y_e, psi_e=out.psi_e, beta=out.beta,
            V=out.V2, rate=gains_at(params, q.u).k2 + jnp.abs(out.y_e) * out.v_t, state_dot=(),
            signals=out)

    def check(self, scenario, params, options) -> None:
        check_params(params)
        check_stiffness(scenario, params, options.dt)

    def record(self, t, q, out, tau_act) -> PaperTrajectory:
        o, (tu, tv, tr) = out.signals, tau_act
        return PaperTrajectory(
            t=t, x=q.x, y=q.y, psi=q.psi, u=q.u, v=q.v, r=q.r, s=q.s, eta=q.eta,
            x_e=o.x_e, y_e=o.y_e, psi_e=o.psi_e, psi_los=o.psi_los, beta=o.beta,
            s_dot=o.s_dot, r_d=o.r_d, tau_u=o.tau_u, tau_v=o.tau_v, tau_r=o.tau_r, f=o.f,
            V2=o.V2, psi_los_dot=o.psi_los_dot, beta_dot=o.beta_dot, r_d_dot=o.r_d_dot,
            s_ddot=o.s_ddot, V2_dot=o.V2_dot, tau_u_act=tu, tau_v_act=tv, tau_r_act=tr)


def stiffness_limit(k2, y_e, v_t):
    """Largest stable RK4 step ``2.8 / (k2 + |y_e| v_t)`` [s] far from the path.

    The closed loop's fastest eigenvalue is about ``-(k2 + |y_e| v_t)``.
    """
    return RK4_STABILITY / (k2 + abs(y_e) * v_t)


@jax.jit
def _initial_y_e(path, x, y, eta):
    p = path_point(path, eta)
    return frenet_errors(x, y, 0.0, 0.0, p.x, p.y, p.psi_F).y_e


def check_stiffness(sc, cp: PaperParams, dt: float) -> None:
    """Refuse ``dt`` if the initial condition of the scenario ``sc`` is beyond RK4's
    stability limit under the parameters ``cp``; warn if it will be once the surge speed
    reaches ``u_d`` with the initial cross-track error. A schedule's largest k2 (at a
    knot) bounds the loop's rate."""
    k2 = peak_gains(cp.gains, cp.schedule).k2
    vals = [concrete(x) for x in (k2, sc.initial.x, sc.initial.y, sc.initial.u,
                                  sc.initial.v, sc.initial.eta, cp.reference.u_d)]
    if any(v is None for v in vals) or any(v.ndim for v in vals):
        return
    k2, x, y, u, v, eta, u_d = (float(v) for v in vals)
    try:
        y_e = float(_initial_y_e(sc.path, x, y, eta))
    except Exception:  # a path we cannot evaluate: leave it to the run's own check
        return
    v_t = math.hypot(u, v)
    lim0 = stiffness_limit(k2, y_e, v_t)
    if dt >= lim0:
        raise ValueError(
            f"sim.dt = {dt!r} is too large for RK4 at the initial condition: the loop's "
            f"fastest rate is k2 + |y_e| v_t = {k2 + abs(y_e) * v_t:.4g} 1/s, so dt must be "
            f"< {lim0:.4g} s"
        )
    lim = stiffness_limit(k2, y_e, max(v_t, u_d))
    if dt >= lim:
        warnings.warn(
            f"sim.dt = {dt!r} exceeds the RK4 stability limit {lim:.4g} s that the initial "
            f"cross-track error |y_e| = {abs(y_e):.4g} m reaches at u = u_d; the run may be "
            "flagged 'stiff_step'",
            stacklevel=4,
        )


def check_params(cp: PaperParams) -> None:
    """Raise ``ValueError`` naming the config key for invalid concrete parameters of the
    paper's controller: non-finite values, a gain <= 0, transition thresholds not
    0 < u1 < u2 (28), a bad spline shape or schedule, u_d <= 0, abs_eps < 0, and a
    model vehicle with non-positive masses (3) or violating (20) m_u < m_v (which keeps
    the loop gain in r_dot below 1, notes A7)."""
    for group in ("gains", "transition", "reference"):
        nt = getattr(cp, group)
        for key, val in zip(nt._fields, nt):
            if key != "shape":
                require_finite(f"{group}.{key}", val)
    for key, val in zip(cp.gains._fields, cp.gains):
        require_positive(f"gains.{key}", val)
    vp = cp.vehicle
    check_masses(vp)
    m_u, m_v = concrete(vp.m_u), concrete(vp.m_v)
    if m_u is not None and m_v is not None and not np.all(m_u < m_v):
        raise ValueError(
            "vehicle: condition (20) m_u < m_v is violated: m_u = m - X_udot = "
            f"{fmt_array(m_u)}, m_v = m - Y_vdot = {fmt_array(m_v)} (need X_udot > Y_vdot)"
        )
    tr = cp.transition
    u1, u2 = concrete(tr.u1), concrete(tr.u2)
    require_positive("transition.u1", tr.u1)
    if u1 is not None and u2 is not None and not np.all(u1 < u2):
        raise ValueError(f"transition.u1 must be < transition.u2, got u1={fmt_array(u1)}, "
                         f"u2={fmt_array(u2)}")
    _check_shape(tr)
    _check_schedule(cp.schedule)
    require_positive("reference.u_d", cp.reference.u_d)
    eps = require_finite("path.abs_eps", cp.abs_eps)
    if eps is not None and not np.all(eps >= 0):
        raise ValueError(f"path.abs_eps must be >= 0, got {fmt_array(eps)}")


def _check_shape(tr) -> None:
    """A spline transition (``Transition.shape``): >= 2 values, 0 to 1, increasing."""
    shape = None if tr.shape is None else concrete(tr.shape)
    if shape is None:
        return
    if shape.ndim != 1 or shape.shape[0] < 2:
        raise ValueError(f"transition.shape needs >= 2 knot values, got {fmt_array(shape)}")
    if shape[0] != 0.0 or shape[-1] != 1.0 or not np.all(np.diff(shape) > 0):
        raise ValueError("transition.shape must increase strictly from 0 to 1, got "
                         f"{fmt_array(shape)}")


def _check_schedule(sch) -> None:
    """A speed schedule (:class:`auvjax.GainSchedule`): >= 2 increasing knot speeds and
    one finite log-ratio per knot for each gain of k0-k5."""
    if sch is None:
        return
    speeds = concrete(sch.speeds)
    if speeds is None:
        return
    if speeds.ndim != 1 or speeds.shape[0] < 2 or not np.all(np.diff(speeds) > 0):
        raise ValueError("schedule.speeds must be >= 2 strictly increasing speeds, got "
                         f"{fmt_array(speeds)}")
    for name, z in sch.log_ratio.items():
        if name not in SCHEDULABLE:
            raise ValueError(f"schedule.{name}: no such schedulable gain (k0..k5)")
        zc = require_finite(f"schedule.{name}", z)
        if zc is not None and zc.shape != speeds.shape:
            raise ValueError(f"schedule.{name} needs one value per speed "
                             f"({speeds.shape[0]}), got shape {zc.shape}")
