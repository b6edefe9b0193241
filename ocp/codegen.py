"""CasADi functions generated to C and compiled, cached on disk.

>>> from sensorplan.ocp.codegen import compiled
>>> fast = compiled(f)          # doctest: +SKIP  (same inputs and outputs as f)

The SX virtual machine spends ~10 ns per instruction; a closed-loop step of a
few thousand instructions evaluated every 50 ms of simulated time is ~10x
faster compiled. The C source is CasADi's own code generator; the shared
library is keyed by a hash of the source, the CasADi version and the compiler
flags, kept in ``$SENSORPLAN_CACHE`` (default ``~/.cache/sensorplan``), written
under a temporary name and renamed, so concurrent processes (Dask workers)
never load a half-written file, and built under a per-library lock, so
processes that need the same library at once compile it once. The flags leave out ``-ffast-math`` and FMA
contraction, so the compiled function performs the same IEEE operations in
the same order as the virtual machine (the tests compare them bit for bit).
Without a C compiler, or with ``SENSORPLAN_COMPILE=0``, the function is
returned unchanged; so is a function of more than ``max_instructions``
instructions, whose compilation (~1 min for 50 000 instructions on a busy
2-core machine) would cost more than a study spends evaluating it.

Whole NLPs: :func:`compiled_nlpsol` generates the functions a solver plugin
evaluates (objective, constraints, their gradient, Jacobian and Lagrangian
Hessian), compiles them into one library in the same cache, keyed by a hash of
the serialised NLP, the plugin, the options that shape the generated functions
(not tolerances or warm-start settings), the CasADi version and the compiler
command, and creates the ``nlpsol`` from it. :class:`~sensorplan.ocp.OCP`
passes its mapped transcription (one stage function and its derivatives
looped over the horizon, on a graph of a constant number of nodes), which keeps
the C small (Van der Pol at N = 200: 0.5 MB, ~1.2 s of compiler CPU time).
NLPs that differ only in their literal constants (a study's grid cells: a
sensor's opening angle and radius baked into the cost and its derivatives)
share one compiled object: the generated C has every literal of the
expression code (``a7=1.0471975511965976e+00;``) replaced by a read of a
constants array defined in a second, tiny translation unit, so the object is
keyed by the C of the instruction structure alone and compiled once, and each
NLP's library is that object linked with its own constants (a fraction of a
second). The operations, their order and the numbers are those of the
directly compiled C, so the results are bit for bit the same. Cells whose
constants let CasADi build another graph (a factor that happens to be 1, two
constants that happen to be equal and so share one node) have a different
structure and get their own object.
``OCP.solve`` compiles by default (:func:`compiled_by_default`: unless
``SENSORPLAN_COMPILE=0``); without a working compiler it says so in one line
on stderr (once per process) and uses the virtual machine.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["compiled", "compiled_nlpsol", "compiled_by_default", "cache_dir", "NumpyFunction", "constants_as_input",
           "constants_as_data"]

FLAGS = ("-O1", "-shared", "-fPIC", "-ffp-contract=off")
#: Tune for this machine's processor (vector instructions; still no FMA contraction or fast-math, so the same
#: IEEE operations in the same order). The cache key then includes what it resolves to (:func:`native_target`),
#: so a shared cache never hands one machine's library to a processor without its instructions.
NATIVE = "-march=native"


def cache_dir() -> Path:
    """Folder of the compiled functions (``$SENSORPLAN_CACHE`` or ``~/.cache/sensorplan``)."""
    return Path(os.environ.get("SENSORPLAN_CACHE", Path.home() / ".cache" / "sensorplan")) / "casadi"


def _compiler() -> str | None:
    command = find_compiler() if compiled_by_default() else None
    return shutil.which(command[0]) if command else None


def compiled(function: ca.Function, max_instructions: int = 10_000, flags: tuple = FLAGS) -> ca.Function:
    """``function`` as a compiled external of the same signature (or ``function`` itself, see above).

    ``flags``: the compiler flags (e.g. ``-O2`` for a function evaluated millions of times); they must keep
    ``-ffp-contract=off`` and leave out ``-ffast-math`` so that the results stay the virtual machine's.
    """
    compiler = _compiler()
    if compiler is None or not function.is_a("SXFunction"):  # e.g. already compiled
        return function
    if function.n_instructions() > max_instructions:
        return function
    target = native_target(compiler) if NATIVE in flags else ""
    if NATIVE in flags and not target:
        flags = tuple(flag for flag in flags if flag != NATIVE)
    name = function.name()
    with tempfile.TemporaryDirectory() as scratch:
        generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        generator.add(function)
        generator.generate(scratch + os.sep)
        source = Path(scratch, f"{name}.c").read_text()
        identity = "\n".join([ca.__version__, compiler, *flags, target, source])
        key = hashlib.sha256(identity.encode()).hexdigest()[:20]
        library = cache_dir() / f"{name}_{key}.so"
        with _building(library) if not library.is_file() else contextlib.nullcontext():
            if not library.is_file():
                partial = library.with_name(f"{library.name}.{os.getpid()}.tmp")
                result = subprocess.run([compiler, *flags, "-o", str(partial), str(Path(scratch, f"{name}.c"))],
                                        capture_output=True, text=True)
                if result.returncode != 0:
                    partial.unlink(missing_ok=True)
                    return function  # a broken toolchain costs speed, never results
                os.replace(partial, library)
    return ca.external(name, str(library))


@functools.lru_cache(maxsize=None)
def native_target(compiler: str) -> str:
    """A digest of the target options ``-march=native`` enables with ``compiler`` on this machine
    (``cc -march=native -Q --help=target``); empty when the compiler does not support it."""
    try:
        result = subprocess.run([compiler, NATIVE, "-Q", "--help=target"], capture_output=True, text=True,
                                timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return ""
    if result.returncode != 0 or not result.stdout:
        return ""
    return hashlib.sha256(result.stdout.encode()).hexdigest()[:16]


@contextlib.contextmanager
def _building(library: Path):
    """Hold ``library``'s build lock (a POSIX advisory lock on a sibling file; none elsewhere), so that
    processes needing the same library at once (two workers on one study cell) compile it once:
    the others wait and then find it in the cache."""
    library.parent.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # not POSIX: concurrent builds stay correct (atomic rename), only redundant
        yield
        return
    with open(library.with_name(f"{library.name}.lock"), "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def constants_as_input(function: ca.Function) -> tuple[ca.Function, np.ndarray]:
    """``(template, values)``: the SX ``function`` with each of its literal constants read from a last input.

    ``template(*args, values)`` performs the operations of ``function(*args)`` in the same order on the same
    numbers (the graph is rebuilt instruction by instruction), so both give the same bits; functions that
    differ only in their constants (e.g. data-dependent scalings baked in, after CasADi folded them into
    its derivatives) share one template and hence one compiled library.
    """
    inputs = function.sx_in()
    outputs = [ca.SX.zeros(function.sparsity_out(i)) for i in range(function.n_out())]
    work, symbols, values = {}, [], []
    for k in range(function.n_instructions()):
        op, args, res = function.instruction_id(k), function.instruction_input(k), function.instruction_output(k)
        if op == ca.OP_INPUT:
            work[res[0]] = inputs[args[0]].nz[args[1]]
        elif op == ca.OP_OUTPUT:
            outputs[res[0]].nz[res[1]] = work[args[0]]
        elif op == ca.OP_CONST:
            symbols.append(ca.SX.sym(f"c{len(symbols)}"))
            values.append(function.instruction_constant(k))
            work[res[0]] = symbols[-1]
        elif len(args) == 2:
            work[res[0]] = ca.SX.binary(op, work[args[0]], work[args[1]])
        else:
            work[res[0]] = ca.SX.unary(op, work[args[0]])
    template = ca.Function(function.name(), [*inputs, ca.vertcat(*symbols)], outputs)
    return template, np.array(values, dtype=float)


class NumpyFunction:
    """A CasADi function of dense inputs evaluated into numpy arrays through its buffer interface.

    ``NumpyFunction(f)(*args)`` returns the outputs of ``f(*args)`` as C-ordered (rows, cols) float arrays,
    as ``DM.full()`` does (a list, or the array of a single output, as a call returns), without the ``DM`` conversions of a plain call, which cost more than evaluating
    ``f`` for large outputs (a Jacobian of 70 000 entries: ~10x). The arithmetic is that of ``f``.
    """

    def __init__(self, function: ca.Function):
        for i in range(function.n_in()):
            if not function.sparsity_in(i).is_dense():
                raise ValueError(f"{function.name()}: input {i} is sparse")
        if not all(function.sparsity_out(i).is_dense() for i in range(function.n_out())):
            args = function.mx_in()
            function = ca.Function(function.name(), args, [ca.densify(out) for out in function.call(args)])
        self.function = function
        self._buffer, self._evaluate = function.buffer()
        self._shapes = [function.size_out(i) for i in range(function.n_out())]
        self._sizes = [function.nnz_in(i) for i in range(function.n_in())]

    def __call__(self, *args) -> list:
        inputs = [np.ravel(np.asarray(arg, dtype=float), order="F") for arg in args]
        for i, value in enumerate(inputs):
            if value.size != self._sizes[i]:
                raise ValueError(f"{self.function.name()}: input {i} has {value.size} entries, expected {self._sizes[i]}")
            self._buffer.set_arg(i, memoryview(value))
        outputs = [np.empty(rows * cols) for rows, cols in self._shapes]
        for i, value in enumerate(outputs):
            self._buffer.set_res(i, memoryview(value))
        self._evaluate()
        results = [np.ascontiguousarray(value.reshape(shape, order="F")) for value, shape in zip(outputs, self._shapes)]
        return results[0] if len(results) == 1 else results


# ---------------------------------------------------------------------- whole NLPs
_warned = set()


def compiled_by_default() -> bool:
    """Whether :meth:`~sensorplan.ocp.problem.OCP.solve` compiles when not told: yes, unless the
    environment sets ``SENSORPLAN_COMPILE=0`` (the test suite does, to stay fast)."""
    return os.environ.get("SENSORPLAN_COMPILE", "1").strip() != "0"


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
    with _building(library) if not library.exists() else contextlib.nullcontext():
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


def _build_library(generator: ca.Function, library: Path, compiler: list[str]) -> bool:
    """Generate the solver's functions and link ``library`` from the compiled object of their instruction
    structure (compiled here unless cached) and their constants (atomic rename); False on failure."""
    library.parent.mkdir(parents=True, exist_ok=True)
    code = ca.CodeGenerator("nlp.c")
    code.add(generator.oracle())  # "nlp": the library's entry point; then the derivatives the plugin uses
    for function in generator.get_function():
        code.add(generator.get_function(function))
    structure, literals = constants_as_data(code.dump())
    with tempfile.TemporaryDirectory(dir=library.parent, prefix=".build_") as folder:
        obj = _structure_object(structure, compiler)
        if obj is None:
            return False
        Path(folder, "constants.c").write_text(constants_source(literals))
        private = Path(folder) / library.name
        if not _run_compiler([*compiler, *FLAGS, str(obj), "constants.c", "-o", private.name], folder):
            return False
        os.replace(private, library)
    return True


#: The array the templated C reads its constants from: hidden (resolved inside the library, never interposed).
CONSTANTS = "sensorplan_nlp_constants"
_HIDDEN = '#if defined(__GNUC__)\n__attribute__((visibility("hidden")))\n#endif\n'
#: A literal constant of CasADi's SX code (``  a12=-5.2269931133496650e-01;``; ``3.`` for integers).
_LITERAL = re.compile(r"^(  a\d+=)(-?\d+\.\d*(?:e[-+]\d+)?);$", re.MULTILINE)
#: Where the declaration goes: after CasADi's definition of ``casadi_real``.
_REAL = "#ifndef casadi_real\n#define casadi_real double\n#endif\n"


def constants_as_data(source: str) -> tuple[str, list[str]]:
    """``(structure, literals)``: CasADi-generated C with each literal constant of its SX code read from
    :data:`CONSTANTS` (declared, defined elsewhere), and the literals in order, as written.

    ``structure`` with ``literals`` put back is ``source`` character for character; without the
    ``casadi_real`` definition to anchor the declaration the source is returned unchanged.
    """
    if _REAL not in source:
        return source, []
    literals = []

    def read(match):
        literals.append(match.group(2))
        return f"{match.group(1)}{CONSTANTS}[{len(literals) - 1}];"

    structure = _LITERAL.sub(read, source)
    if not literals:
        return source, []
    declaration = f"{_HIDDEN}extern const casadi_real {CONSTANTS}[{len(literals)}];\n"
    return structure.replace(_REAL, _REAL + declaration, 1), literals


def constants_source(literals: list[str]) -> str:
    """The C translation unit defining :data:`CONSTANTS` as ``literals`` (their exact text)."""
    if not literals:
        return "typedef int sensorplan_no_constants;\n"  # ISO C wants a declaration in every file
    rows = ",\n".join(f"  {literal}" for literal in literals)
    return f"{_HIDDEN}const double {CONSTANTS}[{len(literals)}] = {{\n{rows}\n}};\n"


def _structure_object(structure: str, compiler: list[str]) -> Path | None:
    """The compiled object of ``structure`` from the cache (compiled there under its build lock if missing)."""
    flags = [flag for flag in FLAGS if flag != "-shared"] + ["-c"]
    identity = "\n".join([ca.__version__, *compiler, *flags, structure])
    obj = cache_dir() / f"nlp_structure_{hashlib.sha256(identity.encode()).hexdigest()[:32]}.o"
    with _building(obj) if not obj.exists() else contextlib.nullcontext():
        if not obj.exists():
            with tempfile.TemporaryDirectory(dir=obj.parent, prefix=".build_") as folder:
                Path(folder, "nlp.c").write_text(structure)
                if not _run_compiler([*compiler, *flags, "nlp.c", "-o", "nlp.o"], folder):
                    return None
                os.replace(Path(folder, "nlp.o"), obj)
    return obj


def _run_compiler(command: list[str], folder: str) -> bool:
    result = subprocess.run(command, cwd=folder, capture_output=True, text=True)
    if result.returncode != 0:
        reason = (result.stderr.strip().splitlines() or ["no message"])[-1]
        _warn_once(f"sensorplan.ocp: compiling the NLP failed ({reason}); "
                   "evaluating it in CasADi's virtual machine")
        return False
    return True


def _warn_once(message: str) -> None:
    if message not in _warned:
        _warned.add(message)
        print(message, file=sys.stderr)
