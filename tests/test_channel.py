"""The channel: delay profiles, interpolation, chain-rule derivatives and the hold rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleopsim import ParameterError, load_scenario, simulate
from teleopsim.channels import (
    ConstantDelay,
    ExponentialDelay,
    IdealChannel,
    PiecewiseLinearDelay,
    SinusoidalDelay,
)
from teleopsim.channels import _kernels as chk

PROFILES = [
    ConstantDelay(value=0.3),
    ExponentialDelay(),  # the paper's 1 - 0.5 exp(-0.5 t)
    SinusoidalDelay(mean=0.5, amplitude=0.2, frequency=2.0, phase=0.3),
    PiecewiseLinearDelay(times=(0.0, 1.0, 2.5), values=(0.2, 0.8, 0.4)),
]


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.kind)
def test_delay_derivatives_match_finite_differences(profile):
    # central differences with step 1e-5: truncation ~ T''' e^2 ~ 1e-10, rounding ~ 1e-11
    t = np.linspace(0.05, 4.0, 57)
    t = (
        t[np.all(np.abs(t[:, None] - np.array(profile.kinks())[None, :]) > 1e-3, axis=1)]
        if profile.kinks()
        else t
    )
    eps = 1e-5
    _, dT, ddT = profile.evaluate(t)
    Tp, dTp, _ = profile.evaluate(t + eps)
    Tm, dTm, _ = profile.evaluate(t - eps)
    np.testing.assert_allclose(dT, (Tp - Tm) / (2 * eps), atol=1e-8)
    np.testing.assert_allclose(ddT, (dTp - dTm) / (2 * eps), atol=1e-7)


def test_paper_delay_values():
    # T = 1 - 0.5 exp(-0.5 t) (Sec. V): T(0) = 0.5, T(inf) = 1
    d = ExponentialDelay()
    np.testing.assert_allclose(d([0.0, 2.0, 1e3]), [0.5, 1 - 0.5 * np.exp(-1.0), 1.0], rtol=1e-15)


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.kind)
def test_arrival_time_solves_t_minus_T(profile):
    for ts in (0.0, 0.7, 3.1):
        ta = profile.arrival_time(ts)
        assert ta >= ts
        assert abs(ta - float(profile(ta)) - ts) < 1e-12


@pytest.mark.parametrize(
    ("factory", "field"),
    [
        (lambda: ExponentialDelay(amplitude=2.0, rate=0.6, final=3.0), "delay"),  # T' = 1.2
        (lambda: ExponentialDelay(final=0.5, amplitude=1.0), "amplitude"),  # T(0) < 0
        (lambda: SinusoidalDelay(mean=1.0, amplitude=0.5, frequency=2.0), "delay"),  # T' = 1
        (lambda: SinusoidalDelay(mean=0.1, amplitude=0.2), "mean"),  # T < 0
        (lambda: PiecewiseLinearDelay(times=(0.0, 1.0), values=(0.0, 1.5)), "delay"),
        (lambda: PiecewiseLinearDelay(times=(0.0, 1.0), values=(0.2, -0.1)), "values[1]"),
        (lambda: ConstantDelay(value=-0.1), "value"),
        (lambda: ConstantDelay(value=float("nan")), "value"),
    ],
)
def test_bad_delay_profiles_are_rejected(factory, field):
    with pytest.raises(ParameterError) as info:
        factory()
    assert info.value.field == field
    if field == "delay":
        assert "T'(t) < 1" in str(info.value)


@given(st.floats(0.0, 1.0), st.lists(st.floats(-3, 3), min_size=6, max_size=6))
@settings(max_examples=100, deadline=None)
def test_quintic_hermite_is_exact_for_quintics(s, coef):
    # a quintic polynomial is reproduced exactly (to rounding) with its two derivatives
    p = np.polynomial.Polynomial(coef)
    t0, t1 = 0.3, 0.55
    tau = t0 + s * (t1 - t0)
    v = [np.array([f(x)]) for x in (t0, t1) for f in (p, p.deriv(), p.deriv(2))]
    out = [np.zeros(1) for _ in range(3)]
    chk.quintic_hermite(t0, t1, v[0], v[1], v[2], v[3], v[4], v[5], tau, *out)
    scale = 1 + sum(abs(c) for c in coef) * 10
    assert abs(out[0][0] - p(tau)) < 1e-12 * scale
    assert abs(out[1][0] - p.deriv()(tau)) < 1e-10 * scale
    assert abs(out[2][0] - p.deriv(2)(tau)) < 1e-8 * scale


def _sine_channel(delay, h=1e-2, t_end=6.0):
    t = np.arange(0.0, t_end + h / 2, h)
    w = np.array([1.3, 2.1])
    return IdealChannel(
        delay,
        t,
        np.sin(w * t[:, None]),
        w * np.cos(w * t[:, None]),
        -(w**2) * np.sin(w * t[:, None]),
    ), w


@pytest.mark.parametrize("profile", PROFILES[1:3], ids=lambda p: p.kind)
def test_delayed_reference_chain_rule(profile):
    ch, w = _sine_channel(profile)
    eps = 1e-5
    for t in np.linspace(1.5, 5.0, 23):
        q, dq, ddq = ch.reference(t)
        T, dT, ddT = (float(x) for x in profile.evaluate(t))
        tau = t - T
        # against the analytic delayed signal: interpolation error O(h^6) in q, h^4 in q''
        np.testing.assert_allclose(q, np.sin(w * tau), atol=1e-11)
        np.testing.assert_allclose(dq, (1 - dT) * w * np.cos(w * tau), atol=1e-9)
        np.testing.assert_allclose(
            ddq, -((1 - dT) ** 2) * w**2 * np.sin(w * tau) - ddT * w * np.cos(w * tau), atol=1e-6
        )
        # e2 = d/dt e1 exactly: the derivatives are those of the interpolant itself
        qp, dqp, _ = ch.reference(t + eps)
        qm, dqm, _ = ch.reference(t - eps)
        np.testing.assert_allclose(dq, (qp - qm) / (2 * eps), atol=1e-8)
        np.testing.assert_allclose(ddq, (dqp - dqm) / (2 * eps), atol=1e-5)


def test_hold_before_first_arrival():
    ch, _ = _sine_channel(ExponentialDelay())
    t_star = ExponentialDelay().arrival_time(0.0)
    for t in (0.0, 0.3, t_star - 1e-6):
        q, dq, ddq = ch.reference(t)
        np.testing.assert_array_equal(q, ch.q[0])
        np.testing.assert_array_equal(dq, 0.0)
        np.testing.assert_array_equal(ddq, 0.0)
    assert ch.arrived(t_star + 1e-9)


def test_simulated_slave_reference_hold_and_delay():
    # the simulator's logged slave reference: hold q_m(0) before t*, then q_m(t - T)
    res = simulate(load_scenario("paper-nftsmc-v1", simulation__t_end=3.0))
    t_star = ExponentialDelay().arrival_time(0.0)
    before = res.t < t_star
    np.testing.assert_array_equal(
        res.qr[1][before], np.broadcast_to(res.q[0, 0], (before.sum(), 2))
    )
    np.testing.assert_array_equal(res.dqr[1][before], 0.0)
    # after: interpolate the master's logged motion at t - T(t) (cubic Hermite on q, dq,
    # error ~ (1e-3)^4 * max|q''''|: the chattering master makes that ~1e-6)
    from scipy.interpolate import CubicHermiteSpline

    after = res.t > t_star + 0.01
    tau = res.t[after] - res.delay[after]
    for j in range(2):
        sp = CubicHermiteSpline(res.t, res.q[0, :, j], res.dq[0, :, j])
        np.testing.assert_allclose(res.qr[1][after, j], sp(tau), atol=1e-5)


def test_zero_delay_slave_tracks_master_now():
    res = simulate(
        load_scenario(
            "paper-nftsmc-v1",
            {"simulation.t_end": 1.0, "channel.delay.kind": "constant", "channel.delay.value": 0.0},
        )
    )
    np.testing.assert_allclose(res.qr[1], res.q[0], atol=1e-14)
    np.testing.assert_allclose(res.dqr[1], res.dq[0], atol=1e-12)


def test_constant_delay_on_grid_is_exact_shift():
    res = simulate(
        load_scenario(
            "paper-nftsmc-v1",
            {
                "simulation.t_end": 2.0,
                "channel.delay.kind": "constant",
                "channel.delay.value": 0.25,
            },
        )
    )
    k = 250  # 0.25 s at Tc = 1 ms: the delayed sample is a stored node
    np.testing.assert_allclose(res.qr[1][k + 1 :], res.q[0][1:-k], atol=1e-13)


def test_desired_reference_mode_delays_the_trajectory():
    res = simulate(
        load_scenario("paper-nftsmc-v1", {"simulation.t_end": 3.0, "channel.reference": "desired"})
    )
    t_star = ExponentialDelay().arrival_time(0.0)
    after = res.t > t_star
    tau = res.t[after] - res.delay[after]
    np.testing.assert_allclose(res.qr[1][after], np.cos(tau)[:, None] * np.ones(2), atol=1e-14)
    np.testing.assert_allclose(res.qr[1][~after], 1.0)  # q_md(0) = cos 0, held


# --- the slave's reference against the master's exact motion under the held control ---------


def _paper_arm_accel(q, dq, u, t, m1=4.0, m2=0.5, l1=0.5, l2=0.5, g=9.81, payload=0.0):
    """The paper's two-link arm with the scenario's true masses m (1 + 0.1 sin t), a payload
    on the tip mass and the disturbance sin t, written out from docs/model.md section 2
    (independent of the kernels)."""
    d = 1.0 + 0.1 * np.sin(t)
    m1, m2 = m1 * d, m2 * d + payload
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m12 = m2 * l2**2 + m2 * l1 * l2 * c2
    M = np.array([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m12], [m12, m2 * l2**2]])
    hh = m2 * l1 * l2 * s2
    Cdq = np.array([-hh * dq[1] * (2 * dq[0] + dq[1]), hh * dq[0] ** 2])
    G = np.array(
        [
            (m1 + m2) * g * l1 * np.cos(q[0]) + m2 * g * l2 * np.cos(q[0] + q[1]),
            m2 * g * l2 * np.cos(q[0] + q[1]),
        ]
    )
    return np.linalg.solve(M, u + np.sin(t) - Cdq - G)


def _run_with_history(sid: str, overrides: dict):
    """Run the compiled loop and return its buffers (logs and the channel's history)."""
    from teleopsim.sim import _kernel
    from teleopsim.sim.simulate import _buffers, pack

    args = pack(load_scenario(sid, overrides))
    bufs = _buffers(args)
    status, _n_logged, _t_fail, _arm = _kernel.run_kernel(**args, **bufs)
    assert status == _kernel.OK
    return args, bufs


def test_delayed_reference_matches_master_motion_under_held_control():
    # Under a zero-order hold the master's acceleration jumps at each control instant; the
    # channel's quintic piece on [t_k, t_k+1] must use q''(t_k+) at its left end and
    # q''(t_k+1 -) at its right end. Reference: the master's motion inside the interval,
    # integrated again from the node state at t_k under the control held over the interval
    # (SciPy DOP853, rtol 1e-13) with the dynamics written out above. With the post-update
    # acceleration at both ends the error was 6e-7 rad and 2.3e-3 rad/s (paper NFTSMC, 1 ms);
    # with both one-sided values it is the interpolant's O(h^6) plus the RK4 node error.
    from scipy.integrate import solve_ivp

    sc_over = {"simulation.t_end": 6.0}
    _args, bufs = _run_with_history("paper-nftsmc-v1", sc_over)
    sc = load_scenario("paper-nftsmc-v1", sc_over)
    nh = int(np.argmax(bufs["ht"])) + 1  # rows written (the buffer may have spare rows)
    ht, hq, hdq, hddq = bufs["ht"][:nh], bufs["hq"][:nh], bufs["hdq"][:nh], bufs["hddq"][:, :nh]
    delay = sc.channel.delay
    ch = IdealChannel(delay, ht, hq, hdq, hddq[0], hddq[1])
    Tc = sc.simulation.control_period
    u_log = bufs["log_u"][0]  # the master's control from each control instant j Tc on
    rng = np.random.default_rng(3)
    worst_q = worst_dq = 0.0
    for t in rng.uniform(1.5, 5.9, 120):
        T, dT, _ = (float(x) for x in delay.evaluate(t))
        tau = t - T
        k = int(np.searchsorted(ht, tau, side="right")) - 1
        u = u_log[int(np.floor(ht[k] / Tc + 1e-9))]
        sol = solve_ivp(
            lambda s, y, u=u: np.concatenate([y[2:], _paper_arm_accel(y[:2], y[2:], u, s)]),
            (ht[k], tau),
            np.concatenate([hq[k], hdq[k]]),
            method="DOP853",
            rtol=1e-13,
            atol=1e-15,
        )
        exact = sol.y[:, -1]
        q_sd, dq_sd, _ = ch.reference(t)
        worst_q = max(worst_q, float(np.abs(q_sd - exact[:2]).max()))
        worst_dq = max(worst_dq, float(np.abs(dq_sd - (1 - dT) * exact[2:]).max()))
    assert worst_q <= 1e-12, worst_q
    assert worst_dq <= 1e-9, worst_dq
    # the left limits differ from the right ones at control instants (the test has teeth)
    assert np.abs(hddq[1, 1:] - hddq[0, 1:]).max() > 1.0


def test_a_master_payload_step_between_control_instants_is_a_one_sided_jump():
    # A payload picked up by the master at 1.2345 s (inside a control period; the step is
    # split there) makes q'' jump at that node under an unchanged control: the piece that
    # ends there must use the acceleration without the payload. Zero delay, so the slave's
    # reference is the interpolant itself; reference as in the test above.
    from scipy.integrate import solve_ivp

    tp, mp = 1.2345, 0.3
    over = {
        "simulation.t_end": 2.0,
        "payload.0.arm": "master",
        "payload.0.time": tp,
        "payload.0.mass": mp,
        "channel.delay.kind": "constant",
        "channel.delay.value": 0.0,
    }
    _args, bufs = _run_with_history("paper-nftsmc-v1", over)
    nh = int(np.argmax(bufs["ht"])) + 1
    ht, hq, hdq, hddq = bufs["ht"][:nh], bufs["hq"][:nh], bufs["hdq"][:nh], bufs["hddq"][:, :nh]
    node = int(np.flatnonzero(ht == tp)[0])  # the split node
    assert abs(tp / 1e-3 - round(tp / 1e-3)) > 0.1  # not a control instant
    assert np.abs(hddq[1, node] - hddq[0, node]).max() > 0.1  # the payload's jump
    ch = IdealChannel(ConstantDelay(value=0.0), ht, hq, hdq, hddq[0], hddq[1])
    worst_q = worst_dq = 0.0
    for tau in np.linspace(tp - 2e-3, tp + 2e-3, 41):
        k = int(np.searchsorted(ht, tau, side="right")) - 1
        u = bufs["log_u"][0][int(np.floor(ht[k] / 1e-3 + 1e-9))]
        pay = mp if ht[k] >= tp else 0.0  # what holds over the interval

        def rhs(s, y, u=u, pay=pay):
            return np.concatenate([y[2:], _paper_arm_accel(y[:2], y[2:], u, s, payload=pay)])

        y0 = np.concatenate([hq[k], hdq[k]])
        exact = solve_ivp(rhs, (ht[k], tau), y0, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
        q, dq, _ = ch.reference(tau)
        worst_q = max(worst_q, float(np.abs(q - exact[:2]).max()))
        worst_dq = max(worst_dq, float(np.abs(dq - exact[2:]).max()))
    assert worst_q <= 1e-12, worst_q  # measured 4e-15
    assert worst_dq <= 1e-9, worst_dq  # measured 9e-12


def test_one_sided_accelerations_equal_in_continuous_mode():
    # q'' is continuous when the control is evaluated at every stage: both values coincide
    _args, bufs = _run_with_history(
        "paper-nftsmc-v1", {"simulation.t_end": 1.0, "simulation.controller_mode": "continuous"}
    )
    np.testing.assert_array_equal(bufs["hddq"][0], bufs["hddq"][1])


def test_desired_trajectory_keeps_exact_zeros():
    # q_md = cos t: the velocity at t = 0 is -sin(0) = 0 exactly, not cos(fl(pi/2)) = 6e-17
    res = simulate(load_scenario("paper-pd-v1", {"simulation.t_end": 0.01}))
    assert res.dqr[0, 0].tolist() == [0.0, 0.0]
    assert res.qr[0, 0].tolist() == [1.0, 1.0]
