"""Compiled manipulator dynamics: the only place the equations of motion are written.

Every function is a Numba ``njit`` kernel over plain arrays, writing into caller-owned output
buffers so that the simulation loop allocates nothing. A model is selected by an integer
``kind`` and described by a float parameter vector ``p``; the Python classes in this package
pack ``p`` and call these same kernels, so the Python API and the simulator cannot disagree.

The simulation loop calls the scalar forms (:func:`trig2`, :func:`trig2_near`, :func:`terms2`,
:func:`solve2`), which return tuples; the array forms (:func:`model_trig`, :func:`model_terms`)
wrap the same functions for the Python API and the tests. The trigonometric functions of ``q``
are evaluated once per integrator stage and shared by the true plant, the nominal model and
the controller; at a stage they are rotated from the node's (:func:`trig2_near`).

The kernels take arrays but never allocate or keep one, so they are compiled without Numba's
reference counting (``_nrt=False``): with it, every call from the simulation loop would pay
atomic increments and decrements on each array argument, which cost more than the dynamics.

Adding a two-joint model means a new ``kind`` branch in :func:`trig2` and :func:`terms2`; the
simulator and the controllers do not change. The loop is written for two joints; a model with
more joints would need it generalised (the array kernels here and in ``controllers`` are the
place to start).
"""

from __future__ import annotations

import numpy as np
from numba import njit

TWO_LINK_PLANAR = 0

# Size of the trig workspace: cos q1, sin q1, cos q2, sin q2.
N_TRIG = 4


@njit(cache=True, _nrt=False, inline="always")
def trig2(kind: int, q1: float, q2: float) -> tuple[float, float, float, float]:
    """``(cos q1, sin q1, cos q2, sin q2)``: the trigonometric functions a two-joint model uses.

    Two ``sincos`` calls per evaluation; the simulation loop evaluates them once per stage and
    shares them between the nominal model (the controller's) and the true plant.
    """
    return np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)


# Largest angle increment for which trig2_near uses its polynomials (rad)
SMALL_ANGLE = 1.0 / 32.0


@njit(cache=True, _nrt=False, inline="always")
def _sincos_small(d: float) -> tuple[float, float]:
    """``(sin d, 1 - cos d)`` for ``|d| <= SMALL_ANGLE`` by their Taylor series.

    Through ``d^7`` and ``d^8``: the first omitted terms, ``d^9 / 9!`` and ``d^10 / 10!``, are
    below 1e-19 and 1e-21, far under a rounding of the results.
    """
    d2 = d * d
    d4 = d2 * d2
    # Estrin's scheme: two independent halves, a shorter dependency chain than Horner's rule
    sn = d * ((1.0 - d2 * (1.0 / 6.0)) + d4 * (1.0 / 120.0 - d2 * (1.0 / 5040.0)))
    vc = d2 * ((0.5 - d2 * (1.0 / 24.0)) + d4 * (1.0 / 720.0 - d2 * (1.0 / 40320.0)))
    return sn, vc


@njit(cache=True, _nrt=False, inline="always")
def _rotate(c: float, s: float, d: float) -> tuple[float, float]:
    """``(cos(x + d), sin(x + d))`` from ``(cos x, sin x)`` for a small increment ``d``."""
    sd, vc = _sincos_small(d)
    return c - (c * vc + s * sd), s + (c * sd - s * vc)


@njit(cache=True, _nrt=False, inline="always")
def trig2_near(
    kind: int,
    q1: float,
    q2: float,
    q1n: float,
    q2n: float,
    c1n: float,
    s1n: float,
    c2n: float,
    s2n: float,
) -> tuple[float, float, float, float]:
    """:func:`trig2` at ``q``, from its values ``c1n, s1n, c2n, s2n`` at a nearby ``qn``.

    A Runge-Kutta stage is a small step away from the node it starts from, so its sines and
    cosines follow from the node's by the angle-sum identities with the sine and cosine of the
    increment as short series (:func:`_sincos_small`): no libm call. The results are within
    two roundings of the direct ones. An increment larger than ``SMALL_ANGLE`` (a large step or
    a fast arm) falls back to :func:`trig2`.
    """
    d1 = q1 - q1n
    d2 = q2 - q2n
    if abs(d1) > SMALL_ANGLE or abs(d2) > SMALL_ANGLE:
        return trig2(kind, q1, q2)
    c1, s1 = _rotate(c1n, s1n, d1)
    c2, s2 = _rotate(c2n, s2n, d2)
    return c1, s1, c2, s2


