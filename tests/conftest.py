"""Test-session defaults.

CasADi functions and OCPs are evaluated by the SX virtual machine in the tests (``SENSORPLAN_COMPILE=0``):
compiling each closed loop and each OCP the tests build once would cost more than the tests themselves.
``tests/ocp/test_codegen.py`` checks compiled functions against the virtual machine bit for bit,
``tests/ocp/test_compiled.py`` compiled OCPs (``compiled=True``) against it; child processes inherit this.
"""
import os

os.environ.setdefault("SENSORPLAN_COMPILE", "0")
