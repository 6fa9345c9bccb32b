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

import inspect
import math
from typing import Any, Callable, NamedTuple

from .._errors import ConfigError
from .._options import SimOptions
from .base import Controller
from .configured import Configured
from .ilos_pid import ILOSPIDController, ILOSPIDParams
from .paper import PaperController
from .paper_current import PaperCurrentController, PaperCurrentParams

__all__ = ["ControllerSpec", "CONTROLLERS", "DEFAULT_CONTROLLER", "controller_names",
           "controller_spec", "controller_keys", "check_controller_section",
           "build_controller", "describe_controller", "describe_controllers"]

#: The controller of a configuration without ``[controller] type``.
DEFAULT_CONTROLLER = "paper"


class ControllerSpec(NamedTuple):
    """One controller of the registry.

    Attributes:
        name: its ``[controller] type``.
        summary: one line for listings.
        make: ``make(mode, derivatives) -> Controller``, given the ``[sim]`` choices of
            :attr:`choices` (the others are at their defaults).
        params: the parameter NamedTuple class whose float fields with a default are
            the ``[controller]`` keys (None: no keys).
        reads: the other config sections its parameters come from (its model of the
            vehicle, gains, references); their fields are not ``[controller]`` keys.
        choices: the ``[sim]`` static choices that apply to it (``mode``,
            ``derivatives``); another one at a non-default value is refused.
        exclude: float fields of ``params`` that come from the scenario (e.g. ``u_d``
            from ``[reference]``), not ``[controller]`` keys.

    The documentation of a key is the line of its field in the ``Attributes:`` section
    of the params class docstring (the one place it is written).
    """

    name: str
    summary: str
    make: Callable[[str, str], Controller]
    params: Any
    reads: tuple
    choices: tuple = ()
    exclude: tuple = ()

    @property
    def keys(self) -> dict:
        """``{key: doc}`` of this controller's ``[controller]`` keys, in field order."""
        if self.params is None:
            return {}
        d, docs = self.params._field_defaults, _attribute_docs(self.params)
        return {k: docs.get(k) or f"see {self.params.__name__}"
                for k in self.params._fields
                if isinstance(d.get(k), (int, float)) and not isinstance(d.get(k), bool)
                and k not in self.exclude}

    def defaults(self) -> dict:
        """``{key: default}`` of this controller's ``[controller]`` keys."""
        d = self.params._field_defaults if self.params is not None else {}
        return {k: float(d[k]) for k in self.keys}


def _attribute_docs(cls) -> dict:
    """``{field: one line}`` from the ``Attributes:`` section of a Google-style
    docstring (``name: text`` or ``a, b: text``, continuation lines indented deeper)."""
    lines = inspect.cleandoc(cls.__doc__ or "").splitlines()
    out, cur, indent, inside = {}, None, None, False
    for line in lines:
        if line.strip() == "Attributes:":
            inside = True
            continue
        if not inside:
            continue
        if not line.strip():
            cur = None
            continue
        ind = len(line) - len(line.lstrip())
        if ind == 0:  # the section ended
            break
        head, sep, rest = line.strip().partition(": ")
        names = [n.strip().strip("`") for n in head.split(",")]
        if sep and (indent is None or ind <= indent) and all(n.isidentifier() for n in names):
            indent, cur = ind, names
            for n in names:
                out[n] = rest.strip()
        elif cur is not None:
            for n in cur:
                out[n] += " " + line.strip()
    return out


_PAPER_READS = ("vehicle", "gains", "transition", "reference")

CONTROLLERS: dict[str, ControllerSpec] = {
    "paper": ControllerSpec(
        name="paper",
        summary="Xiang, Lapierre & Jouvencel (2015): LOS + Lyapunov/backstepping laws, "
        "smooth fully- to under-actuated transition (29)-(31); no current in its model",
        make=lambda mode, derivatives: PaperController(mode=mode, derivatives=derivatives),
        params=None, reads=_PAPER_READS, choices=("mode", "derivatives")),
    "paper-current": ControllerSpec(
        name="paper-current",
        summary="the paper's law with an estimate of an unknown current (velocity over "
        "ground measured, I&I current estimator as controller state); gains from [gains]",
        make=lambda mode, derivatives: PaperCurrentController(mode=mode),
        params=PaperCurrentParams, reads=_PAPER_READS, choices=("mode",)),
    "ilos-pid": ControllerSpec(
        name="ilos-pid",
        summary="the standard baseline: integral LOS guidance (Borhaug, Pavlov & "
        "Pettersen 2008), PID heading autopilot with a reference model (Fossen 2021), "
        "PI surge speed; under-actuated (tau_v = 0)",
        make=lambda mode, derivatives: ILOSPIDController(),
        params=ILOSPIDParams, reads=("vehicle", "reference"),
        exclude=("u_d",)),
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
    for spec in CONTROLLERS.values():
        defaults = spec.defaults()
        for key, doc in spec.keys.items():
            if key not in out:
                out[key] = (defaults[key], "float", f"{'/'.join(_owners(key))}: {doc}")
    return out


def check_controller_section(given: dict, sim: dict | None = None) -> dict:
    """Validate the ``[controller]`` keys a user gave; return the full section of the
    chosen type: ``{"type": name, key: value, ...}`` (defaults filled).

    ``ConfigError`` naming the key for an unknown type, a key that belongs to another
    controller (or none), a value that is not a finite number, and, with ``sim`` (the
    validated ``[sim]`` section), a non-default ``sim.mode`` / ``sim.derivatives`` next
    to a controller they do not apply to. The bounds of the values (a negative gain)
    are the controller's own :meth:`auvjax.Controller.check`, which
    :func:`auvjax.load_config` calls on the built controller.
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
    for key in spec.keys:
        v = given.get(key, defaults[key])
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"controller.{key}: expected a number, got {v!r} "
                              f"({type(v).__name__})")
        v = float(v)
        if not math.isfinite(v):
            raise ConfigError(f"controller.{key} must be finite, got {v!r}")
        out[key] = v
    for k in ("mode", "derivatives"):
        d = getattr(SimOptions, k)
        if sim is not None and k not in spec.choices and sim.get(k, d) != d:
            users = [n for n, s_ in CONTROLLERS.items() if k in s_.choices]
            raise ConfigError(f"sim.{k} = {sim[k]!r} does not apply to controller.type = "
                              f"{name!r} (only to {', '.join(users)})")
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
    keys = spec.keys
    for key, v in spec.defaults().items():
        lines.append(f"  {key} = {v!r}  # {keys[key]}")
    lines += ["", f"also reads: {_reads(spec)}"]
    if spec.choices:
        lines.append("static choices: " + ", ".join(f"sim.{c}" for c in spec.choices))
    return "\n".join(lines)


def describe_controllers() -> str:
    """One block per controller: name, summary and its keys with defaults."""
    blocks = []
    for name, spec in CONTROLLERS.items():
        keys = ", ".join(f"{k}={v:g}" for k, v in spec.defaults().items())
        blocks.append(f"{name}\n  {spec.summary}\n  [controller] keys: "
                      f"{keys or '(none)'}\n  also reads: {_reads(spec)}")
    return "\n\n".join(blocks)
