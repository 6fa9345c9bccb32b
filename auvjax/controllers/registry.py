"""The controllers by name: the one table that the configuration (``[controller] type``),
the command line (``auvjax controllers``, ``compare --controllers``) and the jobs read.

Each entry (:class:`ControllerSpec`) says how to build the controller, which of its
parameters a ``[controller]`` section may set (top-level float fields of its parameter
NamedTuple, with the class's defaults and one line of documentation each) and which
other sections it reads. Parameters not listed (the vehicle model, the paper's gains,
the references) come from the scenario: ``[vehicle]``, ``[gains]``, ``[transition]``,
``[reference]``, ``path.abs_eps``.
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple

from .._errors import ConfigError
from .._options import SimOptions
from .base import Controller
from .configured import Configured
from .paper import PaperController

__all__ = ["ControllerSpec", "CONTROLLERS", "DEFAULT_CONTROLLER", "controller_names",
           "controller_spec", "controller_keys", "check_controller_section",
           "build_controller", "describe_controller", "describe_controllers"]

#: The controller of a configuration without ``[controller] type``.
DEFAULT_CONTROLLER = "paper"

# bounds of a [controller] key: "> 0", ">= 0" or "" (any finite number)
_BOUNDS = {"> 0": lambda v: v > 0, ">= 0": lambda v: v >= 0, "": lambda v: True}


class ControllerSpec(NamedTuple):
    """One controller of the registry.

    Attributes:
        name: its ``[controller] type``.
        summary: one line for listings.
        make: ``make(mode, derivatives) -> Controller`` (the ``[sim]`` mode and
            derivatives, for the controllers that have the paper's transition; the
            others ignore them).
        params: the parameter NamedTuple class whose defaults the keys have (None if
            the controller has no ``[controller]`` keys).
        keys: ``{field: (bound, doc)}``: the ``[controller]`` keys, ``bound`` one of
            ``"> 0"``, ``">= 0"``, ``""``.
        reads: the other config sections its parameters come from (its model of the
            vehicle, gains, references), for the listings.
        paper_choices: whether ``sim.mode`` and ``sim.derivatives`` apply to it.
    """

    name: str
    summary: str
    make: Callable[[str, str], Controller]
    params: Any
    keys: dict
    reads: tuple
    paper_choices: bool

    def defaults(self) -> dict:
        """``{key: default}`` of this controller's ``[controller]`` keys."""
        if self.params is None:
            return {}
        d = self.params._field_defaults
        return {k: float(d[k]) for k in self.keys}


_PAPER_READS = ("vehicle", "gains", "transition", "reference")

CONTROLLERS: dict[str, ControllerSpec] = {
    "paper": ControllerSpec(
        name="paper",
        summary="Xiang, Lapierre & Jouvencel (2015): LOS + Lyapunov/backstepping laws, "
        "smooth fully- to under-actuated transition (29)-(31); no current in its model",
        make=lambda mode, derivatives: PaperController(mode=mode, derivatives=derivatives),
        params=None, keys={}, reads=_PAPER_READS, paper_choices=True),
}


def _reads(spec) -> str:
    return ", ".join(f"[{s}]" for s in spec.reads) + (", path.abs_eps" if "gains" in spec.reads
                                                      else "")


def controller_names() -> tuple:
    """The names of the registered controllers, in table order."""
    return tuple(CONTROLLERS)


def controller_spec(name: str) -> ControllerSpec:
    """The :class:`ControllerSpec` of ``name`` (``ConfigError`` naming
    ``controller.type`` for an unknown name)."""
    if name not in CONTROLLERS:
        raise ConfigError(f"controller.type must be one of {', '.join(CONTROLLERS)}; "
                          f"got {name!r}")
    return CONTROLLERS[name]


def _owners(key: str) -> list:
    return [n for n, s in CONTROLLERS.items() if key in s.keys]


def controller_keys() -> dict:
    """``{key: (default, "float", doc)}``: every controller's ``[controller]`` keys, for
    :data:`auvjax.SCHEMA` (a key shared by several controllers is listed once, with the
    first one's default)."""
    out = {}
    for name, spec in CONTROLLERS.items():
        defaults = spec.defaults()
        for key, (bound, doc) in spec.keys.items():
            if key in out:
                continue
            owners = _owners(key)
            cond = f", {bound}" if bound else ""
            out[key] = (defaults[key], "float", f"{'/'.join(owners)}: {doc}{cond}")
    return out


