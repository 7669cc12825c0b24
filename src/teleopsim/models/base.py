"""The manipulator interface shared by every model.

A model is a frozen, keyword-only dataclass of physical parameters in SI units. It exposes the
rigid-body terms of (1), ``M(q) q'' + C(q, q') q' + G(q) = u + P(t)``, as NumPy functions for
analysis and tests, and packs itself into a ``kind`` id plus a parameter vector for the compiled
simulator (:mod:`teleopsim.models._kernels`). Both paths evaluate the same compiled code.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from teleopsim.models import _kernels

FloatArray = NDArray[np.float64]

__all__ = ["FloatArray", "Manipulator"]


class Manipulator(ABC):
    """An n-joint rigid manipulator, ``M(q) q'' + C(q, q') q' + G(q) = tau``.

    Subclasses define :attr:`kind` (the scenario name), :attr:`kernel_id`, :attr:`n_joints`,
    :attr:`mass_names` (the masses that mass uncertainty scales) and :meth:`kernel_params`.
    """

    kind: ClassVar[str]
    kernel_id: ClassVar[int]
    n_joints: ClassVar[int]
    mass_names: ClassVar[tuple[str, ...]]

    @abstractmethod
    def kernel_params(self) -> FloatArray:
        """The parameter vector ``p`` read by the compiled kernels."""

    @abstractmethod
    def coriolis_matrix(
        self, q: ArrayLike, dq: ArrayLike, factorisation: str = "christoffel"
    ) -> FloatArray:
        """The matrix ``C(q, dq)`` (shape (n, n)); ``C dq`` is the same for every factorisation."""

    # ----------------------------------------------------------------- shared NumPy front end
    def nominal_masses(self) -> FloatArray:
        """The nominal value of each mass in :attr:`mass_names` (kg)."""
        return np.array([getattr(self, name) for name in self.mass_names], dtype=float)

    def terms(
        self,
        q: ArrayLike,
        dq: ArrayLike,
        mass_scale: ArrayLike | None = None,
        payload: float = 0.0,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return ``(M, C dq, G)`` at one state.

        Parameters
        ----------
        q, dq : array_like, shape (n,)
            Joint positions (rad) and velocities (rad/s).
        mass_scale : array_like, shape (n_masses,), optional
            Multiplier of each nominal mass (default all ones).
        payload : float, optional
            Mass added at the tip (kg).
        """
        n = self.n_joints
        q = np.ascontiguousarray(q, dtype=float).reshape(n)
        dq = np.ascontiguousarray(dq, dtype=float).reshape(n)
        scale = (
            np.ones(len(self.mass_names))
            if mass_scale is None
            else np.ascontiguousarray(mass_scale, dtype=float).reshape(len(self.mass_names))
        )
        trig = np.empty(_kernels.N_TRIG)
        M = np.empty((n, n))
        Cdq = np.empty(n)
        G = np.empty(n)
        _kernels.model_trig(self.kernel_id, q, trig)
        _kernels.model_terms(
            self.kernel_id, self.kernel_params(), scale, float(payload), trig, dq, M, Cdq, G
        )
        return M, Cdq, G

    def mass_matrix(self, q: ArrayLike, **kw: object) -> FloatArray:
        """Inertia matrix ``M(q)``, shape (n, n), kg m^2."""
        return self.terms(q, np.zeros(self.n_joints), **kw)[0]  # type: ignore[arg-type]

    def coriolis_vector(self, q: ArrayLike, dq: ArrayLike, **kw: object) -> FloatArray:
        """Coriolis and centrifugal torques ``C(q, dq) dq``, shape (n,), N m."""
        return self.terms(q, dq, **kw)[1]  # type: ignore[arg-type]

    def gravity(self, q: ArrayLike, **kw: object) -> FloatArray:
        """Gravity torques ``G(q)``, shape (n,), N m."""
        return self.terms(q, np.zeros(self.n_joints), **kw)[2]  # type: ignore[arg-type]

    def forward_dynamics(
        self, q: ArrayLike, dq: ArrayLike, tau: ArrayLike, **kw: object
    ) -> FloatArray:
        """Joint accelerations ``q'' = M^-1 (tau - C dq - G)``, shape (n,), rad/s^2."""
        M, Cdq, G = self.terms(q, dq, **kw)  # type: ignore[arg-type]
        return np.linalg.solve(M, np.asarray(tau, dtype=float) - Cdq - G)

    def inverse_dynamics(
        self, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike, **kw: object
    ) -> FloatArray:
        """Joint torques ``tau = M q'' + C dq + G``, shape (n,), N m."""
        M, Cdq, G = self.terms(q, dq, **kw)  # type: ignore[arg-type]
        return M @ np.asarray(ddq, dtype=float) + Cdq + G
