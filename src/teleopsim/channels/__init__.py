"""Communication channel: delay profiles and the ideal interpolating channel (docs/model.md §4)."""

from teleopsim.channels.delays import (
    DELAYS,
    ConstantDelay,
    DelayProfile,
    ExponentialDelay,
    PiecewiseLinearDelay,
    SinusoidalDelay,
)
from teleopsim.channels.ideal import IdealChannel

__all__ = [
    "DELAYS",
    "ConstantDelay",
    "DelayProfile",
    "ExponentialDelay",
    "IdealChannel",
    "PiecewiseLinearDelay",
    "SinusoidalDelay",
]
