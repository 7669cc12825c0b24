"""Compiled control laws (SPEC 5). One function, :func:`control_law`, dispatches on ``kind``.

Every law sees the same inputs: its parameters ``p``, its state ``xc`` (the adaptive estimates
of ANFTSMC; empty otherwise), the measured state ``q, q'``, the tracking errors
``e1 = q_r - q`` and ``e2 = q_r' - q'``, the reference acceleration ``q_r''`` and the nominal
model ``M0, C0 q', G0`` at ``q``. It writes the torque ``u``, the sliding variable ``s`` it logs,
and the state derivative ``dxc``.

Parameter vectors (``NP`` floats, unused entries ignored):

=========  ========================================================================
PD         ``[kp, kd]``; ``u = G0 + kp e1 + kd e2``; logs ``s = e2 + (kp/kd) e1``
NFTSMC     ``[alpha, beta, K1, K2, K, c0, c1, c2, b]``                       (6)-(9)
ANFTSMC    ``[alpha, beta, K1, K2, K, a, g0, g1, g2, sigma, dz, c0max, b, c1max, c2max]``
           (6), (7), (16), (26)
CTC        ``[kp, kd]``; ``u = M0 (q_r'' + kp e1 + kd e2) + C0 q' + G0``
SMC        ``[lam, k, b]``; ``s = e2 + lam e1``,
           ``u = M0 (q_r'' + lam e2 + k sat(s / b)) + C0 q' + G0``
=========  ========================================================================

``b`` is a boundary-layer width: ``b > 0`` replaces ``sign(s)`` by ``sat(s / b)``; ``b = 0`` keeps
the discontinuous ``sign``.

Like the model kernels, these never allocate or keep an array and are compiled without Numba's
reference counting (``_nrt=False``), which would otherwise dominate their cost in the loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit

PD = 0
NFTSMC = 1
ANFTSMC = 2
CTC = 3
SMC = 4

NP = 16  # length of every controller parameter vector
NX = 3  # length of every controller state vector (ANFTSMC: c0_hat, c1_hat, c2_hat)
CMAX_INDEX = (11, 13, 14)  # where ANFTSMC's projection bounds c0_max, c1_max, c2_max sit in p


# The switching functions below are written without branches on the sign of their argument:
# on a sliding surface that sign flips from sample to sample, and each mispredicted branch
# costs more than the arithmetic. They return the same numbers as the branching definitions.


@njit(cache=True, _nrt=False, inline="always")
def _switch(s: float, b: float) -> float:
    """``sign(s)`` (0 at 0) if ``b == 0``, else ``sat(s / b)``."""
    if b > 0.0:  # fixed for a run: predictable
        return min(max(s / b, -1.0), 1.0)
    return (1.0 if s > 0.0 else 0.0) - (1.0 if s < 0.0 else 0.0)


@njit(cache=True, _nrt=False, inline="always")
def apow(ax: float, power: float) -> float:
    """``ax ** power`` for ``ax >= 0``, with the paper's exponents computed without ``pow``.

    ``power`` 1, 2 and 0.5 give ``ax``, ``ax * ax`` and ``sqrt(ax)``, which are what a correctly
    rounded ``pow`` returns, bit for bit. ``power`` 1.5 (the paper's ``alpha``) gives
    ``ax * sqrt(ax)``, within one rounding of ``pow``. Any other power calls ``pow``. ``pow`` is
    the costliest operation of a step (about 15 ns, a dozen times per step); these are free.
    """
    if power == 1.0:
        return ax
    if power == 2.0:
        return ax * ax
    if power == 0.5:
        return np.sqrt(ax)
    if power == 1.5:
        return ax * np.sqrt(ax)
    return ax**power


@njit(cache=True, _nrt=False, inline="always")
def _sig(x: float, power: float) -> float:
    """``sig^power(x) = |x|^power sign(x)`` (with :func:`apow`; ``power > 0``)."""
    return np.copysign(apow(abs(x), power), x)


@njit(cache=True, _nrt=False, inline="always")
def _ftsm_joint(
    e1: float,
    e2: float,
    ddqr: float,
    alpha: float,
    beta: float,
    K1: float,
    K2: float,
    K: float,
    rho: float,
    b: float,
    inv_aK2: float,
    adaptive: bool,
    dz: float,
    shared: bool,
) -> tuple[float, float, float]:
    """One joint of (N)FTSMC: the surface (6), the bracket of (7) + (9)/(16), a term of (26).

    Returns ``(s, v, w)``: the sliding variable, the joint's entry of the vector that ``M0``
    multiplies in (7), and its term of ``s^T diag(|e2|^(alpha - 1)) sign(s)`` in (26) (zero
    when not ``adaptive`` or inside the dead zone ``|s| <= dz``).
    """
    ae1 = abs(e1)
    ae2 = abs(e2)
    sj = e1 + K1 * _sig(e1, beta) + K2 * _sig(e2, alpha)
    sw = _switch(sj, b)
    pe = apow(ae2, 2.0 - alpha)
    sig_e2 = np.copysign(pe, e2)  # sig^(2 - alpha)(e2), as _sig computes it
    v = ddqr + inv_aK2 * sig_e2 * (1.0 + beta * K1 * apow(ae1, beta - 1.0)) + K * sj + rho * sw
    w = 0.0
    if adaptive and abs(sj) > dz:
        # with sat(s/b) for sign(s) when b > 0
        pw = pe if shared else apow(ae2, alpha - 1.0)
        w = sj * sw * pw
    return sj, v, w


@njit(cache=True, _nrt=False, inline="always")
def control_law2(
    kind: int,
    p: np.ndarray,
    x0: float,
    x1: float,
    x2: float,
    q1: float,
    q2: float,
    dq1: float,
    dq2: float,
    e11: float,
    e12: float,
    e21: float,
    e22: float,
    dd1: float,
    dd2: float,
    M11: float,
    M12: float,
    M22: float,
    C1: float,
    C2: float,
    G1: float,
    G2: float,
) -> tuple[float, float, float, float, float, float, float]:
    """The control law of a two-joint arm, on scalars: what the simulation loop calls.

    Inputs: parameters ``p``, state ``(x0, x1, x2)``, ``q``, ``q'``, the errors
    ``e1 = (e11, e12)`` and ``e2 = (e21, e22)``, ``q_r'' = (dd1, dd2)`` and the nominal model
    (``M0`` symmetric, ``C0 q'``, ``G0``). Returns ``(u1, u2, s1, s2, dx0, dx1, dx2)``.
    :func:`control_law` is the array form of the same function.
    """
    if kind == PD:
        kp = p[0]
        kd = p[1]
        r = kp / kd
        return (
            G1 + kp * e11 + kd * e21,
            G2 + kp * e12 + kd * e22,
            e21 + r * e11,
            e22 + r * e12,
            0.0,
            0.0,
            0.0,
        )
    if kind == CTC:
        r = p[0] / p[1]
        s1 = e21 + r * e11
        s2 = e22 + r * e12
        v1 = dd1 + p[0] * e11 + p[1] * e21
        v2 = dd2 + p[0] * e12 + p[1] * e22
        return C1 + G1 + M11 * v1 + M12 * v2, C2 + G2 + M12 * v1 + M22 * v2, s1, s2, 0.0, 0.0, 0.0
    if kind == SMC:
        s1 = e21 + p[0] * e11
        s2 = e22 + p[0] * e12
        v1 = dd1 + p[0] * e21 + p[1] * _switch(s1, p[2])
        v2 = dd2 + p[0] * e22 + p[1] * _switch(s2, p[2])
        return C1 + G1 + M11 * v1 + M12 * v2, C2 + G2 + M12 * v1 + M22 * v2, s1, s2, 0.0, 0.0, 0.0
    # NFTSMC and ANFTSMC share the surface (6) and the equivalent control (7)
    alpha = p[0]
    beta = p[1]
    K1 = p[2]
    K2 = p[3]
    K = p[4]
    nq = np.sqrt(q1 * q1 + q2 * q2)
    ndq2 = dq1 * dq1 + dq2 * dq2
    adaptive = kind == ANFTSMC
    if adaptive:
        rho = p[5] + x0 + x1 * nq + x2 * ndq2
        b = p[12]
    else:
        rho = p[5] + p[6] * nq + p[7] * ndq2
        b = p[8]
    dz = p[10]
    inv_aK2 = 1.0 / (alpha * K2)
    # |e2|^(2 - alpha) doubles as the |e2|^(alpha - 1) of (26) when the two exponents are the
    # same number (alpha = 1.5), with bit-identical results
    shared = (2.0 - alpha) == (alpha - 1.0)
    s1, v1, w1 = _ftsm_joint(
        e11, e21, dd1, alpha, beta, K1, K2, K, rho, b, inv_aK2, adaptive, dz, shared
    )
    s2, v2, w2 = _ftsm_joint(
        e12, e22, dd2, alpha, beta, K1, K2, K, rho, b, inv_aK2, adaptive, dz, shared
    )
    u1 = C1 + G1 + M11 * v1 + M12 * v2
    u2 = C2 + G2 + M12 * v1 + M22 * v2
    if not adaptive:
        return u1, u2, s1, s2, 0.0, 0.0, 0.0
    w = w1 + w2
    sigma = p[9]
    dx0 = p[6] * (w - sigma * x0)
    dx1 = p[7] * (w * nq - sigma * x1)
    dx2 = p[8] * (w * ndq2 - sigma * x2)
    # projection of each estimate onto [0, cj_max]: stop at the bounds
    if p[11] < np.inf and ((x0 >= p[11] and dx0 > 0.0) or (x0 <= 0.0 and dx0 < 0.0)):
        dx0 = 0.0
    if p[13] < np.inf and ((x1 >= p[13] and dx1 > 0.0) or (x1 <= 0.0 and dx1 < 0.0)):
        dx1 = 0.0
    if p[14] < np.inf and ((x2 >= p[14] and dx2 > 0.0) or (x2 <= 0.0 and dx2 < 0.0)):
        dx2 = 0.0
    return u1, u2, s1, s2, dx0, dx1, dx2


@njit(cache=True, _nrt=False)
def control_law(
    kind: int,
    p: np.ndarray,
    xc: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    ddqr: np.ndarray,
    M0: np.ndarray,
    Cdq0: np.ndarray,
    G0: np.ndarray,
    u: np.ndarray,
    s: np.ndarray,
    dxc: np.ndarray,
) -> None:
    """Evaluate the control law of a two-joint arm into ``u, s, dxc``: the array form of
    :func:`control_law2`, for the Python API and the tests. See the module docstring."""
    u[0], u[1], s[0], s[1], dxc[0], dxc[1], dxc[2] = control_law2(
        kind, p, xc[0], xc[1], xc[2], q[0], q[1], dq[0], dq[1], e1[0], e1[1], e2[0], e2[1],
        ddqr[0], ddqr[1], M0[0, 0], M0[0, 1], M0[1, 1], Cdq0[0], Cdq0[1], G0[0], G0[1],
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def project_state(kind: int, p: np.ndarray, xc: np.ndarray) -> None:
    """Clip each adaptive estimate into ``[0, cj_max]`` where its projection is on."""
    if kind == ANFTSMC:
        for k in range(3):
            cmax = p[CMAX_INDEX[k]]
            if cmax < np.inf:
                if xc[k] > cmax:
                    xc[k] = cmax
                elif xc[k] < 0.0:
                    xc[k] = 0.0
