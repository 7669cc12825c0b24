"""teleopsim: robust control of delayed master-slave manipulators, simulated fast.

The public API::

    from teleopsim import load_scenario, simulate
    result = simulate(load_scenario("paper-anftsmc-v1"))
    result.metrics, result.to_dataframe()
"""

from teleopsim._cache import configure_cache

configure_cache()  # before any kernel module is imported (see teleopsim/_cache.py)

from teleopsim._errors import ParameterError
from teleopsim.sim import (
    Scenario,
    SimulationDiverged,
    SimulationResult,
    builtin_scenarios,
    load_scenario,
    simulate,
)
from teleopsim.sim.batch import BatchResult, simulate_batch

__version__ = "0.1.0"

__all__ = [
    "BatchResult",
    "ParameterError",
    "Scenario",
    "SimulationDiverged",
    "SimulationResult",
    "builtin_scenarios",
    "load_scenario",
    "simulate",
    "simulate_batch",
]
