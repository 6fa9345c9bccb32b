"""The repository holds code, not history, and the package shows a surface of entry
points: no commit hash in any docstring of ``auvjax/`` or ``tuning/``, modules of at
most 450 lines, and at most 80 top-level names in ``auvjax``. Reads the checkout's
sources (no JAX tracing)."""

import ast
import re
import types
from pathlib import Path

import auvjax

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted(p for pkg in ("auvjax", "tuning") for p in (ROOT / pkg).rglob("*.py"))
#: a 7-to-40-digit hexadecimal word with a letter and a digit: a commit hash
HASH = re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b")


def _docstrings(tree):
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                yield node, doc


def test_the_sources_are_there():
    assert len(SOURCES) > 40 and (ROOT / "auvjax" / "__init__.py") in SOURCES


def test_no_commit_hash_in_docstrings():
    found = [f"{p.relative_to(ROOT)}:{getattr(node, 'lineno', 1)}: {HASH.findall(doc)}"
             for p in SOURCES for node, doc in _docstrings(ast.parse(p.read_text()))
             if HASH.search(doc)]
    assert not found, found


def test_hash_pattern_finds_hashes_not_numbers():
    assert HASH.search("measured at 8b2110a") and HASH.search("5470c1f4e")
    assert not HASH.search("1000000 runs, 0.25 m, deadbeefs? no: 1e-12, abcdefg")


def test_modules_are_short():
    long = {str(p.relative_to(ROOT)): n for p in SOURCES
            if (n := len(p.read_text().splitlines())) > 450}
    assert not long, long


def test_public_surface_is_entry_points():
    names = [n for n, v in vars(auvjax).items()
             if not n.startswith("_") and not isinstance(v, types.ModuleType)]
    assert len(names) <= 80, len(names)
    # the entry points a user calls, and the types they see
    for n in ("simulate", "run_batch", "sample_runs", "MonteCarlo", "load_config",
              "PaperController", "PaperParams", "Scenario", "leaf_paths"):
        assert n in names
    # helpers stay in their submodules
    for n in ("cast", "is_writer", "fetch_batch", "pchip", "check_scenario",
              "check_montecarlo", "Configured", "ControlOutput", "BasicTrajectory"):
        assert n not in names
