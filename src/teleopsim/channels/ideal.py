"""The ideal channel as a Python object: interpolate a master history through a delay.

The compiled simulator evaluates the same interpolation and chain rule at every stage
(:func:`teleopsim.channels._kernels.delayed_reference2`, the scalar form of
:func:`~teleopsim.channels._kernels.delayed_reference`, which this wrapper calls); this wrapper
exposes it for analysis and tests.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from teleopsim.channels import _kernels
from teleopsim.channels.delays import DelayProfile
from teleopsim.models.base import FloatArray

__all__ = ["IdealChannel"]


class IdealChannel:
    """A delay line over the master's sampled history ``(t_k, q_k, q'_k, q''_k)``.

    The reference at receiver time ``t`` is the quintic Hermite interpolant of the history at
    ``t - T(t)`` with the chain rule (``docs/model.md``, section 4).

    Parameters
    ----------
    delay : DelayProfile
        The delay ``T(t)`` at the receiver.
    times : array_like, shape (K,)
        Sample times, non-decreasing, starting at 0 (s).
    q, dq, ddq : array_like, shape (K, n)
        Master position (rad), velocity (rad/s) and acceleration (rad/s^2) at the samples;
        where the acceleration jumps at a sample (a control update under a zero-order hold),
        ``ddq`` is its right limit ``q''(t_k+)``.
    ddq_left : array_like, shape (K, n), optional
        The left limits ``q''(t_k-)``. The piece on ``[t_k, t_k+1]`` uses ``ddq[k]`` at its
        left end and ``ddq_left[k + 1]`` at its right end. Default: ``ddq`` (a continuous
        acceleration).

    Examples
    --------
    >>> import numpy as np
    >>> from teleopsim.channels import ConstantDelay
    >>> t = np.linspace(0.0, 2.0, 201)
    >>> ch = IdealChannel(ConstantDelay(value=0.5), t, np.sin(t)[:, None],
    ...                   np.cos(t)[:, None], -np.sin(t)[:, None])
    >>> q, dq, ddq = ch.reference(1.5)
    >>> bool(abs(q[0] - np.sin(1.0)) < 1e-12)
    True
    """

    def __init__(
        self,
        delay: DelayProfile,
        times: ArrayLike,
        q: ArrayLike,
        dq: ArrayLike,
        ddq: ArrayLike,
        ddq_left: ArrayLike | None = None,
    ) -> None:
        self.delay = delay
        self.times = np.ascontiguousarray(times, dtype=float)
        self.q = np.ascontiguousarray(q, dtype=float)
        self.dq = np.ascontiguousarray(dq, dtype=float)
        self.ddq = np.ascontiguousarray(ddq, dtype=float)
        self.ddq_left = self.ddq if ddq_left is None else np.asarray(ddq_left, dtype=float)
        shapes = {a.shape for a in (self.q, self.dq, self.ddq, self.ddq_left)}
        if self.q.ndim != 2 or len(shapes) != 1:
            raise ValueError(
                "q, dq, ddq, ddq_left: must all have shape (K, n), got "
                + ", ".join(str(a.shape) for a in (self.q, self.dq, self.ddq, self.ddq_left))
            )
        self._hddq = np.ascontiguousarray(np.stack([self.ddq, self.ddq_left]))
        if self.times.shape != (self.q.shape[0],):
            raise ValueError("times: must have one entry per sample")
        if np.any(np.diff(self.times) < 0):
            raise ValueError("times: must be non-decreasing")

    def arrived(self, t: float) -> bool:
        """Whether the first sample has reached the receiver by time ``t``."""
        return bool(t - float(self.delay(t)) >= self.times[0])

    def reference(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(q_sd, q_sd', q_sd'')`` at receiver time ``t``, each shape (n,)."""
        n = self.q.shape[1]
        out = np.empty((3, n))
        _kernels.delayed_reference(
            self.delay.kernel_id,
            self.delay.kernel_params(),
            float(t),
            self.arrived(t),
            self.times,
            self.q,
            self.dq,
            self._hddq,
            len(self.times),
            0,
            out[0],
            out[1],
            out[2],
        )
        return out[0].copy(), out[1].copy(), out[2].copy()
