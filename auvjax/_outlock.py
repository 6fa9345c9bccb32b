"""One writer per output directory: a lock file in ``--out``.

A command that writes a directory (``simulate``, ``montecarlo``, ``compare``, ``tune``,
``identify``) first creates ``DIR/.auvjax.lock`` with ``O_CREAT | O_EXCL`` (atomic: of
two commands started together exactly one succeeds), holding the process id, the host
and the command, and removes it when the command ends, however it ends (done, bad
input, Ctrl-C, an exception). A second command on the same directory is refused with
one line naming the holder. A lock whose process is gone (killed with SIGKILL, a
crashed machine) is *stale*: on the same host it is recognised (no such process) and
reported, and ``--force`` clears it; a lock from another host cannot be checked from
here and also needs ``--force``. In a ``jax.distributed`` run only process 0 (the one
that writes) holds the lock.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from pathlib import Path

from ._errors import ConfigError

__all__ = ["LOCK_NAME", "out_lock"]

#: The lock file's name in the output directory.
LOCK_NAME = ".auvjax.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _holder(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _acquire(path: Path, force: bool, option: str) -> None:
    me = {"pid": os.getpid(), "host": socket.gethostname(),
          "command": " ".join(["auvjax", *sys.argv[1:]])[:200],
          "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            h = _holder(path)
            pid, host = h.get("pid"), h.get("host")
            here = host == me["host"]
            stale = here and isinstance(pid, int) and not _alive(pid)
            if force:
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()
                continue
            who = f"process {pid} on {host}" if pid else "an unreadable lock"
            what = f" ({h['command']!r}, since {h.get('since')})" if h.get("command") else ""
            if stale:
                raise ConfigError(f"{option} {str(path.parent)!r}: stale lock {path.name} of "
                                  f"{who}{what}, which is no longer running; pass --force to "
                                  "clear it") from None
            raise ConfigError(f"{option} {str(path.parent)!r} is in use by {who}{what}"
                              + ("" if here else " (another host: cannot check it from here)")
                              + f"; wait for it, choose another {option}, or pass --force if "
                              "it is dead") from None
        with os.fdopen(fd, "w") as fh:
            json.dump(me, fh)
        return
    raise ConfigError(f"{option} {str(path.parent)!r}: could not take the lock {path.name}")


@contextlib.contextmanager
def out_lock(directory, *, force: bool = False, option: str = "--out", hold: bool = True,
             created: bool = False):
    """Hold ``directory/.auvjax.lock`` while the body runs (see the module docstring);
    :class:`auvjax.ConfigError` naming ``option`` and the holder if another command
    holds it. ``hold=False`` (a process other than 0 of a multi-process run) takes
    nothing. ``created``: the directory was made for this command; it is removed again
    if nothing was written into it (a command refused for bad input leaves no trace)."""
    if not hold:
        yield
        return
    path = Path(directory) / LOCK_NAME
    _acquire(path, force, option)
    try:
        yield
    finally:
        if _holder(path).get("pid") == os.getpid():
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
        if created:
            with contextlib.suppress(OSError):  # not empty: the command wrote there
                os.rmdir(directory)
