"""TOML configuration: one validated boundary between files/CLI and the pytrees.

A config is a TOML document of sections; every key has a default, a type and a line
of documentation in :data:`auvjax.SCHEMA`. :func:`load_config` merges defaults, TOML
files (in order) and ``section.key=value`` overrides, validates every value, and builds
the :class:`auvjax.Scenario`, the :class:`auvjax.SimOptions`, the controller and its
parameters (:mod:`auvjax.config.build`). Errors are :class:`auvjax.ConfigError` (a ``ValueError``)
with a one-line message naming the field.
"""

from __future__ import annotations

import dataclasses
import tomllib
from typing import Any, Iterable

from .._errors import ConfigError
from .._checks import check_seed, check_value
from .build import build_controller, build_scenario, navigation_from_sections
from .registry import CONTROLLERS, check_controller_section
from .scenarios import scenario_file
from .schema import PATH_KEYS, SCHEMA, toml_value

__all__ = ["Config", "load_config", "parse_override", "to_toml", "applicable_sections",
           "resolved_sections"]


@dataclasses.dataclass(frozen=True)
class Config:
    """A validated configuration.

    Attributes:
        sections: every section as a plain dict of validated values (defaults filled).
        scenario: the :class:`auvjax.Scenario` it describes (the world).
        sim: the :class:`auvjax.SimOptions` it describes.
        controller: the :class:`auvjax.Controller` of ``[controller] type`` (with the
            ``[sim]`` choices that apply to it).
        params: that controller's parameter pytree (``[gains]``, ``[transition]``,
            ``[reference]``, ``[controller]``, ..., the scenario's vehicle as its model).
        given: the ``"section.key"`` names set by the scenario, the files, ``doc`` or the
            overrides (the others hold their defaults).
    """

    sections: dict
    scenario: Any
    sim: Any
    controller: Any
    params: Any
    given: frozenset = frozenset()

    def __getitem__(self, section):
        return self.sections[section]


