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

The time ``0`` is handled as the first such node, with no advance before it.

Controller modes:

* ``zoh`` (``continuous = False``): the control is computed at control instants ``j Tc`` and
  held; ANFTSMC's estimates are integrated by forward Euler at the control period.
* ``continuous``: the control is evaluated at every integrator stage, and the estimates are
  part of the integrated state, as Simulink runs continuous blocks under a fixed-step solver.

Cost (under a microsecond per step of both arms with RK4; ``benchmarks/profile_kernel.py``):

* nothing is evaluated twice. The time-dependent inputs (the master's desired trajectory,
  every mass perturbation and disturbance, all of the form ``c0 + c1 sin(c2 t + c3)``, and the
  delay ``T(t)``) are evaluated once per distinct time of a step, in a *time slot* shared by
  both arms, with one sine per distinct phase ``c2 t + c3`` (and a cosine where a derivative
  is used). The trigonometric functions of ``q`` are evaluated once per stage and shared by
  the control law (nominal model) and the plant (true model). An arm's reference is
  recomputed only when the stage time changes (RK4's two middle stages share it, and its
  last stage shares it with the next step's first);
* no reference counting: :func:`run_kernel` allocates every workspace and hands them to
  :func:`_loop`, which like all the kernels it calls is compiled without Numba's reference
  counting (``_nrt=False``; none of them allocates or keeps an array). With it, every array
  argument of every call, and every view, would cost atomic operations, more than the
  arithmetic. Without it a view (``Y[a]``, ``ys[:n]``) costs a few instructions;
* few calls: the helpers marked ``inline="always"`` (here, and the channel and linear-algebra
  kernels the loop uses) are inlined into :func:`_loop`, nearly all at one call site; no call
  has more than 30 arguments (Python compiles longer calls into a call on a built tuple,
  which Numba can neither inline nor pass without refcounting);
* the outputs are bit for bit those of the straightforward evaluation: the same operations in
  the same order, only not repeated.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from teleopsim.channels._kernels import delay_eval, delayed_reference_at
from teleopsim.controllers._kernels import NX, control_law, project_state
from teleopsim.models._kernels import N_TRIG, model_terms, model_trig, solve_spd

# run status codes
OK = 0
NONFINITE = 1
SPEED_LIMIT = 2

REF_MASTER = 0  # q_sd(t) = q_m(t - T(t))        (Sec. V, default)
REF_DESIRED = 1  # q_sd(t) = q_md(t - T(t))      (Sec. III)

_ARRIVED_TOL = 1e-12  # tau >= -tol counts as "the first sample has arrived"


@njit(cache=True, _nrt=False)
def _sin4(c: np.ndarray, r: int, t: float) -> tuple[float, float, float]:
    """``c0 + c1 sin(c2 t + c3)`` for row ``r`` of ``c`` and its first two time derivatives."""
    ph = c[r, 2] * t + c[r, 3]
    sn = np.sin(ph)
    cs = np.cos(ph)
    return c[r, 0] + c[r, 1] * sn, c[r, 1] * c[r, 2] * cs, -c[r, 1] * c[r, 2] * c[r, 2] * sn


@njit(cache=True, _nrt=False)
def _payload(events: np.ndarray, arm: int, t: float) -> float:
    """Total payload on ``arm`` for a step starting at ``t`` (events: rows (arm, mass, time))."""
    m = 0.0
    for e in range(events.shape[0]):
        if int(events[e, 0]) == arm and t >= events[e, 2] - 1e-12:
            m += events[e, 1]
    return m


# --- time-dependent inputs, evaluated once per distinct time and shared by both arms ---------


@njit(cache=True, _nrt=False)
def _same(x: float, y: float) -> bool:
    """``x`` and ``y`` are the same number (signed zeros told apart)."""
    return x == y and np.copysign(1.0, x) == np.copysign(1.0, y)


@njit(cache=True)
def _sine_table(
    traj: np.ndarray, mass_pert: np.ndarray, dist: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All sine-form inputs ``c0 + c1 sin(c2 t + c3)`` as one table, and their distinct phases.

    Returns ``tab, uidx, uw, uphi, ucos``. The rows of ``tab`` (R, 4) are the master's desired
    trajectory (rows ``j < n``), then the mass perturbations (row ``n + a n_masses + k`` for
    arm ``a``, mass ``k``), then the disturbances (row ``n + 2 n_masses + a n + j``). Row ``r``
    has the phase ``uw[u] t + uphi[u]`` with ``u = uidx[r]``; rows with the same ``(c2, c3)``
    share it, and so one sine. ``ucos[u]`` says whether some row needs its cosine too (only
    the trajectory, whose derivatives are used).
    """
    n = traj.shape[0]
    nm = mass_pert.shape[1]
    R = n + 2 * nm + 2 * n
    tab = np.empty((R, 4))
    for c in range(4):
        for j in range(n):
            tab[j, c] = traj[j, c]
        for a in range(2):
            for k in range(nm):
                tab[n + a * nm + k, c] = mass_pert[a, k, c]
            for j in range(n):
                tab[n + 2 * nm + a * n + j, c] = dist[a, j, c]
    uidx = np.empty(R, dtype=np.int64)
    uw = np.empty(R)
    uphi = np.empty(R)
    ucos = np.zeros(R, dtype=np.bool_)
    nu = 0
    for r in range(R):
        u = 0
        while u < nu and not (_same(uw[u], tab[r, 2]) and _same(uphi[u], tab[r, 3])):
            u += 1
        if u == nu:
            uw[u] = tab[r, 2]
            uphi[u] = tab[r, 3]
            nu += 1
        uidx[r] = u
        if r < n:
            ucos[u] = True
    return tab, uidx, uw[:nu].copy(), uphi[:nu].copy(), ucos[:nu].copy()


@njit(cache=True, _nrt=False, inline="always")
def _fill_slot(
    k: int,
    t: float,
    delay_kind: int,
    delay_p: np.ndarray,
    tab: np.ndarray,
    uidx: np.ndarray,
    uw: np.ndarray,
    uphi: np.ndarray,
    ucos: np.ndarray,
    sn: np.ndarray,
    cs: np.ndarray,
    slot_t: np.ndarray,
    slot_T: np.ndarray,
    val: np.ndarray,
    dval: np.ndarray,
    ddval: np.ndarray,
) -> None:
    """Evaluate every time-dependent input at ``t`` into time slot ``k``.

    ``slot_T[k] = (T, T', T'')``, ``val[k, r]`` is the value of row ``r`` of the sine table
    (:func:`_sine_table`) and ``dval[k, j], ddval[k, j]`` are the first two derivatives of the
    trajectory rows ``j < n``, with the arithmetic of :func:`_sin4`. ``sn, cs`` are workspaces
    for one sine (and cosine where needed) per distinct phase.
    """
    slot_t[k] = t
    T, dT, ddT = delay_eval(delay_kind, delay_p, t)
    slot_T[k, 0] = T
    slot_T[k, 1] = dT
    slot_T[k, 2] = ddT
    for u in range(uw.shape[0]):
        ph = uw[u] * t + uphi[u]
        if ucos[u]:  # sin and cos of the same phase: one sincos call
            sph = np.sin(ph)
            cph = np.cos(ph)
            sn[u] = sph
            cs[u] = cph
        else:
            sn[u] = np.sin(ph)
    for r in range(tab.shape[0]):
        val[k, r] = tab[r, 0] + tab[r, 1] * sn[uidx[r]]
    for j in range(dval.shape[1]):
        u = uidx[j]
        dval[k, j] = tab[j, 1] * tab[j, 2] * cs[u]
        ddval[k, j] = -tab[j, 1] * tab[j, 2] * tab[j, 2] * sn[u]


@njit(cache=True, _nrt=False, inline="always")
def _copy_slot(
    src: int,
    dst: int,
    slot_t: np.ndarray,
    slot_T: np.ndarray,
    val: np.ndarray,
    dval: np.ndarray,
    ddval: np.ndarray,
) -> None:
    slot_t[dst] = slot_t[src]
    for c in range(3):
        slot_T[dst, c] = slot_T[src, c]
    for r in range(val.shape[1]):
        val[dst, r] = val[src, r]
    for j in range(dval.shape[1]):
        dval[dst, j] = dval[src, j]
        ddval[dst, j] = ddval[src, j]


@njit(cache=True, _nrt=False, inline="always")
def _arrived(slot_t: np.ndarray, slot_T: np.ndarray, k: int) -> bool:
    """Whether the master's first sample has reached the slave at the time of slot ``k``."""
    return slot_t[k] - slot_T[k, 0] >= -_ARRIVED_TOL


@njit(cache=True, _nrt=False, inline="always")
def _reference(
    arm: int,
    t: float,
    k: int,
    arrived: bool,
    ref_source: int,
    tab: np.ndarray,
    slot_T: np.ndarray,
    val: np.ndarray,
    dval: np.ndarray,
    ddval: np.ndarray,
    ht: np.ndarray,
    hq: np.ndarray,
    hdq: np.ndarray,
    hddq: np.ndarray,
    hcount: int,
    ptr: int,
    qr: np.ndarray,
    dqr: np.ndarray,
    ddqr: np.ndarray,
    iv: np.ndarray,
    ia: np.ndarray,
) -> int:
    """The reference of ``arm`` at ``t`` (time slot ``k``) into ``qr, dqr, ddqr``.

    ``q_md(t)`` for the master, the channel's for the slave; before the first sample arrives
    the slave holds the first sample with zero derivatives. Returns the history pointer.
    """
    n = qr.shape[0]
    if arm == 0:
        for j in range(n):
            qr[j] = val[k, j]
            dqr[j] = dval[k, j]
            ddqr[j] = ddval[k, j]
        return ptr
    T = slot_T[k, 0]
    dT = slot_T[k, 1]
    ddT = slot_T[k, 2]
    if ref_source == REF_MASTER:
        return delayed_reference_at(
            T, dT, ddT, t, arrived, ht, hq, hdq, hddq, hcount, ptr, qr, dqr, ddqr, iv, ia
        )
    # REF_DESIRED: the desired trajectory, delayed, with the same hold and chain rule
    if not arrived:
        for j in range(n):
            qr[j] = _sin4(tab, j, 0.0)[0]
            dqr[j] = 0.0
            ddqr[j] = 0.0
        return ptr
    tau = max(t - T, 0.0)
    g = 1.0 - dT
    for j in range(n):
        y, yd, ydd = _sin4(tab, j, tau)
        qr[j] = y
        dqr[j] = g * yd
        ddqr[j] = g * g * ydd - ddT * yd
    return ptr


# --- one arm ---------------------------------------------------------------------------------
# The loop takes views of one arm's rows (its state Y[a], stages K[a], parameters, held control):
# without reference counting, a view costs a few instructions.


@njit(cache=True, _nrt=False, inline="always")
def _stage_state(
    st: int, hs: float, rk_a: np.ndarray, Ya: np.ndarray, Ka: np.ndarray, ys: np.ndarray
) -> None:
    """The state of Runge-Kutta stage ``st`` into ``ys``: ``Ya + hs sum_jj rk_a[st, jj] Ka[jj]``.

    Summed over ``jj`` in order; stage 0 is ``Ya`` itself.
    """
    D = ys.shape[0]
    for d in range(D):
        ys[d] = Ya[d]
    for jj in range(st):
        w = hs * rk_a[st, jj]
        for d in range(D):
            ys[d] += w * Ka[jj, d]


@njit(cache=True, _nrt=False, inline="always")
def _advance(hs: float, rk_b: np.ndarray, Ya: np.ndarray, Ka: np.ndarray, dy: np.ndarray) -> None:
    """Complete a step: ``Ya += hs sum_st rk_b[st] Ka[st]`` (``dy`` is a workspace)."""
    D = Ya.shape[0]
    for d in range(D):
        dy[d] = 0.0
    for st in range(rk_b.shape[0]):
        b = rk_b[st]
        for d in range(D):
            dy[d] += b * Ka[st, d]
    for d in range(D):
        Ya[d] += hs * dy[d]


@njit(cache=True, _nrt=False, inline="always")
def _control(
    model_kind: int,
    mp: np.ndarray,
    ctrl_kind: int,
    cp: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    xc: np.ndarray,
    qr: np.ndarray,
    dqr: np.ndarray,
    ddqr: np.ndarray,
    trig: np.ndarray,
    M0: np.ndarray,
    Cdq0: np.ndarray,
    G0: np.ndarray,
    ones: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    u: np.ndarray,
    s: np.ndarray,
    dxc: np.ndarray,
    v: np.ndarray,
) -> None:
    """The control ``u``, sliding variable ``s`` and controller state derivative ``dxc``.

    At the state ``(q, dq, xc)`` and reference ``(qr, dqr, ddqr)``, from the nominal model at
    ``trig`` (:func:`model_trig` of ``q``, shared with :func:`_dynamics`).
    """
    n = q.shape[0]
    model_terms(model_kind, mp, ones, 0.0, trig, dq, M0, Cdq0, G0)
    for j in range(n):
        e1[j] = qr[j] - q[j]
        e2[j] = dqr[j] - dq[j]
    control_law(ctrl_kind, cp, xc, q, dq, e1, e2, ddqr, M0, Cdq0, G0, u, s, dxc, v)


@njit(cache=True, _nrt=False, inline="always")
def _dynamics(
    k: int,
    mrow: int,
    drow: int,
    continuous: bool,
    payload: float,
    model_kind: int,
    mp: np.ndarray,
    dq: np.ndarray,
    val: np.ndarray,
    u: np.ndarray,
    dxc: np.ndarray,
    dy: np.ndarray,
    trig: np.ndarray,
    M: np.ndarray,
    Cdq: np.ndarray,
    G: np.ndarray,
    scale: np.ndarray,
    rhs: np.ndarray,
    acc: np.ndarray,
    L: np.ndarray,
) -> None:
    """Time derivative ``dy`` of one arm's state ``[q, q', xc]`` under the control ``u``.

    The plant is the true model at ``trig`` (:func:`model_trig` of the stage's ``q``) and
    velocity ``dq``: mass perturbations and disturbances at the time of slot ``k`` (sine table
    rows from ``mrow`` and ``drow``), ``payload`` at the tip. The controller state's derivative
    is ``dxc`` in continuous mode and zero in zoh mode.
    """
    n = dq.shape[0]
    for m in range(scale.shape[0]):
        scale[m] = 1.0 + val[k, mrow + m]
    model_terms(model_kind, mp, scale, payload, trig, dq, M, Cdq, G)
    for j in range(n):
        rhs[j] = u[j] + val[k, drow + j] - Cdq[j] - G[j]
    solve_spd(M, rhs, acc, L)
    for j in range(n):
        dy[j] = dq[j]
        dy[n + j] = acc[j]
    for c in range(dxc.shape[0]):
        dy[2 * n + c] = dxc[c] if continuous else 0.0


@njit(cache=True, _nrt=False, inline="always")
def _push_history(
    c: int,
    t: float,
    Y: np.ndarray,
    K: np.ndarray,
    ht: np.ndarray,
    hq: np.ndarray,
    hdq: np.ndarray,
    hddq: np.ndarray,
) -> None:
    """Store the master's sample ``(t, q, q', q'')`` as history row ``c`` (``q''``: stage 1)."""
    n = hq.shape[1]
    ht[c] = t
    for j in range(n):
        hq[c, j] = Y[0, j]
        hdq[c, j] = Y[0, n + j]
        hddq[c, j] = K[0, 0, n + j]


@njit(cache=True, _nrt=False, inline="always")
def _log_row(
    a: int,
    r: int,
    t: float,
    T: float,
    pay: float,
    Ya: np.ndarray,
    qr: np.ndarray,
    dqr: np.ndarray,
    u: np.ndarray,
    s: np.ndarray,
    scale: np.ndarray,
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
) -> None:
    """Write arm ``a``'s log row ``r`` (and, for the master, the time ``t`` and delay ``T``)."""
    n = qr.shape[0]
    if a == 0:
        log_t[r] = t
        log_T[r] = T
    for j in range(n):
        log_q[a, r, j] = Ya[j]
        log_dq[a, r, j] = Ya[n + j]
        log_qr[a, r, j] = qr[j]
        log_dqr[a, r, j] = dqr[j]
        log_u[a, r, j] = u[j]
        log_s[a, r, j] = s[j]
    for c in range(NX):
        log_xc[a, r, c] = Ya[2 * n + c]
    for m in range(scale.shape[0]):
        log_scale[a, r, m] = scale[m]
    log_payload[a, r] = pay


# --- the loop ----------------------------------------------------------------------------------


@njit(cache=True, _nrt=False)
def _loop(
    model_kind: int,
    model_p: np.ndarray,
    payload_ev: np.ndarray,
    ctrl_kind: np.ndarray,
    ctrl_p: np.ndarray,
    ctrl_x0: np.ndarray,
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
    logs: tuple,
    history: tuple,
    table: tuple,
    slots: tuple,
    state: tuple,
    work: tuple,
) -> tuple[int, int, float, int]:
    """The stepping loop of :func:`run_kernel`, on the workspaces it allocated.

    ``logs`` and ``history`` are run_kernel's output and history arrays, ``table`` the output
    of :func:`_sine_table`, ``slots`` the time slots (:func:`_fill_slot`), ``state`` the arms'
    states ``Y``, stages ``K`` and held controls ``U, Sv, DXC``, and ``work`` the workspaces of
    the arm being advanced, among them ``ys``, the state at a stage. Returns what
    :func:`run_kernel` returns.
    """
    log_t, log_T, log_q, log_dq, log_qr, log_dqr, log_u, log_s, log_xc, log_scale, log_payload = (
        logs
    )
    ht, hq, hdq, hddq = history
    tab, uidx, uw, uphi, ucos = table
    slot_t, slot_T, val, dval, ddval, sn, cs, stime, sslot = slots
    Y, K, U, Sv, DXC = state
    (
        ys, qr, dqr, ddqr, iv, ia, trig, M, Cdq, G, M0, Cdq0, G0, L, scale, ones, e1, e2, rhs,
        acc, v, dy,
    ) = work  # fmt: skip
    n = q0.shape[1]
    S = rk_b.shape[0]
    NM = scale.shape[0]
    Tc = h * n_sub
    qs = ys[:n]  # the stage state ys = [q, q', xc]
    dqs = ys[n : 2 * n]
    xcs = ys[2 * n :]
    for a in range(2):
        for j in range(n):
            Y[a, j] = q0[a, j]
            Y[a, n + j] = dq0[a, j]
        for c in range(NX):
            Y[a, 2 * n + c] = ctrl_x0[a, c]

    status = OK
    t_fail = np.nan
    fail_arm = -1
    n_logged = 0
    n_split = splits.shape[0]
    sp = 0
    n_steps = n_ctrl * n_sub
    tol = 1e-9 * h
    hcount = 0
    hptr = 0

    # Step i advances both arms from ta = i h to (i + 1) h, in segments [ta, tb] split at the
    # kinks, each ending at a node tb. i = -1 is the node t = 0 alone (a control instant, a
    # logged one, no advance before it).
    i = -1
    ta = 0.0
    step_control = True  # step i ends at a control instant
    step_log = True  # ... which is logged
    isub = 0  # (i + 1) % n_sub
    jrow = 0  # (i + 1) // n_sub: that control instant
    ilog = 0  # jrow % log_every
    r = 0  # jrow // log_every: its log row
    while True:
        if i < 0:
            tb = 0.0
            last = True
        else:
            t1 = (i + 1) * h
            while sp < n_split and splits[sp] <= ta + tol:
                sp += 1
            if sp < n_split and splits[sp] < t1 - tol:
                tb = splits[sp]
                last = False
            else:
                tb = t1
                last = True
        hs = tb - ta
        at_control = last and step_control
        do_log = last and step_log
        # time slots: slot 0 holds ta (none at t = 0), then the stage times and tb, each once
        ns = 1 if i >= 0 else 0
        for st in range(1 if i >= 0 else S, S + 1):
            ts = ta + rk_c[st] * hs if st < S else tb
            k = 0
            while k < ns and slot_t[k] != ts:
                k += 1
            if k == ns:
                _fill_slot(
                    k, ts, delay_kind, delay_p, tab, uidx, uw, uphi, ucos, sn, cs, slot_t, slot_T,
                    val, dval, ddval,
                )  # fmt: skip
                ns += 1
            stime[st] = ts
            sslot[st] = k
        kb = sslot[S]
        for a in range(2):
            # arm a's rows
            Ya = Y[a]
            Ka = K[a]
            ua = U[a]
            sa = Sv[a]
            dxca = DXC[a]
            mp = model_p[a]
            cp = ctrl_p[a]
            ck = ctrl_kind[a]
            mrow = n + a * NM  # its mass perturbation rows in the sine table
            drow = n + 2 * NM + a * n  # its disturbance rows
            pay_a = _payload(payload_ev, a, ta)
            arrived_a = a == 0 or _arrived(slot_t, slot_T, 0)
            rk = -1  # slot of the reference now in qr, dqr, ddqr (-1: none yet)
            r_arrived = False  # ... and whether it was computed as arrived
            # evaluations st = 1..S-1: stages 2..S of the step (stage 1 was evaluated at the
            # node ta); st = S: the node tb, whose evaluation is the first stage of the next
            # step, with the control update at a control instant. t = 0 has only the node.
            for st in range(1 if i >= 0 else S, S + 1):
                if st == S and i >= 0:  # complete the step
                    _advance(hs, rk_b, Ya, Ka, dy)
                    if continuous:
                        project_state(ck, cp, Ya[2 * n :])
                    # divergence check
                    for d in range(2 * n):
                        if not np.isfinite(Ya[d]):
                            status = NONFINITE
                    for j in range(n):
                        if abs(Ya[n + j]) > dq_max and status == OK:
                            status = SPEED_LIMIT
                    if status != OK:
                        t_fail = tb
                        fail_arm = a
                        break
                kst = st if st < S else 0  # the stage this evaluates (the node: stage 1, Ya)
                _stage_state(kst, hs, rk_a, Ya, Ka, ys)
                if st < S:
                    k = sslot[st]
                    pay = pay_a
                    arrived = arrived_a
                    control = continuous
                else:
                    k = kb
                    pay = _payload(payload_ev, a, tb)
                    arrived = a == 0 or _arrived(slot_t, slot_T, kb)
                    control = continuous or at_control
                if k != rk or arrived != r_arrived:
                    hptr = _reference(
                        a, stime[st], k, arrived, ref_source, tab, slot_T, val, dval, ddval, ht,
                        hq, hdq, hddq, hcount, hptr, qr, dqr, ddqr, iv, ia,
                    )  # fmt: skip
                    rk = k
                    r_arrived = arrived
                model_trig(model_kind, qs, trig)  # shared by control and dynamics
                if control:
                    _control(
                        model_kind, mp, ck, cp, qs, dqs, xcs, qr, dqr, ddqr, trig, M0, Cdq0, G0,
                        ones, e1, e2, ua, sa, dxca, v,
                    )  # fmt: skip
                _dynamics(
                    k, mrow, drow, continuous, pay, model_kind, mp, dqs, val, ua, dxca, Ka[kst],
                    trig, M, Cdq, G, scale, rhs, acc, L,
                )  # fmt: skip
            if status != OK:
                break
            # node tb: logging, Euler update of xc at a control instant (zoh), history
            if do_log:
                _log_row(
                    a, r, jrow * Tc, slot_T[kb, 0], pay, Ya, qr, dqr, ua, sa, scale, log_t, log_T,
                    log_q, log_dq, log_qr, log_dqr, log_u, log_s, log_xc, log_scale, log_payload,
                )  # fmt: skip
                if a == 1:
                    n_logged = r + 1
            if at_control and not continuous:
                for c in range(NX):
                    Ya[2 * n + c] += Tc * dxca[c]
                project_state(ck, cp, Ya[2 * n :])
            if a == 0:
                _push_history(hcount, tb, Y, K, ht, hq, hdq, hddq)
                hcount += 1
        if status != OK:
            break
        _copy_slot(kb, 0, slot_t, slot_T, val, dval, ddval)  # tb is the next ta
        ta = tb
        if last:
            i += 1
            if i == n_steps:
                break
            isub += 1
            step_control = isub == n_sub
            step_log = False
            if step_control:
                isub = 0
                jrow += 1
                ilog += 1
                if ilog == log_every:
                    ilog = 0
                    r += 1
                    step_log = True
    return status, n_logged, t_fail, fail_arm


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
    S = rk_b.shape[0]
    NM = mass_pert.shape[1]
    # every workspace of the loop is allocated here, so that the loop itself allocates nothing
    tab, uidx, uw, uphi, ucos = _sine_table(traj, mass_pert, dist)
    NS = S + 1  # distinct times of a step at most: its start, its stage times, its end
    slots = (
        np.full(NS, np.nan),  # slot_t: the time of each slot
        np.zeros((NS, 3)),  # slot_T: T, T', T''
        np.zeros((NS, tab.shape[0])),  # val: sine table rows
        np.zeros((NS, n)),  # dval: trajectory derivatives
        np.zeros((NS, n)),  # ddval
        np.zeros(uw.shape[0]),  # sn: one sine per distinct phase
        np.zeros(uw.shape[0]),  # cs
        np.zeros(S + 1),  # stime: time of each stage of the current step (index S: its end)
        np.zeros(S + 1, dtype=np.int64),  # sslot: and its slot
    )
    D = 2 * n + NX
    state = (
        np.zeros((2, D)),  # Y: state of each arm
        np.zeros((2, S, D)),  # K: its Runge-Kutta stages
        np.zeros((2, n)),  # U: its control
        np.zeros((2, n)),  # Sv: its sliding variable
        np.zeros((2, NX)),  # DXC: its controller state derivative
    )
    work = (
        np.zeros(D),  # ys: state of the arm being advanced at a stage
        np.zeros(n),  # qr: its reference
        np.zeros(n),  # dqr
        np.zeros(n),  # ddqr
        np.zeros(n),  # iv: interpolation workspaces
        np.zeros(n),  # ia
        np.zeros(N_TRIG),  # trig
        np.zeros((n, n)),  # M: true model
        np.zeros(n),  # Cdq
        np.zeros(n),  # G
        np.zeros((n, n)),  # M0: nominal model
        np.zeros(n),  # Cdq0
        np.zeros(n),  # G0
        np.zeros((n, n)),  # L: Cholesky workspace
        np.ones(NM),  # scale: mass multipliers
        np.ones(NM),  # ones: nominal masses
        np.zeros(n),  # e1
        np.zeros(n),  # e2
        np.zeros(n),  # rhs
        np.zeros(n),  # acc
        np.zeros(n),  # v
        np.zeros(D),  # dy: state increment of a step
    )
    logs = (
        log_t, log_T, log_q, log_dq, log_qr, log_dqr, log_u, log_s, log_xc, log_scale,
        log_payload,
    )  # fmt: skip
    return _loop(
        model_kind, model_p, payload_ev, ctrl_kind, ctrl_p, ctrl_x0, delay_kind, delay_p,
        ref_source, q0, dq0, h, n_sub, n_ctrl, continuous, rk_a, rk_b, rk_c, splits, log_every,
        dq_max, logs, (ht, hq, hdq, hddq), (tab, uidx, uw, uphi, ucos), slots, state, work,
    )  # fmt: skip
