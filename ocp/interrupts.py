"""Ctrl-C inside native solvers: a stop, never a result.

Native solvers do not let Ctrl-C through. bonmin installs its own SIGINT
handler when it starts (and never gives it back) and answers ``USER_INTERRUPT``;
CasADi's IPOPT interface catches the ``KeyboardInterrupt`` raised inside its
callbacks, logs it, and carries on (an evaluation error to IPOPT, which then
takes other steps) or stops with ``User_Requested_Stop``. Either way the call
returns normally, with numbers that are not the uninterrupted solution.

:func:`native_solve` wraps the call: Ctrl-C during it is remembered, and the
call then raises :class:`~sensorplan.models.errors.SolverInterrupted` (a
``KeyboardInterrupt``) instead of returning; Python's own handler is
installed again afterwards. :func:`raise_if_interrupted` turns an interrupt
status into the same stop.
"""
from __future__ import annotations

import contextlib
import signal
import sys
import threading

from sensorplan.models.errors import INTERRUPT_STATUSES, SolverInterrupted


@contextlib.contextmanager
def native_solve(solver: str = "solver"):
    """Run a native solver call; Ctrl-C during it raises SolverInterrupted once it returns."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signals reach the main thread only (Dask runs tasks in worker threads)
        return
    previous = signal.getsignal(signal.SIGINT)
    caught = []

    def remember(signum, frame):
        caught.append(signum)
        raise KeyboardInterrupt  # lets CasADi stop IPOPT early where it can; the result is dropped anyway

    if previous is signal.default_int_handler:  # a process started with Ctrl-C ignored keeps ignoring it
        signal.signal(signal.SIGINT, remember)
    errors = _WithoutInterruptWarnings(sys.stderr)
    try:
        with contextlib.redirect_stderr(errors):
            yield
    except KeyboardInterrupt:
        raise SolverInterrupted(solver, "Ctrl-C") from None
    finally:
        errors.flush()
        if previous is not None:
            signal.signal(signal.SIGINT, previous)  # also undoes bonmin's handler
    if caught:
        raise SolverInterrupted(solver, "Ctrl-C")


class _WithoutInterruptWarnings:
    """``sys.stderr`` less CasADi's ``WARNING("KeyboardInterruptException")`` lines (the stop is reported
    once, by the caller); CasADi writes a line in pieces, so whole lines are passed on."""

    def __init__(self, stream):
        self._stream = stream
        self._line = ""

    def write(self, text: str) -> int:
        self._line += text
        *lines, self._line = self._line.split("\n")
        for line in lines:
            if "KeyboardInterruptException" not in line:
                self._stream.write(line + "\n")
        return len(text)

    def flush(self) -> None:
        if self._line and "KeyboardInterruptException" not in self._line:
            self._stream.write(self._line)
        self._line = ""
        self._stream.flush()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def raise_if_interrupted(solver: str, status) -> None:
    """Raise :class:`SolverInterrupted` when ``status`` says the solver was interrupted."""
    if str(status) in INTERRUPT_STATUSES:
        raise SolverInterrupted(solver, str(status))
