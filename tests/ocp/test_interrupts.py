"""Ctrl-C inside IPOPT: CasADi catches it and carries on; the call must raise SolverInterrupted instead."""
import os
import signal
import threading
import time

import numpy as np
import pytest

from sensorplan.models.errors import SolverInterrupted
from sensorplan.ocp.interrupts import native_solve, raise_if_interrupted
from sensorplan.ocp.unicycle import solve_min_time


def test_sigint_during_ipopt_raises_solver_interrupted(capfd):
    """A goal 1e20 m away takes IPOPT thousands of iterations; Ctrl-C after 0.5 s stops it, never a result."""
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(SolverInterrupted) as info:
            solve_min_time(np.zeros(3), np.array([1e20, 0.0, 0.0]))
    finally:
        timer.cancel()
    assert time.perf_counter() - start < 15
    assert info.value.solver == "ipopt"
    assert "KeyboardInterruptException" not in capfd.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_interrupt_statuses_are_stops():
    for status in ("USER_INTERRUPT", "User_Requested_Stop"):
        with pytest.raises(SolverInterrupted):
            raise_if_interrupted("bonmin", status)
    raise_if_interrupted("ipopt", "Solve_Succeeded")


def test_ignored_sigint_stays_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with native_solve("ipopt"):
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
