"""The checks of ``sensorplan verify``: one module per topic.

Each module declares its checks by decorating functions ``check(rng) ->
CheckResult`` with :func:`sensorplan.studies.verify.register_check`; the modules
are found by :mod:`sensorplan.studies.registry`.
"""
