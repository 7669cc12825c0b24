"""System-level checks of the simulator on the paper's scenarios."""

from __future__ import annotations

import numpy as np
import pytest

from teleopsim import load_scenario, simulate
from teleopsim.sim.simulate import kink_times


@pytest.fixture(scope="module")
def paper_runs():
    return {sid: simulate(load_scenario(sid)) for sid in ("paper-nftsmc-v1", "paper-anftsmc-v1")}


# Bounds asserted for the paper scenarios (20 s, Tc = 1 ms, zoh, RK4). Measured when the
# defaults were chosen: NFTSMC settles in 1.90 s (master) and 14.5 s (slave); ANFTSMC in
# 2.87 s and 3.09 s; late (15-20 s) RMS errors 0.8e-3 to 2.1e-3 rad. The bounds leave margin
# for platform rounding but fail if either controller stops converging.
@pytest.mark.parametrize(
    ("sid", "settle_bound"),
    [("paper-nftsmc-v1", (3.0, 17.0)), ("paper-anftsmc-v1", (4.0, 5.0))],
)
def test_paper_scenarios_converge(paper_runs, sid, settle_bound):
    res = paper_runs[sid]
    assert res.ok, res.message
    m = res.metrics
    for arm, bound in zip(("master", "slave"), settle_bound, strict=True):
        tr = m[arm]["tracking"]
        assert tr["settling_time"] is not None and tr["settling_time"] < bound, (arm, tr)
        assert tr["late"]["rms"] < 5e-3
        assert tr["late"]["max"] < 1e-2  # inside the settling band
    # the master-slave mismatch is set by the ~1 s delay on a 1 rad/s cosine: ~2 sin(T/2)
    # per joint, so a late RMS near 0.88 rad, far above the tracking error
    assert 0.7 < m["mismatch"]["late"]["rms"] < 1.0


def test_literal_adaptive_law_never_decreases(paper_runs):
    res = paper_runs["paper-anftsmc-v1"]
    # (26) integrates gamma * w * phi with w >= 0 and phi >= 0: estimates are non-decreasing
    assert np.all(np.diff(res.chat, axis=1) >= 0.0)
    assert np.all(res.chat[:, -1] > res.chat[:, 0])


def test_literal_law_non_decreasing_in_continuous_mode():
    res = simulate(
        load_scenario(
            "paper-anftsmc-v1",
            {"simulation.t_end": 3.0, "simulation.controller_mode": "continuous"},
        )
    )
    assert res.ok
    assert np.all(np.diff(res.chat, axis=1) >= -1e-15)


def test_leakage_and_projection_bound_the_estimates():
    ov = {"simulation.t_end": 6.0}
    for arm in ("master", "slave"):
        ov[f"{arm}.controller.c_max"] = 30.0
    res = simulate(load_scenario("paper-anftsmc-v1", ov))
    assert res.ok and res.chat.max() <= 30.0
    assert res.chat.max() == pytest.approx(30.0)  # the literal law does reach the bound here
    leak = {f"{arm}.controller.leakage": 1.0 for arm in ("master", "slave")}
    res2 = simulate(load_scenario("paper-anftsmc-v1", {"simulation.t_end": 6.0, **leak}))
    assert res2.ok
    assert np.any(np.diff(res2.chat[1, :, 0]) < 0)  # leakage lets the estimate come back down


def test_projection_bounds_each_estimate_by_its_own_limit():
    # c_max takes one bound per estimate (c0_max, c1_max, c2_max). In the paper's scenario the
    # slave's estimates peak at about (20+, 0.43, 2.3) under a common bound of 20, so bounds
    # (20, 0.2, 1) bind on all three where (20, 20, 20) binds on c0_hat alone
    runs = {
        key: simulate(load_scenario("paper-anftsmc-v1", {"slave.controller.c_max": cmax}))
        for key, cmax in (("each", [20.0, 0.2, 1.0]), ("list", [20.0] * 3), ("scalar", 20.0))
    }
    assert all(r.ok for r in runs.values())
    # one number is the same bound on all three, bit for bit
    np.testing.assert_array_equal(runs["list"].q, runs["scalar"].q)
    np.testing.assert_array_equal(runs["list"].chat, runs["scalar"].chat)
    each, free = runs["each"].chat[1], runs["list"].chat[1]
    assert free[:, 1].max() > 0.3 and free[:, 2].max() > 2.0  # not bound by 20 ...
    assert each.max(axis=0) == pytest.approx([20.0, 0.2, 1.0])  # ... each stops at its own
    moved = np.abs(runs["each"].q[1] - runs["list"].q[1]).max()
    assert moved > 1e-3, moved  # the bounds change the slave's motion (measured 1.6e-2 rad)


