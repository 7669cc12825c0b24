"""Metrics (docs/model.md §8): NumPy reference functions on analytic signals, and the compiled batch
metrics against them on real runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleopsim import load_scenario, metrics, simulate
from teleopsim.sim import _metrics


def test_error_metrics_of_analytic_signals():
    t = np.linspace(0.0, 2 * np.pi, 200_001)
    e = np.stack([np.sin(t), np.zeros_like(t)], 1)
    m = metrics.error_metrics(t, e)
    # ||e|| = |sin t|: RMS 1/sqrt(2), max 1, IAE 4, ITAE = int t |sin t| = 4 pi  (trapezoid
    # error with h = 3e-5 is ~1e-9)
    assert m["rms"] == pytest.approx(1 / math.sqrt(2), abs=1e-9)
    assert m["max"] == pytest.approx(1.0, abs=1e-9)
    assert m["iae"] == pytest.approx(4.0, abs=1e-8)
    assert m["itae"] == pytest.approx(4 * np.pi, abs=1e-7)


def test_settling_time_definition():
    t = np.arange(0.0, 10.0, 0.5)
    e = np.exp(-t)[:, None] * np.array([1.0, 0.5])
    # exp(-t) <= 0.01 from t = ln 100 = 4.605: first sample inside and staying is 5.0
    assert metrics.settling_time(t, e, 0.01) == 5.0
    e2 = e.copy()
    e2[-1, 1] = 0.2  # leaves the band at the end: never settled
    assert metrics.settling_time(t, e2, 0.01) is None
    e3 = e.copy()
    e3[12, 0] = 0.05  # a later excursion moves the settling time after it
    assert metrics.settling_time(t, e3, 0.01) == t[13]


def test_band_excursions_lists_every_exit_and_the_last_entry():
    # a synthetic error with two excursions after t = 5, like NFTSMC's slave after the payload:
    # out of a 0.01 band over [7.6, 8.2) and [13.9, 14.5), inside elsewhere
    t = np.round(np.arange(0.0, 20.0, 0.1), 10)
    e = np.zeros((len(t), 2))
    e[(t >= 7.6) & (t < 8.2), 0] = 0.02
    e[(t >= 13.9) & (t < 14.5), 1] = -0.03
    e[t < 1.0, 0] = 0.5  # the initial transient, before the window
    exits = metrics.band_excursions(t, e, 0.01, start=5.0)
    assert exits == [(7.6, 8.2), (13.9, 14.5)]
    # recovery is the last entry into the band, 9.5 s after t = 5, not the first one
    assert exits[-1][1] - 5.0 == pytest.approx(9.5)
    # without a start the transient counts; the settling time is the last entry
    assert metrics.band_excursions(t, e, 0.01)[0] == (0.0, 1.0)
    assert metrics.settling_time(t, e, 0.01) == 14.5
    # an excursion under way at the start begins there; one still under way ends in None
    e[t >= 19.0, 1] = 0.05
    assert metrics.band_excursions(t, e, 0.01, start=7.8) == [
        (7.8, 8.2),
        (13.9, 14.5),
        (19.0, None),
    ]
    assert metrics.band_excursions(t, np.zeros_like(e), 0.01, start=5.0) == []


def test_chattering_effort_and_drift():
    t = np.linspace(0.0, 1.0, 1001)
    u = np.stack([np.where(np.arange(1001) % 2 == 0, 1.0, -1.0), np.zeros(1001)], 1)
    assert metrics.chattering(t, u) == pytest.approx(2.0 * 1000)  # 1000 jumps of 2 in 1 s
    assert metrics.control_effort(t, u) == pytest.approx(1.0)
    x = np.stack([3.0 * t + 1.0, -t, np.ones_like(t)], 1)
    np.testing.assert_allclose(metrics.drift_rate(t, x), [3.0, -1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("sid", ["paper-anftsmc-v1", "paper-nftsmc-v1"])
def test_compiled_metrics_match_the_numpy_reference(sid):
    res = simulate(load_scenario(sid, simulation__t_end=8.0))
    sc = res.scenario
    out = np.empty(_metrics.N_METRICS)
    late_start = sc.simulation.t_end - sc.metrics.late_window
    _metrics.run_metrics(
        res.t, res.q, res.qr, res.u, res.chat, len(res.t), sc.metrics.settling_band, late_start, out
    )
    names = _metrics.metric_names()
    got = dict(zip(names, out, strict=True))
    m = res.metrics
    pairs = {}
    for arm in ("master", "slave", "mismatch"):
        tr = m[arm]["tracking"] if arm != "mismatch" else m["mismatch"]
        pairs[f"{arm}.settling_time"] = tr["settling_time"]
        for w, pre in (("all", ""), ("late", "late_")):
            for k in ("rms", "max", "iae", "itae"):
                pairs[f"{arm}.{pre}{k}"] = tr[w][k]
        if arm != "mismatch":
            pairs[f"{arm}.effort"] = m[arm]["effort"]
            pairs[f"{arm}.chattering"] = m[arm]["chattering"]
            pairs[f"{arm}.chattering_late"] = m[arm]["chattering_late"]
            if "adaptive" in m[arm]:
                for c in range(3):
                    pairs[f"{arm}.c{c}_final"] = m[arm]["adaptive"]["final"][c]
                    pairs[f"{arm}.c{c}_drift_late"] = m[arm]["adaptive"]["drift_rate_late"][c]
    for key, ref in pairs.items():
        if ref is None:
            assert math.isnan(got[key]), key
        else:
            # same definitions, different summation order: agreement to 1e-11 relative
            assert got[key] == pytest.approx(ref, rel=1e-11, abs=1e-13), key
