"""Where native libraries print: file descriptor 1 redirected for the length of a block.

Solvers written in C/C++ (bonmin, IPOPT's banners) print to descriptor 1 or
through C stdio whatever their log levels say; Python's ``sys.stdout`` is
another writer to the same descriptor. The CLI sends descriptor 1 to stderr so
that banners cannot corrupt its JSON, the OCP core discards bonmin's NLP log.
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import sys


@contextlib.contextmanager
def native_stdout_redirected(target_fd: int):
    """Point descriptor 1 at ``target_fd`` inside the block; yields a duplicate of the original stdout.

    Python's ``sys.stdout`` and the C stdio buffer are flushed on entry and exit,
    so nothing written inside leaks out after the descriptor is restored. The
    yielded descriptor stays valid for the block; close it, or wrap it in
    :func:`os.fdopen`, to write to the real stdout meanwhile.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(target_fd, 1)
        yield os.dup(saved)
    finally:
        sys.stdout.flush()
        flush_c_stdio()
        os.dup2(saved, 1)
        os.close(saved)


@contextlib.contextmanager
def native_stdout_silenced():
    """Discard stdout, Python's and descriptor 1 (CasADi may route native output through ``sys.stdout``)."""
    with open(os.devnull, "w") as sink, native_stdout_redirected(sink.fileno()) as original, \
            contextlib.redirect_stdout(sink):
        os.close(original)
        yield


def flush_c_stdio() -> None:
    """Flush the C library's stdio buffers (bonmin writes through them)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no C library to flush (non-POSIX)
        pass
