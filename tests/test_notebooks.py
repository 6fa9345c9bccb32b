"""Execute every notebook in ``notebooks/`` top to bottom in a real Jupyter kernel.

Each runs at CI size (``AUVJAX_NB_SIZE=ci``; each notebook has one size knob at the
top) with ``nbclient`` and ``ipykernel``; any cell error fails the test. The notebooks
carry their own assertions (closed forms, V2 monotone under the corrected law and
rising under the printed one, the transition's sway force never jumping like the
switch's, ...). They are stored executed at full size, so that a code host shows their
figures, each file at most 1 MB, and their cells must match their sources in
``notebooks/_src`` (``python notebooks/_build.py`` rewrites and executes them).

Deselect with ``-m "not notebooks"`` (each takes 20-80 s on a 2-core machine).
"""

import sys
from pathlib import Path

import pytest
from _pkg import subprocess_env

ROOT = Path(__file__).resolve().parents[1]
NB_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("[0-9][0-9]_*.ipynb"))

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

pytestmark = pytest.mark.notebooks


def test_notebooks_exist_and_match_their_sources():
    names = [p.stem for p in NOTEBOOKS]
    assert names == ["01_paper_reproduction", "02_monte_carlo", "03_gain_tuning",
                     "04_realistic_plant", "05_identify_tune"]
    sys.path.insert(0, str(NB_DIR))
    try:
        import _build
    finally:
        sys.path.remove(str(NB_DIR))
    assert _build.main(["--check"]) == 0, "run python notebooks/_build.py"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_executed(path):
    assert path.stat().st_size <= 1_000_000
    nb = nbformat.read(path, as_version=4)
    assert nb.metadata.get("auvjax", {}).get("executed_size") == "full"
    code = [c for c in nb.cells if c.cell_type == "code"]
    # every cell ran, in order, without an error, and the figures are there
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1))
    outputs = [o for c in code for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, monkeypatch):
    monkeypatch.setenv("AUVJAX_NB_SIZE", "ci")
    monkeypatch.setenv("PYTHONPATH", subprocess_env()["PYTHONPATH"])  # the auvjax under test
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the notebooks use %matplotlib inline
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(NB_DIR)}})
    client.execute()  # raises CellExecutionError on the first failing cell
    # every code cell ran
    assert all(c.execution_count for c in nb.cells if c.cell_type == "code")
