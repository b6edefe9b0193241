"""Test-session defaults.

CasADi functions are evaluated by the SX virtual machine in the tests (``SENSORPLAN_COMPILE=0``):
compiling each closed loop the tests build once would cost more than the tests themselves.
``tests/ocp/test_codegen.py`` checks the compiled path against the virtual machine bit for bit.
"""
import os

os.environ.setdefault("SENSORPLAN_COMPILE", "0")
