"""From validated config sections to what a run needs: the scenario and options, the
controller, and the plant of the ``[plant]`` section."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._checks import check_scenario
from .._errors import ConfigError
from .._options import SimOptions, check_options
from .._path import Circle, Line, Polynomial, Waypoints, eta_from_s
from .._schedule import SCHEDULABLE, schedule_from_values
from .._scenario import Scenario
from .._state import State
from .._transition import Transition
from .._vehicle import TABLE1, VehicleParams
from ..controllers.base import Controller
from ..controllers.registry import CONTROLLERS, DEFAULT_CONTROLLER, build_controller
from ..controllers.paper_laws import Gains, Reference
from ..plants.realistic import Current, LateralThruster, RealisticPlant, perturb_vehicle
from .schema import SCHEMA

__all__ = ["build_path", "build_scenario", "controller_from_config", "controllers_from_config",
           "plant_from_config", "plant_errors"]

INF = math.inf


def _plant_error(name, msg):
    return ConfigError(f"plant.{name} {msg}")


def controller_from_config(cfg) -> Controller:
    """The controller of a :class:`auvjax.Config`: ``[controller] type`` (default the
    paper's, in ``[sim] mode`` with ``[sim] derivatives``: ``PaperController`` exactly
    as before the registry) with the section's parameters
    (:func:`auvjax.build_controller`; its default parameters are the configured ones).

    For another type, ``cfg.sim`` keeps the default mode and derivatives (they configure
    only the paper's default controller of :func:`auvjax.simulate`) and the ``[sim]``
    choices that apply to it (``mode`` for ``paper-current``) go to the controller."""
    sec = cfg.sections.get("controller") or {"type": DEFAULT_CONTROLLER}
    sim = cfg.sections.get("sim") or {}
    return build_controller(sec, sim.get("mode", cfg.sim.mode),
                            sim.get("derivatives", cfg.sim.derivatives))


def controllers_from_config(cfg, names) -> dict:
    """``{name: Controller}`` for a comparison of the controllers ``names`` (a
    comma-separated string or a sequence) on ``cfg``: the configured one
    (``[controller] type``) with its ``[controller]`` keys (and ``[sim] mode``), the
    others with their defaults. ``ConfigError`` naming ``--controllers`` for an unknown
    or repeated name."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    names = list(names)
    if not names:
        raise ConfigError("--controllers: expected comma-separated names, e.g. "
                          f"{','.join(CONTROLLERS)}")
    out = {}
    for n in names:
        if n not in CONTROLLERS:
            raise ConfigError(f"--controllers: unknown controller {n!r}; valid: "
                              f"{', '.join(CONTROLLERS)}")
        if n in out:
            raise ConfigError(f"--controllers: {n!r} is named twice")
        out[n] = (controller_from_config(cfg) if n == cfg["controller"]["type"]
                  else build_controller({"type": n}))
    return out


def plant_errors(cfg) -> dict:
    """``{Table 1 name: relative error}`` of the ``[plant]`` section's non-zero
    ``error_*`` (the model error of the plant against the controller's vehicle)."""
    return {k: cfg["plant"][f"error_{k}"] for k in TABLE1 if cfg["plant"][f"error_{k}"] != 0.0}


def build_path(p: dict):
    """The path object described by a validated ``[path]`` section."""
    t = p["type"]
    if t == "polynomial":
        return Polynomial(tuple(p["a"]), tuple(p["b"]))
    if t == "line":
        return Line(p["x0"], p["y0"], p["heading"])
    if t == "circle":
        if p["R"] <= 0:
            raise ConfigError(f"path.R must be > 0, got {p['R']!r}")
        if p["direction"] not in (1.0, -1.0):
            raise ConfigError(f"path.direction must be 1 or -1, got {p['direction']!r}")
        return Circle(p["x_c"], p["y_c"], p["R"], p["direction"])
    try:
        return Waypoints.through(p["waypoints"])
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def build_shape(tr: dict):
    """The spline transition of ``[transition] shape`` (None for ``[]``, the sine)."""
    shape = tr["shape"]
    if not shape:
        return None
    if len(shape) < 2:
        raise ConfigError(f"transition.shape needs >= 2 knot values, got {shape!r}")
    if shape[0] != 0.0 or shape[-1] != 1.0:
        raise ConfigError(f"transition.shape must start at 0 and end at 1 (f(u1) = 0, "
                          f"f(u2) = 1), got {shape!r}")
    if not all(b > a for a, b in zip(shape, shape[1:])):
        raise ConfigError(f"transition.shape must be strictly increasing, got {shape!r}")
    return np.asarray(shape, dtype=np.float64)


def build_schedule(sch: dict, gains: Gains):
    """The :class:`auvjax.GainSchedule` of a ``[schedule]`` section (None if empty)."""
    speeds = sch["speeds"]
    values = {k: sch[k] for k in SCHEDULABLE if sch[k]}
    if not values:
        return None
    if len(speeds) < 2:
        raise ConfigError(f"schedule.speeds needs >= 2 knot speeds, got {speeds!r}")
    if not (speeds[0] > 0 and all(b > a for a, b in zip(speeds, speeds[1:]))):
        raise ConfigError(f"schedule.speeds must be > 0 and strictly increasing, got {speeds!r}")
    for k, v in values.items():
        if len(v) != len(speeds):
            raise ConfigError(f"schedule.{k} needs one value per speed ({len(speeds)}), "
                              f"got {len(v)}")
        if not all(x > 0 for x in v):
            raise ConfigError(f"schedule.{k} must be > 0, got {v!r}")
        if not getattr(gains, k) > 0:
            raise ConfigError(f"gains.{k} must be > 0, got {getattr(gains, k)!r}")
    return schedule_from_values(gains, speeds, values)


def build_scenario(sec: dict):
    """``(Scenario, SimOptions)`` of validated sections (``ConfigError`` naming the
    field for a value the schema alone cannot judge)."""
    path = build_path(sec["path"])
    ini = sec["initial"]
    eta0 = 0.0 if ini["s"] == 0.0 else float(eta_from_s(path, ini["s"], eta_guess=0.0))
    gains = Gains(**sec["gains"])
    tr = sec["transition"]
    scenario = Scenario(
        vehicle=VehicleParams(**sec["vehicle"]),
        gains=gains,
        transition=Transition(u1=tr["u1"], u2=tr["u2"], shape=build_shape(tr)),
        reference=Reference(**sec["reference"]),
        initial=State(eta=eta0, **ini),
        path=path,
        abs_eps=sec["path"]["abs_eps"],
        schedule=build_schedule(sec["schedule"], gains),
    )
    s = sec["sim"]
    # sim.mode / sim.derivatives configure the default (paper) controller of the options;
    # another controller that has them gets them itself (controller_from_config)
    paper = sec.get("controller", {}).get("type", DEFAULT_CONTROLLER) == DEFAULT_CONTROLLER
    sim = SimOptions(dt=s["dt"], horizon=s["horizon"], save_every=s["save_every"],
                     mode=s["mode"] if paper else SimOptions.mode, precision=s["precision"],
                     max_error=s["max_error"],
                     derivatives=s["derivatives"] if paper else SimOptions.derivatives)
    try:
        check_scenario(scenario)
        _check_sim_without_x64(sim)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return scenario, sim


def _check_sim_without_x64(sim):
    # precision is validated by the schema; the x64 switch is the runner's business
    check_options(dataclasses.replace(sim, precision=None))


def plant_from_config(cfg):
    """The plant of a :class:`auvjax.Config`'s ``[plant]`` section, or ``None`` when
    every effect is off (the nominal plant, the paper's perfect world)."""
    p = cfg["plant"]
    defaults = {k: v[0] for k, v in SCHEMA["plant"].items()}
    if all(p[k] == defaults[k] for k in p):
        return None
    for key in TABLE1:
        e = p[f"error_{key}"]
        if not e > -1.0:
            raise _plant_error(f"error_{key}", f"must be > -1 (a relative error), got {e!r}")
    if p["failure"] != "none" and p["failure_time"] < 0:
        raise _plant_error("failure_time", f"must be >= 0 [s], got {p['failure_time']!r}")
    for k in ("tau_u_max", "tau_v_max", "tau_r_max", "lateral_u_half"):
        if p[k] < 0:
            raise _plant_error(k, f"must be >= 0 (0 = off), got {p[k]!r}")
    vehicle = perturb_vehicle(cfg.scenario.vehicle, plant_errors(cfg))
    off = lambda x: INF if x == 0.0 else x  # noqa: E731
    plant = RealisticPlant(
        vehicle=vehicle,
        current=Current(**{f: p[f"current_{f}"] for f in Current._fields}),
        tau_max=(off(p["tau_u_max"]), off(p["tau_v_max"]), off(p["tau_r_max"])),
        lag=(p["lag_u"], p["lag_v"], p["lag_r"]),
        lateral=LateralThruster(u_half=off(p["lateral_u_half"]),
                                exponent=p["lateral_exponent"], eta_min=p["lateral_eta_min"]),
        t_fail=INF if p["failure"] == "none" else p["failure_time"],
        saturation=p["saturation"],
        told=p["failure"] == "told",
    )
    plant.check(dt=cfg.sim.dt)
    return plant
