"""Explicit Runge-Kutta methods as data: a Butcher table chosen by name.

The compiled loop (:mod:`teleopsim.sim._kernel`) runs any explicit table; its first stage is
always at ``c = 0`` and is reused as the acceleration sample that the channel stores.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teleopsim._errors import ParameterError
from teleopsim.models.base import FloatArray

__all__ = ["INTEGRATORS", "ButcherTable", "get_integrator"]


@dataclass(frozen=True)
class ButcherTable:
    """An explicit Runge-Kutta method ``(A, b, c)`` of the given classical ``order``."""

    name: str
    A: FloatArray
    b: FloatArray
    c: FloatArray
    order: int

    def __post_init__(self) -> None:
        s = len(self.b)
        if self.A.shape != (s, s) or self.c.shape != (s,):
            raise ValueError(f"{self.name}: inconsistent Butcher table shapes")
        if np.any(np.triu(self.A) != 0.0):
            raise ValueError(f"{self.name}: only explicit methods (strictly lower A) are supported")
        if self.c[0] != 0.0:
            raise ValueError(f"{self.name}: the first stage must be at c = 0")


INTEGRATORS: dict[str, ButcherTable] = {
    "euler": ButcherTable("euler", np.zeros((1, 1)), np.array([1.0]), np.array([0.0]), 1),
    "rk4": ButcherTable(
        "rk4",
        np.array(
            [[0.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]
        ),
        np.array([1.0, 2.0, 2.0, 1.0]) / 6.0,
        np.array([0.0, 0.5, 0.5, 1.0]),
        4,
    ),
}


def get_integrator(name: str) -> ButcherTable:
    """Return the Butcher table called ``name``; unknown names list the valid ones."""
    try:
        return INTEGRATORS[name]
    except KeyError:
        raise ParameterError(
            "simulation.integrator", "must be one of " + ", ".join(map(repr, INTEGRATORS)), name
        ) from None
