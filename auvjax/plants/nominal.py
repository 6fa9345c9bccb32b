"""The nominal plant: the paper's perfect world, the exact model (1)-(2) with ideal
actuators."""

from __future__ import annotations

import dataclasses

import jax

from .._vehicle import VehicleParams, body_accelerations, kinematics
from .base import Plant

__all__ = ["NominalPlant"]


@dataclasses.dataclass(frozen=True)
class NominalPlant(Plant):
    """The model (1)-(2) with parameters ``vehicle`` (Table 1) and ideal actuators."""

    vehicle: VehicleParams

    def rhs(self, t, q, plant_state, tau_cmd):
        tau_u, tau_v, tau_r = tau_cmd
        x_dot, y_dot, psi_dot = kinematics(q.psi, q.u, q.v, q.r)
        u_dot, v_dot, r_dot = body_accelerations(self.vehicle, q.u, q.v, q.r, tau_u, tau_v, tau_r)
        return (x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot), (), tau_cmd


jax.tree_util.register_dataclass(NominalPlant)