def parse_override(text: str):
    """Parse ``section.key=value``; the value is read as TOML (bare words as strings)."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError(f"--set expects section.key=value, got {text!r}")
    lhs, raw = text.split("=", 1)
    section, key = lhs.strip().split(".", 1)
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return section, key, value


def _read_toml(path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ConfigError(f"cannot read config file {str(path)!r}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {str(path)!r} is not UTF-8 text: byte "
                          f"{exc.object[exc.start:exc.start + 1]!r} at offset {exc.start}") from None


def _merge(target: dict, doc: dict, origin: str):
    for section, table in doc.items():
        if section not in SCHEMA:
            raise ConfigError(
                f"{origin}: unknown section [{section}]; valid sections: {', '.join(SCHEMA)}"
            )
        if not isinstance(table, dict):
            raise ConfigError(f"{origin}: [{section}] must be a table, got {table!r}")
        for key, value in table.items():
            if key not in SCHEMA[section]:
                raise ConfigError(
                    f"{origin}: unknown key {section}.{key}; valid keys of [{section}]: "
                    f"{', '.join(SCHEMA[section])}"
                )
            target.setdefault(section, {})[key] = value


def peek_value(section: str, key: str, files: Iterable = (), overrides: Iterable[str] = (),
               scenario: str | None = None):
    """The raw value of ``section.key`` in the layers :func:`load_config` would read
    (scenario, files, overrides; ``None`` if none sets it), from the TOML alone: nothing
    is built, so JAX is not started (``sim.cpu_devices`` must be known before it is)."""
    value = None
    layers = ([scenario_file(scenario)] if scenario and str(scenario).strip() else [])
    for f in [*layers, *files]:
        value = _read_toml(f).get(section, {}).get(key, value)
    for text in overrides:
        sec, k, v = parse_override(text)
        if (sec, k) == (section, key):
            value = v
    return value


def load_config(files: Iterable = (), overrides: Iterable[str] = (), doc: dict | None = None,
                scenario: str | None = None) -> Config:
    """Build a validated :class:`Config`.

    Args:
        scenario: the name of a shipped scenario (:func:`auvjax.list_scenarios`), read
            before the files.
        files: TOML files, applied in order (later ones win).
        overrides: ``section.key=value`` strings, applied last.
        doc: an extra already-parsed TOML mapping, applied after the files.
    """
    given: dict = {}
    if scenario is not None and not str(scenario).strip():
        raise ConfigError(f"--scenario {scenario!r} is empty; give a name (see `auvjax "
                          "scenarios`)")
    if scenario:
        files = [scenario_file(scenario)] + list(files)
    for f in files:
        _merge(given, _read_toml(f), str(f))
    if doc:
        _merge(given, doc, "config")
    for text in overrides:
        section, key, value = parse_override(text)
        _merge(given, {section: {key: value}}, "--set")

    sections = {}
    for section, keys in SCHEMA.items():
        if section == "controller":  # the keys of the chosen type only
            continue
        vals = {}
        for key, (default, kind, _doc) in keys.items():
            raw = given.get(section, {}).get(key, default)
            vals[key] = check_value(section, key, raw, kind)
        sections[section] = vals
    ptype = sections["path"]["type"]
    stray = set(given.get("path", {})) - PATH_KEYS[ptype] - {"type", "abs_eps"}
    if stray:
        raise ConfigError(
            f"path.{sorted(stray)[0]} does not apply to path.type = {ptype!r} (its keys: "
            f"{', '.join(sorted(PATH_KEYS[ptype]))})"
        )
    sections["controller"] = check_controller_section(given.get("controller", {}),
                                                      sections["sim"])
    sections = {k: sections[k] for k in SCHEMA}  # the schema's order
    if not sections["sim"]["cpu_devices"] >= 0:
        raise ConfigError(f"sim.cpu_devices must be >= 0 (0: one per core), got "
                          f"{sections['sim']['cpu_devices']!r}")
    for section, table in sections.items():  # seeds: checked whichever command runs
        if "seed" in table:
            check_seed(f"{section}.seed", table["seed"])
    scenario, sim = build_scenario(sections)
    # the controller's own bounds on its parameters, before anything is traced
    controller, params = build_controller(sections, scenario, sim=sim)
    navigation_from_sections(sections, scenario, sim, check_only=True)  # [sensors], [navigation]
    given_keys = frozenset(f"{sec}.{key}" for sec, table in given.items() for key in table)
    return Config(sections=sections, scenario=scenario, sim=sim, controller=controller,
                  params=params, given=given_keys)


def applicable_sections(sections: dict) -> dict:
    """A copy of ``sections`` without the ``[path]`` keys of the other path types and
    the ``[controller]`` keys of the other controllers, which :func:`load_config`
    rejects: what a resolved config file should hold."""
    out = {k: dict(v) for k, v in sections.items()}
    ctl = out.get("controller")
    if ctl is not None and ctl.get("type") in CONTROLLERS:
        mine = CONTROLLERS[ctl["type"]].own_keys
        out["controller"] = {k: v for k, v in ctl.items() if k == "type" or k in mine}
    path = out.get("path")
    if path is not None and path.get("type") in PATH_KEYS:
        other = set().union(*PATH_KEYS.values()) - PATH_KEYS[path["type"]]
        out["path"] = {k: v for k, v in path.items() if k not in other}
    return out


def resolved_sections(cfg: Config, updates: dict | None = None) -> dict:
    """``cfg.sections`` with ``updates`` (``{"section.key": value}``: what a command's
    flags chose, e.g. ``--n``, ``--seed``, ``--precision``) folded in: what the
    command's ``config.toml`` holds, so that ``--config DIR/config.toml`` alone redoes
    the run. A key outside :data:`auvjax.SCHEMA` is a bug (``KeyError``)."""
    out = {k: dict(v) for k, v in cfg.sections.items()}
    for name, value in (updates or {}).items():
        section, key = name.split(".", 1)
        if section != "controller" and key not in SCHEMA[section]:
            raise KeyError(name)
        out[section][key] = value
    return out


def to_toml(sections: dict) -> str:
    """Write ``{section: {key: value}}`` as TOML that :func:`load_config` reads back
    (inapplicable ``[path]`` keys are left out, see :func:`applicable_sections`)."""
    sections = applicable_sections(sections)
    out = []
    for section, table in sections.items():
        out.append(f"[{section}]")
        out += [f"{k} = {toml_value(v)}" for k, v in table.items()]
        out.append("")
    return "\n".join(out)
