"""Compiled metrics of SPEC 8, for batched runs that keep no trajectories.

The same definitions as :mod:`teleopsim.metrics` (the readable NumPy reference, which the tests
compare this against), evaluated inside the compiled batch on each run's logs, so that a batch
of thousands of runs returns a small table instead of gigabytes of samples.

Layout of one run's metric vector (``N_METRICS`` floats; NaN where undefined, e.g. a settling
time never reached):

* for each of master and slave (``ARM_BLOCK`` floats each): the error block of its tracking
  error against its own reference, then ``effort, chattering, chattering_late``, then
  ``c_final[0:3], drift_rate_late[0:3]`` of the controller state;
* the error block of the master-slave mismatch ``q_m - q_s``.

An error block is ``settling_time, rms, max, iae, itae`` over the whole run, then
``rms, max, iae, itae`` over the late window (``ERROR_BLOCK = 9`` floats).
"""

from __future__ import annotations

import numpy as np
from numba import njit

ERROR_BLOCK = 9
ARM_BLOCK = ERROR_BLOCK + 3 + 6
N_METRICS = 2 * ARM_BLOCK + ERROR_BLOCK

ERROR_NAMES = (
    "settling_time",
    "rms",
    "max",
    "iae",
    "itae",
    "late_rms",
    "late_max",
    "late_iae",
    "late_itae",
)
ARM_NAMES = (
    *ERROR_NAMES,
    "effort",
    "chattering",
    "chattering_late",
    "c0_final",
    "c1_final",
    "c2_final",
    "c0_drift_late",
    "c1_drift_late",
    "c2_drift_late",
)


def metric_names() -> list[str]:
    """Column names of the metric vector, e.g. ``slave.late_rms`` or ``mismatch.settling_time``."""
    names = [f"{arm}.{k}" for arm in ("master", "slave") for k in ARM_NAMES]
    return names + [f"mismatch.{k}" for k in ERROR_NAMES]


@njit(cache=True)
def _norm_row(e: np.ndarray, k: int) -> float:
    acc = 0.0
    for j in range(e.shape[1]):
        acc += e[k, j] * e[k, j]
    return np.sqrt(acc)


@njit(cache=True)
def _error_block(
    t: np.ndarray, e: np.ndarray, n: int, band: float, k_late: int, out: np.ndarray, o: int
) -> None:
    """Fill ``out[o:o + ERROR_BLOCK]`` for the first ``n`` rows of ``e``."""
    # settling time: first time after which every joint stays inside the band
    last_out = -1
    for k in range(n):
        for j in range(e.shape[1]):
            if abs(e[k, j]) > band:
                last_out = k
                break
    if n == 0 or last_out == n - 1:
        out[o] = np.nan
    elif last_out < 0:
        out[o] = t[0]
    else:
        out[o] = t[last_out + 1]
    for w in range(2):
        k0 = 0 if w == 0 else k_late
        base = o + 1 + 4 * w
        if n - k0 <= 0:
            for m in range(4):
                out[base + m] = np.nan
            continue
        mx = 0.0
        iae = 0.0
        itae = 0.0
        sq = 0.0
        prev = _norm_row(e, k0)
        mx = prev
        for k in range(k0 + 1, n):
            cur = _norm_row(e, k)
            dt = t[k] - t[k - 1]
            iae += 0.5 * (cur + prev) * dt
            itae += 0.5 * (t[k] * cur + t[k - 1] * prev) * dt
            sq += 0.5 * (cur * cur + prev * prev) * dt
            if cur > mx:
                mx = cur
            prev = cur
        dur = t[n - 1] - t[k0]
        out[base] = np.sqrt(sq / dur) if dur > 0 else _norm_row(e, k0)
        out[base + 1] = mx
        out[base + 2] = iae
        out[base + 3] = itae


@njit(cache=True)
def _tv_rate(t: np.ndarray, u: np.ndarray, k0: int, n: int) -> float:
    if n - k0 < 2:
        return 0.0
    acc = 0.0
    for k in range(k0 + 1, n):
        for j in range(u.shape[1]):
            acc += abs(u[k, j] - u[k - 1, j])
    return acc / (t[n - 1] - t[k0])


@njit(cache=True)
def run_metrics(
    t: np.ndarray,
    q: np.ndarray,
    qr: np.ndarray,
    u: np.ndarray,
    xc: np.ndarray,
    n: int,
    band: float,
    late_start: float,
    out: np.ndarray,
) -> None:
    """Metric vector of one run from its logs (first ``n`` rows); see the module docstring.

    ``q, qr, u`` have shape (2, N, n_joints), ``xc`` (2, N, NX); ``out`` has ``N_METRICS``.
    """
    nj = q.shape[2]
    k_late = n
    for k in range(n):
        if t[k] >= late_start - 1e-12:
            k_late = k
            break
    e = np.empty((n, nj))
    for a in range(2):
        o = a * ARM_BLOCK
        for k in range(n):
            for j in range(nj):
                e[k, j] = qr[a, k, j] - q[a, k, j]
        _error_block(t, e, n, band, k_late, out, o)
        eff = 0.0
        for k in range(1, n):
            s1 = 0.0
            s0 = 0.0
            for j in range(nj):
                s1 += u[a, k, j] * u[a, k, j]
                s0 += u[a, k - 1, j] * u[a, k - 1, j]
            eff += 0.5 * (s1 + s0) * (t[k] - t[k - 1])
        out[o + ERROR_BLOCK] = eff
        out[o + ERROR_BLOCK + 1] = _tv_rate(t, u[a], 0, n)
        out[o + ERROR_BLOCK + 2] = _tv_rate(t, u[a], k_late, n)
        for c in range(3):
            out[o + ERROR_BLOCK + 3 + c] = xc[a, n - 1, c] if n > 0 else np.nan
            m = n - k_late
            if m < 2:
                out[o + ERROR_BLOCK + 6 + c] = 0.0
                continue
            tm = 0.0
            xm = 0.0
            for k in range(k_late, n):
                tm += t[k]
                xm += xc[a, k, c]
            tm /= m
            xm /= m
            num = 0.0
            den = 0.0
            for k in range(k_late, n):
                num += (t[k] - tm) * (xc[a, k, c] - xm)
                den += (t[k] - tm) * (t[k] - tm)
            out[o + ERROR_BLOCK + 6 + c] = num / den
    for k in range(n):
        for j in range(nj):
            e[k, j] = q[0, k, j] - q[1, k, j]
    _error_block(t, e, n, band, k_late, out, 2 * ARM_BLOCK)
