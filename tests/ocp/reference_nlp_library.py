"""Frozen reference: the NLP library compiled directly from the generated C, constants as literals
(one compilation per NLP, the way ``sensorplan.ocp.codegen`` built every library before NLPs that differ
only in their constants came to share one compiled object)."""
from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from sensorplan.ocp.codegen import FLAGS


def build_library(generator: ca.Function, library: Path, compiler: list[str]) -> bool:
    """Generate and compile the solver's functions into ``library``; False on failure."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent, prefix=".build_") as folder:
        code = ca.CodeGenerator("nlp.c")
        code.add(generator.oracle())
        for function in generator.get_function():
            code.add(generator.get_function(function))
        code.generate(folder + os.sep)
        private = Path(folder) / library.name
        result = subprocess.run([*compiler, *FLAGS, "nlp.c", "-o", private.name], cwd=folder,
                                capture_output=True, text=True)
        if result.returncode != 0:
            return False
        os.replace(private, library)
    return True
