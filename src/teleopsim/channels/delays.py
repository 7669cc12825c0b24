"""Time-varying communication delay profiles ``T(t)`` (docs/model.md §4).

Each profile is a frozen dataclass validated on construction. A profile must satisfy
``T(t) >= 0`` and ``T'(t) < 1`` for all ``t >= 0``: otherwise a later sample would arrive before
an earlier one and ``t - T(t)`` would not be increasing. Profiles that break this are rejected
with a :class:`~teleopsim._errors.ParameterError` naming the parameter.

``T`` is a function of the receiver's (slave's) time: the slave at time ``t`` sees the master's
sample sent at ``t - T(t)``.
"""

from __future__ import annotations

import csv
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from teleopsim._errors import (
    ParameterError,
    check_finite,
    check_nonnegative,
)
from teleopsim.channels import _kernels
from teleopsim.models.base import FloatArray

__all__ = [
    "DELAYS",
    "ConstantDelay",
    "DelayProfile",
    "ExponentialDelay",
    "PiecewiseLinearDelay",
    "SinusoidalDelay",
]


class DelayProfile(ABC):
    """A delay profile ``T(t)`` with its first two derivatives."""

    kind: ClassVar[str]
    kernel_id: ClassVar[int]

    @abstractmethod
    def kernel_params(self) -> FloatArray:
        """The parameter vector read by :func:`teleopsim.channels._kernels.delay_eval`."""

    def kinks(self) -> tuple[float, ...]:
        """Receiver times where ``T'`` jumps (the integrator splits its step there)."""
        return ()

    def evaluate(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(T, T', T'')`` at the times ``t`` (s), each with the shape of ``t``."""
        t = np.asarray(t, dtype=float)
        flat = np.ascontiguousarray(t.reshape(-1))
        out = np.empty((3, flat.size))
        _kernels.delay_eval_many(self.kernel_id, self.kernel_params(), flat, out)
        return out[0].reshape(t.shape), out[1].reshape(t.shape), out[2].reshape(t.shape)

    def __call__(self, t: ArrayLike) -> FloatArray:
        """The delay ``T(t)`` (s)."""
        return self.evaluate(t)[0]

    def arrival_time(self, t_sent: float) -> float:
        """The receiver time ``t`` at which the sample sent at ``t_sent`` arrives.

        Solves ``t - T(t) = t_sent``; the solution is unique because ``T' < 1``.
        """
        p = self.kernel_params()

        def gap(t: float) -> float:
            return t - _kernels.delay_eval(self.kernel_id, p, t)[0] - t_sent

        lo = max(t_sent, 0.0)
        if gap(lo) >= 0.0:
            return lo
        width = 1.0
        while gap(lo + width) < 0.0:
            width *= 2.0
            if width > 1e9:  # pragma: no cover - excluded by validation
                raise RuntimeError("delay profile never delivers the sample")
        hi = lo + width
        # bisection to the last bit: gap is strictly increasing (T' < 1), ~60 iterations
        while True:
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                return hi
            if gap(mid) < 0.0:
                lo = mid
            else:
                hi = mid

    def to_dict(self) -> dict[str, object]:
        """The profile as scenario-file keys (``kind`` first)."""
        from dataclasses import asdict

        return {"kind": self.kind, **asdict(self)}  # type: ignore[call-overload]


def _order_error(requirement_detail: str, value: object) -> ParameterError:
    return ParameterError(
        "delay",
        "must satisfy T(t) >= 0 and T'(t) < 1 for t >= 0 (otherwise samples arrive out of "
        f"order); {requirement_detail}",
        value,
    )


@dataclass(frozen=True, kw_only=True)
class ConstantDelay(DelayProfile):
    """``T(t) = value`` (s)."""

    value: float = 0.5

    kind: ClassVar[str] = "constant"
    kernel_id: ClassVar[int] = _kernels.CONSTANT

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", check_nonnegative("value", self.value))

    def kernel_params(self) -> FloatArray:
        return np.array([self.value])


@dataclass(frozen=True, kw_only=True)
class ExponentialDelay(DelayProfile):
    """``T(t) = final - amplitude * exp(-rate * t)`` (s); the paper's is (1, 0.5, 0.5).

    Parameters
    ----------
    final : float
        Delay as ``t -> inf`` (s).
    amplitude : float
        ``final - T(0)`` (s).
    rate : float
        Decay rate (1/s), >= 0.
    """

    final: float = 1.0
    amplitude: float = 0.5
    rate: float = 0.5

    kind: ClassVar[str] = "exponential"
    kernel_id: ClassVar[int] = _kernels.EXPONENTIAL

    def __post_init__(self) -> None:
        final = check_finite("final", self.final)
        amp = check_finite("amplitude", self.amplitude)
        rate = check_nonnegative("rate", self.rate)
        if final - amp < 0:
            raise ParameterError("amplitude", "must be <= final so that T(0) >= 0", amp)
        if final < 0:
            raise ParameterError("final", "must be >= 0", final)
        if amp * rate >= 1.0:
            raise _order_error(f"max T' = amplitude * rate = {amp * rate:g} >= 1", amp * rate)
        object.__setattr__(self, "final", final)
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "rate", rate)

    def kernel_params(self) -> FloatArray:
        return np.array([self.final, self.amplitude, self.rate])


@dataclass(frozen=True, kw_only=True)
class SinusoidalDelay(DelayProfile):
    """``T(t) = mean + amplitude * sin(frequency * t + phase)`` (s).

    Requires ``mean >= |amplitude|`` and ``|amplitude| * frequency < 1``.
    """

    mean: float = 0.5
    amplitude: float = 0.2
    frequency: float = 1.0
    phase: float = 0.0

    kind: ClassVar[str] = "sinusoid"
    kernel_id: ClassVar[int] = _kernels.SINUSOID

    def __post_init__(self) -> None:
        mean = check_finite("mean", self.mean)
        amp = check_finite("amplitude", self.amplitude)
        freq = check_nonnegative("frequency", self.frequency)
        phase = check_finite("phase", self.phase)
        if mean < abs(amp):
            raise ParameterError("mean", f"must be >= |amplitude| = {abs(amp):g} so T >= 0", mean)
        if abs(amp) * freq >= 1.0:
            raise _order_error(f"max T' = |amplitude| * frequency = {abs(amp) * freq:g} >= 1", amp)
        for name, v in (("mean", mean), ("amplitude", amp), ("frequency", freq), ("phase", phase)):
            object.__setattr__(self, name, v)

    def kernel_params(self) -> FloatArray:
        return np.array([self.mean, self.amplitude, self.frequency, self.phase])


@dataclass(frozen=True, kw_only=True)
class PiecewiseLinearDelay(DelayProfile):
    """Piecewise-linear ``T(t)`` through the knots ``(times[k], values[k])``, constant outside.

    Build one from a measured trace with :meth:`from_csv`.
    """

    times: tuple[float, ...] = field(default=(0.0, 1.0))
    values: tuple[float, ...] = field(default=(0.5, 0.5))

    kind: ClassVar[str] = "piecewise_linear"
    kernel_id: ClassVar[int] = _kernels.PIECEWISE_LINEAR

    def __post_init__(self) -> None:
        times = _float_tuple("times", self.times)
        values = _float_tuple("values", self.values)
        if len(times) == 0:
            raise ParameterError("times", "must hold at least one knot", list(times))
        if len(times) != len(values):
            raise ParameterError(
                "values", f"must have as many entries as times ({len(times)})", list(values)
            )
        for k in range(1, len(times)):
            if not times[k] > times[k - 1]:
                raise ParameterError(f"times[{k}]", "must be strictly increasing", times[k])
        for k, v in enumerate(values):
            if v < 0:
                raise ParameterError(f"values[{k}]", "must be >= 0 (a delay)", v)
        for k in range(1, len(times)):
            slope = (values[k] - values[k - 1]) / (times[k] - times[k - 1])
            if slope >= 1.0:
                raise _order_error(f"slope {slope:g} between knots {k - 1} and {k} is >= 1", slope)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

    @classmethod
    def from_csv(cls, path: str | Path) -> PiecewiseLinearDelay:
        """Read a trace with a header naming columns ``t`` and ``delay`` (both in seconds).

        Raises
        ------
        ParameterError
            Naming ``file`` (and the line) for a file that is not UTF-8 text, lacks the
            columns, or has a row without two numbers under them.
        """
        path = Path(path)
        times: list[float] = []
        values: list[float] = []
        try:
            with path.open(newline="", encoding="utf-8") as fh:
                reader = csv.DictReader(fh)
                cols = reader.fieldnames or []
                if "t" not in cols or "delay" not in cols:
                    raise ParameterError(
                        "file", "must be a CSV with columns 't' and 'delay'", str(path)
                    )
                for row in reader:
                    line = f"line {reader.line_num} of {path.name}"
                    cells = (row.get("t"), row.get("delay"))
                    if any(c is None for c in cells):
                        raise ParameterError("file", f"{line} must give both 't' and 'delay'", row)
                    try:
                        t, d = (float(c) for c in cells)  # type: ignore[arg-type]
                    except ValueError:
                        raise ParameterError(
                            "file", f"{line} must hold numbers", list(cells)
                        ) from None
                    times.append(t)
                    values.append(d)
        except (UnicodeDecodeError, csv.Error):
            raise ParameterError("file", "must be a UTF-8 text CSV file", str(path)) from None
        return cls(times=tuple(times), values=tuple(values))

    def kinks(self) -> tuple[float, ...]:
        return self.times

    def kernel_params(self) -> FloatArray:
        return np.concatenate(([float(len(self.times))], self.times, self.values))

    def to_dict(self) -> dict[str, object]:
        return {"kind": self.kind, "times": list(self.times), "values": list(self.values)}


def _float_tuple(name: str, value: object) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ParameterError(name, "must be a list of numbers", value)
    out = tuple(check_finite(f"{name}[{k}]", v) for k, v in enumerate(value))
    if any(math.isnan(v) for v in out):  # pragma: no cover - check_finite already refuses
        raise ParameterError(name, "must not contain NaN", value)
    return out


#: Delay profile classes by scenario name (``channel.delay.kind``).
DELAYS: dict[str, type[DelayProfile]] = {
    cls.kind: cls
    for cls in (ConstantDelay, ExponentialDelay, SinusoidalDelay, PiecewiseLinearDelay)
}
