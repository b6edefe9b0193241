"""The command line's outer boundary: argument types, error -> exit code, clean interrupts.

Every ``sensorplan`` command runs inside :func:`guarded`, which turns what can
go wrong into one line on stderr and an exit code:

====  ==========================================================================
0     success
1     a check failed (or, with a one-line note, an unexpected internal error)
2     bad input, or an output that cannot be written (read-only, disk full)
3     a solver failed or returned a non-finite cost (its status is printed)
130   interrupted (Ctrl-C): the rows already stored are kept; rerun to resume
====  ==========================================================================

No traceback reaches the user unless ``--debug`` is given anywhere on the
command line (then the full one is printed as well).
"""
from __future__ import annotations

import argparse
import contextlib
import logging
import math
import signal
import sqlite3
import sys
import threading
import traceback
import warnings
from pathlib import Path

from sensorplan.models.errors import InputError, SolverError

MAX_SEED = 2**63 - 1


# ------------------------------------------------------------ argparse types


def seed(text: str) -> int:
    """``--seed``: an integer in [0, 2**63 - 1]."""
    value = _integer(text)
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer from 0 to 2**63-1, got {_short(text)}")
    return value


def replicates(text: str) -> int:
    """``--replicates``: a positive integer (its upper limit is checked with the plan)."""
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {_short(text)}")
    return value


def workers(text: str) -> int:
    """``--workers``: from 1 to what this machine can run (:func:`.cluster.max_workers`)."""
    from sensorplan.studies import cluster

    value = _integer(text)
    try:
        return cluster.check_workers(value)
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None


def _integer(text: str) -> int:
    text = str(text).strip()
    if len(text) > 30:
        raise argparse.ArgumentTypeError(f"{len(text)} digits is not a usable integer")
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{_short(text)} is not an integer") from None


def _short(text, width: int = 40) -> str:
    text = repr(str(text))
    return text if len(text) <= width else text[:width - 3] + "..."


# ------------------------------------------------------------ results


def finite_json(value):
    """``value`` made JSON-safe: NaN/inf -> None, numpy arrays and scalars -> Python, tuples -> lists,
    dict keys -> str; so every JSON the toolkit writes is valid JSON."""
    if isinstance(value, dict):
        return {str(k): finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    if hasattr(value, "tolist") and hasattr(value, "dtype"):  # numpy arrays and scalars
        return finite_json(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def check_solution(args, result) -> None:
    """A ``solve`` whose cost is not a finite number failed, whatever status the method reported."""
    if getattr(args, "command", None) != "solve" or not isinstance(result, dict):
        return
    for key in ("cost", "T", "objective"):
        value = result.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isfinite(value):
            status = result.get("status", "unknown")
            method = getattr(args, "method", None) or getattr(args, "target", "solver")
            raise SolverError(str(method), f"non-finite {key}",
                              f"{key} = {value} (the method reported {status!r}); the problem's numbers "
                              "overflow double precision: scale the inputs")


# ------------------------------------------------------------ the guard


def guarded(main, argv: list[str]) -> int:
    """Run ``main(argv, debug)`` (``--debug`` removed from ``argv``) and map every failure to an exit code."""
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    _file_size_limit_as_error()
    try:
        with warnings.catch_warnings(), _quiet_dask(debug):
            if not debug:  # numpy's overflow warnings: the failure itself is reported in one line
                warnings.simplefilter("ignore", RuntimeWarning)
            return main(argv, debug)
    except SystemExit as exc:  # argparse
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except KeyboardInterrupt as exc:
        line = _interrupt_line(exc, argv)
        _with_sigint_ignored(lambda: report_failure(line, debug))
        return 130
    except InputError as exc:
        return _fail(2, f"error: {exc}", debug)
    except SolverError as exc:
        return _fail(3, f"solver failed: {exc}", debug)
    except sqlite3.DatabaseError as exc:
        return _fail(2, f"error: --out: the results store cannot be used: {exc}", debug)
    except OSError as exc:
        where = f" {exc.filename}" if exc.filename else ""
        return _fail(2, f"error: cannot access{where}: {exc.strerror or exc}", debug)
    except RecursionError:
        return _fail(2, "error: an input is nested too deeply", debug)
    except MemoryError:
        return _fail(2, "error: out of memory: the input is too large for this machine", debug)
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, not a traceback
        message = " ".join(str(exc).split())[:300]
        return _fail(1, f"internal error: {type(exc).__name__}: {message} (rerun with --debug for the traceback)",
                     debug)


@contextlib.contextmanager
def _quiet_dask(debug: bool):
    """Library logs off (dask logs a lost connection as tracebacks); the command reports in one line."""
    if not debug:
        logging.disable(logging.CRITICAL)
    try:
        yield
    finally:
        if not debug:
            logging.disable(logging.NOTSET)


def _fail(code: int, line: str, debug: bool) -> int:
    report_failure(line, debug)
    return code


def report_failure(line: str, debug: bool) -> None:
    """``sensorplan: LINE`` on stderr, after the traceback of the exception being handled with ``debug``."""
    if debug:
        traceback.print_exc()
    print(f"sensorplan: {line}", file=sys.stderr, flush=True)


def _interrupt_line(exc: BaseException, argv: list[str]) -> str:
    where = _out_folder(argv)
    count = stored_rows(where) if where is not None else None
    stored = f"{count} rows stored in {where}; rerun the same command to resume" if count is not None \
        else "no rows stored"
    cause = getattr(exc, "message", "")
    detail = f" ({cause.removeprefix('interrupted: ')})" if cause and cause != "interrupted" else ""
    return f"interrupted{detail}: {stored}"


def _out_folder(argv: list[str]) -> Path | None:
    if not argv or argv[0] not in ("study", "reproduce"):
        return None
    for i, arg in enumerate(argv):
        if arg == "--out" and i + 1 < len(argv):
            return Path(argv[i + 1])
        if arg.startswith("--out="):
            return Path(arg.split("=", 1)[1])
    return Path("results")


def stored_rows(folder: Path) -> int | None:
    """Rows in ``folder/results.sqlite`` (or its study subfolders), read-only; None if there is none."""
    from sensorplan.studies.store import FILENAME, count_rows

    try:
        files = [folder / FILENAME] if (folder / FILENAME).is_file() else \
            sorted(folder.glob(f"*/{FILENAME}"))
        if not files:
            return None
        return sum(count_rows(f) for f in files)
    except (OSError, sqlite3.Error, InputError):
        return None


def _with_sigint_ignored(action) -> None:
    """Run the last words with Ctrl-C ignored, so a second Ctrl-C cannot turn them into a traceback."""
    if threading.current_thread() is not threading.main_thread():
        action()
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        action()
    finally:
        signal.signal(signal.SIGINT, previous)


def _file_size_limit_as_error() -> None:
    """Under ``ulimit -f`` a write past the limit kills the process (SIGXFSZ); ignored, it is EFBIG,
    which is reported like a full disk."""
    if hasattr(signal, "SIGXFSZ") and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