@njit(cache=True, _nrt=False, inline="always")
def terms2(
    kind: int,
    p: np.ndarray,
    scale1: float,
    scale2: float,
    payload: float,
    c1: float,
    s1: float,
    c2: float,
    s2: float,
    dq1: float,
    dq2: float,
) -> tuple[float, float, float, float, float, float, float]:
    """``(M11, M12, M22, (C dq)_1, (C dq)_2, G1, G2)`` of a two-joint model, on scalars.

    ``scale1, scale2`` multiply the nominal masses (``1 + delta_k(t)``, docs/model.md §3),
    ``payload`` is added at the tip, and ``c1, s1, c2, s2`` come from :func:`trig2`.
    :func:`model_terms` is the array form of the same function; see it for the equations.
    """
    m1 = p[0] * scale1
    m2 = p[1] * scale2 + payload
    l1 = p[2]
    l2 = p[3]
    g = p[4]
    c12 = c1 * c2 - s1 * s2  # cos(q1 + q2) by the angle-sum identity: no third libm call
    m2l2l2 = m2 * l2 * l2
    m2l1l2 = m2 * l1 * l2
    M12 = m2l2l2 + m2l1l2 * c2
    h = m2l1l2 * s2
    g2 = m2 * g * l2 * c12
    return (
        (m1 + m2) * l1 * l1 + m2l2l2 + 2.0 * m2l1l2 * c2,
        M12,
        m2l2l2,
        -h * dq2 * (2.0 * dq1 + dq2),
        h * dq1 * dq1,
        (m1 + m2) * g * l1 * c1 + g2,
        g2,
    )


@njit(cache=True, _nrt=False, inline="always")
def solve2(M11: float, M12: float, M22: float, b1: float, b2: float) -> tuple[float, float]:
    """Solve ``M x = b`` for a symmetric 2 x 2 ``M`` in closed form (by Cramer's rule)."""
    inv_det = 1.0 / (M11 * M22 - M12 * M12)
    return (M22 * b1 - M12 * b2) * inv_det, (M11 * b2 - M12 * b1) * inv_det


@njit(cache=True, _nrt=False)
def model_trig(kind: int, q: np.ndarray, trig: np.ndarray) -> None:
    """:func:`trig2` of ``q`` into ``trig = [cos q1, sin q1, cos q2, sin q2]``."""
    trig[0], trig[1], trig[2], trig[3] = trig2(kind, q[0], q[1])


@njit(cache=True, _nrt=False)
def model_terms(
    kind: int,
    p: np.ndarray,
    mass_scale: np.ndarray,
    payload: float,
    trig: np.ndarray,
    dq: np.ndarray,
    M: np.ndarray,
    Cdq: np.ndarray,
    G: np.ndarray,
) -> None:
    """Mass matrix ``M``, Coriolis/centrifugal vector ``C(q, dq) dq`` and gravity ``G``.

    The array form of :func:`terms2`, for the Python API and the tests.

    Parameters
    ----------
    kind : int
        Model id (``TWO_LINK_PLANAR``).
    p : ndarray
        Model parameters; two-link: ``[m1, m2, l1, l2, g]`` in kg, m, m/s^2.
    mass_scale : ndarray, shape (n_masses,)
        Multiplier of each nominal mass, ``1 + delta_k(t)`` (docs/model.md §3).
    payload : float
        Mass added at the tip (kg), on top of the scaled tip mass.
    trig : ndarray
        Output of :func:`model_trig` at the same ``q``.
    dq : ndarray, shape (n,)
        Joint velocities (rad/s).
    M, Cdq, G : ndarray
        Outputs, shapes (n, n), (n,), (n,).

    Notes
    -----
    Two-link planar arm, point masses at the link ends, angles from the horizontal, in the
    vertical plane (paper Sec. V with the corrections of docs/model.md §6)::

        M11 = (m1 + m2) l1^2 + m2 l2^2 + 2 m2 l1 l2 cos q2
        M12 = M21 = m2 l2^2 + m2 l1 l2 cos q2,   M22 = m2 l2^2
        h = m2 l1 l2 sin q2,   C dq = (-2 h dq1 dq2 - h dq2^2,  h dq1^2)
        G1 = (m1 + m2) g l1 cos q1 + m2 g l2 cos(q1 + q2),   G2 = m2 g l2 cos(q1 + q2)
    """
    M[0, 0], M[0, 1], M[1, 1], Cdq[0], Cdq[1], G[0], G[1] = terms2(
        kind, p, mass_scale[0], mass_scale[1], payload, trig[0], trig[1], trig[2], trig[3],
        dq[0], dq[1],
    )  # fmt: skip
    M[1, 0] = M[0, 1]


@njit(cache=True, _nrt=False, inline="always")
def solve_spd(M: np.ndarray, b: np.ndarray, x: np.ndarray, L: np.ndarray) -> None:
    """Solve ``M x = b`` for a symmetric positive definite ``M`` (closed form for n <= 2: the
    simulator's :func:`solve2`).

    ``L`` is an (n, n) workspace for the Cholesky factor when n > 2.
    """
    n = b.shape[0]
    if n == 1:
        x[0] = b[0] / M[0, 0]
    elif n == 2:
        x[0], x[1] = solve2(M[0, 0], M[0, 1], M[1, 1], b[0], b[1])
    else:
        for i in range(n):
            for j in range(i + 1):
                acc = M[i, j]
                for k in range(j):
                    acc -= L[i, k] * L[j, k]
                if i == j:
                    L[i, i] = np.sqrt(acc)
                else:
                    L[i, j] = acc / L[j, j]
        for i in range(n):  # forward substitution L y = b
            acc = b[i]
            for k in range(i):
                acc -= L[i, k] * x[k]
            x[i] = acc / L[i, i]
        for i in range(n - 1, -1, -1):  # back substitution L^T x = y
            acc = x[i]
            for k in range(i + 1, n):
                acc -= L[k, i] * x[k]
            x[i] = acc / L[i, i]
