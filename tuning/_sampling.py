"""Minibatches of initial conditions and plants for the tuning cost, drawn from the
``[montecarlo]`` distributions around the ``[plant]`` section.

A run of a batch draws

* its start and its Table 1 plant vehicle (model error) by :func:`auvjax.sample_runs`
  (offset, heading, u0; ``rel_*``), and
* its plant's effects, around the ``[plant]`` template ``P``, with ``w ~ U[-1, 1]``
  independent per quantity (:class:`PlantDraw`):

  =====================  =====================================================  ===================
  quantity               per run                                                ``[montecarlo]`` key
  =====================  =====================================================  ===================
  current speed V_c      ``P.V_c (1 + δ w)`` [m/s]                              ``rel_current_speed``
  current direction β_c  ``P.β_c + Δ w`` [rad]                                  ``current_direction_spread``
  lateral u_half         ``P.u_half (1 + δ w)`` [m/s] (ideal stays ideal)       ``rel_lateral_u_half``
  lateral eta_min        ``clip(P.eta_min (1 + δ w), 0, 1)``                    ``rel_lateral_eta_min``
  thrust limits          ``P.tau_i_max (1 + δ w_i)``, i = u, v, r (inf stays)   ``rel_tau_max``
  =====================  =====================================================  ===================

Randomness: the plant of run ``i`` uses ``fold_in(fold_in(key, PLANT_STREAM), i)``,
independent of the start stream of :func:`auvjax.sample_runs` (run ``i`` uses
``fold_in(key, i)``), so adding plant draws leaves the starts unchanged, and the
first ``m`` runs of a batch of ``n`` equal a batch of ``m``.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp

from auvjax import ConfigError, MonteCarlo, RealisticPlant, sample_runs
from auvjax.batch import run_dtype

__all__ = ["Batch", "PlantDraw", "PLANT_SPREADS", "sample_batch", "batch_sampler",
           "check_plant_spreads", "apply_draw"]

#: The ``[montecarlo]`` keys of the per-run plant draws.
PLANT_SPREADS = ("rel_current_speed", "current_direction_spread", "rel_lateral_u_half",
                 "rel_lateral_eta_min", "rel_tau_max")
PLANT_STREAM = 0x504C414E  # "PLAN": the fold-in constant of the plant stream


class Batch(NamedTuple):
    """``initial``: a :class:`auvjax.State` with leading axis n; ``vehicle``: the
    plant's :class:`auvjax.VehicleParams`, batched the same way; ``plant``: a
    :class:`PlantDraw` batched the same way, or ``None`` (every run gets the
    ``[plant]`` template's effects as they are)."""

    initial: Any
    vehicle: Any
    plant: Any = None


class PlantDraw(NamedTuple):
    """One run's plant effects (module docstring): current speed [m/s] and direction
    [rad], thrust limits (tau_u, tau_v, tau_r) [N, N, N m], lateral u_half [m/s] and
    eta_min [-]."""

    current_speed: Any
    current_direction: Any
    tau_max: Any
    u_half: Any
    eta_min: Any


def check_plant_spreads(mc: MonteCarlo, plant) -> dict:
    """``{key: spread}`` of the non-zero plant spreads of the :class:`auvjax.MonteCarlo`
    spec ``mc``, checked against the ``[plant]`` template ``plant`` (``None``: every
    effect off). Raises :class:`auvjax.ConfigError` naming ``montecarlo.<key>`` for a
    spread out of range, or one with nothing to spread (e.g. ``rel_tau_max`` with no
    thrust limit), before any tracing."""
    spreads = {k: float(getattr(mc, k)) for k in PLANT_SPREADS}
    ranges = {"rel_current_speed": (1.0, "[0, 1]"),
              "current_direction_spread": (math.pi, "[0, pi]")}
    for k, v in spreads.items():
        hi, what = ranges.get(k, (None, "[0, 1)"))
        if not (0.0 <= v <= hi if hi is not None else 0.0 <= v < 1.0):
            raise ConfigError(f"montecarlo.{k} must be in {what}, got {v!r}")
    on = {k: v for k, v in spreads.items() if v != 0.0}
    if not on:
        return on
    p = plant if isinstance(plant, RealisticPlant) else None
    has = {"rel_current_speed": p is not None and float(p.current.speed) > 0,
           "current_direction_spread": p is not None and float(p.current.speed) > 0,
           "rel_lateral_u_half": p is not None and math.isfinite(float(p.lateral.u_half)),
           "rel_lateral_eta_min": p is not None and math.isfinite(float(p.lateral.u_half)),
           "rel_tau_max": p is not None and any(math.isfinite(float(t)) for t in p.tau_max)}
    need = {"rel_current_speed": "plant.current_speed > 0",
            "current_direction_spread": "plant.current_speed > 0",
            "rel_lateral_u_half": "plant.lateral_u_half > 0",
            "rel_lateral_eta_min": "plant.lateral_u_half > 0",
            "rel_tau_max": "a thrust limit plant.tau_*_max > 0"}
    for k in on:
        if not has[k]:
            raise ConfigError(f"montecarlo.{k} = {on[k]!r} has nothing to spread: it needs "
                              f"{need[k]}")
    return on


def _draw_plants(key, n, plant: RealisticPlant, spreads: dict, dtype) -> PlantDraw:
    kp = jax.random.fold_in(key, PLANT_STREAM)
    keys = jax.vmap(lambda i: jax.random.fold_in(kp, i))(jnp.arange(n, dtype=jnp.uint32))
    sp = lambda k: jnp.asarray(spreads.get(k, 0.0), dtype)  # noqa: E731
    c, lt = plant.current, plant.lateral
    tau = jnp.asarray(plant.tau_max, dtype)

    def one(k):
        w = jax.random.uniform(k, (7,), dtype, -1.0, 1.0)
        # inf * (1 + d w) stays inf (d < 1); an ideal thruster (u_half = inf) stays ideal
        return PlantDraw(
            current_speed=jnp.asarray(c.speed, dtype) * (1.0 + sp("rel_current_speed") * w[0]),
            current_direction=(jnp.asarray(c.direction, dtype)
                               + sp("current_direction_spread") * w[1]),
            tau_max=tau * (1.0 + sp("rel_tau_max") * w[2:5]),
            u_half=jnp.asarray(lt.u_half, dtype) * (1.0 + sp("rel_lateral_u_half") * w[5]),
            eta_min=jnp.clip(jnp.asarray(lt.eta_min, dtype)
                             * (1.0 + sp("rel_lateral_eta_min") * w[6]), 0.0, 1.0))

    return jax.vmap(one)(keys)


def apply_draw(plant: RealisticPlant, d: Optional[PlantDraw]):
    """``plant`` with one run's :class:`PlantDraw` substituted (traceable; ``d=None``:
    ``plant`` unchanged)."""
    if d is None:
        return plant
    return plant.replace(
        current=plant.current._replace(speed=d.current_speed, direction=d.current_direction),
        tau_max=(d.tau_max[0], d.tau_max[1], d.tau_max[2]),
        lateral=plant.lateral._replace(u_half=d.u_half, eta_min=d.eta_min))


def sample_batch(key, n: int, scenario, mc: MonteCarlo | None = None, plant=None) -> Batch:
    """Draw ``n`` runs from the :class:`auvjax.MonteCarlo` spec ``mc`` around ``scenario``
    (start offset, heading, u0 and Table 1 perturbations of the plant) and, where ``mc``
    spreads them, the effects of the ``[plant]`` template ``plant`` (module docstring;
    ``plant=None`` or no spread: ``Batch.plant`` is ``None``)."""
    mc = MonteCarlo() if mc is None else mc
    spreads = check_plant_spreads(mc, plant)
    ini, veh = sample_runs(key, n, scenario, mc)
    if not spreads:
        return Batch(ini, veh)
    if isinstance(key, int):
        key = jax.random.key(key)
    return Batch(ini, veh, _draw_plants(key, n, plant, spreads, run_dtype(None)))


def batch_sampler(n: int, scenario, mc: MonteCarlo | None = None, plant=None):
    """``key -> Batch`` of ``n`` runs, jitted once (``sample_batch`` retraces per call)."""
    mc = MonteCarlo() if mc is None else mc
    mc.check_vehicle(scenario.vehicle)  # validate before tracing
    check_plant_spreads(mc, plant)
    return jax.jit(lambda key: sample_batch(key, n, scenario, mc, plant))
