"""Ctrl-C and SIGTERM: one way to stop a long job cleanly.

A batch scheduler, ``timeout`` or ``kill`` send SIGTERM; a terminal sends SIGINT
(Ctrl-C). Inside :func:`sigterm_as_interrupt` (the command line runs every command in
it) both raise :class:`Interrupted`, a ``KeyboardInterrupt``, where the program is,
so the code that checkpoints on Ctrl-C (``except KeyboardInterrupt``) checkpoints on
SIGTERM too. A second signal while that runs is ignored; SIGKILL cannot be caught,
and loses what was not yet checkpointed.

A signal that lands while Python runs a callback whose exceptions are discarded
(JAX's garbage-collection callback during a compilation: "Exception ignored in
_xla_gc_callback") would be lost; the handler therefore also records it, and
:func:`check_interrupt`, called by the long loops between steps (the batch's chunks,
the tuner's steps), raises it again, and Python's report of the discarded exception
("Exception ignored in ...", a traceback) is not printed. Ctrl-C is honoured at any
moment, compilation included: at the latest when the compilation returns.

Exit statuses of ``auvjax``: 0 done, 1 a ``simulate`` run diverged (outputs
written), 2 bad input, :data:`EXIT_FAILURE` (3) an internal or environment failure
(out of memory, disk full, no permission), :data:`EXIT_INTERRUPTED` (130 = 128 +
SIGINT) after Ctrl-C and :data:`EXIT_TERMINATED` (143 = 128 + SIGTERM) after SIGTERM,
the shell's conventions.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

__all__ = ["EXIT_FAILURE", "EXIT_INTERRUPTED", "EXIT_TERMINATED", "Interrupted",
           "sigterm_as_interrupt", "check_interrupt", "interrupt_status", "interrupt_message",
           "note_saved"]

#: Exit status of an internal or environment failure (out of memory, disk full, ...).
EXIT_FAILURE = 3

#: Exit status after Ctrl-C (SIGINT): 128 + 2.
EXIT_INTERRUPTED = 128 + int(signal.SIGINT)
#: Exit status after SIGTERM: 128 + 15.
EXIT_TERMINATED = 128 + int(signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """A stop requested by a signal (``signum``), raised like Ctrl-C's
    ``KeyboardInterrupt``."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


#: Signals received and not yet handled (see the module docstring).
_PENDING: list = []


def _raise(signum, _frame):
    signal.signal(signum, signal.SIG_IGN)  # a second one while checkpointing is ignored
    _PENDING.append(int(signum))
    raise Interrupted(signum)


def check_interrupt() -> None:
    """Raise the :class:`Interrupted` of a signal whose exception was discarded (see
    the module docstring); nothing if none is pending."""
    if _PENDING:
        raise Interrupted(_PENDING[0])


@contextlib.contextmanager
def sigterm_as_interrupt():
    """While active, SIGTERM and SIGINT raise :class:`Interrupted` (and are recorded for
    :func:`check_interrupt`); main thread only, elsewhere a no-op. The previous
    handlers are restored and the record cleared on exit."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise) for s in (signal.SIGTERM, signal.SIGINT)}
    old_hook = sys.unraisablehook

    def hook(info):  # a recorded interrupt, discarded by a callback: no report
        if not isinstance(info.exc_value, Interrupted):
            old_hook(info)

    sys.unraisablehook = hook
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        sys.unraisablehook = old_hook
        _PENDING.clear()


def note_saved(exc: BaseException, text: str) -> None:
    """Attach what was saved (e.g. ``"checkpoint in DIR (continue with --resume)"``)
    to an interrupt, for :func:`interrupt_message`."""
    exc.auvjax_saved = text


def interrupt_status(exc: KeyboardInterrupt) -> int:
    """:data:`EXIT_TERMINATED` for SIGTERM, else :data:`EXIT_INTERRUPTED`."""
    return 128 + getattr(exc, "signum", int(signal.SIGINT))


def interrupt_message(exc: KeyboardInterrupt) -> str:
    """The one line printed on an interrupt: the signal and what was saved."""
    signum = getattr(exc, "signum", int(signal.SIGINT))
    what = "terminated (SIGTERM)" if signum == signal.SIGTERM else "interrupted"
    if signum not in (signal.SIGTERM, signal.SIGINT):
        what = f"stopped by {signal.Signals(signum).name}"
    saved = getattr(exc, "auvjax_saved", None)
    return f"auvjax: {what}" + (f"; {saved}" if saved else "")
