"""Typed exceptions shared by every layer of the toolkit.

The command line maps them to exit codes: :class:`InputError` -> 2,
:class:`SolverError` -> 3, :class:`CheckFailed` -> 1, :class:`RowsFailed` -> 4,
:class:`Interrupted` -> 130.
"""

#: Solver statuses that mean "stopped by Ctrl-C" (bonmin, IPOPT, CasADi's own loops):
#: a stop, never a result to store.
INTERRUPT_STATUSES = frozenset({"USER_INTERRUPT", "User_Requested_Stop", "user_requested_stop",
                                "SOLVER_RET_USER_INTERRUPT", "KeyboardInterrupt"})


class SensorplanError(Exception):
    """Base class of the toolkit's own exceptions."""


class InputError(SensorplanError, ValueError):
    """Bad user input. ``field`` names the offending input.

    Parameters
    ----------
    field : str
        Name of the bad field (a CLI option, a config key, an argument name).
    message : str
        What is wrong with it, one line.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")

    def __reduce__(self):
        return type(self), (self.field, self.message)


class SolverError(SensorplanError, RuntimeError):
    """A numerical solver failed; ``status`` is the solver's own status string."""

    def __init__(self, solver: str, status: str, message: str = ""):
        self.solver = solver
        self.status = status
        text = f"{solver} failed with status {status!r}"
        self.detail = message
        super().__init__(f"{text}: {message}" if message else text)

    def __reduce__(self):
        return type(self), (self.solver, self.status, self.detail)


class CheckFailed(SensorplanError):
    """A verification check or a strict claim did not hold."""


class RowsFailed(SensorplanError):
    """A sweep finished, but some of its rows failed.

    ``result`` is the command's full result (still printed); ``failures`` lists the failed rows
    as ``"study point replicate: error"`` lines.
    """

    def __init__(self, result: dict, failures: list):
        self.result = result
        self.failures = list(failures)
        super().__init__(f"{len(self.failures)} rows failed")

    def __reduce__(self):
        return type(self), (self.result, self.failures)


class Interrupted(KeyboardInterrupt):
    """The user stopped the work (Ctrl-C), possibly inside a native solver.

    A :class:`KeyboardInterrupt`, so ``except Exception`` never turns it into
    data. ``message`` says what was kept (e.g. how many rows are stored).
    """

    def __init__(self, message: str = "interrupted"):
        self.message = message
        super().__init__(message)


class SolverInterrupted(Interrupted):
    """A solver returned an interrupt status (``USER_INTERRUPT``, ``User_Requested_Stop``):
    the native code caught Ctrl-C, so its result is not a solution."""

    def __init__(self, solver: str, status: str):
        self.solver = solver
        self.status = status
        super().__init__(f"interrupted: {solver} stopped with status {status!r}")

    def __reduce__(self):
        return type(self), (self.solver, self.status)
