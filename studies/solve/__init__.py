"""Targets of ``sensorplan solve``: one module per target, named by its file (``switched_lq.py`` is
``sensorplan solve switched-lq``; see :mod:`sensorplan.studies.registry`).

Each module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> dict`` (JSON-serialisable result with at least ``status``); it
raises :class:`sensorplan.models.errors.InputError` for bad input and
:class:`sensorplan.models.errors.SolverError` when a solver fails. The module
is imported only when its target runs.
"""
