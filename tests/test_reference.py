"""The compiled loop against the pure-Python reference path (teleopsim.sim.reference).

The reference evaluates the same expressions in the same order, so the two agree to
rounding; the sliding-mode controllers switch on sign(s) and would turn any real discrepancy
into a visible one within a few periods. Required: 1e-9 over a full 20 s paper run.
"""

from __future__ import annotations

import numpy as np
import pytest

from teleopsim import load_scenario, simulate
from teleopsim.sim.reference import simulate_reference

FIELDS = ("q", "dq", "qr", "dqr", "u", "s", "chat")


def _max_diff(res, ref) -> dict[str, float]:
    return {k: float(np.abs(getattr(res, k) - ref[k]).max()) for k in FIELDS}


@pytest.mark.parametrize("sid", ["paper-nftsmc-v1", "paper-anftsmc-v1"])
def test_full_paper_run_agrees_with_reference(sid):
    sc = load_scenario(sid)
    res = simulate(sc)
    ref = simulate_reference(sc)
    np.testing.assert_array_equal(res.t, ref["t"])
    diffs = _max_diff(res, ref)
    assert max(diffs.values()) <= 1e-9, diffs


@pytest.mark.parametrize(
    ("sid", "ov"),
    [
        ("paper-anftsmc-v1", {"simulation.controller_mode": "continuous"}),
        ("paper-nftsmc-v1", {"simulation.integrator": "euler", "simulation.substeps": 3}),
        ("paper-nftsmc-v1", {"channel.reference": "desired"}),
        ("paper-pd-v1", {"channel.delay.kind": "constant", "channel.delay.value": 0.0}),
        ("paper-ctc-v1", {"channel.delay.kind": "sinusoid"}),
        ("paper-smc-v1", {"payload.0.arm": "master", "payload.0.time": 1.2345}),
        (
            "paper-anftsmc-v1",
            {
                "slave.controller.c_max": [5.0, 0.02, 0.01],
                "slave.controller.leakage": 0.1,
                "slave.controller.dead_zone": 0.01,
                "slave.controller.boundary_layer": 0.05,
            },
        ),
    ],
)
def test_variants_agree_with_reference(sid, ov):
    sc = load_scenario(sid, {"simulation.t_end": 2.5, **ov})
    diffs = _max_diff(simulate(sc), simulate_reference(sc))
    assert max(diffs.values()) <= 1e-9, diffs
