"""The closed-loop state shared by every controller and plant: the vehicle's pose (1)
and body velocities (2), and the virtual target on the path (Sec. 2.2)."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

__all__ = ["State"]


class State(NamedTuple):
    """Closed-loop state: vehicle pose (1), body velocities (2), virtual target.

    x, y [m], psi [rad]; u, v [m/s], r [rad/s] (over ground); s: arc length of the
    target [m]; eta: its path parameter, integrated with ``eta_dot = s_dot / |p'(eta)|``
    (notes B8). A controller's own state (an integrator, an estimate) is kept apart,
    see :class:`auvjax.Controller`.
    """

    x: jnp.ndarray
    y: jnp.ndarray
    psi: jnp.ndarray
    u: jnp.ndarray
    v: jnp.ndarray
    r: jnp.ndarray
    s: jnp.ndarray
    eta: jnp.ndarray
