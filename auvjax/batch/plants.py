"""The plant of each run of a batch: one rule, used by the Monte Carlo batch and the
tuner, and the one check of its arguments."""

from __future__ import annotations

from typing import Any, NamedTuple

from .._options import cast
from ..plants.base import check_is_plant
from ..plants.nominal import NominalPlant
from ..plants.realistic import RealisticPlant, perturb_vehicle

__all__ = ["PlantContext", "plant_of_run", "plant_context"]


def plant_of_run(template, errors, vehicle):
    """The plant of one run of a batch.

    ``template`` (a :class:`auvjax.RealisticPlant`: current, limits, lag, lateral
    thruster, failure) with its vehicle replaced by the run's Table 1 ``vehicle`` (e.g.
    a ``[montecarlo]`` perturbation) and the relative ``errors`` (``[plant] error_*``, a
    mapping, see :func:`auvjax.perturb_vehicle`) applied on top. ``template=None``: the
    exact model ``NominalPlant(vehicle)``. ``vehicle=None``: ``template`` as it is
    (``None``: the scenario's exact model). Traceable: used inside ``vmap`` by the Monte
    Carlo batch and the tuner.
    """
    if vehicle is None:
        return template
    if template is None:
        return NominalPlant(vehicle)
    return template.replace(vehicle=perturb_vehicle(vehicle, errors or {}))


class PlantContext(NamedTuple):
    """The plant arguments of a batch, checked and cast (:func:`plant_context`): the
    template and the relative errors of :func:`plant_of_run`."""

    template: Any
    errors: Any


def plant_context(plant, plant_errors, per_run_vehicles: bool, dt, dtype) -> PlantContext:
    """Validate batch plant arguments before tracing; return the :class:`PlantContext`
    cast to ``dtype`` for :func:`plant_of_run` (``(None, None)``: exact model).

    ``plant``: ``None``, any :class:`auvjax.Plant` that every run drives (without
    ``per_run_vehicles``), or a :class:`auvjax.RealisticPlant` template whose vehicle
    each run replaces (with them); ``plant_errors``: ``{Table 1 name: relative
    error}``, applied on top of per-run vehicles, so it needs both a template and
    ``per_run_vehicles``. Raises ``ValueError`` (or
    :class:`auvjax.ConfigError` from :meth:`auvjax.RealisticPlant.check`) naming the
    argument.
    """
    if plant is None:
        if plant_errors:
            raise ValueError("plant_errors: given without a plant template (pass plant=, "
                             "e.g. auvjax.plant_from_config(cfg))")
        return PlantContext(None, None)
    check_is_plant(plant)
    if per_run_vehicles and not isinstance(plant, RealisticPlant):
        raise ValueError(f"plant: expected an auvjax.RealisticPlant template (its vehicle is "
                         f"replaced by each run's plant_vehicle), got {type(plant).__name__}")
    errors = {k: float(v) for k, v in (plant_errors or {}).items()}
    if errors and not per_run_vehicles:
        raise ValueError("plant_errors: apply to each run's plant_vehicle; without "
                         "plant_vehicle put the model error in plant.vehicle instead")
    if errors:
        perturb_vehicle(plant.vehicle, errors)  # names checked before tracing
    plant.check(dt)
    return PlantContext(cast(plant, dtype), cast(errors, dtype))
