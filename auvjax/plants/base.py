"""The plant protocol: the vehicle that the controller drives.

The controller keeps its own nominal model; the plant may differ from it (model error,
current, actuator limits). A plant is an immutable pytree (a registered dataclass:
numbers are leaves, static choices are static fields) with:

``init(q) -> plant_state``
    any extra state of the plant (actuator lags, ...); ``()`` if none.
``rhs(t, q, plant_state, tau_cmd) -> (body_rates, plant_state_dot, tau_act)``
    ``body_rates = (x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot)`` under the commanded
    ``tau_cmd = (tau_u, tau_v, tau_r)``, and the forces/torque actually applied.
``lateral_lost(t) -> None | bool``
    ``None`` (the default) if the controller is never told anything, else a boolean
    (may be traced) that is true once the controller has been told that its lateral
    thruster is lost (:class:`auvjax.RealisticPlant` with ``told=True``).
``check(dt)``
    validation of concrete parameters before tracing (``ValueError`` naming
    ``plant.<key>``); the default checks nothing.
"""

from __future__ import annotations

import abc

__all__ = ["Plant", "check_is_plant"]


class Plant(abc.ABC):
    """Base class of the plants (see the module docstring for the protocol)."""

    def init(self, q):
        """Extra plant state at the initial :class:`auvjax.State` ``q``; ``()`` if none."""
        return ()

    @abc.abstractmethod
    def rhs(self, t, q, plant_state, tau_cmd):
        """``(body_rates, plant_state_dot, tau_act)`` at time ``t`` [s] and state ``q``."""

    def lateral_lost(self, t):
        """``None``: the controller is never told of a lost lateral thruster."""
        return None

    def check(self, dt=None) -> None:
        """Validate concrete parameters before tracing (default: nothing to check)."""


def check_is_plant(plant) -> None:
    """``ValueError`` naming ``plant`` unless it is an :class:`auvjax.Plant`."""
    if not isinstance(plant, Plant):
        raise ValueError(f"plant: expected an auvjax.Plant, got {type(plant).__name__}")
