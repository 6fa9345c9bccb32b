"""Minibatches of initial conditions and plant vehicles for the tuning cost, drawn
from the ``[montecarlo]`` distributions by :func:`auvjax.sample_runs`."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax

from auvjax import check_montecarlo, sample_runs

__all__ = ["Batch", "sample_batch", "batch_sampler"]


class Batch(NamedTuple):
    """``initial``: a :class:`auvjax.State` with leading axis n; ``vehicle``: the
    plant's :class:`auvjax.VehicleParams`, batched the same way."""

    initial: Any
    vehicle: Any


def sample_batch(key, n: int, scenario, mc: dict | None) -> Batch:
    """Draw ``n`` runs from the ``[montecarlo]`` section ``mc`` around ``scenario``
    (start offset, heading, u0 and Table 1 perturbations of the plant)."""
    ini, veh = sample_runs(key, n, scenario, mc)
    return Batch(ini, veh)


def batch_sampler(n: int, scenario, mc: dict | None):
    """``key -> Batch`` of ``n`` runs, jitted once (``sample_batch`` retraces per call)."""
    mc = check_montecarlo(mc, scenario.vehicle)  # validate before tracing
    return jax.jit(lambda key: sample_batch(key, n, scenario, mc))
