"""crashrecon: reconstruction of two-car collisions with a second impact.

The Python API: read a scenario with :func:`load_scenario`, run the forward model with
:func:`simulate` (or build a :class:`World` for many runs), and render with :mod:`render`.
"""

from sim.scenario import Scenario, ScenarioError, load_scenario
from sim.trajectory import ImpactEvent, Trajectory
from sim.world import Motion, SimConfig, SimulationError, World, simulate

__all__ = ["Scenario", "ScenarioError", "load_scenario", "ImpactEvent", "Trajectory", "Motion",
           "SimConfig", "SimulationError", "World", "simulate"]
__version__ = "0.1.0"