def check_controller_section(given: dict, sim: dict | None = None) -> dict:
    """Validate the ``[controller]`` keys a user gave; return the full section of the
    chosen type: ``{"type": name, key: value, ...}`` (defaults filled).

    ``ConfigError`` naming the key for an unknown type, a key that belongs to another
    controller (or none), a value that is not a finite number or is out of bounds, and,
    with ``sim`` (the validated ``[sim]`` section), a non-default ``sim.mode`` /
    ``sim.derivatives`` next to a controller they do not apply to.
    """
    name = given.get("type", DEFAULT_CONTROLLER)
    if not isinstance(name, str):
        raise ConfigError(f"controller.type: expected a string, got {name!r}")
    spec = controller_spec(name)
    out = {"type": name}
    defaults = spec.defaults()
    for key in given:
        if key == "type":
            continue
        if key not in spec.keys:
            owners = _owners(key)
            where = (f"it belongs to controller.type = {' / '.join(map(repr, owners))}"
                     if owners else "no controller has it")
            mine = ", ".join(spec.keys) or "none: its parameters come from " + _reads(spec)
            raise ConfigError(f"controller.{key} does not apply to controller.type = "
                              f"{name!r} ({where}; {name!r} keys: {mine})")
    for key, (bound, _doc) in spec.keys.items():
        v = given.get(key, defaults[key])
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"controller.{key}: expected a number, got {v!r} "
                              f"({type(v).__name__})")
        v = float(v)
        if not math.isfinite(v):
            raise ConfigError(f"controller.{key} must be finite, got {v!r}")
        if not _BOUNDS[bound](v):
            raise ConfigError(f"controller.{key} must be {bound}, got {v!r}")
        out[key] = v
    if sim is not None and not spec.paper_choices:
        for k in ("mode", "derivatives"):
            d = getattr(SimOptions, k)
            if sim.get(k, d) != d:
                raise ConfigError(f"sim.{k} = {sim[k]!r} applies to the paper's controllers "
                                  f"only, not to controller.type = {name!r}")
    return out


def build_controller(section: dict, mode: str = SimOptions.mode,
                     derivatives: str = SimOptions.derivatives) -> Controller:
    """The controller of a validated ``[controller]`` section (see
    :func:`check_controller_section`): the registered one, wrapped in
    :class:`auvjax.Configured` when a key differs from its default. ``mode``,
    ``derivatives``: the ``[sim]`` choices, for the paper's controllers."""
    spec = controller_spec(section.get("type", DEFAULT_CONTROLLER))
    controller = spec.make(mode, derivatives)
    defaults = spec.defaults()
    changed = tuple((k, float(section[k])) for k in spec.keys
                    if k in section and float(section[k]) != defaults[k])
    return Configured(controller, changed) if changed else controller


def describe_controller(name: str) -> str:
    """Several lines: the controller's summary, its ``[controller]`` keys with defaults
    and documentation, and the sections it also reads (``auvjax controllers --show``)."""
    spec = controller_spec(name)
    lines = [f"{name}: {spec.summary}", "", "[controller]", f'  type = "{name}"']
    for key, v in spec.defaults().items():
        bound, doc = spec.keys[key]
        lines.append(f"  {key} = {v!r}  # {doc}{', ' + bound if bound else ''}")
    lines += ["", f"also reads: {_reads(spec)}"]
    if spec.paper_choices:
        lines.append("static choices: sim.mode (transition|switch|under|full), "
                     "sim.derivatives (analytic|autodiff)")
    return "\n".join(lines)


def describe_controllers() -> str:
    """One block per controller: name, summary and its keys with defaults."""
    blocks = []
    for name, spec in CONTROLLERS.items():
        keys = ", ".join(f"{k}={v:g}" for k, v in spec.defaults().items())
        blocks.append(f"{name}\n  {spec.summary}\n  [controller] keys: "
                      f"{keys or '(none)'}\n  also reads: {_reads(spec)}")
    return "\n\n".join(blocks)
