"""The command line in this process, for the tests: :func:`run_cli` runs ``auvjax ARGV``
with its output captured (the runs share this process's compiled programs)."""

from __future__ import annotations

import contextlib
import io

from auvjax.cli import main

__all__ = ["run_cli"]


def run_cli(argv) -> tuple:
    """``(status, stdout, stderr)`` of ``auvjax argv``."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()
