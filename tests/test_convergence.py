"""Convergence order of the fixed-step loop on the smooth PD loop under the paper's delay.

``continuous`` mode is a plain RK4 discretisation of the delayed closed loop, so its global
error must fall as h^4; ``zoh`` mode holds the control over each period, an O(Tc) change of
the system itself, so its error against the continuous-time loop falls as Tc^1. The reference
is the independent SciPy solution of tests/reference_solver.py (DOP853, rtol = atol = 1e-12).
"""

from __future__ import annotations

import numpy as np
import pytest

from reference_solver import solve_pd_reference
from teleopsim import load_scenario, simulate

T_END = 3.0  # covers the first arrival of the master's samples at t* = 0.6353 s


def _pd_scenario(**extra):
    ov = {
        "master.controller.kind": "pd",
        "slave.controller.kind": "pd",
        # gains soft enough that h * |eigenvalue| stays in RK4's asymptotic range at h = 0.02 s
        "master.controller.kp": 10.0,
        "master.controller.kd": 2.0,
        "slave.controller.kp": 10.0,
        "slave.controller.kd": 2.0,
        "payload": [],
        "simulation.t_end": T_END,
        **extra,
    }
    return load_scenario("paper-anftsmc-v1", ov)


@pytest.fixture(scope="module")
def reference():
    sc = _pd_scenario(**{"simulation.control_period": 0.02})
    t = np.arange(0, round(T_END / 0.02) + 1) * 0.02
    qm, qs = solve_pd_reference(sc, t)
    return t, qm, qs


def _error(res, reference) -> float:
    t_ref, qm, qs = reference
    stride = round((t_ref[1] - t_ref[0]) / res.scenario.simulation.control_period)
    assert np.allclose(res.t[::stride], t_ref, atol=1e-12)
    return max(np.abs(res.q[0, ::stride] - qm).max(), np.abs(res.q[1, ::stride] - qs).max())


def _fit_order(h: np.ndarray, err: np.ndarray) -> float:
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


def test_continuous_mode_is_fourth_order(reference):
    substeps = [1, 2, 4, 8]
    hs, errs = [], []
    for m in substeps:
        sc = _pd_scenario(
            **{
                "simulation.control_period": 0.02,
                "simulation.substeps": m,
                "simulation.controller_mode": "continuous",
            }
        )
        res = simulate(sc)
        assert res.ok
        hs.append(0.02 / m)
        errs.append(_error(res, reference))
    order = _fit_order(np.array(hs), np.array(errs))
    # RK4 is fourth order; 3.7-4.3 allows for the pre-asymptotic range at h = 0.02 s
    assert 3.7 < order < 4.3, (order, errs)
    # and the finest run is accurate in absolute terms (reference accurate to ~1e-11)
    assert errs[-1] < 1e-7


def test_zoh_mode_is_first_order(reference):
    periods = [0.02, 0.01, 0.005, 0.0025]
    errs = []
    for tc in periods:
        sc = _pd_scenario(**{"simulation.control_period": tc, "simulation.substeps": 4})
        res = simulate(sc)
        assert res.ok
        errs.append(_error(res, reference))
    order = _fit_order(np.array(periods), np.array(errs))
    # holding the control for Tc perturbs the closed loop by O(Tc): first order
    assert 0.85 < order < 1.15, (order, errs)


def test_euler_is_first_order(reference):
    errs, hs = [], []
    for m in [4, 8, 16, 32]:
        sc = _pd_scenario(
            **{
                "simulation.control_period": 0.02,
                "simulation.substeps": m,
                "simulation.controller_mode": "continuous",
                "simulation.integrator": "euler",
            }
        )
        res = simulate(sc)
        hs.append(0.02 / m)
        errs.append(_error(res, reference))
    order = _fit_order(np.array(hs), np.array(errs))
    assert 0.85 < order < 1.15, (order, errs)
