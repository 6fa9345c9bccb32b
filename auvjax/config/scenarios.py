"""Named scenarios: TOML files shipped in ``auvjax/scenarios/``.

Each file is an ordinary config (see :mod:`auvjax.config`) whose first line is a
``# description`` comment, shown by ``auvjax scenarios``. ``--scenario NAME`` loads it
before any ``--config`` file and ``--set`` override.
"""

from __future__ import annotations

from pathlib import Path as _FsPath

__all__ = ["SCENARIO_DIR", "list_scenarios", "scenario_file", "scenario_description"]

#: Directory of the shipped scenario files.
SCENARIO_DIR = _FsPath(__file__).resolve().parents[1] / "scenarios"


def _names() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def scenario_description(path) -> str:
    """The first line of a scenario file without its ``#``, or ``""``."""
    with open(path, encoding="utf-8") as fh:
        first = fh.readline().strip()
    return first[1:].strip() if first.startswith("#") else ""


def list_scenarios() -> list[tuple[str, str]]:
    """``[(name, one-line description)]`` of the shipped scenarios, sorted by name."""
    return [(n, scenario_description(SCENARIO_DIR / f"{n}.toml")) for n in _names()]


def scenario_file(name: str) -> _FsPath:
    """Path of the scenario file ``name``; ``ValueError`` listing the valid names."""
    names = _names()
    if name not in names:
        raise ValueError(f"unknown scenario {name!r}; valid scenarios: {', '.join(names)} "
                         "(see `auvjax scenarios`)")
    return SCENARIO_DIR / f"{name}.toml"
