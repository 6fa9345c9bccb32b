"""The paper's controller (9)-(31) as an implementation of :class:`auvjax.Controller`.

The laws are in :mod:`auvjax.controllers.paper_laws`; this module adds what the
protocol asks for: parameters from the scenario (:class:`ControllerParams`), the four
modes, the monitored signals (V2 (13) as the Lyapunov function, ``k2 + |y_e| v_t`` as
the fastest rate), the paper's :class:`Trajectory` record and the RK4 step check.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .._checks import concrete
from .._guidance import frenet_errors
from .._options import check_paper_choices
from .._path import path_point
from .._status import RK4_STABILITY
from .base import Controller, ControllerOutput
from .._schedule import peak_gains
from .paper_laws import control, gains_at

__all__ = ["PaperController", "Trajectory", "stiffness_limit", "check_stiffness"]


class Trajectory(NamedTuple):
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

    Parameters: :class:`auvjax.ControllerParams` (the nominal vehicle, Table 3 gains,
    transition thresholds, references, |c_c| smoothing, optional speed schedule of
    the gains), by default those of the scenario. No controller state. ``lateral_lost`` forces f = 1 (under-actuated).
    """

    mode: str = "transition"
    derivatives: str = "analytic"

    def __post_init__(self):
        check_paper_choices(self.mode, self.derivatives)

    @classmethod
    def from_options(cls, options) -> "PaperController":
        """The controller that :class:`auvjax.SimOptions` ``mode`` and ``derivatives``
        describe (the default of :func:`auvjax.simulate`)."""
        return cls(mode=options.mode, derivatives=options.derivatives)

    def default_params(self, scenario):
        return scenario.controller()

    def __call__(self, t, q, state, path, params, *, lateral_lost=None) -> ControllerOutput:
        under = None if lateral_lost is None or self.mode == "under" else lateral_lost
        out = control(q, params, path, self.mode, self.derivatives, under)
        return ControllerOutput(
            tau_u=out.tau_u, tau_v=out.tau_v, tau_r=out.tau_r, s_dot=out.s_dot,
            eta_dot=out.eta_dot, x_e=out.x_e, y_e=out.y_e, psi_e=out.psi_e, beta=out.beta,
            V=out.V2, rate=gains_at(params, q.u).k2 + jnp.abs(out.y_e) * out.v_t, state_dot=(),
            signals=out)

    def check(self, scenario, params, options) -> None:
        # a schedule's largest k2 (at a knot) bounds the loop's rate
        check_stiffness(scenario._replace(gains=peak_gains(params.gains, params.schedule)),
                        options.dt)

    def record(self, t, q, out, tau_act) -> Trajectory:
        o, (tu, tv, tr) = out.signals, tau_act
        return Trajectory(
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


def check_stiffness(sc, dt: float) -> None:
    """Refuse ``dt`` if the initial condition is beyond RK4's stability limit; warn if
    it will be once the surge speed reaches ``u_d`` with the initial cross-track error."""
    vals = [concrete(x) for x in (sc.gains.k2, sc.initial.x, sc.initial.y, sc.initial.u,
                                  sc.initial.v, sc.initial.eta, sc.reference.u_d)]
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
