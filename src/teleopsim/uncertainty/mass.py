"""Mass uncertainty: the true masses ``m_k(t) = m_k,nominal (1 + delta_k(t))`` (docs/model.md §3).

The controller knows only the nominal masses; the plant uses the true ones. Every profile is
reduced to coefficients ``(c, A, w, phi)`` per mass with ``delta_k(t) = c + A sin(w t + phi)``,
the form the compiled simulator evaluates.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from teleopsim._errors import ParameterError, check_finite, check_nonnegative
from teleopsim.models.base import FloatArray

__all__ = [
    "MASS_UNCERTAINTIES",
    "ConstantMassUncertainty",
    "MassUncertainty",
    "NoMassUncertainty",
    "RandomMassUncertainty",
    "SinusoidalMassUncertainty",
]


class MassUncertainty(ABC):
    """A mass perturbation ``delta_k(t)`` applied to every mass of one arm."""

    kind: ClassVar[str]

    @abstractmethod
    def coefficients(self, n_masses: int, stream: int = 0) -> FloatArray:
        """Coefficients ``(c, A, w, phi)`` per mass, shape (n_masses, 4).

        ``stream`` separates the random draws of different arms sharing a seed.
        """

    def to_dict(self) -> dict[str, object]:
        """The profile as scenario-file keys (``kind`` first)."""
        return {"kind": self.kind, **asdict(self)}  # type: ignore[call-overload]


def _check_delta_bound(field: str, bound: float, value: object) -> None:
    if bound >= 1.0:
        raise ParameterError(field, "must keep |delta| < 1 so that masses stay positive", value)


@dataclass(frozen=True, kw_only=True)
class NoMassUncertainty(MassUncertainty):
    """True masses equal the nominal ones."""

    kind: ClassVar[str] = "none"

    def coefficients(self, n_masses: int, stream: int = 0) -> FloatArray:
        return np.zeros((n_masses, 4))


@dataclass(frozen=True, kw_only=True)
class SinusoidalMassUncertainty(MassUncertainty):
    """``delta(t) = amplitude sin(frequency t + phase)`` on every mass (paper default 0.1 sin t).

    Parameters
    ----------
    amplitude : float
        Relative amplitude (-), ``|amplitude| < 1``.
    frequency : float
        Angular frequency (rad/s).
    phase : float
        Phase (rad).
    """

    amplitude: float = 0.1
    frequency: float = 1.0
    phase: float = 0.0

    kind: ClassVar[str] = "sinusoid"

    def __post_init__(self) -> None:
        amp = check_finite("amplitude", self.amplitude)
        _check_delta_bound("amplitude", abs(amp), amp)
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "frequency", check_nonnegative("frequency", self.frequency))
        object.__setattr__(self, "phase", check_finite("phase", self.phase))

    def coefficients(self, n_masses: int, stream: int = 0) -> FloatArray:
        c = np.zeros((n_masses, 4))
        c[:, 1] = self.amplitude
        c[:, 2] = self.frequency
        c[:, 3] = self.phase
        return c


@dataclass(frozen=True, kw_only=True)
class ConstantMassUncertainty(MassUncertainty):
    """A constant relative error ``delta = value`` on every mass."""

    value: float = 0.1

    kind: ClassVar[str] = "constant"

    def __post_init__(self) -> None:
        v = check_finite("value", self.value)
        _check_delta_bound("value", abs(v), v)
        object.__setattr__(self, "value", v)

    def coefficients(self, n_masses: int, stream: int = 0) -> FloatArray:
        c = np.zeros((n_masses, 4))
        c[:, 0] = self.value
        return c


@dataclass(frozen=True, kw_only=True)
class RandomMassUncertainty(MassUncertainty):
    """A constant ``delta_k`` per mass drawn uniformly from ``[-bound, bound]``.

    The draw uses ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(stream,)))``, so the
    same seed gives the same masses, and the master (stream 0) and slave (stream 1) get
    independent draws.

    Parameters
    ----------
    bound : float
        Half-width of the uniform draw (-), ``0 <= bound < 1``.
    seed : int
        Seed of the draw, >= 0.
    """

    bound: float = 0.1
    seed: int = 0

    kind: ClassVar[str] = "random"

    def __post_init__(self) -> None:
        b = check_nonnegative("bound", self.bound)
        _check_delta_bound("bound", b, b)
        object.__setattr__(self, "bound", b)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("seed", "must be an integer >= 0", self.seed)

    def draws(self, n_masses: int, stream: int = 0) -> FloatArray:
        """The drawn ``delta_k``, shape (n_masses,)."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(stream,)))
        return rng.uniform(-self.bound, self.bound, size=n_masses)

    def coefficients(self, n_masses: int, stream: int = 0) -> FloatArray:
        c = np.zeros((n_masses, 4))
        c[:, 0] = self.draws(n_masses, stream)
        return c


#: Mass uncertainty classes by scenario name (``uncertainty.kind``).
MASS_UNCERTAINTIES: dict[str, type[MassUncertainty]] = {
    cls.kind: cls
    for cls in (
        NoMassUncertainty,
        SinusoidalMassUncertainty,
        ConstantMassUncertainty,
        RandomMassUncertainty,
    )
}
