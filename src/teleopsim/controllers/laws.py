"""Controller parameter objects: NFTSMC and ANFTSMC (the paper's) and baselines.

The equations are in :mod:`teleopsim.controllers._kernels`; these classes validate and pack
parameters. Defaults are the paper's values (Sec. V) where it gives them; the parameters it
leaves out (``K``, ``a``, ``gamma_j``, ``cj_init``) default to the values chosen by the study
documented in ``docs/parameters.md`` and written into the ``paper-*-v1`` scenarios.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from teleopsim._errors import (
    ParameterError,
    check_in_open_interval,
    check_nonnegative,
    check_positive,
)
from teleopsim.controllers import _kernels
from teleopsim.controllers.base import Controller
from teleopsim.models.base import FloatArray

__all__ = ["ANFTSMC", "CONTROLLERS", "NFTSMC", "BoundaryLayerSMC", "ComputedTorque", "PDGravity"]


def _set(obj: object, name: str, value: float) -> None:
    object.__setattr__(obj, name, value)


def _check_surface(obj: NFTSMC | ANFTSMC) -> None:
    _set(obj, "alpha", check_in_open_interval("alpha", obj.alpha, 1.0, 2.0))
    beta = check_positive("beta", obj.beta)
    if not beta > obj.alpha:
        raise ParameterError("beta", f"must be > alpha = {obj.alpha:g}", obj.beta)
    _set(obj, "beta", beta)
    _set(obj, "K1", check_positive("K1", obj.K1))
    _set(obj, "K2", check_positive("K2", obj.K2))
    _set(obj, "K", check_nonnegative("K", obj.K))
    _set(obj, "boundary_layer", check_nonnegative("boundary_layer", obj.boundary_layer))


@dataclass(frozen=True, kw_only=True)
class _PDGains(Controller):
    """Proportional and derivative gains shared by PD and computed torque."""

    kp: float = 100.0
    kd: float = 20.0

    def __post_init__(self) -> None:
        _set(self, "kp", check_nonnegative("kp", self.kp))
        _set(self, "kd", check_positive("kd", self.kd))

    def _param_list(self) -> list[float]:
        return [self.kp, self.kd]


@dataclass(frozen=True, kw_only=True)
class PDGravity(_PDGains):
    """PD with nominal gravity compensation, ``u = G0(q) + kp e1 + kd e2``.

    The smooth loop the convergence tests use. For the slave, ``e1, e2`` are taken against the
    delayed reference and its chain-rule velocity (SPEC 4).

    Parameters
    ----------
    kp : float
        Proportional gain (N m/rad).
    kd : float
        Derivative gain (N m s/rad).
    """

    kind: ClassVar[str] = "pd"
    kernel_id: ClassVar[int] = _kernels.PD


@dataclass(frozen=True, kw_only=True)
class ComputedTorque(_PDGains):
    """Computed-torque control on the nominal model.

    ``u = M0 (q_r'' + kp e1 + kd e2) + C0 q' + G0``.

    Parameters
    ----------
    kp : float
        Proportional gain (1/s^2).
    kd : float
        Derivative gain (1/s).
    """

    kind: ClassVar[str] = "ctc"
    kernel_id: ClassVar[int] = _kernels.CTC


@dataclass(frozen=True, kw_only=True)
class BoundaryLayerSMC(Controller):
    """Classical sliding mode with a boundary layer on ``s = e2 + lam e1``.

    ``u = M0 (q_r'' + lam e2 + k sat(s / b)) + C0 q' + G0``.

    Parameters
    ----------
    lam : float
        Surface slope (1/s).
    k : float
        Switching gain (rad/s^2).
    boundary_layer : float
        Layer width ``b`` (rad/s); 0 gives the discontinuous ``sign(s)``.
    """

    lam: float = 5.0
    k: float = 20.0
    boundary_layer: float = 0.05

    kind: ClassVar[str] = "smc"
    kernel_id: ClassVar[int] = _kernels.SMC

    def __post_init__(self) -> None:
        _set(self, "lam", check_positive("lam", self.lam))
        _set(self, "k", check_nonnegative("k", self.k))
        _set(self, "boundary_layer", check_nonnegative("boundary_layer", self.boundary_layer))

    def _param_list(self) -> list[float]:
        return [self.lam, self.k, self.boundary_layer]


@dataclass(frozen=True, kw_only=True)
class NFTSMC(Controller):
    """Nonsingular fast terminal sliding mode control, (6)-(9).

    ``s = e1 + K1 sig^beta(e1) + K2 sig^alpha(e2)``, ``u = u_eq + M0 (K s + rho sign(s))``,
    ``rho = c0 + c1 ||q|| + c2 ||q'||^2``, with ``u_eq`` of (7).

    Parameters
    ----------
    alpha : float
        Surface exponent, ``1 < alpha < 2`` (paper: 1.5).
    beta : float
        Surface exponent, ``beta > alpha`` (paper: 2).
    K1, K2 : float
        Surface gains, > 0 (paper: 1, 1).
    K : float
        Reaching gain (1/s^2 per unit of ``s``), >= 0; not given by the paper.
    c0, c1, c2 : float
        Uncertainty bound coefficients (paper: 9.5, 2.2, 2.8).
    boundary_layer : float
        0 (default) for ``sign(s)``; ``b > 0`` for ``sat(s / b)``.

    References
    ----------
    Ounissi and Ben Romdhane (2020), eqs. (6)-(9); ``M0`` in (9) per SPEC 6.
    """

    alpha: float = 1.5
    beta: float = 2.0
    K1: float = 1.0
    K2: float = 1.0
    K: float = 5.0
    c0: float = 9.5
    c1: float = 2.2
    c2: float = 2.8
    boundary_layer: float = 0.0

    kind: ClassVar[str] = "nftsmc"
    kernel_id: ClassVar[int] = _kernels.NFTSMC

    def __post_init__(self) -> None:
        _check_surface(self)
        for name in ("c0", "c1", "c2"):
            _set(self, name, check_nonnegative(name, getattr(self, name)))

    def _param_list(self) -> list[float]:
        return [
            self.alpha,
            self.beta,
            self.K1,
            self.K2,
            self.K,
            self.c0,
            self.c1,
            self.c2,
            self.boundary_layer,
        ]


@dataclass(frozen=True, kw_only=True)
class ANFTSMC(Controller):
    """Adaptive NFTSMC, (6), (7), (16), (26), with the drift remedies of SPEC 5 as options.

    ``u = u_eq + M0 (K s + rho_hat sign(s))``, ``rho_hat = a + c0_hat + c1_hat ||q||
    + c2_hat ||q'||^2`` and ``d/dt cj_hat = gamma_j (w phi_j - leakage cj_hat)`` with
    ``w = sum_k |s_k| |e2_k|^(alpha-1)`` and ``phi = (1, ||q||, ||q'||^2)``.

    Parameters
    ----------
    alpha, beta, K1, K2, K, boundary_layer :
        As in :class:`NFTSMC`.
    a : float
        Constant added to the estimated bound, >= 0.
    gamma_0, gamma_1, gamma_2 : float
        Adaptation rates, >= 0.
    c0_init, c1_init, c2_init : float
        Initial estimates ``cj_hat(0)``, >= 0.
    leakage : float
        Sigma-modification rate ``sigma`` (1/s); 0 (default) is the paper's literal law.
    dead_zone : float
        Joint ``k`` adapts only while ``|s_k| > dead_zone``; 0 (default) is off.
    c_max : float or sequence of 3 floats
        Projection: each estimate ``cj_hat`` kept within ``[0, cj_max]``; one number bounds
        all three, three numbers ``(c0_max, c1_max, c2_max)`` bound each its own; ``inf``
        (default) is off for that estimate.

    References
    ----------
    Ounissi and Ben Romdhane (2020), eqs. (16) and (26), corrected per SPEC 6.
    """

    alpha: float = 1.5
    beta: float = 2.0
    K1: float = 1.0
    K2: float = 1.0
    K: float = 5.0
    a: float = 0.5
    gamma_0: float = 1.0
    gamma_1: float = 1.0
    gamma_2: float = 1.0
    c0_init: float = 0.0
    c1_init: float = 0.0
    c2_init: float = 0.0
    leakage: float = 0.0
    dead_zone: float = 0.0
    c_max: float | tuple[float, float, float] = math.inf
    boundary_layer: float = 0.0

    kind: ClassVar[str] = "anftsmc"
    kernel_id: ClassVar[int] = _kernels.ANFTSMC
    state_names: ClassVar[tuple[str, ...]] = ("c0_hat", "c1_hat", "c2_hat")

    def __post_init__(self) -> None:
        _check_surface(self)
        for name in ("a", "gamma_0", "gamma_1", "gamma_2", "leakage", "dead_zone"):
            _set(self, name, check_nonnegative(name, getattr(self, name)))
        if isinstance(self.c_max, (int, float)) and not isinstance(self.c_max, bool):
            _set(self, "c_max", check_positive("c_max", self.c_max, allow_inf=True))
        else:
            if isinstance(self.c_max, (str, bytes)) or not isinstance(self.c_max, Sequence):
                raise ParameterError("c_max", "must be a number or a list of 3 numbers", self.c_max)
            if len(self.c_max) != 3:
                raise ParameterError(
                    "c_max", "must have 3 entries (c0_max, c1_max, c2_max)", self.c_max
                )
            each = tuple(
                check_positive(f"c_max[{j}]", v, allow_inf=True) for j, v in enumerate(self.c_max)
            )
            _set(self, "c_max", each)
        for j, bound in enumerate(self.c_max_each):
            name = f"c{j}_init"
            v = check_nonnegative(name, getattr(self, name))
            if v > bound:
                where = "c_max" if isinstance(self.c_max, float) else f"c_max[{j}]"
                raise ParameterError(name, f"must be <= {where} = {bound:g}", v)
            _set(self, name, v)

    @property
    def c_max_each(self) -> tuple[float, float, float]:
        """The projection bounds ``(c0_max, c1_max, c2_max)``, one per estimate."""
        if isinstance(self.c_max, tuple):
            return self.c_max
        return (self.c_max, self.c_max, self.c_max)

    def _param_list(self) -> list[float]:
        return [
            self.alpha,
            self.beta,
            self.K1,
            self.K2,
            self.K,
            self.a,
            self.gamma_0,
            self.gamma_1,
            self.gamma_2,
            self.leakage,
            self.dead_zone,
            self.c_max_each[0],
            self.boundary_layer,
            self.c_max_each[1],
            self.c_max_each[2],
        ]

    def initial_state(self) -> FloatArray:
        x = np.zeros(_kernels.NX)
        x[:3] = (self.c0_init, self.c1_init, self.c2_init)
        return x


#: Controller classes by scenario name (``controller.kind``).
CONTROLLERS: dict[str, type[Controller]] = {
    cls.kind: cls for cls in (PDGravity, NFTSMC, ANFTSMC, ComputedTorque, BoundaryLayerSMC)
}
