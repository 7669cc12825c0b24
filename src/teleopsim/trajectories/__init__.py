"""Desired trajectories ``q_d(t)`` for the master (Sec. V: ``q_md = (cos t, cos t)``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from teleopsim._errors import ParameterError, check_finite, check_vector
from teleopsim.models.base import FloatArray

__all__ = ["TRAJECTORIES", "SinusoidTrajectory"]


@dataclass(frozen=True, kw_only=True)
class SinusoidTrajectory:
    """``q_d,j(t) = offset_j + amplitude_j cos(frequency_j t + phase_j)`` (rad).

    Each field is a float (all joints) or a list with one entry per joint. ``amplitude = 0``
    gives a set-point ``offset``.

    Parameters
    ----------
    amplitude : float or list of float
        Amplitude (rad).
    frequency : float or list of float
        Angular frequency (rad/s).
    phase : float or list of float
        Phase (rad).
    offset : float or list of float
        Mean position (rad).
    """

    kind: str = "sinusoid"
    amplitude: float | tuple[float, ...] = 1.0
    frequency: float | tuple[float, ...] = 1.0
    phase: float | tuple[float, ...] = 0.0
    offset: float | tuple[float, ...] = 0.0

    kinds: ClassVar[tuple[str, ...]] = ("sinusoid",)

    def __post_init__(self) -> None:
        if self.kind not in self.kinds:
            raise ParameterError("kind", "must be one of " + ", ".join(self.kinds), self.kind)
        for name in ("amplitude", "frequency", "phase", "offset"):
            v = getattr(self, name)
            if isinstance(v, (list, tuple)):
                object.__setattr__(self, name, check_vector(name, v))
            else:
                object.__setattr__(self, name, check_finite(name, v))

    def _vec(self, name: str, n: int) -> FloatArray:
        v = getattr(self, name)
        if isinstance(v, tuple):
            if len(v) != n:
                raise ParameterError(name, f"must have {n} entries (one per joint)", list(v))
            return np.array(v, dtype=float)
        return np.full(n, float(v))

    def coefficients(self, n_joints: int) -> FloatArray:
        """Kernel coefficients ``(offset, A, w, phi)`` per joint (cosine form), shape (n, 4).

        The kernel writes the derivatives with the sine and cosine of the phase itself
        (``-A w sin``, ``-A w^2 cos``), so that exact zeros stay exact: a zero phase gives a
        velocity of exactly 0 at ``t = 0``, where the sine form ``sin(w t + fl(pi/2))`` would
        give 6e-17.
        """
        c = np.empty((n_joints, 4))
        c[:, 0] = self._vec("offset", n_joints)
        c[:, 1] = self._vec("amplitude", n_joints)
        c[:, 2] = self._vec("frequency", n_joints)
        c[:, 3] = self._vec("phase", n_joints)
        return c

    def __call__(self, t: float | FloatArray, n_joints: int = 2) -> FloatArray:
        """``q_d(t)``, shape ``t.shape + (n_joints,)``."""
        c = self.coefficients(n_joints)
        t = np.asarray(t, dtype=float)[..., None]
        return c[:, 0] + c[:, 1] * np.cos(c[:, 2] * t + c[:, 3])

    def to_dict(self) -> dict[str, object]:
        def conv(v: float | tuple[float, ...]) -> float | list[float]:
            return list(v) if isinstance(v, tuple) else v

        return {
            "kind": self.kind,
            "amplitude": conv(self.amplitude),
            "frequency": conv(self.frequency),
            "phase": conv(self.phase),
            "offset": conv(self.offset),
        }


TRAJECTORIES: dict[str, type[SinusoidTrajectory]] = {"sinusoid": SinusoidTrajectory}
