"""Optimized visibility tracking (Chapter 4.6, 5.3, Fig. 5.13): Algorithm A.1 vs the potential tracker.

A unicycle sensor with a sector FOV follows a moving target for 100 steps; each
controller picks the control that maximises the predicted detection probability
P_d (4.90)-(4.94) (Algorithm A.1) or follows the potential (5.5)-(5.7). Prints
the detection percentage beta (5.3).

Run: ``python examples/optimized_visibility.py``
"""
from sensorplan.solvers.visibility.simulation import simulate
from sensorplan.solvers.visibility.controllers import optimized_visibility_controller, potential_controller

for name, controller in (("optimized visibility (A.1)", optimized_visibility_controller),
                         ("potential tracker (5.5)", potential_controller)):
    run = simulate(controller, steps=100, seed=0)
    print(f"{name:28s} beta = {run.beta:5.1f} % of steps with a detection")
