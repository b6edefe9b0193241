"""Ctrl-C inside native solvers: a stop, never a result.

bonmin installs its own SIGINT handler when it starts and never gives it back,
so the Python interpreter stops seeing Ctrl-C; CasADi's IPOPT callback turns
Ctrl-C into the status ``User_Requested_Stop``. Either way the solver returns
normally with an interrupt status. :func:`native_solve` restores Python's
handler after the call, and :func:`raise_if_interrupted` turns the status into
:class:`~sensorplan.models.errors.SolverInterrupted` (a ``KeyboardInterrupt``).
"""
from __future__ import annotations

import contextlib
import signal
import threading

from sensorplan.models.errors import INTERRUPT_STATUSES, SolverInterrupted


@contextlib.contextmanager
def native_solve():
    """Run a native solver call; afterwards Python's own SIGINT handler is installed again."""
    in_main = threading.current_thread() is threading.main_thread()
    saved = signal.getsignal(signal.SIGINT) if in_main else None
    try:
        yield
    finally:
        if in_main and saved is not None:
            signal.signal(signal.SIGINT, saved)


def raise_if_interrupted(solver: str, status) -> None:
    """Raise :class:`SolverInterrupted` when ``status`` says the solver was interrupted."""
    if str(status) in INTERRUPT_STATUSES:
        raise SolverInterrupted(solver, str(status))
