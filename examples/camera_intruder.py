"""Camera intruder monitoring (Chapter 5.2, Figs 5.8-5.11): DP-GP expected-KL FOV control vs random.

A short mission (40 steps, 20 particles, a small Gibbs sampler) under the MIP prior;
prints the final velocity RMS error (5.4) of the learned DP-GP model and the
fraction of first-field targets observed. The study is
``sensorplan study run camera-intruder``.

Run: ``python examples/camera_intruder.py``
"""
from sensorplan.solvers.camera.mission import MissionSettings, run_mission
from sensorplan.solvers.camera.dpgp import GibbsSettings
from sensorplan.studies.blas import single_threaded_blas

single_threaded_blas()  # many tiny BLAS calls: a thread pool only slows them down

settings = MissionSettings(steps=40, particles=20, test_trajectories=8, update_every=2,
                           gibbs=GibbsSettings(burn_in=4, samples=2, thinning=1))
for strategy in ("dpgp-ekl", "random"):
    out = run_mission(strategy, "MIP", seed=0, settings=settings)
    print(f"{strategy:10s} final RMS velocity error {out['final_rms']:.3f} m/s")
