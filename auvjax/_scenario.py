"""A scenario is the world of a run: the vehicle, the path and the initial state.

What a controller knows (its gains, references, its model of the vehicle) is its own
parameter pytree (:meth:`auvjax.Controller.default_params`); what the water does to
the vehicle (a current, actuator limits) is the plant's (:mod:`auvjax.plants`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from ._path import Polynomial
from ._state import State
from ._vehicle import VehicleParams

__all__ = ["Scenario", "paper_initial_state", "paper_scenario"]


def paper_initial_state() -> State:
    """Initial conditions of Sec. 4.2: x=60 m, y=-20 m, psi=3pi/4, u=0.1 m/s, v=r=s=0."""
    return State(x=60.0, y=-20.0, psi=3.0 * math.pi / 4.0, u=0.1, v=0.0, r=0.0, s=0.0, eta=0.0)


class Scenario(NamedTuple):
    """The world of one closed-loop run, as a pytree (every leaf may be traced).

    Attributes:
        vehicle: Table 1 (and L): the simulated vehicle unless a plant is given to
            :func:`auvjax.simulate`, and the default model of the controllers.
        initial: the initial :class:`State` (``eta`` consistent with ``s``).
        path: the path to follow (Table 2's polynomial by default).
    """

    vehicle: VehicleParams = VehicleParams()
    initial: State = paper_initial_state()
    path: Any = Polynomial()


def paper_scenario() -> Scenario:
    """The scenario of Sec. 4: the S-path of Table 2, the vehicle of Table 1 and the
    initial state of Sec. 4.2. With :class:`auvjax.PaperController` and its default
    parameters (Table 3, u1 = 0.5, u2 = 1.5, k_u = 1, u_d = 2; notes C1) and dt = 0.01 s
    over 150 s, it is the paper's run."""
    return Scenario()
