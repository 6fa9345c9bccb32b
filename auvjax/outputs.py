"""Output files written atomically: a reader (or a crash) never sees half a file.

Every file a command writes goes through :func:`atomic_path`: the bytes are written to
a temporary name in the same directory (``.NAME.auvjax-tmp-XXXX.SUFFIX``), flushed to
disk, and renamed onto ``NAME`` with ``os.replace``, which is atomic on POSIX file
systems.
A run interrupted at any instant (Ctrl-C, SIGTERM, a full disk, an exception) leaves
either the previous file or the new one, never a truncated one; the temporary file is
removed on failure.

:func:`save_npz` writes ``.npz`` archives with fixed entry timestamps, so the same
arrays give the same bytes: a run re-done from its saved ``config.toml`` gives a
byte-identical ``runs.npz`` or ``trajectory.npz``.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["atomic_path", "write_text", "write_json", "save_npz", "save_figure"]

#: The timestamp of every ``.npz`` entry (the zip format's earliest date).
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _file_mode() -> int:
    """The mode ``open()`` gives a new file (0o666 less the umask); ``mkstemp``'s 0o600
    would otherwise survive the rename."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


_MODE = _file_mode()


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on a normal exit it is fsynced and
    renamed onto ``path``, on an exception it is removed and ``path`` is untouched."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.auvjax-tmp-",
                               suffix=path.suffix)  # writers that go by the suffix
    os.fchmod(fd, _MODE)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json(path, obj, **kw) -> None:
    """Write ``json.dumps(obj, indent=2, **kw)`` and a newline to ``path`` atomically."""
    write_text(path, json.dumps(obj, indent=2, **kw) + "\n")


def save_npz(path, arrays: dict, compressed: bool = False) -> None:
    """Write ``{name: array}`` as an ``.npz`` archive (``np.load`` reads it; no pickles)
    atomically, with fixed entry timestamps (the same arrays give the same bytes)."""
    method = zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=method, allowZip64=True) as zf:
            for name, a in arrays.items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
                info.compress_type = method
                info.external_attr = 0o644 << 16
                with zf.open(info, "w", force_zip64=True) as fh:
                    np.lib.format.write_array(fh, np.asanyarray(a), allow_pickle=False)


def save_figure(fig, path, **kw) -> None:
    """``fig.savefig(path, **kw)`` atomically (the format from ``path``'s suffix)."""
    path = Path(path)
    kw.setdefault("format", path.suffix.lstrip(".") or None)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kw)
