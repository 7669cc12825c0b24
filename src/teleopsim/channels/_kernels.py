"""Compiled delay profiles and the ideal interpolating channel.

Delay kinds and their parameter vectors ``p``:

* ``CONSTANT``:    ``T = p0``
* ``EXPONENTIAL``: ``T = p0 - p1 exp(-p2 t)``; the paper's ``1 - 0.5 exp(-0.5 t)`` is (1, .5, .5)
* ``SINUSOID``:    ``T = p0 + p1 sin(p2 t + p3)``
* ``PIECEWISE_LINEAR``: ``p = [N, t_0 .. t_{N-1}, T_0 .. T_{N-1}]``, held constant outside

The channel stores the master's samples ``(t_k, q_k, q'_k, q''_k+, q''_k-)`` and reconstructs the
master's motion between them by quintic Hermite interpolation, which matches position, velocity
and acceleration at both ends. Under a zero-order hold the master's acceleration jumps at every
control instant, so each sample carries both one-sided accelerations: ``hddq[0, k]`` is
``q''(t_k+)`` (under the control applied from ``t_k`` on) and ``hddq[1, k]`` is ``q''(t_k-)``
(under the control held over the interval that ends at ``t_k``). The piece on
``[t_k, t_k+1]`` uses ``q''(t_k+)`` at its left end and ``q''(t_k+1 -)`` at its right end; the
master's motion is smooth inside the interval, so the piece reproduces it to O(h^6) in
position and O(h^5) in velocity. Where the acceleration is continuous the two are equal. The
slave's reference and its derivatives are the exact time derivatives of that interpolant
composed with ``tau(t) = t - T(t)`` (``docs/model.md``, section 4)::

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


@njit(cache=True, _nrt=False, inline="always")
def delay_from_exp(p: np.ndarray, e: float) -> tuple[float, float, float]:
    """``(T, T', T'')`` of an ``EXPONENTIAL`` delay from ``e = exp(-p2 t)``."""
    return p[0] - p[1] * e, p[1] * p[2] * e, -p[1] * p[2] * p[2] * e


@njit(cache=True, _nrt=False, inline="always")
def delay_from_phase(p: np.ndarray, sn: float, cs: float) -> tuple[float, float, float]:
    """``(T, T', T'')`` of a ``SINUSOID`` delay from the sine and cosine of its phase."""
    return p[0] + p[1] * sn, p[1] * p[2] * cs, -p[1] * p[2] * p[2] * sn


@njit(cache=True, _nrt=False)
def delay_eval(kind: int, p: np.ndarray, t: float) -> tuple[float, float, float]:
    """Return ``(T, T', T'')`` of the delay profile at receiver time ``t`` (s, -, 1/s)."""
    if kind == CONSTANT:
        return p[0], 0.0, 0.0
    if kind == EXPONENTIAL:
        return delay_from_exp(p, np.exp(-p[2] * t))
    if kind == SINUSOID:
        ph = p[2] * t + p[3]
        return delay_from_phase(p, np.sin(ph), np.cos(ph))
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
def _hermite_point(
    s: float,
    h: float,
    ih: float,
    y0: float,
    v0: float,
    a0: float,
    y1: float,
    v1: float,
    a1: float,
) -> tuple[float, float, float]:
    """The quintic Hermite interpolant of one coordinate and its two time derivatives.

    On an interval of length ``h`` (``ih = 1 / h``) at ``s = (tau - t0) / h`` in [0, 1], with
    the samples ``(y, v, a)`` at both ends. The quintic ``y(s) = A + B s + C/2 s^2 + c3 s^3 +
    c4 s^4 + c5 s^5`` with ``A = y0, B = h v0, C = h^2 a0`` matches ``y1, h v1, h^2 a1`` at
    ``s = 1`` when, with ``P = y1 - A - B - C/2``, ``Q = h v1 - B - C``, ``R = h^2 a1 - C``::

        c3 = 10 P - 4 Q + R/2,   c4 = -15 P + 7 Q - R,   c5 = 6 P - 3 Q + R/2

    It and its derivatives are evaluated by Horner's rule (about 60 flops per coordinate).
    """
    hh = h * h
    B = h * v0
    C = hh * a0
    P = y1 - y0 - B - 0.5 * C
    Q = h * v1 - B - C
    R = hh * a1 - C
    c3 = 10.0 * P - 4.0 * Q + 0.5 * R
    c4 = -15.0 * P + 7.0 * Q - R
    c5 = 6.0 * P - 3.0 * Q + 0.5 * R
    y = y0 + s * (B + s * (0.5 * C + s * (c3 + s * (c4 + s * c5))))
    dy = B + s * (C + s * (3.0 * c3 + s * (4.0 * c4 + s * (5.0 * c5))))
    ddy = C + s * (6.0 * c3 + s * (12.0 * c4 + s * (20.0 * c5)))
    return y, dy * ih, ddy * (ih * ih)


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
    """Quintic Hermite interpolant on ``[t0, t1]`` and its first two derivatives at ``tau``.

    Matches position, velocity and acceleration at both ends (:func:`_hermite_point`).
    """
    h = t1 - t0
    ih = 1.0 / h
    s = (tau - t0) * ih
    for j in range(y0.shape[0]):
        out_y[j], out_v[j], out_a[j] = _hermite_point(
            s, h, ih, y0[j], v0[j], a0[j], y1[j], v1[j], a1[j]
        )


@njit(cache=True, _nrt=False, inline="always")
def history_interval(ht: np.ndarray, count: int, ptr: int, tau: float) -> tuple[int, float]:
    """The history interval ``[ht[k], ht[k + 1]]`` holding ``tau``, and ``tau`` clamped to it.

    ``ht[:count]`` (``count >= 2``) is non-decreasing. ``ptr`` is the previous answer: a
    monotone sweep costs O(1) per query. Zero-length intervals (a split point that coincides
    with a node) are skipped.
    """
    if ptr > count - 2:
        ptr = count - 2
    while ptr > 0 and ht[ptr] > tau:
        ptr -= 1
    while ptr < count - 2 and ht[ptr + 1] <= tau:
        ptr += 1
    while ptr < count - 2 and ht[ptr + 1] <= ht[ptr]:
        ptr += 1
    t0 = ht[ptr]
    t1 = ht[ptr + 1]
    if tau < t0:
        tau = t0
    elif tau > t1:
        tau = t1
    return ptr, tau


@njit(cache=True, _nrt=False)
def delay_eval_many(kind: int, p: np.ndarray, t: np.ndarray, out: np.ndarray) -> None:
    """``out[:, k] = (T, T', T'')`` at each time ``t[k]``; out has shape (3, len(t))."""
    for k in range(t.shape[0]):
        a, b, c = delay_eval(kind, p, t[k])
        out[0, k] = a
        out[1, k] = b
        out[2, k] = c


@njit(cache=True, _nrt=False, inline="always")
def _delayed_interval(
    T: float, t: float, ht: np.ndarray, count: int, ptr: int
) -> tuple[int, float, float, float]:
    """Where ``tau = t - T`` falls in the history: ``(ptr, s, h, 1/h)`` of its interval.

    ``tau`` is clamped to the stored span (:func:`history_interval`); with a single sample
    (``count == 1``) there is no interval and ``ptr = 0, s = h = 1/h = 0``.
    """
    tau = t - T
    if tau < ht[0]:
        tau = ht[0]
    if count == 1:
        return 0, 0.0, 0.0, 0.0
    ptr, tau = history_interval(ht, count, ptr, tau)
    t0 = ht[ptr]
    h = ht[ptr + 1] - t0
    ih = 1.0 / h
    return ptr, (tau - t0) * ih, h, ih


@njit(cache=True, _nrt=False, inline="always")
def _delayed_joint(
    j: int,
    dT: float,
    ddT: float,
    hq: np.ndarray,
    hdq: np.ndarray,
    hddq: np.ndarray,
    count: int,
    k: int,
    s: float,
    h: float,
    ih: float,
) -> tuple[float, float, float]:
    """``(q_sd, q_sd', q_sd'')`` of joint ``j`` on the interval of :func:`_delayed_interval`.

    The quintic Hermite interpolant of the history (``hddq`` holds both one-sided
    accelerations, see the module docstring) and the chain rule.
    """
    if count == 1:
        y, v, a = hq[0, j], hdq[0, j], hddq[0, 0, j]
    else:  # q''(t_k+) at the left end, q''(t_k+1 -) at the right end
        y, v, a = _hermite_point(
            s, h, ih, hq[k, j], hdq[k, j], hddq[0, k, j], hq[k + 1, j], hdq[k + 1, j],
            hddq[1, k + 1, j],
        )  # fmt: skip
    g = 1.0 - dT
    return y, g * v, g * g * a - ddT * v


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
) -> int:
    """The slave's reference ``q_sd(t) = q_m(t - T(t))`` and its two time derivatives.

    The history is ``ht`` (K,), ``hq, hdq`` (K, n) and ``hddq`` (2, K, n): the one-sided
    accelerations ``q''(t_k+)`` and ``q''(t_k-)`` (the module docstring). Before the first
    sample has arrived (``arrived`` false) it holds the first sample with zero derivatives.
    Otherwise it evaluates the quintic Hermite interpolant ``p`` of the history at
    ``tau = t - T(t)`` and applies the chain rule (the module docstring). Returns the updated
    history pointer. The simulation loop's form is :func:`delayed_reference2`.
    """
    n = out_q.shape[0]
    if not arrived:
        for j in range(n):
            out_q[j] = hq[0, j]
            out_dq[j] = 0.0
            out_ddq[j] = 0.0
        return ptr
    T, dT, ddT = delay_eval(delay_kind, delay_p, t)
    ptr, s, h, ih = _delayed_interval(T, t, ht, count, ptr)
    for j in range(n):
        out_q[j], out_dq[j], out_ddq[j] = _delayed_joint(
            j, dT, ddT, hq, hdq, hddq, count, ptr, s, h, ih
        )
    return ptr


@njit(cache=True, _nrt=False, inline="always")
def delayed_reference2(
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
) -> tuple[int, float, float, float, float, float, float]:
    """:func:`delayed_reference` for a two-joint master on scalars, with ``(T, T', T'')`` at
    ``t`` already evaluated (the simulation loop's form: it shares the delay between arms).

    Returns ``(ptr, q1, q2, q1', q2', q1'', q2'')`` of ``q_sd`` at ``t``; the delay values are
    ignored while ``arrived`` is false.
    """
    if not arrived:
        return ptr, hq[0, 0], hq[0, 1], 0.0, 0.0, 0.0, 0.0
    ptr, s, h, ih = _delayed_interval(T, t, ht, count, ptr)
    y1, v1, a1 = _delayed_joint(0, dT, ddT, hq, hdq, hddq, count, ptr, s, h, ih)
    y2, v2, a2 = _delayed_joint(1, dT, ddT, hq, hdq, hddq, count, ptr, s, h, ih)
    return ptr, y1, y2, v1, v2, a1, a2
