"""The ``auvjax`` command line: a thin layer over the Python API.

Each subcommand lives in its own module ``auvjax/cli/<name>.py`` exposing
``register(subparsers)``, which adds its parser and sets ``func(args) -> int``; the
work itself is done by the public Python API.
User mistakes (``ValueError``, including :class:`auvjax.ConfigError`) print one line
``auvjax: error: ...`` and exit with status 2, without a traceback; the paths the user
names (``--out``, ``--from``, ``--config``) are checked first and their ``OSError`` or
decoding error becomes such a line naming the path (:mod:`auvjax._userpaths`). A
failure of the machine during the work (out of memory, a full disk, a permission
lost) prints one line and exits 3 (:func:`environment_failure`); any other exception
is a bug: its traceback, then one line, exit 3 -- so 1 only ever means that a run
diverged. Ctrl-C exits 130 and SIGTERM 143, after the command has checkpointed, with
one line saying what was saved (:mod:`auvjax._signals`).
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import re
import sys
import textwrap
import traceback

from ..batch.devices import default_cpu_devices, set_cpu_devices
from ._cache import CACHE_HELP, enable_compile_cache
from ..config.io import load_config, peek_value
from .._outlock import LOCK_NAME, out_lock
from .._userpaths import prepare_out_dir
from .._signals import (EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_TERMINATED, check_interrupt,
                        interrupt_message, interrupt_status, sigterm_as_interrupt)

EXIT_HELP = (
    "exit status: 0 done; 1 a simulate run diverged or an identify fit did not converge "
    "(its outputs written); 2 bad input "
    "(one line naming the key or option, nothing run); 3 an internal or environment "
    "failure (out of memory, a full disk, no permission: one line; a bug also prints its "
    "traceback); 130 Ctrl-C and 143 SIGTERM (after checkpointing what can be resumed).")
LIMITS_HELP = (
    f"before any work: a command estimates its memory, disk and time; it refuses what "
    f"exceeds the available memory ($AUVJAX_MEMORY_LIMIT, e.g. 8G, instead) or the free "
    f"disk, and asks for --yes for more than half the memory or more than a day "
    f"($AUVJAX_TIME_LIMIT seconds instead). One command writes an --out directory at a "
    f"time ({LOCK_NAME} in it); --force clears the lock a killed command left.")

COMMANDS = ("simulate", "montecarlo", "tune", "compare", "scenarios", "controllers", "animate",
            "manoeuvre", "identify")


def add_config_args(parser: argparse.ArgumentParser, scenario: bool = True) -> None:
    """The options shared by commands that read a configuration."""
    if scenario:
        parser.add_argument("--scenario", metavar="NAME",
                            help="start from a named scenario (see `auvjax scenarios`)")
    parser.add_argument("--config", metavar="FILE.toml", action="append", default=[],
                        help="TOML config file (repeatable; later files win)")
    parser.add_argument("--set", metavar="SECTION.KEY=VALUE", action="append", default=[],
                        dest="overrides", help="override one key, e.g. --set gains.k_u=0.5")


def plain_text(doc: str) -> str:
    """A docstring as ``--help`` text: reStructuredText roles (``:func:`auvjax.x```)
    and literals (````x````) become their plain words."""
    doc = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", doc)
    return re.sub(r"``([^`]+?)``", r"\1", doc)


def add_force_arg(parser: argparse.ArgumentParser) -> None:
    """``--force``: take over an output directory whose lock a dead command left."""
    parser.add_argument("--force", action="store_true",
                        help=f"clear a stale lock DIR/{LOCK_NAME} left by a command that is "
                        "no longer running (see `auvjax --help`)")


def add_yes_arg(parser: argparse.ArgumentParser) -> None:
    """``--yes``: start a job estimated at more than a day (:mod:`auvjax.jobs._cost`)."""
    parser.add_argument("--yes", action="store_true",
                        help="start even if the job is estimated at more than a day of "
                        "computing (it is refused otherwise)")


def locked_out(args, hold: bool = True):
    """The lock of ``--out`` for the command's duration (:mod:`auvjax._outlock`): one
    writer per directory; ``hold=False`` in processes other than 0."""
    created = not os.path.isdir(args.out)
    prepare_out_dir(args.out)  # a bad --out: one line, before the lock and any work
    return out_lock(args.out, force=args.force, hold=hold, created=created)


def config_from_args(args):
    """Load the :class:`auvjax.Config` named by ``--scenario``, ``--config``, ``--set``."""
    return load_config(files=args.config, overrides=args.overrides,
                       scenario=getattr(args, "scenario", None))


def add_cpu_devices_arg(p, what: str) -> None:
    """The ``--cpu-devices K`` option of the commands that split a batch over devices."""
    p.add_argument("--cpu-devices", type=int, default=None, metavar="K",
                   help=f"host CPU devices to split {what} over (default "
                        "$AUVJAX_CPU_DEVICES or the number of cores)")


def apply_cpu_devices(args) -> None:
    """Ask JAX for the host devices (before it starts): ``--cpu-devices``, else the
    configuration's ``sim.cpu_devices`` (read from its TOML layers alone, which starts
    nothing), else :func:`auvjax.batch.default_cpu_devices` (one per core)."""
    k = args.cpu_devices
    if k is None:
        v = peek_value("sim", "cpu_devices", args.config, args.overrides,
                       getattr(args, "scenario", None))
        if isinstance(v, int) and not isinstance(v, bool) and v > 0:
            k = v  # another value: refused by load_config, naming the key
    if k is None:
        k = default_cpu_devices()
    if k < 1:
        raise ValueError(f"--cpu-devices must be >= 1, got {k}")
    set_cpu_devices(k)


class _Parser(argparse.ArgumentParser):
    """argparse's parser with its mistakes in one line, like the project's own: a bad
    option, value or choice prints ``PROG: error: MESSAGE (see PROG --help)`` and exits
    with status 2 (argparse would print the whole usage block first). The subcommands'
    parsers are of this class too (``add_subparsers`` uses the parent's class)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="auvjax",
        description="Differentiable AUV path-following simulator and gain tuner "
        "(Xiang, Lapierre & Jouvencel 2015).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"auvjax.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"auvjax.cli.{name}":
                raise
            continue
        mod.register(sub)
    return parser


def main(argv=None) -> int:
    import jax

    # Every array in auvjax is cast to the run's precision explicitly, so enabling
    # 64-bit mode only makes float64 available; float32 runs stay float32.
    jax.config.update("jax_enable_x64", True)
    parser = build_parser()
    parser.epilog = "\n\n".join(textwrap.fill(t, 79)
                                  for t in (EXIT_HELP, LIMITS_HELP, CACHE_HELP))
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    args = parser.parse_args(argv)
    try:
        enable_compile_cache()  # before the first compilation (see auvjax/cli/_cache.py)
        with sigterm_as_interrupt():  # SIGTERM stops the command as Ctrl-C does
            status = int(args.func(args) or 0)
            check_interrupt()  # a Ctrl-C that a callback discarded is still honoured
            return status
    except ValueError as exc:
        print(f"auvjax: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(interrupt_message(exc), file=sys.stderr)
        return interrupt_status(exc)
    except Exception as exc:  # noqa: BLE001 - sorted below; a bug keeps its traceback
        line = environment_failure(exc)
        if line is None:
            traceback.print_exc()
            line = "internal error (a bug: the traceback above says where)"
        print(f"auvjax: error: {line}", file=sys.stderr)
        return EXIT_FAILURE


def run() -> None:
    """The ``auvjax`` program (``python -m auvjax``, the console script): :func:`main`,
    then exit with its status. After Ctrl-C or SIGTERM the process ends at once
    (``os._exit``, its outputs and lock already dealt with): an interrupt that lands in
    XLA's compilation can leave JAX's runtime in a state that crashes the interpreter's
    finalisation (a segmentation fault, status 139, instead of 130)."""
    status = main()
    if status in (EXIT_INTERRUPTED, EXIT_TERMINATED):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)


#: ``errno`` values of an ``OSError`` that the machine, not the program, caused.
_ENVIRONMENT_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EROFS,
                       errno.EIO, errno.EMFILE, errno.ENFILE, errno.ENOMEM}


def environment_failure(exc: BaseException):
    """One line for a failure of the machine (out of memory, a full disk, no
    permission, ...), or ``None`` for anything else (a bug, which keeps its traceback).
    Outputs are written atomically (:mod:`auvjax.outputs`): none is left half-written."""
    if isinstance(exc, MemoryError) or (isinstance(exc, RuntimeError)
                                        and "RESOURCE_EXHAUSTED" in str(exc)):
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "MemoryError"
        return (f"out of memory ({first[:160]}); ask for less: a shorter sim.horizon, a "
                "larger sim.dt or sim.save_every, a smaller --n or --chunk")
    if isinstance(exc, OSError) and exc.errno in _ENVIRONMENT_ERRNOS:
        where = f": {exc.filename}" if exc.filename else ""
        return f"{exc.strerror or exc}{where} (no output file is left half-written)"
    return None


if __name__ == "__main__":  # pragma: no cover
    run()
