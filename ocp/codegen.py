"""CasADi functions generated to C and compiled, cached on disk.

>>> from sensorplan.ocp.codegen import compiled
>>> fast = compiled(f)          # doctest: +SKIP  (same inputs and outputs as f)

The SX virtual machine spends ~10 ns per instruction; a closed-loop step of a
few thousand instructions evaluated every 50 ms of simulated time is ~10x
faster compiled. The C source is CasADi's own code generator; the shared
library is keyed by a hash of the source, the CasADi version and the compiler
flags, kept in ``$SENSORPLAN_CACHE`` (default ``~/.cache/sensorplan``), written
under a temporary name and renamed, so concurrent processes (Dask workers)
never load a half-written file. The flags leave out ``-ffast-math`` and FMA
contraction, so the compiled function performs the same IEEE operations in
the same order as the virtual machine (the tests compare them bit for bit).
Without a C compiler, or with ``SENSORPLAN_COMPILE=0``, the function is
returned unchanged; so is a function of more than ``max_instructions``
instructions, whose compilation (~1 min for 50 000 instructions on a busy
2-core machine) would cost more than a study spends evaluating it.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

__all__ = ["compiled", "cache_dir"]

FLAGS = ("-O1", "-shared", "-fPIC", "-ffp-contract=off")


def cache_dir() -> Path:
    """Folder of the compiled functions (``$SENSORPLAN_CACHE`` or ``~/.cache/sensorplan``)."""
    return Path(os.environ.get("SENSORPLAN_CACHE", Path.home() / ".cache" / "sensorplan")) / "casadi"


def _compiler() -> str | None:
    if os.environ.get("SENSORPLAN_COMPILE", "1") == "0":
        return None
    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


def compiled(function: ca.Function, max_instructions: int = 10_000) -> ca.Function:
    """``function`` as a compiled external of the same signature (or ``function`` itself, see above)."""
    compiler = _compiler()
    if compiler is None or not function.is_a("SXFunction"):  # e.g. already compiled
        return function
    if function.n_instructions() > max_instructions:
        return function
    name = function.name()
    with tempfile.TemporaryDirectory() as scratch:
        generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        generator.add(function)
        generator.generate(scratch + os.sep)
        source = Path(scratch, f"{name}.c").read_text()
        key = hashlib.sha256("\n".join([ca.__version__, compiler, *FLAGS, source]).encode()).hexdigest()[:20]
        library = cache_dir() / f"{name}_{key}.so"
        if not library.is_file():
            library.parent.mkdir(parents=True, exist_ok=True)
            partial = library.with_name(f"{library.name}.{os.getpid()}.tmp")
            result = subprocess.run([compiler, *FLAGS, "-o", str(partial), str(Path(scratch, f"{name}.c"))],
                                    capture_output=True, text=True)
            if result.returncode != 0:
                partial.unlink(missing_ok=True)
                return function  # a broken toolchain costs speed, never results
            os.replace(partial, library)
    return ca.external(name, str(library))
