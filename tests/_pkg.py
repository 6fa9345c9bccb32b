"""The ``auvjax`` this test session imported, for the subprocesses the tests start.

CI (``.ci/run``) installs the package into a fresh virtual environment and runs the
tests against that install; a subprocess must import the same package as this
process (never the checkout around the tests), so it gets ``PYTHONPATH`` = the
directory that holds the imported ``auvjax`` (and ``tuning``): site-packages in CI,
the checkout with an editable install.
"""

from __future__ import annotations

import os
from pathlib import Path

import auvjax

__all__ = ["PKG_ROOT", "subprocess_env"]

PKG_ROOT = str(Path(auvjax.__file__).resolve().parents[1])


def subprocess_env(**extra) -> dict:
    """``os.environ`` plus ``extra``, with :data:`PKG_ROOT` first on ``PYTHONPATH``."""
    env = dict(os.environ, **extra)
    env["PYTHONPATH"] = os.pathsep.join(
        [PKG_ROOT] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env
