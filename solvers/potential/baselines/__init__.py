"""The reviewed baselines of 4.1-4.3: information cell decomposition, information
roadmap deployment (IRD: PRM + A*) and RRIT, driven along waypoint legs by the
switched IP controller.
"""
from .cell_decomposition import decompose, connectivity_graph, run_cell_decomposition
from .ird import IRDParameters, FreeSpace, hybrid_samples, build_prm, run_ird, follow_graph
from .rrit import RRITParameters, importance, run_rrit
from .waypoint_legs import WaypointRobot

__all__ = [
    'decompose', 'connectivity_graph', 'run_cell_decomposition', 'IRDParameters', 'FreeSpace',
    'hybrid_samples', 'build_prm', 'run_ird', 'follow_graph', 'RRITParameters', 'importance',
    'run_rrit', 'WaypointRobot'
]
