"""Minibatches of initial conditions and plants for the tuning cost, drawn from the
``[montecarlo]`` distributions around the ``[plant]`` section.

A run of a batch draws its start and its Table 1 plant vehicle (model error) by
:func:`auvjax.sample_runs` (offset, heading, u0; ``rel_*``), and its plant's effects
around the ``[plant]`` template by :func:`auvjax.batch.sample_plant_draws` (current
speed and direction, thrust limits, lateral thruster: the table in
:mod:`auvjax.batch.plants`), the same draws as the ``montecarlo`` command's; with
navigation in the loop, its noise key (sensor noise, biases, initial estimate error):
``fold_in(k_nav, i)`` of a key ``k_nav`` folded from the batch's key, so the noise of a
run is fresh with each minibatch and fixed for the held-out batch.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from auvjax import MonteCarlo, sample_runs
from auvjax.batch import (PLANT_SPREADS, PlantDraw, check_plant_spreads, run_dtype,
                          sample_plant_draws)

__all__ = ["Batch", "PlantDraw", "PLANT_SPREADS", "sample_batch", "batch_sampler",
           "check_plant_spreads"]


class Batch(NamedTuple):
    """``initial``: a :class:`auvjax.State` with leading axis n; ``vehicle``: the
    plant's :class:`auvjax.VehicleParams`, batched the same way; ``plant``: a
    :class:`auvjax.batch.PlantDraw` batched the same way, or ``None`` (every run gets the
    ``[plant]`` template's effects as they are); ``keys``: each run's navigation noise
    key as raw key data (``jax.random.key_data``, ``(n, 2)`` uint32), or ``None``
    (no navigation)."""

    initial: Any
    vehicle: Any
    plant: Any = None
    keys: Any = None


#: Folded into a batch's key for its runs' navigation noise keys.
_NAV_STREAM = 0x6E6176


def _noise_keys(key, n: int):
    k_nav = jax.random.fold_in(key, _NAV_STREAM)
    return jax.random.key_data(jax.vmap(lambda i: jax.random.fold_in(k_nav, i))(
        jnp.arange(n, dtype=jnp.uint32)))


def sample_batch(key, n: int, scenario, mc: MonteCarlo | None = None, plant=None,
                 navigation: bool = False) -> Batch:
    """Draw ``n`` runs from the :class:`auvjax.MonteCarlo` spec ``mc`` around ``scenario``
    (start offset, heading, u0 and Table 1 perturbations of the plant) and, where ``mc``
    spreads them, the effects of the ``[plant]`` template ``plant`` (module docstring;
    ``plant=None`` or no spread: ``Batch.plant`` is ``None``); ``navigation``: draw each
    run's noise key too (``Batch.keys``)."""
    mc = MonteCarlo() if mc is None else mc
    spreads = check_plant_spreads(mc, plant)
    ini, veh = sample_runs(key, n, scenario, mc)
    draws = sample_plant_draws(key, n, plant, spreads, run_dtype(None)) if spreads else None
    return Batch(ini, veh, draws, _noise_keys(key, n) if navigation else None)


def batch_sampler(n: int, scenario, mc: MonteCarlo | None = None, plant=None,
                  navigation: bool = False):
    """``key -> Batch`` of ``n`` runs, jitted once (``sample_batch`` retraces per call)."""
    mc = MonteCarlo() if mc is None else mc
    mc.check_vehicle(scenario.vehicle)  # validate before tracing
    check_plant_spreads(mc, plant)
    return jax.jit(lambda key: sample_batch(key, n, scenario, mc, plant, navigation))
