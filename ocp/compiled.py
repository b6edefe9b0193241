"""Compiled evaluation of an NLP's functions: CasADi code generation, the system C compiler, a disk cache.

:func:`compiled_nlpsol` generates C code for the functions a solver plugin
evaluates (objective, constraints, their gradient, Jacobian and Lagrangian
Hessian), compiles it once into a shared library and creates the ``nlpsol``
from that library. The library is cached on disk under a hash of the serialised
NLP, the plugin, the options that shape the generated functions, the CasADi
version and the compiler command, so
that the same problem built again (in this or any other process) loads it
without compiling. Several processes may compile the same problem at once:
each writes a private file and renames it into place atomically.

Compilation is the default of ``OCP.solve`` (``compiled=None``) unless the
environment sets ``SENSORPLAN_COMPILED=0``. The cache directory is
``$SENSORPLAN_CACHE`` (default ``~/.cache/sensorplan``), its ``ocp/`` subfolder. The compiler is ``$CC`` (default ``cc``, then ``gcc``,
``clang``), called as ``CC -O1 -fPIC -shared``; with none found the caller
falls back to CasADi's virtual machine (one line on stderr, once per process).

The multiple-shooting NLP is generated in its mapped form (one stage function
and its derivatives, looped over the horizon, on a graph of a constant number
of nodes), which keeps the C code and the compile time small (Van der Pol at
N = 200: 0.5 MB of C, about 1.2 s of compiler CPU time).
"""
from __future__ import annotations

import hashlib
import os
import pathlib
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

import casadi as ca

FLAGS = ("-O1", "-fPIC", "-shared")
_warned = set()


def compiled_by_default() -> bool:
    """Whether :meth:`~sensorplan.ocp.problem.OCP.solve` compiles when not told: yes, unless the
    environment sets ``SENSORPLAN_COMPILED=0`` (the test suite does, to stay fast)."""
    return os.environ.get("SENSORPLAN_COMPILED", "1").strip() not in ("0", "false", "no", "off")


def cache_dir() -> pathlib.Path:
    """Folder of the compiled NLPs (``$SENSORPLAN_CACHE/ocp``, default ``~/.cache/sensorplan/ocp``)."""
    root = os.environ.get("SENSORPLAN_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "sensorplan")
    return pathlib.Path(root) / "ocp"


def find_compiler() -> list[str] | None:
    """The C compiler command (``$CC``, else ``cc``, ``gcc`` or ``clang`` on PATH), or None."""
    requested = os.environ.get("CC")
    candidates = [requested] if requested else ["cc", "gcc", "clang"]
    for candidate in candidates:
        command = shlex.split(candidate)
        if command and shutil.which(command[0]):
            return command
    return None


def compiled_nlpsol(name: str, plugin: str, problem: dict, options: dict):
    """``(nlpsol, compile_s)`` evaluating the NLP from a compiled library, or None without a compiler.

    ``compile_s`` is the time of code generation and compilation (0 when the
    library came from the cache).
    """
    compiler = find_compiler()
    if compiler is None:
        _warn_once(f"sensorplan.ocp: no C compiler found (CC={os.environ.get('CC', 'unset')!r}); "
                   "evaluating the NLP in CasADi's virtual machine")
        return None
    key = _hash(problem, plugin, options, compiler)
    library = cache_dir() / f"nlp_{key}.so"
    compile_s = 0.0
    if not library.exists():
        start = time.perf_counter()
        generator = ca.nlpsol(name, plugin, problem, options)
        if not _build_library(generator, library, compiler):
            return None
        compile_s = time.perf_counter() - start
    return ca.nlpsol(name, plugin, str(library), options), compile_s


def _hash(problem: dict, plugin: str, options: dict, compiler: list[str]) -> str:
    functions = ca.Function("nlp", [problem["x"], problem["p"]], [problem["f"], problem["g"]])
    digest = hashlib.sha256(functions.serialize().encode())
    generating = {key: value for key, value in options.items() if _shapes_the_code(plugin, key)}
    for part in (plugin, repr(sorted(generating.items(), key=str)), ca.__version__,
                 " ".join(compiler + list(FLAGS))):
        digest.update(b"\0" + part.encode())
    return digest.hexdigest()[:32]


#: nlpsol options that only steer the run (printing, timing, fatrop's stage sizes), not the generated functions.
RUN_OPTIONS = {"print_time", "record_time", "print_header", "print_iteration", "print_status", "qpsol",
               "qpsol_options", "structure_detection", "N", "nx", "nu", "ng", "equality", "discrete"}


def _shapes_the_code(plugin: str, key: str) -> bool:
    """Whether the option ``key`` may change which functions the plugin generates (so enters the hash):
    the plugin's own options (``ipopt.tol``, warm starts, ...) do not, except its Hessian approximation."""
    if key == f"{plugin}.hessian_approximation":
        return True
    return not key.startswith(f"{plugin}.") and key not in RUN_OPTIONS


def _build_library(generator: ca.Function, library: pathlib.Path, compiler: list[str]) -> bool:
    """Generate and compile the solver's functions into ``library`` (atomic rename); False on failure."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent, prefix=".build_") as folder:
        source = "nlp.c"
        code = ca.CodeGenerator(source)
        code.add(generator.oracle())  # "nlp": the library's entry point; then the derivatives the plugin uses
        for function in generator.get_function():
            code.add(generator.get_function(function))
        code.generate(folder + os.sep)
        private = pathlib.Path(folder) / library.name
        result = subprocess.run([*compiler, *FLAGS, source, "-o", private.name], cwd=folder,
                                capture_output=True, text=True)
        if result.returncode != 0:
            reason = (result.stderr.strip().splitlines() or ["no message"])[-1]
            _warn_once(f"sensorplan.ocp: compiling the NLP failed ({reason}); "
                       "evaluating it in CasADi's virtual machine")
            return False
        os.replace(private, library)
    return True


def _warn_once(message: str) -> None:
    if message not in _warned:
        _warned.add(message)
        print(message, file=sys.stderr)
