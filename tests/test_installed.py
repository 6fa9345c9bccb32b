"""The package under test is the installed one, complete.

``.ci/run`` installs the project (not editable) into a fresh virtual environment and
runs ``pytest`` (not ``python -m pytest``, which would put the checkout first on
``sys.path``) with ``AUVJAX_TEST_INSTALLED=1``: then ``auvjax`` and ``tuning`` must
come from the install, not from the checkout around the tests. In every run, the
imported package must hold every subpackage and scenario file of the checkout, so a
wheel missing one fails here.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

import pytest

import auvjax
import tuning

ROOT = Path(__file__).resolve().parents[1]


def _inside(path, root) -> bool:
    return Path(path).resolve().is_relative_to(root.resolve())


@pytest.mark.skipif(os.environ.get("AUVJAX_TEST_INSTALLED") != "1",
                    reason="only under .ci/run (AUVJAX_TEST_INSTALLED=1)")
@pytest.mark.parametrize("module", [auvjax, tuning], ids=["auvjax", "tuning"])
def test_imported_from_the_install_not_the_checkout(module):
    assert not _inside(module.__file__, ROOT), (
        f"{module.__name__} imported from the checkout ({module.__file__}); CI must test "
        "the installed package")


def _subpackages(top: str) -> list[str]:
    base = ROOT / top
    return sorted(".".join(p.parent.relative_to(ROOT).parts)
                  for p in base.rglob("__init__.py"))


@pytest.mark.parametrize("top", ["auvjax", "tuning"])
def test_every_subpackage_is_installed(top):
    names = _subpackages(top)
    assert top in names
    for name in names:
        importlib.import_module(name)


def test_every_scenario_file_is_installed():
    shipped = sorted(p.stem for p in (ROOT / "auvjax" / "scenarios").glob("*.toml"))
    assert shipped
    assert sorted(name for name, _ in auvjax.list_scenarios()) == shipped
    for name in shipped:
        auvjax.load_config(scenario=name)  # the installed file parses and validates


def test_readme_test_command_is_the_ci_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    cmd = "python -m pip install '.[test]' && pytest -q"
    assert cmd in readme and cmd in ci
