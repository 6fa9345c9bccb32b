"""A scenario: vehicle, gains, thresholds, references, initial state and path."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from ._path import Polynomial
from ._state import State
from ._transition import Transition
from ._vehicle import VehicleParams
from .controllers.paper_laws import ControllerParams, Gains, Reference

__all__ = ["Scenario", "paper_initial_state", "paper_scenario"]


def paper_initial_state() -> State:
    """Initial conditions of Sec. 4.2: x=60 m, y=-20 m, psi=3pi/4, u=0.1 m/s, v=r=s=0."""
    return State(x=60.0, y=-20.0, psi=3.0 * math.pi / 4.0, u=0.1, v=0.0, r=0.0, s=0.0, eta=0.0)


class Scenario(NamedTuple):
    """All the numbers of one closed-loop run, as a pytree (every leaf may be traced).

    Attributes:
        vehicle: Table 1 (and L); used by the controller and, unless a plant is given
            to :func:`auvjax.simulate`, by the simulated vehicle as well.
        gains: Table 3.
        transition: thresholds u1, u2 of (29).
        reference: u_d and beta_d.
        initial: the initial :class:`State` (``eta`` consistent with ``s``).
        path: the path to follow (Table 2's polynomial by default).
        abs_eps: smoothing of ``|c_c|`` in (6), 0 = the paper's law (notes B4).
        schedule: None (constant gains), or a speed schedule of some of k0-k5
            (:class:`auvjax.GainSchedule`, relative to ``gains``).
    """

    vehicle: VehicleParams = VehicleParams()
    gains: Gains = Gains()
    transition: Transition = Transition()
    reference: Reference = Reference()
    initial: State = paper_initial_state()
    path: Any = Polynomial()
    abs_eps: float = 0.0
    schedule: Any = None

    def controller(self) -> ControllerParams:
        """The :class:`ControllerParams` of this scenario."""
        return ControllerParams(vehicle=self.vehicle, gains=self.gains,
                                transition=self.transition, reference=self.reference,
                                abs_eps=self.abs_eps, schedule=self.schedule)


def paper_scenario() -> Scenario:
    """The scenario of Sec. 4: S-path of Table 2, Table 1/3 values, u1=0.5, u2=1.5,
    k_u=1, u_d=2 (notes C1). Run it for 150 s with dt = 0.01 s."""
    return Scenario()
