"""The closed loop of the 6-DOF vehicle: plant (:mod:`auvjax.sixdof.rhs`), a path
parameter ``eta`` and a controller's state, integrated together by RK4 under
``lax.scan``; the 3-D errors of the saved states in the target frame.

A 6-DOF controller is an object with ``init(params, dtype) -> state`` and
``__call__(t, x, eta, state, path, params, vehicle, act) -> Output6``: it reads the plant
state ``x`` (:class:`PlantState6`), the path parameter ``eta`` and its own state, and
returns the actuator commands, the rate of ``eta`` and the rates of its state (continuous
in time, as the 3-DOF controllers of auvjax). Parameters are pytrees, so the loop is
differentiable in them.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .actuators import Actuators6, Controls6
from .paths import Errors3, errors3, target_frame
from .rhs import PlantState6, integrate, plant_rhs
from .vehicle import Vehicle6

__all__ = ["Output6", "Loop6", "Run6", "closed_loop_rhs", "simulate6", "cross_track3"]


class Output6(NamedTuple):
    """What a 6-DOF controller returns: ``controls`` (:class:`Controls6`), ``eta_dot``
    (rate of the path parameter), ``state_dot`` (rates of its state, same pytree) and
    ``signals`` (a NamedTuple of named scalars, for plots and tests)."""

    controls: Controls6
    eta_dot: jnp.ndarray
    state_dot: Any
    signals: Any


class Loop6(NamedTuple):
    """The closed loop's state: plant, path parameter, controller state."""

    plant: PlantState6
    eta: jnp.ndarray
    ctrl: Any


class Run6(NamedTuple):
    """A closed-loop run saved every ``save_every`` steps: times ``t`` (n,) [s], the
    stacked :class:`Loop6` ``state`` and the 3-D ``errors`` (:class:`Errors3`, each (n,))."""

    t: jnp.ndarray
    state: Loop6
    errors: Errors3


def closed_loop_rhs(vehicle: Vehicle6, act: Actuators6, controller, params, path,
                    current=None):
    """``f(t, s)`` of the closed loop, ``s`` a :class:`Loop6`; the plant in the NED
    current ``current`` (3,) [m/s] (``None``: still water), which the controller is not
    told."""
    def f(t, s: Loop6) -> Loop6:
        out = controller(t, s.plant, s.eta, s.ctrl, path, params, vehicle, act)
        return Loop6(plant_rhs(vehicle, act, s.plant, out.controls, current), out.eta_dot,
                     out.state_dot)
    return f


def simulate6(vehicle: Vehicle6, act: Actuators6, controller, params, path, x0: PlantState6,
              eta0, dt, n_steps: int, save_every: int = 1, current=None) -> Run6:
    """``n_steps`` RK4 steps of ``dt`` [s] of the closed loop from the plant state ``x0``
    and the path parameter ``eta0``, the controller's state from ``controller.init``;
    the state saved every ``save_every`` steps (``n_steps`` a multiple of it; both
    static); ``current``: a constant NED current (3,) [m/s] or ``None``."""
    if n_steps % save_every:
        raise ValueError(f"n_steps ({n_steps}) must be a multiple of save_every ({save_every})")
    dtype = jnp.result_type(x0.body.eta.dtype, float)
    s0 = Loop6(x0, jnp.asarray(eta0, dtype), controller.init(params, dtype))
    f = closed_loop_rhs(vehicle, act, controller, params, path, current)

    def chunk(carry, _):
        t, s = carry
        s1, _ = integrate(f, s, dt, save_every, t0=t, save=False)
        return (t + save_every * dt, s1), (t + save_every * dt, s1)

    _, (ts, states) = jax.lax.scan(chunk, (jnp.asarray(0.0, dtype), s0), None,
                                   length=n_steps // save_every)
    errs = jax.vmap(lambda e, p: errors3(target_frame(path, e), p))(states.eta,
                                                                    states.plant.body.eta[:, :3])
    return Run6(ts, states, errs)


def cross_track3(errors: Errors3):
    """The 3-D cross-track distance ``sqrt(cross^2 + vertical^2)`` [m]."""
    return jnp.sqrt(errors.cross ** 2 + errors.vertical ** 2)
