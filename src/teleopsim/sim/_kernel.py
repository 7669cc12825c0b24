"""The compiled fixed-step simulation loop of the delayed master-slave pair.

Everything here is a Numba kernel over plain arrays; :mod:`teleopsim.sim.simulate` packs a
:class:`~teleopsim.sim.scenario.Scenario` into these arrays and unpacks the logs. State is
passed explicitly; nothing is global.

Arms are indexed 0 (master) and 1 (slave). Each arm's integrated state is
``y = [q (n), q' (n), xc (NX)]``, where ``xc`` is the controller state (ANFTSMC's estimates).

Order of operations in one step ``[ta, tb]`` (a step may be split at known kinks):

1. the master advances from ``ta`` to ``tb``, updates its control if ``tb`` is a control
   instant, evaluates its acceleration at ``tb`` (the first stage of its next step) and pushes
   the sample ``(tb, q, q', q'')`` into the channel history;
2. the slave advances from ``ta`` to ``tb``; its stages read the history, which by then
   reaches ``tb``, so any delay ``T >= 0`` (including zero) is served by interpolation.

Controller modes:

* ``zoh`` (``continuous = False``): the control is computed at control instants ``j Tc`` and
  held; ANFTSMC's estimates are integrated by forward Euler at the control period.
* ``continuous``: the control is evaluated at every integrator stage, and the estimates are
  part of the integrated state, as Simulink runs continuous blocks under a fixed-step solver.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from teleopsim.channels._kernels import delay_eval, delayed_reference
from teleopsim.controllers._kernels import NX, control_law, project_state
from teleopsim.models._kernels import N_TRIG, model_terms, model_trig, solve_spd

# run status codes
OK = 0
NONFINITE = 1
SPEED_LIMIT = 2

REF_MASTER = 0  # q_sd(t) = q_m(t - T(t))        (Sec. V, default)
REF_DESIRED = 1  # q_sd(t) = q_md(t - T(t))      (Sec. III)

_ARRIVED_TOL = 1e-12  # tau >= -tol counts as "the first sample has arrived"


@njit(cache=True)
def _sin4(c: np.ndarray, t: float) -> tuple[float, float, float]:
    """``c0 + c1 sin(c2 t + c3)`` and its first two time derivatives."""
    ph = c[2] * t + c[3]
    sn = np.sin(ph)
    cs = np.cos(ph)
    return c[0] + c[1] * sn, c[1] * c[2] * cs, -c[1] * c[2] * c[2] * sn


@njit(cache=True)
def _payload(events: np.ndarray, arm: int, t: float) -> float:
    """Total payload on ``arm`` for a step starting at ``t`` (events: rows (arm, mass, time))."""
    m = 0.0
    for e in range(events.shape[0]):
        if int(events[e, 0]) == arm and t >= events[e, 2] - 1e-12:
            m += events[e, 1]
    return m


@njit(cache=True)
def _arrived(delay_kind: int, delay_p: np.ndarray, t: float) -> bool:
    return t - delay_eval(delay_kind, delay_p, t)[0] >= -_ARRIVED_TOL


@njit(cache=True)
def _reference(
    arm: int,
    t: float,
    arrived: bool,
    ref_source: int,
    traj: np.ndarray,
    delay_kind: int,
    delay_p: np.ndarray,
    ht: np.ndarray,
    hq: np.ndarray,
    hdq: np.ndarray,
    hddq: np.ndarray,
    hcount: int,
    ptr: np.ndarray,
    qr: np.ndarray,
    dqr: np.ndarray,
    ddqr: np.ndarray,
    iv: np.ndarray,
    ia: np.ndarray,
) -> None:
    """The reference of ``arm`` at ``t``: ``q_md(t)`` for the master, the channel's for the slave.

    Before the first sample arrives the slave holds the first sample with zero derivatives.
    """
    n = qr.shape[0]
    if arm == 0:
        for j in range(n):
            qr[j], dqr[j], ddqr[j] = _sin4(traj[j], t)
        return
    if ref_source == REF_MASTER:
        ptr[0] = delayed_reference(
            delay_kind,
            delay_p,
            t,
            arrived,
            ht,
            hq,
            hdq,
            hddq,
            hcount,
            ptr[0],
            qr,
            dqr,
            ddqr,
            iv,
            ia,
        )
        return
    # REF_DESIRED: the desired trajectory, delayed, with the same hold and chain rule
    if not arrived:
        for j in range(n):
            qr[j] = _sin4(traj[j], 0.0)[0]
            dqr[j] = 0.0
            ddqr[j] = 0.0
        return
    T, dT, ddT = delay_eval(delay_kind, delay_p, t)
    tau = max(t - T, 0.0)
    g = 1.0 - dT
    for j in range(n):
        y, yd, ydd = _sin4(traj[j], tau)
        qr[j] = y
        dqr[j] = g * yd
        ddqr[j] = g * g * ydd - ddT * yd


@njit(cache=True)
def _arm_rhs(
    arm: int,
    t: float,
    y: np.ndarray,
    n: int,
    continuous: bool,
    payload: float,
    model_kind: int,
    model_p: np.ndarray,
    mass_pert: np.ndarray,
    dist: np.ndarray,
    ctrl_kind: int,
    ctrl_p: np.ndarray,
    qr: np.ndarray,
    dqr: np.ndarray,
    ddqr: np.ndarray,
    u: np.ndarray,
    s: np.ndarray,
    dxc: np.ndarray,
    dy: np.ndarray,
    trig: np.ndarray,
    M: np.ndarray,
    Cdq: np.ndarray,
    G: np.ndarray,
    M0: np.ndarray,
    Cdq0: np.ndarray,
    G0: np.ndarray,
    scale: np.ndarray,
    ones: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    rhs: np.ndarray,
    acc: np.ndarray,
    v: np.ndarray,
    L: np.ndarray,
) -> None:
    """Time derivative ``dy`` of one arm's state; in continuous mode also its control."""
    q = y[:n]
    dq = y[n : 2 * n]
    model_trig(model_kind, q, trig)
    if continuous:
        model_terms(model_kind, model_p, ones, 0.0, trig, dq, M0, Cdq0, G0)
        for j in range(n):
            e1[j] = qr[j] - q[j]
            e2[j] = dqr[j] - dq[j]
        control_law(ctrl_kind, ctrl_p, y[2 * n :], q, dq, e1, e2, ddqr, M0, Cdq0, G0, u, s, dxc, v)
    for k in range(scale.shape[0]):
        scale[k] = 1.0 + _sin4(mass_pert[k], t)[0]
    model_terms(model_kind, model_p, scale, payload, trig, dq, M, Cdq, G)
    for j in range(n):
        rhs[j] = u[j] + _sin4(dist[j], t)[0] - Cdq[j] - G[j]
    solve_spd(M, rhs, acc, L)
    for j in range(n):
        dy[j] = dq[j]
        dy[n + j] = acc[j]
    for k in range(NX):
        dy[2 * n + k] = dxc[k] if continuous else 0.0


