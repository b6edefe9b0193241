"""Direct multiple-shooting transcription of optimal control problems, and the
reference OCPs built with it.

- :mod:`sensorplan.ocp.problem`: the builder :class:`~sensorplan.ocp.problem.OCP`
  (states, controls, parameters, ODE with RK4/CVODES or discrete dynamics,
  stage/terminal cost, minimum time, path and boundary constraints, bounds;
  IPOPT, fatrop, sqpmethod, bonmin). Its module docstring is the API reference.
- :mod:`sensorplan.ocp.solution`: :class:`~sensorplan.ocp.solution.Solution`.
- :mod:`sensorplan.ocp.nlp`: the transcribed :class:`~sensorplan.ocp.nlp.NLP`
  and its stage-wise layout (pack, unpack, shift for warm starts).
- :mod:`sensorplan.ocp.codegen`: CasADi functions and whole NLPs generated to
  C, compiled and cached on disk.
- :mod:`sensorplan.ocp.unicycle`: minimum-time second-order unicycle (2.4)
  with obstacles (``sensorplan solve unicycle``).

>>> from sensorplan.ocp import OCP, FreeTime, Solution
"""
from sensorplan.ocp.nlp import NLP
from sensorplan.ocp.problem import OCP, Bounded, FreeTime
from sensorplan.ocp.solution import Solution

__all__ = ["OCP", "FreeTime", "Bounded", "NLP", "Solution"]
