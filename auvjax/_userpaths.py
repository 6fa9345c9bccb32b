"""The user's paths (``--out``, ``--from``), checked before any long work.

Each helper turns the ``OSError`` of an operation on a path the user named
(``NotADirectoryError``, ``FileExistsError``, ``PermissionError``, ``FileNotFoundError``
under ``/proc``, ...) into a :class:`auvjax.ConfigError` naming the option and the
path, which the command line prints as one line (exit status 2). Only these operations
are wrapped: an ``OSError`` anywhere else is a bug and keeps its traceback.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from ._errors import ConfigError

__all__ = ["prepare_out_dir", "prepare_out_file", "check_source_dir", "read_npz"]


def _why(exc: OSError, path: Path) -> str:
    """What went wrong, in words, with the offending ancestor when it is not ``path``."""
    if isinstance(exc, (FileExistsError, NotADirectoryError)):
        for p in [path, *path.parents]:
            if p.exists() and not p.is_dir():
                return ("exists and is not a directory" if p == path
                        else f"{str(p)!r} is a file, not a directory")
    why = exc.strerror or type(exc).__name__
    bad = exc.filename
    if (bad is not None and os.fspath(bad) != os.fspath(path)
            and ".auvjax-probe-" not in os.fspath(bad)):
        why += f" ({os.fspath(bad)!r})"
    return why


#: The suffixes of the files the commands write (a directory of such a name in
#: ``--out`` is refused before any work).
OUTPUT_SUFFIXES = (".json", ".npz", ".toml", ".png", ".csv", ".gif", ".mp4")


def prepare_out_dir(path, option: str = "--out") -> Path:
    """Create the output directory ``path`` (with its parents) and check that a file can
    be written in it; raises :class:`auvjax.ConfigError` naming ``option`` and ``path``."""
    if not os.fspath(path):
        raise ConfigError(f"{option} is empty; give a directory (e.g. {option} out/run)")
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=p, prefix=".auvjax-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"{option} {str(path)!r}: cannot write there: {_why(exc, p)}") from None
    for entry in os.scandir(p):  # an output's name taken by a directory: the rename would fail
        if entry.name.endswith(OUTPUT_SUFFIXES) and entry.is_dir():
            raise ConfigError(f"{option} {str(path)!r}: {entry.name!r} is a directory where "
                              "an output file goes; remove it or choose another directory")
    return p


def prepare_out_file(path, option: str = "--out", suffix: str | None = None) -> Path:
    """Check that the output file ``path`` (ending in ``suffix`` if given) can be written
    (its directory is created); raises :class:`auvjax.ConfigError` naming ``option``
    and ``path``."""
    p = Path(path)
    if suffix is not None and p.suffix.lower() != suffix:
        raise ConfigError(f"{option} must name a {suffix} file, got {str(path)!r}")
    if p.is_dir():
        raise ConfigError(f"{option} {str(path)!r}: is a directory, expected a file name")
    if p.name in ("", ".", ".."):
        raise ConfigError(f"{option} {str(path)!r}: expected a file name")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=p.parent, prefix=".auvjax-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"{option} {str(path)!r}: cannot write there: "
                          f"{_why(exc, p)}") from None
    return p


def check_source_dir(path, option: str = "--from") -> Path:
    """Check that ``path`` is a readable directory; raises :class:`auvjax.ConfigError`."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{option} {str(path)!r}: no such directory")
    if not p.is_dir():
        raise ConfigError(f"{option} {str(path)!r}: not a directory")
    try:
        os.listdir(p)
    except OSError as exc:
        raise ConfigError(f"{option} {str(path)!r}: cannot read it: {_why(exc, p)}") from None
    return p


def read_npz(path, option: str = "--from") -> dict:
    """All arrays of the ``.npz`` file ``path`` (no pickles), read at once; a file that
    cannot be read or is not such an archive raises :class:`auvjax.ConfigError` naming
    it."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ConfigError(f"{option}: cannot read {str(path)!r}: {why}") from None
    except ValueError:  # not a zip archive: np.load took it for a pickle
        raise ConfigError(f"{option}: {str(path)!r} is not an .npz archive") from None
