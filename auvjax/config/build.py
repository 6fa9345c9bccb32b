"""From validated config sections to what a run needs: the scenario and options, the
controller, and the plant of the ``[plant]`` section."""

from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any, NamedTuple

import jax

from .._checks import check_scenario
from .._errors import ConfigError
from .._navloop import check_navigation
from .._options import SimOptions, check_options, control_steps
from .._path import Circle, Line, Polynomial, Waypoints, eta_from_s
from .._scenario import Scenario
from .._state import State
from .._vehicle import TABLE1, VehicleParams
from ..controllers.base import Controller
from ..navigators import EKF, EKFParams, Navigation
from ..sensors import CHANNELS, Sensor, SensorSuite, check_suite
from ..plants.realistic import Current, LateralThruster, RealisticPlant, perturb_vehicle
from .registry import CONTROLLERS, controller_spec
from .schema import SCHEMA

__all__ = ["ConfiguredController", "build_path", "build_scenario", "build_controller",
           "controllers_from_config", "plant_from_config", "plant_errors",
           "navigation_from_sections", "navigation_from_config"]

INF = math.inf


class ConfiguredController(NamedTuple):
    """A controller and its parameter pytree, as a configuration describes them."""

    controller: Controller
    params: Any


def _plant_error(name, msg):
    return ConfigError(f"plant.{name} {msg}")


def build_controller(sections: dict, scenario: Scenario, name: str | None = None,
                     sim: SimOptions | None = None) -> ConfiguredController:
    """The controller ``name`` (default: ``[controller] type``) of validated sections
    and its parameters (:attr:`ControllerSpec.params`, the scenario's vehicle as its
    model); the ``[controller]`` keys apply to the configured type only, another one
    gets its defaults. With ``sim`` (the run's options) the controller checks its
    parameters (:meth:`auvjax.Controller.check`; :class:`auvjax.ConfigError` naming the
    key, before anything is traced; its warnings are left to the run)."""
    configured = sections["controller"]["type"]
    name = configured if name is None else name
    spec = controller_spec(name)
    own = sections if name == configured else {**sections, "controller": {"type": name}}
    made = ConfiguredController(spec.make(sections["sim"]), spec.params(own, scenario.vehicle))
    if sim is not None:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                made.controller.check(scenario, made.params, sim)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    return made


def controllers_from_config(cfg, names) -> dict:
    """``{name: ConfiguredController}`` for a comparison of the controllers ``names`` (a
    comma-separated string or a sequence) on ``cfg``: the configured one
    (``[controller] type``) with its ``[controller]`` keys, the others with their
    defaults (all with the config's ``[gains]``, ``[reference]``, ... where they read
    them). ``ConfigError`` naming ``--controllers`` for an unknown or repeated name."""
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
        out[n] = build_controller(cfg.sections, cfg.scenario, n, cfg.sim)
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


def build_scenario(sec: dict):
    """``(Scenario, SimOptions)`` of validated sections (``ConfigError`` naming the
    field for a value the schema alone cannot judge)."""
    path = build_path(sec["path"])
    ini = sec["initial"]
    eta0 = 0.0 if ini["s"] == 0.0 else float(eta_from_s(path, ini["s"], eta_guess=0.0))
    scenario = Scenario(vehicle=VehicleParams(**sec["vehicle"]),
                        initial=State(eta=eta0, **ini), path=path)
    s = sec["sim"]
    sim = SimOptions(dt=s["dt"], horizon=s["horizon"], save_every=s["save_every"],
                     precision=s["precision"], max_error=s["max_error"],
                     control_rate=s["control_rate"])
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


def navigation_from_sections(sections: dict, scenario: Scenario, sim: SimOptions, key=None,
                             check_only: bool = False):
    """The :class:`auvjax.navigators.Navigation` of validated ``[sensors]`` and
    ``[navigation]`` sections, or ``None`` for ``navigation.type = "perfect"`` (the
    controller reads the true state). ``key``: the run's key (default
    ``jax.random.key(navigation.seed)``; ``check_only``: no key, which would start JAX's
    backend). :class:`auvjax.ConfigError` naming the key for a bad value, before
    anything is traced (:func:`auvjax._navloop.check_navigation`)."""
    nav_sec, sen = sections["navigation"], sections["sensors"]
    ideal = sen["suite"] == "ideal"
    channels = {}
    for ch in CHANNELS:
        rate = sen[f"{ch}_rate"]
        if rate == 0:
            continue
        vals = {f: 0.0 if ideal else sen[f"{ch}_{f}"]
                for f in ("sigma", "bias", "bias_sigma", "bias_walk", "dropout")}
        channels[ch] = Sensor(rate=rate, delay=sen["fix_delay"] if ch == "fix" else 0.0, **vals)
    suite = SensorSuite(**channels)
    if nav_sec["type"] == "perfect":  # the [sensors] values are checked all the same
        try:
            check_suite(suite, sim.control_rate, sim.dt)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        return None
    navigator = EKF(**{f: nav_sec[f] for f in ("estimate_current", "estimate_bias")})
    # the filter clips its commanded forces to the vehicle's own limits ([plant], 0: none)
    limits = tuple(float(sections.get("plant", {}).get(f"tau_{c}_max", 0.0)) or math.inf
                   for c in "uvr")
    params = EKFParams(vehicle=scenario.vehicle, tau_max=limits,
                       **{f: nav_sec[f] for f in EKFParams._fields if f in nav_sec})
    navigation = Navigation(navigator=navigator, sensors=suite, params=params,
                            key=key if key is not None or check_only
                            else jax.random.key(nav_sec["seed"]),
                            initial_scale=1.0 if nav_sec["initial"] == "sampled" else 0.0)
    try:
        check_navigation(navigation, sim, control_steps(sim))
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return navigation


def navigation_from_config(cfg, key=None):
    """:func:`navigation_from_sections` of a :class:`auvjax.Config`."""
    return navigation_from_sections(cfg.sections, cfg.scenario, cfg.sim, key)
