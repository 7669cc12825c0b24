"""External disturbance ``P(t)`` acting on the joints, (1) and Sec. V (docs/model.md §3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from teleopsim._errors import ParameterError, check_finite, check_nonnegative
from teleopsim.models.base import FloatArray

__all__ = ["Disturbance"]


@dataclass(frozen=True, kw_only=True)
class Disturbance:
    """``P_j(t) = offset + amplitude sin(frequency t + phase)`` on every joint (N m).

    The paper's ``P(t) = sin t`` is the default. ``amplitude = 0`` switches it off.

    Parameters
    ----------
    amplitude : float
        Amplitude (N m).
    frequency : float
        Angular frequency (rad/s), >= 0.
    phase : float
        Phase (rad).
    offset : float
        Constant part (N m).
    """

    kind: str = "sinusoid"
    amplitude: float = 1.0
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    kinds: ClassVar[tuple[str, ...]] = ("sinusoid",)

    def __post_init__(self) -> None:
        if self.kind not in self.kinds:
            raise ParameterError("kind", "must be one of " + ", ".join(self.kinds), self.kind)
        object.__setattr__(self, "amplitude", check_finite("amplitude", self.amplitude))
        object.__setattr__(self, "frequency", check_nonnegative("frequency", self.frequency))
        object.__setattr__(self, "phase", check_finite("phase", self.phase))
        object.__setattr__(self, "offset", check_finite("offset", self.offset))

    def coefficients(self, n_joints: int) -> FloatArray:
        """Coefficients ``(offset, A, w, phi)`` per joint, shape (n_joints, 4)."""
        return np.tile([self.offset, self.amplitude, self.frequency, self.phase], (n_joints, 1))

    def __call__(self, t: float | FloatArray) -> FloatArray:
        """``P(t)`` on one joint (N m)."""
        return self.offset + self.amplitude * np.sin(self.frequency * np.asarray(t) + self.phase)
