"""Parametric uncertainty, disturbances and payload changes (docs/model.md §3)."""

from teleopsim.uncertainty.disturbance import Disturbance
from teleopsim.uncertainty.mass import (
    MASS_UNCERTAINTIES,
    ConstantMassUncertainty,
    MassUncertainty,
    NoMassUncertainty,
    RandomMassUncertainty,
    SinusoidalMassUncertainty,
)
from teleopsim.uncertainty.payload import Payload

__all__ = [
    "MASS_UNCERTAINTIES",
    "ConstantMassUncertainty",
    "Disturbance",
    "MassUncertainty",
    "NoMassUncertainty",
    "Payload",
    "RandomMassUncertainty",
    "SinusoidalMassUncertainty",
]
