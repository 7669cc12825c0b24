"""Experiments at scale: Monte Carlo, parameter sweeps and gain tuning, local or on Dask.

A sweep file (:mod:`teleopsim.sweeps.spec`) names a base scenario and axes: grids and seeded
random draws on any scenario parameter. :func:`run_sweep` executes its runs on a process pool,
in this process (batched compiled loop) or on a Dask cluster (:mod:`~teleopsim.sweeps.executors`),
persists each finished run at once and resumes an interrupted sweep
(:mod:`~teleopsim.sweeps.store`); :func:`write_report` draws its distributions and maps;
:func:`tune` searches chosen parameters for the least objective.

Nothing here imports Dask, pyarrow or matplotlib until a function needs it.

Examples
--------
>>> from teleopsim.sweeps import load_sweep
>>> spec = load_sweep("paper-delay-grid-v1")
>>> spec.n_cells, spec.cell_shape
(44, (2, 22))
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from teleopsim.sweeps.executors import (
        DaskExecutor,
        Executor,
        InProcessExecutor,
        PoolExecutor,
        WorkerLost,
        make_executor,
    )
    from teleopsim.sweeps.runner import SweepInterrupted, SweepSummary, run_sweep
    from teleopsim.sweeps.spec import (
        Axis,
        RunSpec,
        SweepSpec,
        builtin_sweeps,
        load_sweep,
        sweep_from_dict,
    )
    from teleopsim.sweeps.store import SweepStore, read_table, write_table

# The names are loaded on first use (PEP 562), so that ``teleopsim``'s command line, which
# imports ``teleopsim.sweeps.cli`` to build its parser, does not import the sweep machinery.
_SOURCES = {
    "executors": (
        "DaskExecutor",
        "Executor",
        "InProcessExecutor",
        "PoolExecutor",
        "WorkerLost",
        "make_executor",
    ),
    "runner": ("SweepInterrupted", "SweepSummary", "run_sweep"),
    "spec": ("Axis", "RunSpec", "SweepSpec", "builtin_sweeps", "load_sweep", "sweep_from_dict"),
    "store": ("SweepStore", "read_table", "write_table"),
}
_WHERE = {name: mod for mod, names in _SOURCES.items() for name in names}

__all__ = [
    "Axis",
    "DaskExecutor",
    "Executor",
    "InProcessExecutor",
    "PoolExecutor",
    "RunSpec",
    "SweepInterrupted",
    "SweepSpec",
    "SweepStore",
    "SweepSummary",
    "WorkerLost",
    "builtin_sweeps",
    "load_sweep",
    "make_executor",
    "read_table",
    "run_sweep",
    "sweep_from_dict",
    "write_table",
]


def __getattr__(name: str) -> Any:
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{mod}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
