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
ANFTSMC    ``[alpha, beta, K1, K2, K, a, g0, g1, g2, sigma, dz, cmax, b]``   (6), (7), (16), (26)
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


@njit(cache=True, _nrt=False)
def _switch(s: float, b: float) -> float:
    """``sign(s)`` if ``b == 0``, else ``sat(s / b)``."""
    if b > 0.0:
        r = s / b
        if r > 1.0:
            return 1.0
        if r < -1.0:
            return -1.0
        return r
    if s > 0.0:
        return 1.0
    if s < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, _nrt=False)
def _sig(x: float, power: float) -> float:
    """``sig^power(x) = |x|^power sign(x)``."""
    if x > 0.0:
        return x**power
    if x < 0.0:
        return -((-x) ** power)
    return 0.0


@njit(cache=True, _nrt=False)
def _pow(x: float, power: float) -> float:
    """``x ** power``, skipping the ``pow`` call for ``power == 1`` (``pow(x, 1) == x`` exactly)."""
    if power == 1.0:
        return x
    return x**power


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
    v: np.ndarray,
) -> None:
    """Evaluate the control law; ``v`` is an (n,) workspace. See the module docstring."""
    n = q.shape[0]
    for k in range(dxc.shape[0]):
        dxc[k] = 0.0
    if kind == PD:
        kp = p[0]
        kd = p[1]
        for j in range(n):
            u[j] = G0[j] + kp * e1[j] + kd * e2[j]
            s[j] = e2[j] + (kp / kd) * e1[j]
        return
    if kind == CTC or kind == SMC:
        for j in range(n):
            if kind == CTC:
                v[j] = ddqr[j] + p[0] * e1[j] + p[1] * e2[j]
                s[j] = e2[j] + (p[0] / p[1]) * e1[j]
            else:
                s[j] = e2[j] + p[0] * e1[j]
                v[j] = ddqr[j] + p[0] * e2[j] + p[1] * _switch(s[j], p[2])
        for i in range(n):
            acc = Cdq0[i] + G0[i]
            for j in range(n):
                acc += M0[i, j] * v[j]
            u[i] = acc
        return
    # NFTSMC and ANFTSMC share the surface (6) and the equivalent control (7)
    alpha = p[0]
    beta = p[1]
    K1 = p[2]
    K2 = p[3]
    K = p[4]
    nq = 0.0
    ndq2 = 0.0
    for j in range(n):
        nq += q[j] * q[j]
        ndq2 += dq[j] * dq[j]
    nq = np.sqrt(nq)
    if kind == NFTSMC:
        rho = p[5] + p[6] * nq + p[7] * ndq2
        b = p[8]
    else:
        rho = p[5] + xc[0] + xc[1] * nq + xc[2] * ndq2
        b = p[12]
    w = 0.0
    dz = p[10]
    inv_aK2 = 1.0 / (alpha * K2)
    # |e2|^(2 - alpha) doubles as the |e2|^(alpha - 1) of (26) when the two exponents are the
    # same number (alpha = 1.5): one pow instead of two, with bit-identical results
    shared = (2.0 - alpha) == (alpha - 1.0)
    for j in range(n):
        ae1 = abs(e1[j])
        ae2 = abs(e2[j])
        sj = e1[j] + K1 * _sig(e1[j], beta) + K2 * _sig(e2[j], alpha)
        s[j] = sj
        sw = _switch(sj, b)
        # sig^(2 - alpha)(e2), as _sig computes it
        pe = 0.0
        if e2[j] > 0.0:
            pe = ae2 ** (2.0 - alpha)
            sig_e2 = pe
        elif e2[j] < 0.0:
            pe = ae2 ** (2.0 - alpha)
            sig_e2 = -pe
        else:
            sig_e2 = 0.0
        v[j] = (
            ddqr[j]
            + inv_aK2 * sig_e2 * (1.0 + beta * K1 * _pow(ae1, beta - 1.0))
            + K * sj
            + rho * sw
        )
        if kind == ANFTSMC and abs(sj) > dz:
            # s^T diag(|e2|^(alpha-1)) sign(s), with sat(s/b) for sign(s) when b > 0   (26)
            pw = pe if shared and e2[j] != 0.0 else ae2 ** (alpha - 1.0)
            w += sj * sw * pw
    for i in range(n):
        acc = Cdq0[i] + G0[i]
        for j in range(n):
            acc += M0[i, j] * v[j]
        u[i] = acc
    if kind == ANFTSMC:
        sigma = p[9]
        cmax = p[11]
        dxc[0] = p[6] * (w - sigma * xc[0])
        dxc[1] = p[7] * (w * nq - sigma * xc[1])
        dxc[2] = p[8] * (w * ndq2 - sigma * xc[2])
        if cmax < np.inf:  # projection onto [0, cmax]: stop at the bounds
            for k in range(3):
                if (xc[k] >= cmax and dxc[k] > 0.0) or (xc[k] <= 0.0 and dxc[k] < 0.0):
                    dxc[k] = 0.0


@njit(cache=True, _nrt=False)
def project_state(kind: int, p: np.ndarray, xc: np.ndarray) -> None:
    """Clip the adaptive estimates into ``[0, cmax]`` when projection is on."""
    if kind == ANFTSMC:
        cmax = p[11]
        if cmax < np.inf:
            for k in range(3):
                if xc[k] > cmax:
                    xc[k] = cmax
                elif xc[k] < 0.0:
                    xc[k] = 0.0
