"""Algorithms built on the models and OCPs, one subpackage per problem family.

- :mod:`sensorplan.solvers.switched`: exact switched LQR, SDRE, shooting forms, hybrid ADP (ch. 6)
- :mod:`sensorplan.solvers.potential`: information potential controller, roadmap escape,
  treasure hunt and the reviewed baselines (4.1-4.4, 5.1)
- :mod:`sensorplan.solvers.camera`: DP-GP, particle filter, coverage search, camera mission (4.5, 5.2)
- :mod:`sensorplan.solvers.visibility`: EKF, Algorithm A.1, information MPC, tracking simulator (4.6, 5.3)

Families never import each other. Import a family explicitly
(``from sensorplan.solvers.switched import solve_exact``); this package imports
nothing on its own.
"""
