"""Writers for results: CSV, NetCDF (xarray) and MATLAB (.mat) files, and metrics JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from teleopsim.sim.result import SimulationResult

__all__ = ["read_csv", "write_csv", "write_json", "write_mat", "write_netcdf"]


def write_csv(path: str | Path, cols: dict[str, np.ndarray]) -> None:
    """Write named columns as CSV with a header; floats in shortest round-trip form."""
    names = list(cols)
    data = np.column_stack([np.asarray(cols[k], dtype=float) for k in names])
    with Path(path).open("w", newline="") as fh:
        fh.write(",".join(names) + "\n")
        for row in data:
            fh.write(",".join(repr(float(x)) for x in row) + "\n")


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`write_csv` back into named columns."""
    with Path(path).open() as fh:
        names = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {k: data[:, i] for i, k in enumerate(names)}


def write_netcdf(path: str | Path, result: SimulationResult) -> None:
    """Write ``result.to_dataset()``; engine h5netcdf if installed, else SciPy's NetCDF3."""
    ds = result.to_dataset()
    try:  # h5netcdf writes NetCDF4 through h5py; without both, SciPy writes NetCDF3
        import h5netcdf  # noqa: F401
        import h5py  # noqa: F401

        engine = "h5netcdf"
    except ImportError:
        engine = "scipy"
    ds.to_netcdf(path, engine=engine)


def write_mat(path: str | Path, result: SimulationResult) -> None:
    """Write every column of ``result`` plus ``status`` and the scenario TOML to a .mat file."""
    from scipy.io import savemat

    data: dict[str, Any] = dict(result.columns())
    data["status"] = result.status
    data["message"] = result.message
    data["scenario_toml"] = result.scenario.to_toml()
    savemat(str(path), data, do_compression=True)


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON; non-finite floats become ``null``."""
    Path(path).write_text(json.dumps(_json_safe(obj), indent=2, sort_keys=False) + "\n")