@njit(cache=True)
def _sample_control(
    y: np.ndarray,
    n: int,
    model_kind: int,
    model_p: np.ndarray,
    ctrl_kind: int,
    ctrl_p: np.ndarray,
    qr: np.ndarray,
    dqr: np.ndarray,
    ddqr: np.ndarray,
    u: np.ndarray,
    s: np.ndarray,
    dxc: np.ndarray,
    trig: np.ndarray,
    M0: np.ndarray,
    Cdq0: np.ndarray,
    G0: np.ndarray,
    ones: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    v: np.ndarray,
) -> None:
    """The sampled control at a control instant (zoh mode), from the nominal model."""
    q = y[:n]
    dq = y[n : 2 * n]
    model_trig(model_kind, q, trig)
    model_terms(model_kind, model_p, ones, 0.0, trig, dq, M0, Cdq0, G0)
    for j in range(n):
        e1[j] = qr[j] - q[j]
        e2[j] = dqr[j] - dq[j]
    control_law(ctrl_kind, ctrl_p, y[2 * n :], q, dq, e1, e2, ddqr, M0, Cdq0, G0, u, s, dxc, v)


@njit(cache=True)
def run_kernel(
    model_kind: int,
    model_p: np.ndarray,
    mass_pert: np.ndarray,
    dist: np.ndarray,
    payload_ev: np.ndarray,
    ctrl_kind: np.ndarray,
    ctrl_p: np.ndarray,
    ctrl_x0: np.ndarray,
    traj: np.ndarray,
    delay_kind: int,
    delay_p: np.ndarray,
    ref_source: int,
    q0: np.ndarray,
    dq0: np.ndarray,
    h: float,
    n_sub: int,
    n_ctrl: int,
    continuous: bool,
    rk_a: np.ndarray,
    rk_b: np.ndarray,
    rk_c: np.ndarray,
    splits: np.ndarray,
    log_every: int,
    dq_max: float,
    log_t: np.ndarray,
    log_T: np.ndarray,
    log_q: np.ndarray,
    log_dq: np.ndarray,
    log_qr: np.ndarray,
    log_dqr: np.ndarray,
    log_u: np.ndarray,
    log_s: np.ndarray,
    log_xc: np.ndarray,
    log_scale: np.ndarray,
    log_payload: np.ndarray,
    ht: np.ndarray,
    hq: np.ndarray,
    hdq: np.ndarray,
    hddq: np.ndarray,
) -> tuple[int, int, float, int]:
    """Simulate one run; fill the logs in place.

    Parameters
    ----------
    model_kind : int
        Model id shared by both arms (``teleopsim.models._kernels``).
    model_p : ndarray, shape (2, P)
        Nominal model parameters of each arm.
    mass_pert : ndarray, shape (2, n_masses, 4)
        Mass perturbation coefficients, ``delta_k(t) = c0 + c1 sin(c2 t + c3)``.
    dist : ndarray, shape (2, n, 4)
        Disturbance coefficients per joint, same form.
    payload_ev : ndarray, shape (E, 3)
        Payload events ``(arm, mass, time)``.
    ctrl_kind : ndarray of int64, shape (2,)
        Control law of each arm.
    ctrl_p, ctrl_x0 : ndarray, shapes (2, NP), (2, NX)
        Controller parameters and initial state.
    traj : ndarray, shape (n, 4)
        Master's desired trajectory coefficients (sine form).
    delay_kind, delay_p :
        Delay profile (``teleopsim.channels._kernels``).
    ref_source : int
        ``REF_MASTER`` or ``REF_DESIRED``.
    q0, dq0 : ndarray, shape (2, n)
        Initial positions and velocities.
    h : float
        Integrator step, ``Tc / n_sub`` (s).
    n_sub, n_ctrl : int
        Steps per control period, number of control periods.
    continuous : bool
        Controller mode (see the module docstring).
    rk_a, rk_b, rk_c : ndarray
        Butcher table of an explicit Runge-Kutta method.
    splits : ndarray
        Sorted times inside ``(0, t_end)`` at which a step is split (kinks).
    log_every : int
        Log one control sample in ``log_every``.
    dq_max : float
        Divergence bound on any joint speed (rad/s).
    log_* : ndarray
        Outputs, first axis arm (except ``log_t``, ``log_T``), then sample.
    ht, hq, hdq, hddq : ndarray
        Workspace for the channel history, at least ``n_ctrl * n_sub + len(splits) + 1`` rows.

    Returns
    -------
    status : int
        ``OK``, ``NONFINITE`` or ``SPEED_LIMIT``.
    n_logged : int
        Rows of the logs written.
    t_fail : float
        Time of the failure (NaN if none).
    fail_arm : int
        Arm that failed (-1 if none).
    """
    n = q0.shape[1]
    D = 2 * n + NX
    S = rk_b.shape[0]
    Tc = h * n_sub
    NM = mass_pert.shape[1]
    # state and workspaces
    Y = np.zeros((2, D))
    Kst = np.zeros((2, S, D))
    ytmp = np.zeros(D)
    U = np.zeros((2, n))
    Sv = np.zeros((2, n))
    DXC = np.zeros((2, NX))
    qr = np.zeros(n)
    dqr = np.zeros(n)
    ddqr = np.zeros(n)
    iv = np.zeros(n)
    ia = np.zeros(n)
    trig = np.zeros(N_TRIG)
    M = np.zeros((n, n))
    M0 = np.zeros((n, n))
    L = np.zeros((n, n))
    Cdq = np.zeros(n)
    G = np.zeros(n)
    Cdq0 = np.zeros(n)
    G0 = np.zeros(n)
    scale = np.ones(NM)
    ones = np.ones(NM)
    e1 = np.zeros(n)
    e2 = np.zeros(n)
    rhs = np.zeros(n)
    acc = np.zeros(n)
    v = np.zeros(n)
    ptr = np.zeros(1, dtype=np.int64)
    hcount = 0
    for a in range(2):
        for j in range(n):
            Y[a, j] = q0[a, j]
            Y[a, n + j] = dq0[a, j]
        for k in range(NX):
            Y[a, 2 * n + k] = ctrl_x0[a, k]

    status = OK
    t_fail = np.nan
    fail_arm = -1
    n_logged = 0
    n_split = splits.shape[0]
    sp = 0
    n_steps = n_ctrl * n_sub
    tol = 1e-9 * h

    # t = 0: first control sample, first stage, first log row, first history sample
    for a in range(2):
        arrived = a == 0 or _arrived(delay_kind, delay_p, 0.0)
        _reference(
            a,
            0.0,
            arrived,
            ref_source,
            traj,
            delay_kind,
            delay_p,
            ht,
            hq,
            hdq,
            hddq,
            hcount,
            ptr,
            qr,
            dqr,
            ddqr,
            iv,
            ia,
        )
        if not continuous:
            _sample_control(
                Y[a],
                n,
                model_kind,
                model_p[a],
                ctrl_kind[a],
                ctrl_p[a],
                qr,
                dqr,
                ddqr,
                U[a],
                Sv[a],
                DXC[a],
                trig,
                M0,
                Cdq0,
                G0,
                ones,
                e1,
                e2,
                v,
            )
        pay = _payload(payload_ev, a, 0.0)
        _arm_rhs(
            a,
            0.0,
            Y[a],
            n,
            continuous,
            pay,
            model_kind,
            model_p[a],
            mass_pert[a],
            dist[a],
            ctrl_kind[a],
            ctrl_p[a],
            qr,
            dqr,
            ddqr,
            U[a],
            Sv[a],
            DXC[a],
            Kst[a, 0],
            trig,
            M,
            Cdq,
            G,
            M0,
            Cdq0,
            G0,
            scale,
            ones,
            e1,
            e2,
            rhs,
            acc,
            v,
            L,
        )
        # log row 0
        if a == 0:
            log_t[0] = 0.0
            log_T[0] = delay_eval(delay_kind, delay_p, 0.0)[0]
        for j in range(n):
            log_q[a, 0, j] = Y[a, j]
            log_dq[a, 0, j] = Y[a, n + j]
            log_qr[a, 0, j] = qr[j]
            log_dqr[a, 0, j] = dqr[j]
            log_u[a, 0, j] = U[a, j]
            log_s[a, 0, j] = Sv[a, j]
        for k in range(NX):
            log_xc[a, 0, k] = Y[a, 2 * n + k]
        for k in range(NM):
            log_scale[a, 0, k] = scale[k]
        log_payload[a, 0] = pay
        if not continuous:  # Euler update of the controller state at the control period
            for k in range(NX):
                Y[a, 2 * n + k] += Tc * DXC[a, k]
            project_state(ctrl_kind[a], ctrl_p[a], Y[a, 2 * n :])
        if a == 0:
            ht[0] = 0.0
            for j in range(n):
                hq[0, j] = Y[0, j]
                hdq[0, j] = Y[0, n + j]
                hddq[0, j] = Kst[0, 0, n + j]
            hcount = 1
    n_logged = 1

    for i in range(n_steps):
        if status != OK:
            break
        t0 = i * h
        t1 = (i + 1) * h
        ta = t0
        while True:
            while sp < n_split and splits[sp] <= ta + tol:
                sp += 1
            if sp < n_split and splits[sp] < t1 - tol:
                tb = splits[sp]
                last = False
            else:
                tb = t1
                last = True
            hs = tb - ta
            at_control = last and ((i + 1) % n_sub == 0)
            jrow = (i + 1) // n_sub
            do_log = at_control and (jrow % log_every == 0)
            for a in range(2):
                pay = _payload(payload_ev, a, ta)
                arrived = a == 0 or _arrived(delay_kind, delay_p, ta)
                # stages 2..S (stage 1 was evaluated at the end of the previous step)
                for st in range(1, S):
                    for d in range(D):
                        acc_d = Y[a, d]
                        for jj in range(st):
                            acc_d += hs * rk_a[st, jj] * Kst[a, jj, d]
                        ytmp[d] = acc_d
                    ts = ta + rk_c[st] * hs
                    _reference(
                        a,
                        ts,
                        arrived,
                        ref_source,
                        traj,
                        delay_kind,
                        delay_p,
                        ht,
                        hq,
                        hdq,
                        hddq,
                        hcount,
                        ptr,
                        qr,
                        dqr,
                        ddqr,
                        iv,
                        ia,
                    )
                    _arm_rhs(
                        a,
                        ts,
                        ytmp,
                        n,
                        continuous,
                        pay,
                        model_kind,
                        model_p[a],
                        mass_pert[a],
                        dist[a],
                        ctrl_kind[a],
                        ctrl_p[a],
                        qr,
                        dqr,
                        ddqr,
                        U[a],
                        Sv[a],
                        DXC[a],
                        Kst[a, st],
                        trig,
                        M,
                        Cdq,
                        G,
                        M0,
                        Cdq0,
                        G0,
                        scale,
                        ones,
                        e1,
                        e2,
                        rhs,
                        acc,
                        v,
                        L,
                    )
                for d in range(D):
                    acc_d = 0.0
                    for st in range(S):
                        acc_d += rk_b[st] * Kst[a, st, d]
                    Y[a, d] += hs * acc_d
                if continuous:
                    project_state(ctrl_kind[a], ctrl_p[a], Y[a, 2 * n :])
                # divergence check
                for d in range(2 * n):
                    if not np.isfinite(Y[a, d]):
                        status = NONFINITE
                for j in range(n):
                    if abs(Y[a, n + j]) > dq_max and status == OK:
                        status = SPEED_LIMIT
                if status != OK:
                    t_fail = tb
                    fail_arm = a
                    break
                # control update, first stage of the next step, logging, history
                pay = _payload(payload_ev, a, tb)
                arrived = a == 0 or _arrived(delay_kind, delay_p, tb)
                _reference(
                    a,
                    tb,
                    arrived,
                    ref_source,
                    traj,
                    delay_kind,
                    delay_p,
                    ht,
                    hq,
                    hdq,
                    hddq,
                    hcount,
                    ptr,
                    qr,
                    dqr,
                    ddqr,
                    iv,
                    ia,
                )
                if at_control and not continuous:
                    _sample_control(
                        Y[a],
                        n,
                        model_kind,
                        model_p[a],
                        ctrl_kind[a],
                        ctrl_p[a],
                        qr,
                        dqr,
                        ddqr,
                        U[a],
                        Sv[a],
                        DXC[a],
                        trig,
                        M0,
                        Cdq0,
                        G0,
                        ones,
                        e1,
                        e2,
                        v,
                    )
                _arm_rhs(
                    a,
                    tb,
                    Y[a],
                    n,
                    continuous,
                    pay,
                    model_kind,
                    model_p[a],
                    mass_pert[a],
                    dist[a],
                    ctrl_kind[a],
                    ctrl_p[a],
                    qr,
                    dqr,
                    ddqr,
                    U[a],
                    Sv[a],
                    DXC[a],
                    Kst[a, 0],
                    trig,
                    M,
                    Cdq,
                    G,
                    M0,
                    Cdq0,
                    G0,
                    scale,
                    ones,
                    e1,
                    e2,
                    rhs,
                    acc,
                    v,
                    L,
                )
                if do_log:
                    r = jrow // log_every
                    if a == 0:
                        log_t[r] = jrow * Tc
                        log_T[r] = delay_eval(delay_kind, delay_p, tb)[0]
                    for j in range(n):
                        log_q[a, r, j] = Y[a, j]
                        log_dq[a, r, j] = Y[a, n + j]
                        log_qr[a, r, j] = qr[j]
                        log_dqr[a, r, j] = dqr[j]
                        log_u[a, r, j] = U[a, j]
                        log_s[a, r, j] = Sv[a, j]
                    for k in range(NX):
                        log_xc[a, r, k] = Y[a, 2 * n + k]
                    for k in range(NM):
                        log_scale[a, r, k] = scale[k]
                    log_payload[a, r] = pay
                    if a == 1:
                        n_logged = r + 1
                if at_control and not continuous:
                    for k in range(NX):
                        Y[a, 2 * n + k] += Tc * DXC[a, k]
                    project_state(ctrl_kind[a], ctrl_p[a], Y[a, 2 * n :])
                if a == 0:
                    ht[hcount] = tb
                    for j in range(n):
                        hq[hcount, j] = Y[0, j]
                        hdq[hcount, j] = Y[0, n + j]
                        hddq[hcount, j] = Kst[0, 0, n + j]
                    hcount += 1
            if status != OK or last:
                break
            ta = tb
    return status, n_logged, t_fail, fail_arm
