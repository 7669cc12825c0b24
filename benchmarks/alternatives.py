"""What teleopsim replaces: the paper's closed loop written the way a typical user would.

Each ``bench_*`` function re-implements the scenario ``paper-nftsmc-v1`` independently of
teleopsim, in plain NumPy/SciPy, and returns a dict of measured numbers:

* :func:`bench_solve_ivp`: one coupled ``scipy.integrate.solve_ivp`` (RK45) over both arms, with
  the discontinuous control inside the right-hand side, under a wall-clock budget;
* :func:`bench_numpy_loop`: a fixed-step RK4 loop with zero-order-hold control (teleopsim's own
  scheme), one NumPy call at a time, whose final state can be checked against teleopsim;
* :func:`bench_toolbox`: the cost of a general-purpose toolbox, ``roboticstoolbox`` if it is
  installed, else python-control (``control``), else ``None``.

The system (SPEC 2-5): two two-link arms with ``m1 = 4``, ``m2 = 0.5``, ``l1 = l2 = 0.5``,
``g = 9.81``; true masses ``m (1 + 0.1 sin t)``, the slave's tip mass ``+0.1 kg`` from ``t = 5``;
disturbance ``sin t`` on every joint; the master tracks ``q_d = (cos t, cos t)`` from
``(0.6, 0.1)``, the slave tracks ``q_m(t - T(t))`` from ``(-4, -5)`` with
``T = 1 - 0.5 exp(-0.5 t)``; NFTSMC with ``K = 2``, ``alpha = 1.5``, ``beta = 2``,
``K1 = K2 = 1``, ``c0, c1, c2 = 9.5, 2.2, 2.8`` on the nominal model.

Usage::

    python benchmarks/alternatives.py              # run all three, print the numbers
    python benchmarks/alternatives.py --budget 10  # shorter solve_ivp budget

Timings are wall-clock on whatever else the machine is running; repeat them before quoting.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

# --- the paper's system, written out once (SPEC 2-5) ------------------------------------------

M1, M2, L1, L2, GRAV = 4.0, 0.5, 0.5, 0.5, 9.81  # nominal arm (both arms)
MASS_UNCERTAINTY = 0.1  # true masses m (1 + 0.1 sin t)
PAYLOAD_MASS, PAYLOAD_TIME = 0.1, 5.0  # added to the slave's tip mass
ALPHA, BETA, K1, K2, K = 1.5, 2.0, 1.0, 1.0, 2.0
C0, C1, C2 = 9.5, 2.2, 2.8
Q0_MASTER = np.array([0.6, 0.1])
Q0_SLAVE = np.array([-4.0, -5.0])
T_END = 20.0


def arm_model(q, dq, m1=M1, m2=M2):
    """``M(q)``, ``C(q, dq)`` (the paper's factorisation) and ``G(q)`` of the two-link arm."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M11 = (m1 + m2) * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * c2
    M12 = m2 * L2**2 + m2 * L1 * L2 * c2
    M = np.array([[M11, M12], [M12, m2 * L2**2]])
    h = m2 * L1 * L2 * s2
    C = np.array([[-2 * h * dq[1], -h * dq[1]], [h * dq[0], 0.0]])
    g12 = m2 * GRAV * L2 * np.cos(q[0] + q[1])
    G = np.array([(m1 + m2) * GRAV * L1 * np.cos(q[0]) + g12, g12])
    return M, C, G


def sig(x, p):
    """``|x|^p sign(x)``, element-wise."""
    return np.abs(x) ** p * np.sign(x)


def nftsmc(q, dq, qr, dqr, ddqr):
    """NFTSMC torque (6)-(9) on the nominal model."""
    e1 = qr - q
    e2 = dqr - dq
    s = e1 + K1 * sig(e1, BETA) + K2 * sig(e2, ALPHA)
    rho = C0 + C1 * np.linalg.norm(q) + C2 * (dq @ dq)
    v = (
        ddqr
        + sig(e2, 2 - ALPHA) * (1 + BETA * K1 * np.abs(e1) ** (BETA - 1)) / (ALPHA * K2)
        + K * s
        + rho * np.sign(s)
    )
    M0, C0_, G0 = arm_model(q, dq)
    return M0 @ v + C0_ @ dq + G0


def plant_accel(t, q, dq, u, payload=0.0):
    """``q''`` of the true arm: uncertain masses, payload on the tip, disturbance ``sin t``."""
    scale = 1 + MASS_UNCERTAINTY * np.sin(t)
    M, C, G = arm_model(q, dq, M1 * scale, M2 * scale + payload)
    return np.linalg.solve(M, u + np.sin(t) - C @ dq - G)


def desired(t):
    """The master's desired trajectory ``(cos t, cos t)`` and its two derivatives."""
    c, s = np.cos(t), np.sin(t)
    return np.array([c, c]), np.array([-s, -s]), np.array([-c, -c])


def delay(t):
    """``T(t) = 1 - 0.5 exp(-0.5 t)`` and its first two derivatives."""
    e = np.exp(-0.5 * t)
    return 1 - 0.5 * e, 0.25 * e, -0.125 * e


def slave_payload(t):
    return PAYLOAD_MASS if t >= PAYLOAD_TIME - 1e-12 else 0.0


class MasterHistory:
    """The master's samples ``(t, q, q', q'')``, linearly interpolated (``np.interp``).

    Stored one signal per row, so that ``np.interp`` gets contiguous arrays and does not copy
    the whole history on every call (a strided column would be copied: O(n) per lookup).
    """

    def __init__(self, capacity=1024):
        self.n = 0
        self.t = np.empty(capacity)
        self.x = np.empty((6, capacity))  # rows q (2), q' (2), q'' (2)

    def append(self, t, q, dq, ddq):
        if self.n == len(self.t):  # grow by doubling
            self.t = np.concatenate([self.t, np.empty_like(self.t)])
            self.x = np.concatenate([self.x, np.empty_like(self.x)], axis=1)
        self.t[self.n] = t
        self.x[:, self.n] = np.concatenate([q, dq, ddq])
        self.n += 1

    def slave_reference(self, t):
        """``q_m(t - T)`` and its time derivatives; ``q_m(0)`` held until it arrives."""
        T, dT, ddT = delay(t)
        tau = t - T
        if tau < -1e-12:
            return self.x[:2, 0].copy(), np.zeros(2), np.zeros(2)
        ts = self.t[: self.n]
        r = np.array([np.interp(tau, ts, self.x[j, : self.n]) for j in range(6)])
        qm, dqm, ddqm = r[0:2], r[2:4], r[4:6]
        return qm, (1 - dT) * dqm, (1 - dT) ** 2 * ddqm - ddT * dqm


# --- 1. scipy.integrate.solve_ivp --------------------------------------------------------------


class _BudgetExhausted(Exception):
    pass


def bench_solve_ivp(
    control_period: float = 1e-3,
    budget_s: float = 30.0,
    t_end: float = T_END,
    rtol: float = 1e-3,
    atol: float = 1e-6,
) -> dict[str, Any]:
    """One coupled RK45 solve of both arms, control ``sign(s)`` evaluated inside the RHS.

    The choice: a single ``solve_ivp`` over the 8-dim state ``(q_m, q_m', q_s, q_s')`` with
    SciPy's default tolerances and ``max_step = control_period``. The slave's delayed
    reference is read from a history of the master's *accepted* states, linearly interpolated.
    The accepted states are caught with the one hook ``solve_ivp`` offers on accepted steps:
    an ``events`` function, which is evaluated once per accepted step and never changes sign,
    so it triggers no root finding; it also stores ``q_m''`` there (one extra evaluation of the
    master's dynamics per accepted step, not counted in ``rhs_evals``). Since ``T >= 0.5 s``
    and steps are at most ``control_period`` long, the reference never needs a state that has
    not been accepted yet. The control is continuous-time (no zero-order hold): that is what
    ``solve_ivp`` integrates, and why its step size collapses at the switching surface.

    The RHS checks the wall clock and raises when ``budget_s`` is spent; ``simulated_s`` is
    then the time of the last accepted step, and ``final_q`` (shape (2, 2): master, slave) the
    positions there.

    Check of the plumbing: with ``rtol = atol = 1e3`` (every step accepted) and
    ``control_period = 2e-5``, ``final_q`` at ``t_end = 1.2`` agreed with teleopsim's
    ``controller_mode = "continuous"`` at the same step to 4e-5 rad; with the default
    tolerances, to 2e-3 rad.
    """
    hist = MasterHistory()
    counts = {"rhs": 0}
    last = {}
    t0_wall = time.perf_counter()
    deadline = t0_wall + budget_s

    def master_accel(t, y):
        qr, dqr, ddqr = desired(t)
        u = nftsmc(y[0:2], y[2:4], qr, dqr, ddqr)
        return plant_accel(t, y[0:2], y[2:4], u)

    def rhs(t, y):
        counts["rhs"] += 1
        if time.perf_counter() > deadline:
            raise _BudgetExhausted
        qs, dqs = y[4:6], y[6:8]
        us = nftsmc(qs, dqs, *hist.slave_reference(t))
        dds = plant_accel(t, qs, dqs, us, slave_payload(t))
        return np.concatenate([y[2:4], master_accel(t, y), dqs, dds])

    def on_accepted_step(t, y):
        last["y"] = y.copy()
        hist.append(t, y[0:2], y[2:4], master_accel(t, y))
        return 1.0

    y0 = np.concatenate([Q0_MASTER, np.zeros(2), Q0_SLAVE, np.zeros(2)])
    finished = False
    try:
        sol = solve_ivp(
            rhs,
            (0.0, t_end),
            y0,
            method="RK45",
            max_step=control_period,
            rtol=rtol,
            atol=atol,
            events=on_accepted_step,
        )
        finished = bool(sol.success)
    except _BudgetExhausted:
        pass
    wall = time.perf_counter() - t0_wall
    simulated = float(hist.t[hist.n - 1])
    steps = np.diff(hist.t[: hist.n])
    return {
        "simulated_s": simulated,
        "wall_s": wall,
        "sim_s_per_wall_s": simulated / wall,
        "rhs_evals": counts["rhs"],
        "accepted_steps": len(steps),
        "mean_step_s": simulated / max(len(steps), 1),
        "min_step_s": float(steps.min()) if len(steps) else float("nan"),
        "median_step_s": float(np.median(steps)) if len(steps) else float("nan"),
        "finished": finished,
        "final_q": np.array([last["y"][0:2], last["y"][4:6]]),  # at simulated_s
        "method": "RK45",
        "max_step": control_period,
        "rtol": rtol,
        "atol": atol,
    }


# --- 2. a fixed-step NumPy loop ----------------------------------------------------------------


def bench_numpy_loop(control_period: float = 1e-3, t_end: float = 2.0) -> dict[str, Any]:
    """Fixed-step RK4 with zero-order-hold control, one step per control period.

    At each control instant ``t_k``: the master's control from ``q_d(t_k)``; the master's
    acceleration under it, which is both the first RK4 stage and the ``q''`` sample stored with
    ``(t_k, q_m, q_m')`` in the channel history; the slave's reference from that history by
    ``np.interp`` (linear, where teleopsim interpolates a quintic Hermite); the slave's control;
    then one RK4 step of each arm with both controls held. The true masses and the
    disturbance vary within the step, the payload is that of the step's start.

    ``final_q``, ``final_dq`` (shape (2, 2): master, slave) are the state at ``t_end``.
    """
    h = control_period
    n_steps = round(t_end / h)
    hist = MasterHistory(capacity=n_steps + 1)
    qm, dqm = Q0_MASTER.copy(), np.zeros(2)
    qs, dqs = Q0_SLAVE.copy(), np.zeros(2)

    def rk4(t, q, dq, u, payload, a1):
        """One RK4 step of ``(q, q')`` under the held torque ``u``; ``a1`` is the first stage."""
        k1q, k1v = dq, a1
        q2, v2 = q + 0.5 * h * k1q, dq + 0.5 * h * k1v
        k2q, k2v = v2, plant_accel(t + 0.5 * h, q2, v2, u, payload)
        q3, v3 = q + 0.5 * h * k2q, dq + 0.5 * h * k2v
        k3q, k3v = v3, plant_accel(t + 0.5 * h, q3, v3, u, payload)
        q4, v4 = q + h * k3q, dq + h * k3v
        k4q, k4v = v4, plant_accel(t + h, q4, v4, u, payload)
        q_new = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq_new = dq + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        return q_new, dq_new

    t0_wall = time.perf_counter()
    for k in range(n_steps):
        t = k * h
        um = nftsmc(qm, dqm, *desired(t))
        am = plant_accel(t, qm, dqm, um)
        hist.append(t, qm, dqm, am)
        us = nftsmc(qs, dqs, *hist.slave_reference(t))
        pay = slave_payload(t)
        as_ = plant_accel(t, qs, dqs, us, pay)
        qm, dqm = rk4(t, qm, dqm, um, 0.0, am)
        qs, dqs = rk4(t, qs, dqs, us, pay, as_)
    wall = time.perf_counter() - t0_wall
    return {
        "steps": n_steps,
        "wall_s": wall,
        "ns_per_step": wall / n_steps * 1e9,
        "t_end": n_steps * h,
        "control_period": h,
        "final_q": np.array([qm, qs]),
        "final_dq": np.array([dqm, dqs]),
    }


# --- 3. a general-purpose toolbox --------------------------------------------------------------


def _master_closed_loop_accel(t, q, dq):
    """The master arm under continuous NFTSMC: the one-arm closed loop the toolboxes run."""
    u = nftsmc(q, dq, *desired(t))
    return plant_accel(t, q, dq, u)


def _bench_roboticstoolbox(n_eval, control_period, budget_s):
    import roboticstoolbox as rtb

    # point masses at the link ends: the centre of mass at the origin of each link's DH frame;
    # the arm moves in the base x-y plane, x horizontal, so gravity is along -y
    links = [
        rtb.RevoluteDH(a=a, m=m, r=[0, 0, 0], I=np.zeros((3, 3))) for a, m in ((L1, M1), (L2, M2))
    ]
    robot = rtb.DHRobot(links, gravity=[0, -GRAV, 0], name="paper two-link")
    rng = np.random.default_rng(0)
    qs = rng.uniform(-np.pi, np.pi, (n_eval, 2))
    dqs = rng.uniform(-2, 2, (n_eval, 2))
    taus = rng.uniform(-10, 10, (n_eval, 2))
    # the toolbox's model against the one written here (nominal masses, no disturbance)
    mismatch = max(
        float(np.abs(robot.accel(q, dq, tau) - plant_accel(0.0, q, dq, tau)).max())
        for q, dq, tau in zip(qs[:20], dqs[:20], taus[:20], strict=True)
    )
    t0 = time.perf_counter()
    for q, dq, tau in zip(qs, dqs, taus, strict=True):
        robot.accel(q, dq, tau)
    accel_wall = time.perf_counter() - t0

    # fdyn of the master arm's closed loop: the nominal arm of the toolbox, disturbance sin t
    # as a joint torque (its model has fixed masses, so no mass uncertainty here)
    calls = [0]
    deadline = time.perf_counter() + budget_s

    def torque(robot, t, q, dq):
        calls[0] += 1
        if time.perf_counter() > deadline:
            raise _BudgetExhausted
        return nftsmc(q, dq, *desired(t)) + np.sin(t)

    horizon = n_eval * control_period
    t0 = time.perf_counter()
    try:
        robot.fdyn(horizon, Q0_MASTER, torque, solver_args={"max_step": control_period})
        done = True
    except _BudgetExhausted:
        done = False
    fdyn_wall = time.perf_counter() - t0
    return {
        "package": "roboticstoolbox-python",
        "version": rtb.__version__,
        "accel_calls": n_eval,
        "ns_per_accel": accel_wall / n_eval * 1e9,
        "accel_max_abs_diff": mismatch,
        "fdyn_horizon_s": horizon,
        "fdyn_finished": done,
        "fdyn_wall_s": fdyn_wall,
        "fdyn_rhs_evals": calls[0],
        "fdyn_ns_per_rhs_eval": fdyn_wall / max(calls[0], 1) * 1e9,
    }


def _bench_python_control(n_eval, control_period, budget_s):
    import control as ct

    x0 = np.concatenate([Q0_MASTER, np.zeros(2)])
    calls = [0]
    deadline = time.perf_counter() + budget_s

    def updfcn(t, x, u, params):
        calls[0] += 1
        if time.perf_counter() > deadline:
            raise _BudgetExhausted
        return np.concatenate([x[2:4], _master_closed_loop_accel(t, x[0:2], x[2:4])])

    # continuous time: input_output_response integrates with solve_ivp (RK45)
    sys_c = ct.NonlinearIOSystem(updfcn, None, inputs=0, states=4, name="master")
    timepts = np.linspace(0.0, n_eval * control_period, n_eval + 1)
    t0 = time.perf_counter()
    try:
        ct.input_output_response(
            sys_c, timepts, 0.0, x0, solve_ivp_kwargs={"max_step": control_period}
        )
        done = True
    except _BudgetExhausted:
        done = False
    cont_wall = time.perf_counter() - t0
    cont_calls = calls[0]

    # discrete time, dt = control period: the zero-order-hold controller and one RK4 step of
    # the plant per update, the scheme of bench_numpy_loop and of teleopsim
    h = control_period

    def step(t, x, u, params):
        calls[0] += 1
        q, dq = x[0:2], x[2:4]
        tau = nftsmc(q, dq, *desired(t))

        def f(tt, y):
            return np.concatenate([y[2:4], plant_accel(tt, y[0:2], y[2:4], tau)])

        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    sys_d = ct.NonlinearIOSystem(step, None, inputs=0, states=4, dt=h, name="master_zoh")
    timepts_d = np.arange(n_eval + 1) * h
    calls[0] = 0
    t0 = time.perf_counter()
    ct.input_output_response(sys_d, timepts_d, 0.0, x0)
    disc_wall = time.perf_counter() - t0
    return {
        "package": "control",
        "version": ct.__version__,
        "continuous_time_points": len(timepts),
        "continuous_finished": done,
        "continuous_wall_s": cont_wall,
        "continuous_rhs_evals": cont_calls,
        "continuous_ns_per_time_point": cont_wall / len(timepts) * 1e9,
        "continuous_ns_per_rhs_eval": cont_wall / max(cont_calls, 1) * 1e9,
        "discrete_steps": n_eval,
        "discrete_wall_s": disc_wall,
        "discrete_ns_per_step": disc_wall / n_eval * 1e9,
    }


def bench_toolbox(
    n_eval: int = 2000,
    control_period: float = 1e-3,
    budget_s: float = 20.0,
    package: str = "auto",
) -> dict[str, Any] | None:
    """The per-call cost of a general-purpose toolbox on the same arm, or ``None``.

    ``package="auto"`` tries ``roboticstoolbox`` (pip: ``roboticstoolbox-python``), then
    ``control`` (pip: ``control``); ``"roboticstoolbox"`` or ``"control"`` forces one.

    * roboticstoolbox: ``DHRobot.accel`` at ``n_eval`` random states (``ns_per_accel``; checked
      against :func:`arm_model`), and ``fdyn`` (RK45, ``max_step = control_period``) of the
      master's closed loop over ``n_eval`` control periods (``fdyn_ns_per_rhs_eval``).
    * python-control: ``input_output_response`` of the master's closed loop as a
      continuous-time ``NonlinearIOSystem`` over ``n_eval`` control periods (SciPy RK45 inside,
      ``max_step = control_period``; ns per output time point and per RHS evaluation), and as a
      discrete-time one with ``dt = control_period`` whose update is the zero-order-hold control
      plus one RK4 step (``discrete_ns_per_step``).

    The continuous parts stop when ``budget_s`` is spent (``*_finished`` is then False).
    """
    order = {"auto": ("roboticstoolbox", "control")}.get(package, (package,))
    for name in order:
        try:
            if name == "roboticstoolbox":
                import roboticstoolbox  # noqa: F401

                return _bench_roboticstoolbox(n_eval, control_period, budget_s)
            if name == "control":
                import control  # noqa: F401

                return _bench_python_control(n_eval, control_period, budget_s)
        except ImportError:
            continue
        raise ValueError(f"package: must be 'auto', 'roboticstoolbox' or 'control', got {name!r}")
    return None


# --- smoke check and report --------------------------------------------------------------------


def _teleopsim_reference(t_end: float, control_period: float) -> tuple[np.ndarray, float]:
    """teleopsim's final positions (2, 2) and its loop time per step (ns), warm, best of 3."""
    import teleopsim

    sc = teleopsim.load_scenario(
        "paper-nftsmc-v1", simulation__t_end=t_end, simulation__control_period=control_period
    )
    teleopsim.simulate(sc)  # compile or load from the cache
    runs = [teleopsim.simulate(sc) for _ in range(3)]
    best = min(r.wall_time for r in runs)
    return runs[0].q[:, -1], best / (len(runs[0].t) - 1) * 1e9


def _show(title: str, d: dict[str, Any] | None) -> None:
    print(f"\n{title}")
    if d is None:
        print("  (neither roboticstoolbox nor control is installed)")
        return
    for k, v in d.items():
        if isinstance(v, float):
            v = f"{v:.6g}"
        elif isinstance(v, np.ndarray):
            v = np.array2string(v, precision=6, separator=", ").replace("\n", "")
        print(f"  {k:32s} {v}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=float, default=30.0, help="solve_ivp wall budget (s)")
    ap.add_argument("--t-end", type=float, default=2.0, help="NumPy loop horizon (s)")
    ap.add_argument("--period", type=float, default=1e-3, help="control period (s)")
    ap.add_argument("--tol", type=float, default=1e-3, help="smoke check tolerance (rad)")
    args = ap.parse_args(argv)

    loop = bench_numpy_loop(args.period, args.t_end)
    _show("NumPy RK4 loop (zero-order hold)", loop)
    q_ref, ns_ref = _teleopsim_reference(args.t_end, args.period)
    diff = np.abs(loop["final_q"] - q_ref).max(axis=1)
    q_txt = np.array2string(q_ref, precision=6, separator=", ").replace("\n", "")
    print(f"  {'teleopsim final_q':32s} {q_txt}")
    print(f"  {'teleopsim ns_per_step (warm)':32s} {ns_ref:.6g}")
    print(f"  {'teleopsim speed-up':32s} {loop['ns_per_step'] / ns_ref:.0f}x")
    for arm, d in zip(("master", "slave"), diff, strict=True):
        verdict = "ok" if d <= args.tol else f"above the {args.tol:g} rad tolerance"
        print(f"  {'max |q - q_teleopsim|, ' + arm:32s} {d:.3g} rad ({verdict})")
    print(
        "  (the slave's reference feeds forward the master's chattering q'': linear and quintic\n"
        "   interpolation of it differ, and one sign(s) decided differently at |s| ~ 1e-12 splits\n"
        "   even identical arithmetic; the master runs the same scheme and should agree ~1e-11)"
    )

    _show("scipy solve_ivp (RK45, sign(s) in the RHS)", bench_solve_ivp(args.period, args.budget))
    _show("toolbox", bench_toolbox(control_period=args.period))


if __name__ == "__main__":
    main()
