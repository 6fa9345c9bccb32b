"""Build the notebooks ``notebooks/NN_*.ipynb`` from their percent-format sources, and
store them executed, so that a visitor of the code host sees the figures.

Each source ``notebooks/_src/NN_name.py`` is a plain Python file split into cells by
lines starting with ``# %%``; a cell opened by ``# %% [markdown]`` is Markdown, written
as comment lines (``# `` is stripped). Each notebook is then executed top to bottom in
a Jupyter kernel at full size (``AUVJAX_NB_SIZE=full``: the paper's horizons and batch
sizes), its figures at the inline backend's 72 dpi, and stored with its outputs (each
file at most :data:`MAX_BYTES`). The test suite executes them again at CI size
(tests/test_notebooks.py).

    python notebooks/_build.py                 # (re)write and execute every notebook
    python notebooks/_build.py 02_monte_carlo  # only the notebooks whose name has this
    python notebooks/_build.py --no-execute    # write the cells only (no outputs)
    python notebooks/_build.py --check         # exit 1 if a notebook's cells differ
                                               # from its source (outputs not compared)

The format is the one jupytext calls "percent", so ``jupytext --to notebook`` gives
the same cells if you prefer it; this script needs ``nbformat`` and, to execute,
``nbclient`` and ``ipykernel`` (the ``test`` extra).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent
SRC = HERE / "_src"
#: Largest stored notebook [bytes].
MAX_BYTES = 1_000_000
#: The size a stored notebook is executed at (each notebook's one size knob).
STORED_SIZE = "full"


def cells_of(text: str) -> list:
    """The notebook cells of one percent-format source."""
    cells, kind, lines = [], None, []

    def flush():
        if kind is None:
            return
        body = "\n".join(lines).strip("\n")
        if kind == "markdown":
            body = "\n".join(l[2:] if l.startswith("# ") else l.lstrip("#") for l in
                             body.splitlines())
            cells.append(nbformat.v4.new_markdown_cell(body))
        elif body.strip():
            cells.append(nbformat.v4.new_code_cell(body))

    for line in text.splitlines():
        if line.startswith("# %%"):
            flush()
            kind = "markdown" if "[markdown]" in line else "code"
            lines = []
        elif kind is not None:
            lines.append(line)
    flush()
    return cells


def build(src: Path):
    """The notebook of ``src``, without outputs."""
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    nb.cells = cells_of(src.read_text(encoding="utf-8"))
    for i, c in enumerate(nb.cells):  # stable ids: diffs show only real changes
        c["id"] = f"{src.stem[:2]}-{i:03d}"
    return nb


def cells_key(nb) -> list:
    """What a notebook's cells say, outputs aside: what ``--check`` compares."""
    return [(c.cell_type, c.get("id"), c.source) for c in nb.cells]


def execute(nb, size: str = STORED_SIZE, timeout: int = 7200):
    """Run ``nb`` in a fresh kernel at ``AUVJAX_NB_SIZE=size`` (cells in ``HERE``);
    returns it with its outputs, without the run's timestamps (reviewable diffs)."""
    import nbclient

    env = {"AUVJAX_NB_SIZE": size}
    old = {k: os.environ.get(k) for k in (*env, "MPLBACKEND")}
    os.environ.update(env)
    os.environ.pop("MPLBACKEND", None)  # the notebooks use %matplotlib inline
    try:
        nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                resources={"metadata": {"path": str(HERE)}}).execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    for c in nb.cells:
        c.metadata.pop("execution", None)
    nb.metadata["auvjax"] = {"executed_size": size}
    return nb


def target(src: Path) -> Path:
    return HERE / f"{src.stem}.ipynb"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    check, run = "--check" in argv, "--no-execute" not in argv
    only = [a for a in argv if not a.startswith("--")]
    stale, big = [], []
    for src in sorted(SRC.glob("[0-9][0-9]_*.py")):
        if only and not any(o in src.stem for o in only):
            continue
        out = target(src)
        nb = build(src)
        if check:
            if not out.exists() or cells_key(nbformat.read(out, as_version=4)) != cells_key(nb):
                stale.append(out.name)
            continue
        t0 = time.perf_counter()
        if run:
            nb = execute(nb)
        text = nbformat.writes(nb) + "\n"
        out.write_text(text, encoding="utf-8")
        size = len(text.encode())
        big += [out.name] if size > MAX_BYTES else []
        print(f"wrote {out.relative_to(HERE.parent)} ({size / 1e3:.0f} kB"
              + (f", executed in {time.perf_counter() - t0:.0f} s)" if run else ")"))
    if stale:
        print("out of date (run python notebooks/_build.py): " + ", ".join(stale))
        return 1
    if big:
        print(f"over {MAX_BYTES / 1e6:g} MB: " + ", ".join(big))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
