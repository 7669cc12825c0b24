"""An independent continuous-time reference for the PD closed loop (tests only).

The master is integrated first with SciPy's DOP853 at tight tolerances (it does not depend on
the slave); the slave is then integrated with its reference read from the master's dense
output at ``t - T(t)``, split at the first arrival ``t*`` where the reference has a kink. The
control law, the mass perturbation and the disturbance are written out here again from SPEC
2-5, so that the compiled loop is checked against code that shares nothing with it but the
model terms (themselves checked against Pinocchio in test_models.py).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from teleopsim.sim.scenario import Scenario

RTOL = 1e-12
ATOL = 1e-12


def _delta(unc, t: float, n_masses: int, stream: int) -> np.ndarray:
    kind = unc.kind
    if kind == "none":
        return np.zeros(n_masses)
    if kind == "sinusoid":
        return np.full(n_masses, unc.amplitude * np.sin(unc.frequency * t + unc.phase))
    if kind == "constant":
        return np.full(n_masses, unc.value)
    return unc.draws(n_masses, stream)


def _pd_rhs(sc: Scenario, arm_index: int, ref):
    arm = (sc.master, sc.slave)[arm_index]
    model = arm.model
    ctrl = arm.controller
    assert ctrl.kind == "pd"
    dist = arm.disturbance
    n = model.n_joints
    nm = len(model.mass_names)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, dq = y[:n], y[n:]
        qr, dqr = ref(t)
        _, _, G0 = model.terms(q, dq)
        u = G0 + ctrl.kp * (qr - q) + ctrl.kd * (dqr - dq)
        payload = sum(p.mass for p in sc.payload if p.arm_index == arm_index and t >= p.time)
        M, Cdq, G = model.terms(
            q, dq, mass_scale=1.0 + _delta(arm.uncertainty, t, nm, arm_index), payload=payload
        )
        P = dist.offset + dist.amplitude * np.sin(dist.frequency * t + dist.phase)
        return np.concatenate([dq, np.linalg.solve(M, u + P - Cdq - G)])

    return rhs


def solve_pd_reference(sc: Scenario, t_eval: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions of master and slave at ``t_eval``, shapes (len(t_eval), n) each."""
    assert not sc.payload, "the reference handles no payload kinks"
    assert sc.channel.reference == "master"
    n = sc.n_joints
    tr = sc.trajectory

    def master_ref(t: float):
        A, w, ph, off = (
            np.broadcast_to(np.asarray(v, float), (n,))
            for v in (tr.amplitude, tr.frequency, tr.phase, tr.offset)
        )
        return off + A * np.cos(w * t + ph), -A * w * np.sin(w * t + ph)

    t_end = sc.simulation.t_end
    y0m = np.concatenate([sc.master.q0, sc.master.dq0])
    sol_m = solve_ivp(
        _pd_rhs(sc, 0, master_ref),
        (0.0, t_end),
        y0m,
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
        dense_output=True,
    )
    assert sol_m.success
    delay = sc.channel.delay
    t_star = delay.arrival_time(0.0)
    q_m0 = y0m[:n]

    def slave_ref(t: float):
        if t < t_star:
            return q_m0, np.zeros(n)
        T, dT, _ = delay.evaluate(t)
        ym = sol_m.sol(max(t - float(T), 0.0))
        return ym[:n], (1.0 - float(dT)) * ym[n:]

    y0s = np.concatenate([sc.slave.q0, sc.slave.dq0])
    rhs_s = _pd_rhs(sc, 1, slave_ref)
    seg1 = solve_ivp(
        rhs_s, (0.0, t_star), y0s, method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True
    )
    seg2 = solve_ivp(
        rhs_s,
        (t_star, t_end),
        seg1.y[:, -1],
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
        dense_output=True,
    )
    assert seg1.success and seg2.success
    qs = np.array([(seg1.sol(t) if t <= t_star else seg2.sol(t))[:n] for t in t_eval])
    qm = sol_m.sol(t_eval)[:n].T
    return qm, qs