def test_anftsmc_with_frozen_estimates_is_nftsmc():
    # gamma = 0, a = 0 and c_hat(0) = (c0, c1, c2) turn (16) into (9): identical runs
    ov = {"simulation.t_end": 3.0}
    for arm in ("master", "slave"):
        ov.update(
            {
                f"{arm}.controller.gamma_0": 0.0,
                f"{arm}.controller.gamma_1": 0.0,
                f"{arm}.controller.gamma_2": 0.0,
                f"{arm}.controller.a": 0.0,
                f"{arm}.controller.c0_init": 9.5,
                f"{arm}.controller.c1_init": 2.2,
                f"{arm}.controller.c2_init": 2.8,
            }
        )
    a = simulate(load_scenario("paper-anftsmc-v1", ov))
    b = simulate(load_scenario("paper-nftsmc-v1", simulation__t_end=3.0))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.u, b.u)


def test_divergence_stops_with_status_and_no_nans():
    res = simulate(load_scenario("paper-anftsmc-v1", {"slave.controller.gamma_2": 1.0}))
    assert res.status == "diverged"
    assert "slave" in res.message and "t = " in res.message
    assert res.t_fail is not None and 0 < res.t_fail < 1.0
    assert np.all(np.isfinite(res.q)) and len(res.t) < 1000
    assert res.t[-1] <= res.t_fail


def test_nonfinite_state_is_reported():
    # an absurd speed bound still catches a non-finite state first if the state blows up
    res = simulate(
        load_scenario(
            "paper-anftsmc-v1",
            {"slave.controller.gamma_2": 1e6, "simulation.max_joint_speed": 1e300},
        )
    )
    assert res.status == "diverged"
    assert "non-finite" in res.message


def test_payload_and_true_masses_are_logged(paper_runs):
    res = paper_runs["paper-anftsmc-v1"]
    t = res.t
    # slave tip mass = 0.5 (1 + 0.1 sin t) + 0.1 kg from t = 5 s; master has no payload
    expected = 0.5 * (1 + 0.1 * np.sin(t)) + np.where(t >= 5.0, 0.1, 0.0)
    np.testing.assert_allclose(res.mass[1, :, 1], expected, atol=1e-12)
    np.testing.assert_allclose(res.mass[0, :, 0], 4.0 * (1 + 0.1 * np.sin(t)), atol=1e-12)


def test_kinks_include_first_arrival_and_payload():
    sc = load_scenario("paper-anftsmc-v1", {"payload.0.time": 5.0005, "payload.0.arm": "master"})
    k = kink_times(sc)
    d = sc.channel.delay
    assert np.any(np.isclose(k, d.arrival_time(0.0), atol=1e-14))
    assert np.any(np.isclose(k, 5.0005, atol=1e-14))
    assert np.any(np.isclose(k, d.arrival_time(5.0005), atol=1e-14))


def test_decimated_log_is_a_subsample():
    full = simulate(load_scenario("paper-anftsmc-v1", simulation__t_end=2.0))
    dec = simulate(
        load_scenario("paper-anftsmc-v1", simulation__t_end=2.0, simulation__log_every=10)
    )
    np.testing.assert_array_equal(dec.t, full.t[::10])
    np.testing.assert_array_equal(dec.q, full.q[:, ::10])
    np.testing.assert_array_equal(dec.u, full.u[:, ::10])


