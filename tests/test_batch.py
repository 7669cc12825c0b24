"""simulate_batch: one compiled parallel call, bit-identical to single runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import teleopsim as ts
from teleopsim import ParameterError


def _runs():
    base = ts.load_scenario("paper-anftsmc-v1", simulation__t_end=3.0)
    runs = []
    for k in range(6):
        runs.append(
            base.replace(
                **{
                    "master.uncertainty.kind": "random",
                    "master.uncertainty.seed": k,
                    "slave.uncertainty.kind": "random",
                    "slave.uncertainty.seed": 100 + k,
                    "slave.controller.K": 1.0 + k,
                }
            )
        )
    runs.append(base.replace(**{"slave.controller.kind": "nftsmc", "master.controller.kind": "pd"}))
    runs.append(
        base.replace(
            **{
                "channel.delay.kind": "piecewise_linear",
                "channel.delay.times": [0.0, 0.7, 1.9, 2.4],
                "channel.delay.values": [0.3, 0.6, 0.2, 0.4],
            }
        )
    )
    runs.append(
        base.replace(
            **{
                "payload": [
                    {"arm": "slave", "mass": 0.2, "time": 1.0},
                    {"arm": "master", "mass": 0.1, "time": 2.0},
                ]
            }
        )
    )
    runs.append(base.replace(**{"payload": []}))
    runs.append(base.replace(**{"slave.controller.gamma_2": 1.0}))  # diverges at ~0.15 s
    return runs


@pytest.fixture(scope="module")
def batch():
    runs = _runs()
    return runs, ts.simulate_batch(runs, trajectories=True)


def test_batch_trajectories_identical_to_single_runs(batch):
    runs, b = batch
    for i, sc in enumerate(runs):
        r = ts.simulate(sc)
        assert b.status[i] == r.status
        k = len(r.t)
        assert b.n_logged[i] == k
        np.testing.assert_array_equal(b.t[:k], r.t)
        for key in ("q", "dq", "qr", "dqr", "u", "s", "chat"):
            np.testing.assert_array_equal(b.trajectories[key][i][:, :k], getattr(r, key))
        rb = b.result(i)
        np.testing.assert_array_equal(rb.mass, r.mass)
        np.testing.assert_array_equal(rb.delay, r.delay)


def test_batch_metrics_match_single_runs(batch):
    runs, b = batch
    for i, sc in enumerate(runs):
        m = ts.simulate(sc).metrics
        for arm in ("master", "slave"):
            tr = m[arm]["tracking"]
            got = b.metric(f"{arm}.settling_time")[i]
            assert math.isnan(got) if tr["settling_time"] is None else got == tr["settling_time"]
            if b.status[i] == "ok":
                # the same definitions summed in another order: 1e-12 relative
                assert b.metric(f"{arm}.late_rms")[i] == pytest.approx(tr["late"]["rms"], rel=1e-12)
                assert b.metric(f"{arm}.chattering")[i] == pytest.approx(
                    m[arm]["chattering"], rel=1e-12
                )
        mm = m["mismatch"]["all"]["iae"]
        assert b.metric("mismatch.iae")[i] == pytest.approx(mm, rel=1e-12)


def test_diverged_run_is_recorded(batch):
    runs, b = batch
    r = ts.simulate(runs[-1])
    assert b.status[-1] == "diverged" and r.status == "diverged"
    assert b.t_fail[-1] == r.t_fail
    assert b.fail_arm[-1] == 1
    assert np.isnan(b.t_fail[:-1]).all()


def test_one_and_two_threads_agree(batch):
    runs, b = batch
    b1 = ts.simulate_batch(runs, threads=1)
    np.testing.assert_array_equal(b1.metrics, b.metrics)
    np.testing.assert_array_equal(b1.status, b.status)


def test_batch_rejects_mixed_structure():
    a = ts.load_scenario("paper-anftsmc-v1", simulation__t_end=1.0)
    b = ts.load_scenario("paper-anftsmc-v1", simulation__t_end=2.0)
    with pytest.raises(ParameterError) as info:
        ts.simulate_batch([a, b])
    assert info.value.field == "scenarios[1].simulation"
    with pytest.raises(ParameterError):
        ts.simulate_batch([])
    with pytest.raises(ParameterError) as info:
        ts.simulate_batch([a], threads=0)
    assert info.value.field == "threads"


def test_batch_without_trajectories_keeps_none(batch):
    runs, _ = batch
    b = ts.simulate_batch(runs[:2])
    assert b.trajectories is None
    with pytest.raises(ValueError):
        b.result(0)
    d = b.to_dict()
    assert d["scenario"] == [r.id for r in runs[:2]] and "slave.late_rms" in d
    with pytest.raises(KeyError):
        b.metric("slave.bogus")
