"""Where a sweep runs: how many local workers fit, and a user's Dask scheduler reached with time limits.

Before dask's client is created, :func:`probe` opens a plain TCP connection
and reads the first bytes the scheduler sends (a Dask server speaks first: its
handshake, a small length-prefixed frame). A refused port, an unknown host, a
listener that never answers, one that closes at once or answers with foreign
bytes (an HTTP server, say) each fail within :data:`CONNECT_TIMEOUT_S` +
:data:`ANSWER_TIMEOUT_S` seconds with one line, instead of a hang or dask
trying to allocate a frame of the size those bytes spell. Only ``tcp://`` is
supported: ``tls://`` needs a security configuration and ``ucx://`` the
ucx-py package, neither of which the command line takes.
"""
from __future__ import annotations

import os
import socket
import struct
import sys

from sensorplan.models.errors import InputError

CONNECT_TIMEOUT_S = 5.0
ANSWER_TIMEOUT_S = 5.0
WORKER_WAIT_S = 30.0
MAX_HANDSHAKE_BYTES = 2**20
FIELD = "--scheduler"
MEMORY_PER_WORKER = 256 * 2**20  # bytes a local Dask worker process with CasADi takes at least
WORKERS_PER_CORE = 4


def max_workers() -> int:
    """Local worker processes this machine can hold: per core and by available memory."""
    import psutil

    by_memory = psutil.virtual_memory().available // MEMORY_PER_WORKER
    return int(max(1, min(WORKERS_PER_CORE * (os.cpu_count() or 1), by_memory)))


def check_workers(workers) -> int:
    """``workers`` local processes, refused (InputError naming ``--workers``) beyond :func:`max_workers`."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError("--workers", f"must be a positive integer, got {workers!r}")
    limit = max_workers()
    if workers > limit:
        shown = workers if workers < 10**12 else f"{workers:.3g}"
        raise InputError("--workers", f"must be from 1 to {limit} on this machine ({os.cpu_count()} cores, at most "
                                      f"{WORKERS_PER_CORE} per core and {MEMORY_PER_WORKER >> 20} MB of available "
                                      f"memory each), got {shown}")
    return workers


def parse_address(address: str) -> tuple[str, int]:
    """``tcp://host:port`` (or ``host:port``) -> ``(host, port)``."""
    scheme, _, rest = address.partition("://") if "://" in address else ("tcp", "", address)
    if scheme != "tcp":
        raise InputError(FIELD, f"{scheme}:// addresses are not supported; give tcp://host:port")
    host, _, port = rest.rstrip("/").rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(FIELD, f"{address!r} is not an address like tcp://host:8786")
    return host, int(port)


def probe(address: str) -> None:
    """Check that a Dask server answers at ``address`` (InputError otherwise, within the time limits)."""
    host, port = parse_address(address)
    try:
        connection = socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S)
    except socket.gaierror:
        raise InputError(FIELD, f"unknown host {host!r}") from None
    except TimeoutError:
        raise InputError(FIELD, f"no connection to {address} within {CONNECT_TIMEOUT_S:g} s") from None
    except OSError as exc:
        raise InputError(FIELD, f"cannot connect to {address}: {exc.strerror or exc}") from None
    with connection:
        connection.settimeout(ANSWER_TIMEOUT_S)
        try:
            prelude = _read(connection, 8)
        except TimeoutError:
            raise InputError(FIELD, f"{address} accepts connections but sent nothing within "
                                    f"{ANSWER_TIMEOUT_S:g} s: it is not a Dask scheduler") from None
        except OSError as exc:
            raise InputError(FIELD, f"{address} dropped the connection: {exc.strerror or exc}") from None
    if len(prelude) < 8:
        raise InputError(FIELD, f"{address} closed the connection at once: it is not a Dask scheduler")
    (size,) = struct.unpack("<Q", prelude)
    if not 0 < size <= MAX_HANDSHAKE_BYTES:
        raise InputError(FIELD, f"{address} answers with bytes that are not the Dask protocol "
                                f"({prelude[:8]!r}); is it another kind of server?")


def _read(connection: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = connection.recv(n - len(data))
        if not chunk:
            break
        data += chunk
    return data


def connect(address: str):
    """A ``dask.distributed.Client`` of the scheduler at ``address`` that has at least one worker."""
    probe(address)
    from dask.distributed import Client

    try:
        client = Client(address, timeout=f"{CONNECT_TIMEOUT_S + ANSWER_TIMEOUT_S:g}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(FIELD, f"cannot connect to {address}: {' '.join(str(exc).split())}") from None
    try:
        if not client.scheduler_info().get("workers"):
            print(f"sensorplan: waiting up to {WORKER_WAIT_S:g} s for a worker of {address}", file=sys.stderr)
            client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except (TimeoutError, OSError):
        client.close()
        raise InputError(FIELD, f"the scheduler at {address} has no worker after {WORKER_WAIT_S:g} s; "
                                f"start one with `dask worker {address}`") from None
    return client
