"""The paper's claims as rules over measured numbers (``docs/model.md`` §7).

Each claim is a function of the measurements of :func:`measure` and of the thresholds in
:class:`Thresholds`; no verdict is written by hand. Changing a threshold changes the verdicts
that depend on it, which the tests check. "ANFTSMC performs better than NFTSMC" is judged on
each of the paper's criteria separately: settling time, tracking error, robustness to the
payload and chattering.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from teleopsim.metrics import band_excursions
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
        ... and in the settling band for good (its last entry) within this long after the
        step (s).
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
        e = res.error("slave")
        norm = np.sqrt(np.sum(e**2, axis=1))
        before = (res.t >= t_p - 1.0) & (res.t < t_p)
        exits = band_excursions(res.t, e, band, t_p)
        last_entry = t_p if not exits else exits[-1][1]
        out["payload_time"] = t_p
        out["payload_peak"] = float(norm[res.t >= t_p].max())
        out["pre_payload_peak"] = float(norm[before].max())
        out["payload_exits"] = [list(x) for x in exits]
        out["payload_recovery"] = None if last_entry is None else float(last_entry - t_p)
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


def _excursions(m: dict[str, Any]) -> str:
    """The slave's exits from the band after the payload, and its last entry, as text."""
    exits = m["payload_exits"]
    if not exits:
        return "never leaves the band"
    spans = ", ".join(f"{a:.2f}-{'end' if b is None else format(b, '.2f')}" for a, b in exits)
    rec = m["payload_recovery"]
    tail = "still out at the end" if rec is None else f"last entry {_fmt(rec, 's')} after the step"
    return f"out of the band at {spans} s; {tail}"


def _worst(*xs: float | None) -> float:
    """The latest of settling or recovery times, ``inf`` if any is never reached."""
    return max(np.inf if x is None else x for x in xs)


def _better_rows(n: dict[str, Any], a: dict[str, Any]) -> list[dict[str, Any]]:
    """Judge "ANFTSMC performs better than NFTSMC" on each of the paper's criteria."""
    claim = "ANFTSMC performs better than NFTSMC: "
    where = "Abstract, Sec. VI"
    rows = [
        {
            "id": "anftsmc-better-settling",
            "claim": claim + "settling time",
            "where": where,
            "measured": "settling, master / slave: ANFTSMC "
            f"{_fmt(a['settling_master'], 's')} / {_fmt(a['settling_slave'], 's')}, NFTSMC "
            f"{_fmt(n['settling_master'], 's')} / {_fmt(n['settling_slave'], 's')}",
            "rule": "ANFTSMC's later arm settles before NFTSMC's later arm",
            "holds": bool(
                _worst(a["settling_master"], a["settling_slave"])
                < _worst(n["settling_master"], n["settling_slave"])
            ),
        },
        {
            "id": "anftsmc-better-tracking",
            "claim": claim + "tracking error",
            "where": where,
            "measured": "late RMS error, master / slave: ANFTSMC "
            f"{_fmt(a['late_rms_master'], spec='.2e')} / {_fmt(a['late_rms_slave'], 'rad', '.2e')}"
            f", NFTSMC {_fmt(n['late_rms_master'], spec='.2e')} / "
            f"{_fmt(n['late_rms_slave'], 'rad', '.2e')}",
            "rule": "ANFTSMC's at most NFTSMC's on both arms",
            "holds": bool(
                a["late_rms_master"] <= n["late_rms_master"]
                and a["late_rms_slave"] <= n["late_rms_slave"]
            ),
        },
    ]
    if "payload_peak" in a and "payload_peak" in n:
        rows.append(
            {
                "id": "anftsmc-better-payload",
                "claim": claim + "robustness to the payload",
                "where": where,
                "measured": "slave peak error after the step: ANFTSMC "
                f"{_fmt(a['payload_peak'], 'rad')}, NFTSMC {_fmt(n['payload_peak'], 'rad')}; "
                f"last entry into the band after the step: ANFTSMC "
                f"{_fmt(a['payload_recovery'], 's')}, NFTSMC {_fmt(n['payload_recovery'], 's')}",
                "rule": "ANFTSMC's peak and last entry at most NFTSMC's",
                "holds": bool(
                    a["payload_peak"] <= n["payload_peak"]
                    and _worst(a["payload_recovery"]) <= _worst(n["payload_recovery"])
                ),
            }
        )
    rows.append(
        {
            "id": "anftsmc-better-chattering",
            "claim": claim + "chattering",
            "where": where,
            "measured": "late total variation of u, slave: ANFTSMC "
            f"{_fmt(a['chattering_late_slave'], 'N m/s')}, NFTSMC "
            f"{_fmt(n['chattering_late_slave'], 'N m/s')}",
            "rule": "ANFTSMC's below NFTSMC's",
            "holds": bool(a["chattering_late_slave"] < n["chattering_late_slave"]),
        }
    )
    return rows


def evaluate_claims(
    meas: dict[str, dict[str, Any]], thr: Thresholds, t_end: float, late_window: float
) -> list[dict[str, Any]]:
    """Judge the paper's claims for one controller mode.

    Parameters
    ----------
    meas : dict
        :func:`measure` output keyed by ``"nftsmc"``, ``"anftsmc"`` (the ANFTSMC law judged:
        the literal or the remedied one) and ``"ctc"``.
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
                f"(before: {_fmt(m['pre_payload_peak'], 'rad')}); {_excursions(m)}",
                "rule": f"peak <= {thr.payload_peak:g} rad and last entry into the band <= "
                f"{thr.payload_recovery:g} s after the step",
                "holds": bool(
                    m["payload_peak"] <= thr.payload_peak
                    and rec is not None
                    and rec <= thr.payload_recovery
                ),
            }
        )
    rows += _better_rows(n, a)
    return rows


def thresholds_dict(thr: Thresholds) -> dict[str, float]:
    """The thresholds as a plain dict (for summary.json)."""
    return asdict(thr)
