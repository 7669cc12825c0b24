"""Scenario -> fixed-step compiled loop -> result."""

from teleopsim.sim.result import SimulationDiverged, SimulationResult
from teleopsim.sim.scenario import Scenario, builtin_scenarios, load_scenario
from teleopsim.sim.simulate import simulate

__all__ = [
    "Scenario",
    "SimulationDiverged",
    "SimulationResult",
    "builtin_scenarios",
    "load_scenario",
    "simulate",
]