def test_nominal_plant_without_disturbance_pd_holds_equilibrium():
    # gravity compensation on the exact plant, zero error: the arm stays put (up to rounding)
    ov = {
        "master.controller.kind": "pd",
        "slave.controller.kind": "pd",
        "master.uncertainty.kind": "none",
        "slave.uncertainty.kind": "none",
        "master.disturbance.amplitude": 0.0,
        "slave.disturbance.amplitude": 0.0,
        "trajectory.amplitude": 0.0,
        "trajectory.offset": 0.3,
        "master.q0": [0.3, 0.3],
        "slave.q0": [0.3, 0.3],
        "payload": [],
        "simulation.t_end": 2.0,
    }
    res = simulate(load_scenario("paper-anftsmc-v1", ov))
    np.testing.assert_allclose(res.q, 0.3, atol=1e-12)


@pytest.mark.parametrize("delay_kind", ["exponential", "sinusoid", "piecewise_linear"])
def test_rotated_time_slots_match_direct_evaluation(delay_kind):
    # inside a whole step the kernel rotates the inputs at a stage time from those at the step
    # start (no libm); they must agree with evaluating at the stage time directly, to rounding
    from teleopsim.sim import _kernel as k
    from teleopsim.sim.integrators import get_integrator
    from teleopsim.sim.simulate import pack

    ov = {"channel.delay.kind": delay_kind}
    if delay_kind == "piecewise_linear":
        ov = {"channel.delay": {"kind": "piecewise_linear", "times": [0, 5], "values": [0.2, 1]}}
    args = pack(load_scenario("paper-anftsmc-v1", ov))
    tab, uidx, uw, uphi = k._sine_table(args["traj"], args["mass_pert"], args["dist"])
    rk = get_integrator("rk4")
    h = 1e-3
    NU, R, S = len(uw), tab.shape[0], len(rk.b)
    rot = np.array([[[np.cos(w * c * h), np.sin(w * c * h)] for w in uw] for c in rk.c])
    p = args["delay_p"]
    drot = np.zeros((S, 2))
    for st, c in enumerate(rk.c):
        drot[st] = (
            (np.exp(-p[2] * c * h), 0.0)
            if delay_kind == "exponential"
            else (
                np.cos(p[2] * c * h),
                np.sin(p[2] * c * h),
            )
        )

    def slots():
        return (
            np.zeros(3), np.zeros((3, 3)), np.zeros((3, R)), np.zeros((3, 2)), np.zeros((3, 2)),
            np.zeros((3, NU)), np.zeros((3, NU)), np.zeros((3, 2)),
        )  # fmt: skip

    rng = np.random.default_rng(5)
    for _ in range(200):
        ta = float(rng.uniform(0, 20))
        st = int(rng.integers(1, S))
        ts = ta + rk.c[st] * h
        rotd, direct = slots(), slots()
        kd = args["delay_kind"]
        k._fill_slot.py_func(0, ta, kd, p, tab, uidx, uw, uphi, *rotd)
        k._fill_slot_rotated.py_func(1, 0, st, ts, kd, p, tab, uidx, rot, drot, *rotd)
        k._fill_slot.py_func(1, ts, kd, p, tab, uidx, uw, uphi, *direct)
        for got, want in zip(rotd[1:], direct[1:], strict=True):
            np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-14)


def test_node_trigonometry_stays_within_roundings_of_libm():
    # the kernel's node sines and cosines: libm every NODE_ANCHOR-th node, rotated from the
    # previous node in between. Replayed along a logged paper trajectory (both arms, 20 s,
    # every node), they stay within a few roundings of math.cos/sin of each node angle.
    from teleopsim.models import _kernels as mk
    from teleopsim.sim import _kernel as k

    res = simulate(load_scenario("paper-anftsmc-v1"))
    worst = 0.0
    for a in range(2):
        q = res.q[a]
        prev = None
        for i in range(q.shape[0]):
            q1, q2 = float(q[i, 0]), float(q[i, 1])
            if i % k.NODE_ANCHOR == 0:
                trig = mk.trig2.py_func(0, q1, q2)
            else:
                trig = mk.trig2_near.py_func(0, q1, q2, *prev)
            prev = (q1, q2, *trig)
            want = (np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2))
            worst = max(worst, float(np.max(np.abs(np.subtract(trig, want)))))
    assert worst <= 8 * np.finfo(float).eps, worst
