"""``ilos-pid``: integral LOS guidance, PID heading autopilot, PI surge speed (skeleton)."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from .._checks import concrete
from .base import Controller

__all__ = ["ILOSPIDController", "ILOSPIDParams"]


class ILOSPIDParams(NamedTuple):
    """Parameters of :class:`ILOSPIDController` (all floats, SI units)."""

    Delta: float = 10.0
    sigma: float = 0.5
    k_s: float = 0.1
    u_d: float = 2.0
    omega_n: float = 1.0
    zeta: float = 1.0


@dataclasses.dataclass(frozen=True)
class ILOSPIDController(Controller):
    """ILOS + PID baseline (skeleton)."""

    def default_params(self, scenario) -> ILOSPIDParams:
        return ILOSPIDParams(u_d=scenario.reference.u_d)

    def __call__(self, t, q, state, path, params, *, lateral_lost=None):
        raise NotImplementedError

    def check(self, scenario, params, options) -> None:
        for key in ILOSPIDParams._fields:
            a = concrete(getattr(params, key))
            if a is not None and not np.all(a >= 0):
                raise ValueError(f"controller.{key} must be >= 0, got {a}")
