"""The controller interface: a frozen parameter object that packs itself for the kernel."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict
from typing import ClassVar

import numpy as np

from teleopsim.controllers import _kernels
from teleopsim.models.base import FloatArray

__all__ = ["Controller"]


class Controller(ABC):
    """A control law of :mod:`teleopsim.controllers._kernels`, with its parameters.

    Subclasses are frozen, keyword-only dataclasses; :attr:`kind` is the scenario name,
    :attr:`kernel_id` the compiled law, :attr:`state_names` the names of its internal state
    (logged as ``chat{arm}{k}`` for ANFTSMC).
    """

    kind: ClassVar[str]
    kernel_id: ClassVar[int]
    state_names: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def _param_list(self) -> list[float]:
        """The leading entries of the kernel parameter vector."""

    def kernel_params(self) -> FloatArray:
        """The parameter vector (length ``NP``) read by ``control_law``."""
        p = np.zeros(_kernels.NP)
        vals = self._param_list()
        p[: len(vals)] = vals
        return p

    def initial_state(self) -> FloatArray:
        """The controller state at ``t = 0`` (length ``NX``, zero-padded)."""
        return np.zeros(_kernels.NX)

    @property
    def state_dim(self) -> int:
        """Number of meaningful entries of the controller state."""
        return len(self.state_names)

    def to_dict(self) -> dict[str, object]:
        """The controller as scenario-file keys (``kind`` first)."""
        return {"kind": self.kind, **asdict(self)}  # type: ignore[call-overload]
