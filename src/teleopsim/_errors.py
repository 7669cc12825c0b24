"""Error types shared by every part of teleopsim.

Bad input is reported once, at the boundary, by :class:`ParameterError`: its message names the
field (a dotted scenario key such as ``slave.controller.alpha``), what was required and what was
received. Inner loops trust their inputs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

__all__ = [
    "ParameterError",
    "check_choice",
    "check_finite",
    "check_in_open_interval",
    "check_name",
    "check_nonnegative",
    "check_positive",
    "check_vector",
    "shown",
]


class ParameterError(ValueError):
    """An invalid parameter, naming the field, the requirement and the value.

    Parameters
    ----------
    field : str
        Dotted name of the offending parameter, e.g. ``"slave.controller.alpha"``.
    requirement : str
        What the value must satisfy, e.g. ``"must lie in (1, 2)"``.
    value : object
        The value received; the message quotes at most :data:`MAX_SHOWN` characters of it.
    """

    def __init__(self, field: str, requirement: str, value: Any) -> None:
        self.field = field
        self.requirement = requirement
        self.value = value
        super().__init__(f"{field}: {requirement}, got {shown(value)}")

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across worker processes
        return (type(self), (self.field, self.requirement, self.value))


#: Characters of a value quoted in an error message.
MAX_SHOWN = 200


def shown(value: Any) -> str:
    """``repr(value)`` cut to :data:`MAX_SHOWN` characters (a value nested too deeply to print
    is described, not printed)."""
    try:
        text = repr(value)
    except RecursionError:
        return f"<a {type(value).__name__} nested too deeply to show>"
    if len(text) <= MAX_SHOWN:
        return text
    return f"{text[:MAX_SHOWN]}... ({len(text)} characters)"


def check_name(field: str, value: Any) -> str:
    """Return ``value`` if it is a plain name usable as one path component.

    A name is letters, digits, ``.``, ``_`` and ``-``, starts with a letter or a digit (so not
    ``.`` or ``..``, nor a hidden file) and has at most 128 characters: an id that becomes a
    directory name (``runs/<id>/``) can never point outside its parent.
    """
    if not isinstance(value, str) or _NAME.fullmatch(value) is None:
        raise ParameterError(
            field,
            "must be a plain name: letters, digits, '.', '_', '-' (no path separators), "
            "starting with a letter or digit, at most 128 characters",
            value,
        )
    return value


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")


def _as_float(field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(field, "must be a number", value)
    return float(value)


def check_finite(field: str, value: Any) -> float:
    """Return ``value`` as a float, raising :class:`ParameterError` unless it is finite."""
    x = _as_float(field, value)
    if not math.isfinite(x):
        raise ParameterError(field, "must be a finite number", value)
    return x


def check_positive(field: str, value: Any, allow_inf: bool = False) -> float:
    """Return ``value`` as a float, requiring ``value > 0`` (and finite unless ``allow_inf``)."""
    x = _as_float(field, value)
    if math.isnan(x) or x <= 0 or (math.isinf(x) and not allow_inf):
        raise ParameterError(field, "must be > 0" + ("" if allow_inf else " and finite"), value)
    return x


def check_nonnegative(field: str, value: Any, allow_inf: bool = False) -> float:
    """Return ``value`` as a float, requiring ``value >= 0`` (and finite unless ``allow_inf``)."""
    x = _as_float(field, value)
    if math.isnan(x) or x < 0 or (math.isinf(x) and not allow_inf):
        raise ParameterError(field, "must be >= 0" + ("" if allow_inf else " and finite"), value)
    return x


def check_in_open_interval(field: str, value: Any, lo: float, hi: float) -> float:
    """Return ``value`` as a float, requiring ``lo < value < hi``."""
    x = _as_float(field, value)
    if not (lo < x < hi):
        raise ParameterError(field, f"must lie in ({lo:g}, {hi:g})", value)
    return x


def check_choice(field: str, value: Any, choices: Sequence[str]) -> str:
    """Return ``value`` if it is one of ``choices``; otherwise list the valid ones."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(field, "must be one of " + ", ".join(repr(c) for c in choices), value)
    return value


def check_vector(
    field: str, value: Any, n: int | None = None, finite: bool = True
) -> tuple[float, ...]:
    """Return ``value`` as a tuple of floats of length ``n`` (a scalar is broadcast to ``n``)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if n is None:
            raise ParameterError(field, "must be a list of numbers", value)
        value = [value] * n
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ParameterError(field, "must be a list of numbers", value)
    if n is not None and len(value) != n:
        raise ParameterError(field, f"must have {n} entries (one per joint)", value)
    check = check_finite if finite else _as_float
    return tuple(check(f"{field}[{i}]", v) for i, v in enumerate(value))
