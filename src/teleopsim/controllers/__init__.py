"""Controllers: the paper's NFTSMC and ANFTSMC, and baselines, behind one interface."""

from teleopsim.controllers.base import Controller
from teleopsim.controllers.laws import (
    ANFTSMC,
    CONTROLLERS,
    NFTSMC,
    BoundaryLayerSMC,
    ComputedTorque,
    PDGravity,
)

__all__ = [
    "ANFTSMC",
    "CONTROLLERS",
    "NFTSMC",
    "BoundaryLayerSMC",
    "ComputedTorque",
    "Controller",
    "PDGravity",
]
