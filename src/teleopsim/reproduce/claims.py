"""The paper's claims as rules over measured numbers (SPEC 7).

Each claim is a function of the measurements of :func:`measure` and of the thresholds in
:class:`Thresholds`; no verdict is written by hand. Changing a threshold changes the verdicts
that depend on it, which the tests check.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from teleopsim.sim.result import SimulationResult

__all__ = ["Thresholds", "best_lag", "evaluate_claims", "measure"]


@dataclass(frozen=True, kw_only=True)
class Thresholds:
    """What "holds" means for each claim.

    Parameters
    ----------
    one_second : float
        "Convergence in the order of one second": settling time at most this (s).
    chatter_ratio : float
        "Chatters": late total variation of ``u`` at least this many times the smooth
        computed-torque baseline's.
    lag_tolerance : float
        "Follows with a shift due to the delay": the best-fit lag within this of the mean
        delay (s).
    mismatch : float
        "Delay does not affect the output": late RMS of ``q_m - q_s`` at most this (rad).
    payload_peak : float
        Robust to the payload: peak error after the step at most this (rad).
    payload_recovery : float
        ... and back inside the settling band within this (s).
    """

    one_second: float = 2.0
    chatter_ratio: float = 10.0
    lag_tolerance: float = 0.1
    mismatch: float = 0.05
    payload_peak: float = 0.05
    payload_recovery: float = 1.0


def best_lag(
    t: np.ndarray,
    lead: np.ndarray,
    follow: np.ndarray,
    window: tuple[float, float],
    max_lag: float = 2.0,
    step: float = 1e-3,
) -> float:
    """The shift ``L`` minimising the RMS of ``follow(t) - lead(t - L)`` over ``window`` (s)."""
    sel = (t >= window[0]) & (t <= window[1])
    lags = np.arange(0.0, max_lag + step / 2, step)
    best, best_err = 0.0, np.inf
    for L in lags:
        shifted = np.stack([np.interp(t[sel] - L, t, lead[:, j]) for j in range(lead.shape[1])], 1)
        err = float(np.sqrt(np.mean((follow[sel] - shifted) ** 2)))
        if err < best_err:
            best, best_err = float(L), err
    return best


def _recovery(
    res: SimulationResult, t_p: float, band: float, horizon: float
) -> tuple[float, float | None]:
    """Peak slave error norm after ``t_p``, and the time until it re-enters the band for good."""
    t = res.t
    e = res.error("slave")
    sel = (t >= t_p) & (t <= t_p + horizon)
    if not np.any(sel):
        return float("nan"), None
    norm = np.sqrt(np.sum(e[sel] ** 2, axis=1))
    inside = np.all(np.abs(e[sel]) <= band, axis=1)
    peak = float(norm.max())
    if not inside[-1]:
        return peak, None
    out = np.flatnonzero(~inside)
    return peak, 0.0 if len(out) == 0 else float(t[sel][out[-1] + 1] - t_p)


def measure(res: SimulationResult, zero_delay: SimulationResult | None = None) -> dict[str, Any]:
    """The numbers the claims are judged on, for one run."""
    m = res.metrics
    sc = res.scenario
    band = sc.metrics.settling_band
    t_end = sc.simulation.t_end
    late = (t_end - sc.metrics.late_window, t_end)
    sel = (res.t >= late[0]) & (res.t <= late[1])
    out: dict[str, Any] = {
        "status": res.status,
        "settling_master": m["master"]["tracking"]["settling_time"],
        "settling_slave": m["slave"]["tracking"]["settling_time"],
        "late_rms_master": m["master"]["tracking"]["late"]["rms"],
        "late_rms_slave": m["slave"]["tracking"]["late"]["rms"],
        "chattering_late_master": m["master"]["chattering_late"],
        "chattering_late_slave": m["slave"]["chattering_late"],
        "mismatch_late_rms": m["mismatch"]["late"]["rms"],
        "mean_delay_late": float(np.mean(res.delay[sel])) if np.any(sel) else float("nan"),
        "lag_late": best_lag(res.t, res.q[0], res.q[1], late) if res.ok else float("nan"),
    }
    slave_payloads = [p for p in sc.payload if p.arm == "slave" and p.time < t_end]
    if slave_payloads and res.ok:
        t_p = slave_payloads[0].time
        peak, rec = _recovery(res, t_p, band, min(5.0, t_end - t_p))
        before = (res.t >= t_p - 1.0) & (res.t < t_p)
        e = res.error("slave")
        out["payload_time"] = t_p
        out["payload_peak"] = peak
        out["payload_recovery"] = rec
        out["pre_payload_peak"] = float(np.sqrt(np.sum(e[before] ** 2, axis=1)).max())
    if zero_delay is not None:
        out["late_rms_slave_zero_delay"] = zero_delay.metrics["slave"]["tracking"]["late"]["rms"]
        out["mismatch_late_rms_zero_delay"] = zero_delay.metrics["mismatch"]["late"]["rms"]
    return out


def _fmt(x: Any, unit: str = "", spec: str = ".3g") -> str:
    if x is None:
        return "never"
    if isinstance(x, float) and not np.isfinite(x):
        return "n/a"
    return f"{format(x, spec)}{(' ' + unit) if unit else ''}"


def evaluate_claims(
    meas: dict[str, dict[str, Any]], thr: Thresholds, t_end: float, late_window: float
) -> list[dict[str, Any]]:
    """Judge the paper's claims for one controller mode.

    Parameters
    ----------
    meas : dict
        :func:`measure` output keyed by ``"nftsmc"``, ``"anftsmc"`` and ``"ctc"``.
    thr : Thresholds
        The thresholds.
    t_end, late_window : float
        Horizon and late window of the runs (s).

    Returns
    -------
    list of dict
        One row per claim: ``id``, ``claim``, ``where`` (paper section), ``measured``,
        ``holds`` (bool) and ``rule`` (the rule applied, with its threshold).
    """
    rows: list[dict[str, Any]] = []

    def settled(x: Any) -> bool:
        return x is not None and x < t_end - late_window

    for key, name, where in (
        ("nftsmc", "NFTSMC", "Sec. III-B, V-A"),
        ("anftsmc", "ANFTSMC", "Sec. IV, V-B"),
    ):
        m = meas[key]
        rows.append(
            {
                "id": f"{key}-finite-time",
                "claim": f"{name} converges in finite time (both arms)",
                "where": where,
                "measured": f"settling into the band: master {_fmt(m['settling_master'], 's')}, "
                f"slave {_fmt(m['settling_slave'], 's')}",
                "rule": f"both arms settle before t_end - late_window = {t_end - late_window:g} s",
                "holds": m["status"] == "ok"
                and settled(m["settling_master"])
                and settled(m["settling_slave"]),
            }
        )
    n, a, c = meas["nftsmc"], meas["anftsmc"], meas["ctc"]
    ratio = n["chattering_late_slave"] / max(c["chattering_late_slave"], 1e-300)
    rows.append(
        {
            "id": "nftsmc-chatters",
            "claim": "NFTSMC's control shows high-frequency switching (chattering)",
            "where": "Sec. V-A",
            "measured": "late total variation of u, slave: "
            f"{_fmt(n['chattering_late_slave'], 'N m/s')}"
            f" = {_fmt(ratio)} x computed torque's",
            "rule": f"at least {thr.chatter_ratio:g} x the smooth computed-torque baseline",
            "holds": bool(ratio >= thr.chatter_ratio),
        }
    )
    rows.append(
        {
            "id": "anftsmc-less-chattering",
            "claim": "ANFTSMC performs better than NFTSMC (less chattering)",
            "where": "Abstract, Sec. VI",
            "measured": f"late total variation of u, slave: ANFTSMC "
            f"{_fmt(a['chattering_late_slave'], 'N m/s')}, NFTSMC "
            f"{_fmt(n['chattering_late_slave'], 'N m/s')}",
            "rule": "ANFTSMC's below NFTSMC's",
            "holds": bool(a["chattering_late_slave"] < n["chattering_late_slave"]),
        }
    )
    rows.append(
        {
            "id": "nftsmc-shift",
            "claim": "Under NFTSMC the slave follows the master with a shift due to the delay",
            "where": "Sec. V-A",
            "measured": f"best-fit lag of q_s behind q_m {_fmt(n['lag_late'], 's', '.3f')}, mean "
            f"delay {_fmt(n['mean_delay_late'], 's', '.3f')} (last {late_window:g} s); "
            "slave's own "
            f"error {_fmt(n['late_rms_slave'], 'rad')} RMS",
            "rule": f"|lag - mean delay| <= {thr.lag_tolerance:g} s",
            "holds": bool(abs(n["lag_late"] - n["mean_delay_late"]) <= thr.lag_tolerance),
        }
    )
    worst = max(
        (x for x in (a["settling_master"], a["settling_slave"]) if x is not None), default=None
    )
    if a["settling_master"] is None or a["settling_slave"] is None:
        worst = None
    rows.append(
        {
            "id": "anftsmc-one-second",
            "claim": "ANFTSMC converges in the order of one second",
            "where": "Sec. V-B",
            "measured": f"settling: master {_fmt(a['settling_master'], 's')}, slave "
            f"{_fmt(a['settling_slave'], 's')}",
            "rule": f"both arms settle within {thr.one_second:g} s",
            "holds": worst is not None and worst <= thr.one_second,
        }
    )
    zd = a.get("late_rms_slave_zero_delay")
    rows.append(
        {
            "id": "anftsmc-delay-no-effect",
            "claim": "With ANFTSMC the presence of delay does not affect the output",
            "where": "Sec. V-B",
            "measured": f"late RMS of q_m - q_s {_fmt(a['mismatch_late_rms'], 'rad')}; "
            "slave's error "
            f"against its delayed reference {_fmt(a['late_rms_slave'], 'rad')}"
            + (f" (without delay {_fmt(zd, 'rad')})" if zd is not None else ""),
            "rule": f"late RMS of the master-slave mismatch <= {thr.mismatch:g} rad",
            "holds": bool(a["mismatch_late_rms"] <= thr.mismatch),
        }
    )
    for key, name in (("nftsmc", "NFTSMC"), ("anftsmc", "ANFTSMC")):
        m = meas[key]
        if "payload_peak" not in m:
            continue
        rec = m["payload_recovery"]
        rows.append(
            {
                "id": f"{key}-payload",
                "claim": f"{name} is robust to the payload picked up at {m['payload_time']:g} s",
                "where": "Sec. V",
                "measured": f"slave peak error after the step {_fmt(m['payload_peak'], 'rad')} "
                f"(before: {_fmt(m['pre_payload_peak'], 'rad')}), back in the band after "
                f"{_fmt(rec, 's')}",
                "rule": f"peak <= {thr.payload_peak:g} rad and recovery <= "
                f"{thr.payload_recovery:g} s",
                "holds": bool(
                    m["payload_peak"] <= thr.payload_peak
                    and rec is not None
                    and rec <= thr.payload_recovery
                ),
            }
        )
    return rows


def thresholds_dict(thr: Thresholds) -> dict[str, float]:
    """The thresholds as a plain dict (for summary.json)."""
    return asdict(thr)
