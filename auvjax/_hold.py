"""Sampled-data control: the controller's outputs held over a control period.

With :attr:`auvjax.SimOptions.control_rate` ``= 1 / T_c`` the controller is evaluated
at the control instants ``t_j = j T_c`` only, and its outputs there (:class:`Held`) are
held (a zero-order hold) over the RK4 steps of ``[t_j, t_{j+1})``, while the plant (2)
stays continuous under them. What is held is everything the controller hands the
integrator: the forces ``tau_u, tau_v`` [N], ``tau_r`` [N m], the virtual target's rates
``s_dot`` [m/s], ``eta_dot`` [1/s], and the derivative of its own state. A controller's
states (its own and the virtual target's ``s``, ``eta``) therefore advance between
samples with the derivative taken at the last instant: ``x_c(t_{j+1}) = x_c(t_j) + T_c
f_c(t_j)``, the forward-Euler discretisation of the controller at its own period,
which is how such a law is coded on a vehicle's computer. RK4 integrates the constant
derivative exactly, so the controller's states are affine in time between samples.
The hold is a ``jnp.where`` on whether a step starts at an instant: differentiable
everywhere (in the held values; the instants are fixed), and vmappable.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from ._state import State
from .controllers.base import ControllerOutput

__all__ = ["Held", "held_rhs", "apply_hold"]


class Held(NamedTuple):
    """The outputs of a controller that drive the integrator (the fields of
    :class:`auvjax.ControllerOutput` of the same names): held over a control period."""

    tau_u: Any
    tau_v: Any
    tau_r: Any
    s_dot: Any
    eta_dot: Any
    state_dot: Any

    @classmethod
    def of(cls, out: ControllerOutput) -> "Held":
        return cls(*(getattr(out, f) for f in cls._fields))


def held_rhs(t, z, held: Held, plant):
    """``(dz/dt, tau_act)`` at ``z = (q, plant_state, controller_state)`` under the
    controller's outputs ``held``: the plant's rates under the commanded forces, the
    virtual target at ``s_dot``, ``eta_dot``, the controller state at ``state_dot``;
    ``tau_act``: the forces the plant produced."""
    q, ps, _ = z
    body, ps_dot, tau_act = plant.rhs(t, q, ps, (held.tau_u, held.tau_v, held.tau_r))
    x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot = body
    dq = State(x=x_dot, y=y_dot, psi=psi_dot, u=u_dot, v=v_dot, r=r_dot, s=held.s_dot,
               eta=held.eta_dot)
    return (dq, ps_dot, held.state_dot), tau_act


def apply_hold(out: ControllerOutput, held: Held, instant):
    """``(applied, held)``: the outputs in force from now on -- the fresh ``out`` at a
    control instant (``instant``, a traced boolean), else the ``held`` ones -- and
    ``out`` with them in place of its own (its errors, ``V`` and ``rate`` stay the
    evaluation's, the monitored truth)."""
    held = jax.tree.map(lambda a, b: jnp.where(instant, a, b), Held.of(out), held)
    return out._replace(**held._asdict()), held
