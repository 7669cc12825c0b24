"""Compiled delay profiles and the ideal interpolating channel.

Delay kinds and their parameter vectors ``p``:

* ``CONSTANT``:    ``T = p0``
* ``EXPONENTIAL``: ``T = p0 - p1 exp(-p2 t)``; the paper's ``1 - 0.5 exp(-0.5 t)`` is (1, .5, .5)
* ``SINUSOID``:    ``T = p0 + p1 sin(p2 t + p3)``
* ``PIECEWISE_LINEAR``: ``p = [N, t_0 .. t_{N-1}, T_0 .. T_{N-1}]``, held constant outside

The channel stores the master's samples ``(t_k, q_k, q'_k, q''_k)`` and reconstructs the master's
motion between them by quintic Hermite interpolation, which matches position, velocity and
acceleration at both ends (exact for quintic motion, error O(h^6) in position). The slave's
reference and its derivatives are the exact time derivatives of that interpolant composed with
``tau(t) = t - T(t)`` (SPEC 4)::

    q_sd   = p(tau)
    q_sd'  = (1 - T') p'(tau)
    q_sd'' = (1 - T')^2 p''(tau) - T'' p'(tau)

so the slave's ``e2`` is exactly the time derivative of its ``e1``.

Like the model kernels, these never allocate or keep an array and are compiled without Numba's
reference counting (``_nrt=False``), which would otherwise dominate their cost in the loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit

CONSTANT = 0
EXPONENTIAL = 1
SINUSOID = 2
PIECEWISE_LINEAR = 3


@njit(cache=True, _nrt=False)
def delay_eval(kind: int, p: np.ndarray, t: float) -> tuple[float, float, float]:
    """Return ``(T, T', T'')`` of the delay profile at receiver time ``t`` (s, -, 1/s)."""
    if kind == CONSTANT:
        return p[0], 0.0, 0.0
    if kind == EXPONENTIAL:
        e = np.exp(-p[2] * t)
        return p[0] - p[1] * e, p[1] * p[2] * e, -p[1] * p[2] * p[2] * e
    if kind == SINUSOID:
        ph = p[2] * t + p[3]
        sn = np.sin(ph)
        return p[0] + p[1] * sn, p[1] * p[2] * np.cos(ph), -p[1] * p[2] * p[2] * sn
    # PIECEWISE_LINEAR
    n = int(p[0])
    if t <= p[1]:
        return p[1 + n], 0.0, 0.0
    if t >= p[n]:
        return p[2 * n], 0.0, 0.0
    lo = 0
    hi = n - 1
    while hi - lo > 1:  # bisection for the knot interval containing t
        mid = (lo + hi) // 2
        if p[1 + mid] <= t:
            lo = mid
        else:
            hi = mid
    t0 = p[1 + lo]
    t1 = p[1 + hi]
    T0 = p[1 + n + lo]
    T1 = p[1 + n + hi]
    slope = (T1 - T0) / (t1 - t0)
    return T0 + slope * (t - t0), slope, 0.0


@njit(cache=True, _nrt=False, inline="always")
def quintic_hermite(
    t0: float,
    t1: float,
    y0: np.ndarray,
    v0: np.ndarray,
    a0: np.ndarray,
    y1: np.ndarray,
    v1: np.ndarray,
    a1: np.ndarray,
    tau: float,
    out_y: np.ndarray,
    out_v: np.ndarray,
    out_a: np.ndarray,
) -> None:
    """Quintic Hermite interpolant on ``[t0, t1]`` and its first two derivatives at ``tau``."""
    h = t1 - t0
    s = (tau - t0) / h
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    # basis functions (value, d/ds, d2/ds2) for y0, h v0, h^2 a0, y1, h v1, h^2 a1
    b0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5
    b1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5
    b2 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5
    b3 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5
    b4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5
    b5 = 0.5 * s3 - s4 + 0.5 * s5
    d0 = -30.0 * s2 + 60.0 * s3 - 30.0 * s4
    d1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4
    d2 = s - 4.5 * s2 + 6.0 * s3 - 2.5 * s4
    d3 = -d0
    d4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4
    d5 = 1.5 * s2 - 4.0 * s3 + 2.5 * s4
    e0 = -60.0 * s + 180.0 * s2 - 120.0 * s3
    e1 = -36.0 * s + 96.0 * s2 - 60.0 * s3
    e2 = 1.0 - 9.0 * s + 18.0 * s2 - 10.0 * s3
    e3 = -e0
    e4 = -24.0 * s + 84.0 * s2 - 60.0 * s3
    e5 = 3.0 * s - 12.0 * s2 + 10.0 * s3
    hh = h * h
    for j in range(y0.shape[0]):
        A = y0[j]
        B = h * v0[j]
        C = hh * a0[j]
        D = y1[j]
        E = h * v1[j]
        F = hh * a1[j]
        out_y[j] = b0 * A + b1 * B + b2 * C + b3 * D + b4 * E + b5 * F
        out_v[j] = (d0 * A + d1 * B + d2 * C + d3 * D + d4 * E + d5 * F) / h
        out_a[j] = (e0 * A + e1 * B + e2 * C + e3 * D + e4 * E + e5 * F) / hh


@njit(cache=True, _nrt=False, inline="always")
def history_lookup(
    ht: np.ndarray,
    hq: np.ndarray,
    hdq: np.ndarray,
    hddq: np.ndarray,
    count: int,
    ptr: int,
    tau: float,
    out_y: np.ndarray,
    out_v: np.ndarray,
    out_a: np.ndarray,
) -> int:
    """Interpolate the stored history at ``tau``; returns the updated interval pointer.

    ``ht[:count]`` is non-decreasing. ``tau`` outside the stored span is clamped to its ends
    (the simulator never asks for that: the master runs one step ahead of the slave).
    The pointer makes a monotone sweep O(1) per query.
    """
    if count == 1:
        for j in range(out_y.shape[0]):
            out_y[j] = hq[0, j]
            out_v[j] = hdq[0, j]
            out_a[j] = hddq[0, j]
        return 0
    if ptr > count - 2:
        ptr = count - 2
    while ptr > 0 and ht[ptr] > tau:
        ptr -= 1
    while ptr < count - 2 and ht[ptr + 1] <= tau:
        ptr += 1
    # skip zero-length intervals (a split point that coincides with a node)
    while ptr < count - 2 and ht[ptr + 1] <= ht[ptr]:
        ptr += 1
    t0 = ht[ptr]
    t1 = ht[ptr + 1]
    if tau < t0:
        tau = t0
    elif tau > t1:
        tau = t1
    quintic_hermite(
        t0,
        t1,
        hq[ptr],
        hdq[ptr],
        hddq[ptr],
        hq[ptr + 1],
        hdq[ptr + 1],
        hddq[ptr + 1],
        tau,
        out_y,
        out_v,
        out_a,
    )
    return ptr


@njit(cache=True, _nrt=False)
def delay_eval_many(kind: int, p: np.ndarray, t: np.ndarray, out: np.ndarray) -> None:
    """``out[:, k] = (T, T', T'')`` at each time ``t[k]``; out has shape (3, len(t))."""
    for k in range(t.shape[0]):
        a, b, c = delay_eval(kind, p, t[k])
        out[0, k] = a
        out[1, k] = b
        out[2, k] = c


@njit(cache=True, _nrt=False)
def delayed_reference(
    delay_kind: int,
    delay_p: np.ndarray,
    t: float,
    arrived: bool,
    ht: np.ndarray,
    hq: np.ndarray,
    hdq: np.ndarray,
    hddq: np.ndarray,
    count: int,
    ptr: int,
    out_q: np.ndarray,
    out_dq: np.ndarray,
    out_ddq: np.ndarray,
    iv: np.ndarray,
    ia: np.ndarray,
) -> int:
    """The slave's reference ``q_sd(t) = q_m(t - T(t))`` and its two time derivatives.

    Before the first sample has arrived (``arrived`` false) it holds the first sample with zero
    derivatives. Otherwise it evaluates the quintic Hermite interpolant ``p`` of the history at
    ``tau = t - T(t)`` and applies the chain rule of SPEC 4. ``iv, ia`` are (n,) workspaces.
    Returns the updated history pointer. See :func:`delayed_reference_at`.
    """
    T = dT = ddT = 0.0  # not used before the first sample has arrived
    if arrived:
        T, dT, ddT = delay_eval(delay_kind, delay_p, t)
    return delayed_reference_at(
        T, dT, ddT, t, arrived, ht, hq, hdq, hddq, count, ptr, out_q, out_dq, out_ddq, iv, ia
    )


@njit(cache=True, _nrt=False, inline="always")
def delayed_reference_at(
    T: float,
    dT: float,
    ddT: float,
    t: float,
    arrived: bool,
    ht: np.ndarray,
    hq: np.ndarray,
    hdq: np.ndarray,
    hddq: np.ndarray,
    count: int,
    ptr: int,
    out_q: np.ndarray,
    out_dq: np.ndarray,
    out_ddq: np.ndarray,
    iv: np.ndarray,
    ia: np.ndarray,
) -> int:
    """:func:`delayed_reference` with ``(T, T', T'')`` at ``t`` already evaluated.

    The simulator evaluates the delay once per integrator stage time and shares it; the
    delay values are ignored while ``arrived`` is false.
    """
    n = out_q.shape[0]
    if not arrived:
        for j in range(n):
            out_q[j] = hq[0, j]
            out_dq[j] = 0.0
            out_ddq[j] = 0.0
        return ptr
    tau = t - T
    if tau < ht[0]:
        tau = ht[0]
    ptr = history_lookup(ht, hq, hdq, hddq, count, ptr, tau, out_q, iv, ia)
    g = 1.0 - dT
    for j in range(n):
        out_dq[j] = g * iv[j]
        out_ddq[j] = g * g * ia[j] - ddT * iv[j]
    return ptr
