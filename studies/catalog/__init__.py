"""The registered studies: one module per study, each defining ``STUDY``.

The file name is the study's name with ``_`` for ``-`` (``ip_roadmap.py`` holds
``STUDY = Study(name="ip-roadmap", ...)``); see :mod:`sensorplan.studies.registry`.
"""
