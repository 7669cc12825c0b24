"""The compiled fixed-step simulation loop of the delayed master-slave pair.

Everything here is a Numba kernel over plain arrays; :mod:`teleopsim.sim.simulate` packs a
:class:`~teleopsim.sim.scenario.Scenario` into these arrays and unpacks the logs. State is
passed explicitly; nothing is global.

Arms are indexed 0 (master) and 1 (slave); each is a two-joint arm with two masses (the loop
is written for two joints, on scalars). Each arm's integrated state is
``y = [q1, q2, q1', q2', xc0, xc1, xc2]``, where ``xc`` is the controller state (ANFTSMC's
estimates).

Order of operations in one step ``[ta, tb]`` (a step may be split at known kinks):

1. the master advances from ``ta`` to ``tb``, updates its control if ``tb`` is a control
   instant, evaluates its acceleration at ``tb`` (the first stage of its next step) and pushes
   the sample ``(tb, q, q', q''(tb+), q''(tb-))`` into the channel history. Where the
   acceleration jumps at ``tb`` (a control update under the hold, a payload step) the left
   limit ``q''(tb-)`` is the plant's acceleration at the node under what held before: one more
   plant solve, the model terms shared;
2. the slave advances from ``ta`` to ``tb``; its stages read the history, which by then
   reaches ``tb``, so any delay ``T >= 0`` (including zero) is served by interpolation.

The time ``0`` is handled as the first such node, with no advance before it.

Controller modes:

* ``zoh`` (``continuous = False``): the control is computed at control instants ``j Tc`` and
  held; ANFTSMC's estimates are integrated by forward Euler at the control period.
* ``continuous``: the control is evaluated at every integrator stage, and the estimates are
  part of the integrated state, as Simulink runs continuous blocks under a fixed-step solver.

Cost: about 350-370 ns per step of both arms with RK4 on the 2-core Xeon the benchmarks ran
on (``benchmarks/profile_kernel.py``; ``make bench``). A step is ten model evaluations (four
stages of each arm and the controllers' nominal models) and a step's stages form a chain of
dependent operations, so what counts is the work and the length of that chain:

* nothing is evaluated twice. The time-dependent inputs (the master's desired trajectory,
  every mass perturbation and disturbance, all of the form ``c0 + c1 sin(c2 t + c3)``, and the
  delay ``T(t)``) are evaluated once per distinct time of a step, in a *time slot* shared by
  both arms, with one sincos per distinct phase ``c2 t + c3``. The trigonometric functions of
  ``q`` are evaluated once per stage and shared by the control law (nominal model) and the
  plant (true model). An arm's reference is recomputed only when the stage time changes
  (RK4's two middle stages share it, and its last stage shares it with the next step's first);
* few libm calls. Inside a step the stage-time inputs are rotated from the step start's
  (:func:`_fill_slot_rotated`) and the stages' sines of ``q`` from the node's
  (``models._kernels.trig2_near``); the nodes' sines are rotated from the previous node's,
  with libm every ``NODE_ANCHOR``-th node so that errors cannot build up; the paper's
  exponents avoid ``pow`` (``controllers._kernels.apow``). Every such value is within a few
  roundings of the direct evaluation (tested);
* scalars, no branches on data: the loop works on the two joints' scalars (``terms2``,
  ``solve2``, ``control_law2``, ``delayed_reference2`` return tuples), and sign functions are
  selects, since on a sliding surface the sign of ``s`` flips unpredictably;
* no reference counting: :func:`run_kernel` allocates every workspace and hands them to
  :func:`_loop`, which like all the kernels it calls is compiled without Numba's reference
  counting (``_nrt=False``; none of them allocates or keeps an array). With it, every array
  argument of every call, and every view, would cost atomic operations, more than the
  arithmetic. Without it a view (``Y[a]``) costs a few instructions;
* few calls: the helpers marked ``inline="always"`` are inlined into :func:`_loop`; no call has
  more than 30 arguments (Python compiles longer calls into a call on a built tuple, which
  Numba can neither inline nor pass without refcounting).

:mod:`teleopsim.sim.reference` evaluates the same expressions in the same order in pure
Python, so the two agree bit for bit on the paper's runs (``tests/test_reference.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from teleopsim.channels._kernels import (
    EXPONENTIAL,
    SINUSOID,
    delay_eval,
    delay_from_exp,
    delay_from_phase,
    delayed_reference2,
)
from teleopsim.controllers._kernels import NX, control_law2, project_state
from teleopsim.models._kernels import solve2, terms2, trig2, trig2_near

# run status codes
OK = 0
NONFINITE = 1
SPEED_LIMIT = 2

REF_MASTER = 0  # q_sd(t) = q_m(t - T(t))        (Sec. V, default)
REF_DESIRED = 1  # q_sd(t) = q_md(t - T(t))      (Sec. III)

_ARRIVED_TOL = 1e-12  # tau >= -tol counts as "the first sample has arrived"
# An arm's sines and cosines at a node come from libm at every NODE_ANCHOR-th node and are
# rotated from the previous node's in between (models._kernels.trig2_near)
NODE_ANCHOR = 16


@njit(cache=True, _nrt=False)
def _cos4(c: np.ndarray, r: int, t: float) -> tuple[float, float, float]:
    """``c0 + c1 cos(c2 t + c3)`` for row ``r`` of ``c`` and its first two time derivatives.

    The derivatives are written with the sine and cosine of the phase itself, so a zero of
    ``sin`` (at ``t = 0`` for a zero phase) gives an exact zero velocity.
    """
    ph = c[r, 2] * t + c[r, 3]
    sn = np.sin(ph)
    cs = np.cos(ph)
    return c[r, 0] + c[r, 1] * cs, -c[r, 1] * c[r, 2] * sn, -c[r, 1] * c[r, 2] * c[r, 2] * cs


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
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All sinusoidal inputs ``(c0, c1, c2, c3)`` as one table, and their distinct phases.

    Returns ``tab, uidx, uw, uphi``. The rows of ``tab`` (R, 4) are the master's desired
    trajectory (rows ``j < n``, cosine form ``c0 + c1 cos(c2 t + c3)``), then the mass
    perturbations (row ``n + a n_masses + k`` for arm ``a``, mass ``k``), then the disturbances
    (row ``n + 2 n_masses + a n + j``), both in sine form ``c0 + c1 sin(c2 t + c3)``. Row ``r``
    has the phase ``uw[u] t + uphi[u]`` with ``u = uidx[r]``; rows with the same ``(c2, c3)``
    share it, and so one sincos call.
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
    return tab, uidx, uw[:nu].copy(), uphi[:nu].copy()


@njit(cache=True, _nrt=False, inline="always")
def _slot_values(
    k: int,
    tab: np.ndarray,
    uidx: np.ndarray,
    psn: np.ndarray,
    pcs: np.ndarray,
    val: np.ndarray,
    dval: np.ndarray,
    ddval: np.ndarray,
) -> None:
    """Slot ``k``'s sine-table values from its phases' sines and cosines ``psn[k], pcs[k]``.

    ``val[k, r]`` is row ``r``'s value and ``dval[k, j], ddval[k, j]`` the first two
    derivatives of the trajectory rows ``j < n`` (cosine form), with the arithmetic of
    :func:`_cos4`.
    """
    n = dval.shape[1]
    for j in range(n):
        u = uidx[j]
        val[k, j] = tab[j, 0] + tab[j, 1] * pcs[k, u]
        dval[k, j] = -tab[j, 1] * tab[j, 2] * psn[k, u]
        ddval[k, j] = -tab[j, 1] * tab[j, 2] * tab[j, 2] * pcs[k, u]
    for r in range(n, tab.shape[0]):
        val[k, r] = tab[r, 0] + tab[r, 1] * psn[k, uidx[r]]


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
    slot_t: np.ndarray,
    slot_T: np.ndarray,
    val: np.ndarray,
    dval: np.ndarray,
    ddval: np.ndarray,
    psn: np.ndarray,
    pcs: np.ndarray,
    dly: np.ndarray,
) -> None:
    """Evaluate every time-dependent input at ``t`` into time slot ``k`` (libm).

    ``slot_T[k] = (T, T', T'')``; ``psn[k, u], pcs[k, u]`` are the sine and cosine of
    distinct phase ``u`` (one sincos call each) and ``dly[k]`` the delay's ``exp(-p2 t)`` or
    the sine and cosine of its phase, kept so that :func:`_fill_slot_rotated` can start from
    them; the values follow (:func:`_slot_values`).
    """
    slot_t[k] = t
    if delay_kind == EXPONENTIAL:
        e = np.exp(-delay_p[2] * t)
        dly[k, 0] = e
        T, dT, ddT = delay_from_exp(delay_p, e)
    elif delay_kind == SINUSOID:
        ph = delay_p[2] * t + delay_p[3]
        dsn = np.sin(ph)
        dcs = np.cos(ph)
        dly[k, 0] = dsn
        dly[k, 1] = dcs
        T, dT, ddT = delay_from_phase(delay_p, dsn, dcs)
    else:
        T, dT, ddT = delay_eval(delay_kind, delay_p, t)
    slot_T[k, 0] = T
    slot_T[k, 1] = dT
    slot_T[k, 2] = ddT
    for u in range(uw.shape[0]):
        ph = uw[u] * t + uphi[u]
        sph = np.sin(ph)  # sin and cos of the same phase: one sincos call
        cph = np.cos(ph)
        psn[k, u] = sph
        pcs[k, u] = cph
    _slot_values(k, tab, uidx, psn, pcs, val, dval, ddval)


@njit(cache=True, _nrt=False, inline="always")
def _fill_slot_rotated(
    k: int,
    k0: int,
    st: int,
    t: float,
    delay_kind: int,
    delay_p: np.ndarray,
    tab: np.ndarray,
    uidx: np.ndarray,
    rot: np.ndarray,
    drot: np.ndarray,
    slot_t: np.ndarray,
    slot_T: np.ndarray,
    val: np.ndarray,
    dval: np.ndarray,
    ddval: np.ndarray,
    psn: np.ndarray,
    pcs: np.ndarray,
    dly: np.ndarray,
) -> None:
    """Slot ``k`` at the time ``t = ta + c_st h`` of stage ``st`` of a whole step, from slot
    ``k0`` (``ta``) without libm.

    Each phase advances by ``w c_st h``, whose cosine and sine ``rot[st, u]`` were computed
    once per run: ``sin(x + d) = sin x cos d + cos x sin d`` and the cosine alike; an
    exponential delay's ``exp(-p2 t)`` is multiplied by ``drot[st, 0] = exp(-p2 c_st h)``, a
    sinusoidal delay's phase rotated by ``drot[st]``. Within a few roundings of the direct
    evaluation.
    """
    slot_t[k] = t
    if delay_kind == EXPONENTIAL:
        e = dly[k0, 0] * drot[st, 0]
        dly[k, 0] = e
        T, dT, ddT = delay_from_exp(delay_p, e)
    elif delay_kind == SINUSOID:
        rc = drot[st, 0]
        rs = drot[st, 1]
        dsn = dly[k0, 0] * rc + dly[k0, 1] * rs
        dcs = dly[k0, 1] * rc - dly[k0, 0] * rs
        dly[k, 0] = dsn
        dly[k, 1] = dcs
        T, dT, ddT = delay_from_phase(delay_p, dsn, dcs)
    else:
        T, dT, ddT = delay_eval(delay_kind, delay_p, t)
    slot_T[k, 0] = T
    slot_T[k, 1] = dT
    slot_T[k, 2] = ddT
    for u in range(rot.shape[1]):
        rc = rot[st, u, 0]
        rs = rot[st, u, 1]
        psn[k, u] = psn[k0, u] * rc + pcs[k0, u] * rs
        pcs[k, u] = pcs[k0, u] * rc - psn[k0, u] * rs
    _slot_values(k, tab, uidx, psn, pcs, val, dval, ddval)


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
) -> tuple[int, float, float, float, float, float, float]:
    """The reference of ``arm`` at ``t`` (time slot ``k``): ``(ptr, qr1, qr2, qr1', ...)``.

    ``q_md(t)`` for the master, the channel's for the slave; before the first sample arrives
    the slave holds the first sample with zero derivatives. ``ptr`` is the history pointer.
    """
    if arm == 0:
        return ptr, val[k, 0], val[k, 1], dval[k, 0], dval[k, 1], ddval[k, 0], ddval[k, 1]
    T = slot_T[k, 0]
    dT = slot_T[k, 1]
    ddT = slot_T[k, 2]
    if ref_source == REF_MASTER:
        return delayed_reference2(T, dT, ddT, t, arrived, ht, hq, hdq, hddq, hcount, ptr)
    # REF_DESIRED: the desired trajectory, delayed, with the same hold and chain rule
    if not arrived:
        return ptr, _cos4(tab, 0, 0.0)[0], _cos4(tab, 1, 0.0)[0], 0.0, 0.0, 0.0, 0.0
    tau = max(t - T, 0.0)
    g = 1.0 - dT
    y1, yd1, ydd1 = _cos4(tab, 0, tau)
    y2, yd2, ydd2 = _cos4(tab, 1, tau)
    return ptr, y1, y2, g * yd1, g * yd2, g * g * ydd1 - ddT * yd1, g * g * ydd2 - ddT * yd2


# --- one arm ---------------------------------------------------------------------------------
# An arm's state row is Y[a] = [q1, q2, q1', q2', xc0, xc1, xc2] and its stages K[a, st] the
# derivatives of the same entries. Everything per evaluation is scalar: two joints, no loops
# over joints, no workspaces, nothing for the compiler to keep in memory.


@njit(cache=True, _nrt=False, inline="always")
def _stage_q(
    st: int, hs: float, rk_a: np.ndarray, Ya: np.ndarray, Ka: np.ndarray
) -> tuple[float, float, float, float]:
    """``(q1, q2, q1', q2')`` of Runge-Kutta stage ``st``: ``Ya + hs sum_jj rk_a[st, jj] Ka[jj]``.

    Summed over ``jj`` in order; stage 0 is ``Ya`` itself. Zero coefficients (RK4 has three)
    are skipped: adding ``0 * K`` changes nothing but lengthens the chain of additions.
    """
    y0 = Ya[0]
    y1 = Ya[1]
    y2 = Ya[2]
    y3 = Ya[3]
    for jj in range(st):
        if rk_a[st, jj] == 0.0:
            continue
        w = hs * rk_a[st, jj]
        y0 += w * Ka[jj, 0]
        y1 += w * Ka[jj, 1]
        y2 += w * Ka[jj, 2]
        y3 += w * Ka[jj, 3]
    return y0, y1, y2, y3


@njit(cache=True, _nrt=False, inline="always")
def _stage_xc(
    st: int, hs: float, rk_a: np.ndarray, Ya: np.ndarray, Ka: np.ndarray
) -> tuple[float, float, float]:
    """The controller state of stage ``st`` (continuous mode), as :func:`_stage_q`."""
    x0 = Ya[4]
    x1 = Ya[5]
    x2 = Ya[6]
    for jj in range(st):
        if rk_a[st, jj] == 0.0:
            continue
        w = hs * rk_a[st, jj]
        x0 += w * Ka[jj, 4]
        x1 += w * Ka[jj, 5]
        x2 += w * Ka[jj, 6]
    return x0, x1, x2


@njit(cache=True, _nrt=False, inline="always")
def _advance(hs: float, rk_b: np.ndarray, Ya: np.ndarray, Ka: np.ndarray, D: int) -> None:
    """Complete a step: ``Ya[d] += hs sum_st rk_b[st] Ka[st, d]`` for ``d < D``."""
    for d in range(D):
        acc = 0.0
        for st in range(rk_b.shape[0]):
            acc += rk_b[st] * Ka[st, d]
        Ya[d] += hs * acc


@njit(cache=True, _nrt=False, inline="always")
def _push_history(
    c: int,
    t: float,
    Y: np.ndarray,
    K: np.ndarray,
    am1: float,
    am2: float,
    ht: np.ndarray,
    hq: np.ndarray,
    hdq: np.ndarray,
    hddq: np.ndarray,
) -> None:
    """Store the master's sample as history row ``c``: ``(t, q, q')``, ``q''(t+)`` (stage 1 of
    the next step) into ``hddq[0, c]`` and ``q''(t-) = (am1, am2)`` into ``hddq[1, c]``."""
    ht[c] = t
    hq[c, 0] = Y[0, 0]
    hq[c, 1] = Y[0, 1]
    hdq[c, 0] = Y[0, 2]
    hdq[c, 1] = Y[0, 3]
    hddq[0, c, 0] = K[0, 0, 2]
    hddq[0, c, 1] = K[0, 0, 3]
    hddq[1, c, 0] = am1
    hddq[1, c, 1] = am2


@njit(cache=True, _nrt=False, inline="always")
def _log_row(
    a: int,
    r: int,
    t: float,
    T: float,
    pay: float,
    Ya: np.ndarray,
    ref: tuple,
    ua: np.ndarray,
    sa: np.ndarray,
    scale1: float,
    scale2: float,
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
    log_all: bool,
) -> None:
    """Write arm ``a``'s log row ``r`` (and, for the master, the time ``t`` and delay ``T``).

    ``ref`` is ``(qr1, qr2, qr1', qr2')``. Without ``log_all`` only what the compiled metrics
    read (``t, q, qr, u, xc``) is written.
    """
    if a == 0:
        log_t[r] = t
    log_q[a, r, 0] = Ya[0]
    log_q[a, r, 1] = Ya[1]
    log_qr[a, r, 0] = ref[0]
    log_qr[a, r, 1] = ref[1]
    log_u[a, r, 0] = ua[0]
    log_u[a, r, 1] = ua[1]
    log_xc[a, r, 0] = Ya[4]
    log_xc[a, r, 1] = Ya[5]
    log_xc[a, r, 2] = Ya[6]
    if log_all:
        if a == 0:
            log_T[r] = T
        log_dq[a, r, 0] = Ya[2]
        log_dq[a, r, 1] = Ya[3]
        log_dqr[a, r, 0] = ref[2]
        log_dqr[a, r, 1] = ref[3]
        log_s[a, r, 0] = sa[0]
        log_s[a, r, 1] = sa[1]
        log_scale[a, r, 0] = scale1
        log_scale[a, r, 1] = scale2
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
    log_all: bool,
    dq_max: float,
    logs: tuple,
    history: tuple,
    table: tuple,
    slots: tuple,
    state: tuple,
) -> tuple[int, int, float, int]:
    """The stepping loop of :func:`run_kernel`, on the workspaces it allocated.

    ``logs`` and ``history`` are run_kernel's output and history arrays, ``table`` the output
    of :func:`_sine_table`, ``slots`` the time slots (:func:`_fill_slot`) and ``state`` the
    arms' states ``Y``, stages ``K``, held controls ``U, Sv, DXC``, last node's angles and
    their sines ``NT`` and node counts ``NC``. Returns what :func:`run_kernel` returns.
    """
    log_t, log_T, log_q, log_dq, log_qr, log_dqr, log_u, log_s, log_xc, log_scale, log_payload = (
        logs
    )
    ht, hq, hdq, hddq = history
    tab, uidx, uw, uphi = table
    slot_t, slot_T, val, dval, ddval, psn, pcs, dly, rot, drot, stime, sslot = slots
    Y, K, U, Sv, DXC, NT, NC = state
    n = 2
    S = rk_b.shape[0]
    NM = 2
    D = 2 * n + NX if continuous else 2 * n  # the entries a step advances
    Tc = h * n_sub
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
    seg_first = True  # the segment starts its step (no kink before it in the step)
    ka = 1  # the slot of ta (the node t = 0 goes into slot 0)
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
        # time slots: slots 0 and 1 hold ta and tb, in turns (ka is ta's: the previous step's
        # tb), slots from 2 the other stage times, each once. tb is evaluated directly
        # (libm); in a step not split by a kink the stages inside it are rotated from ta.
        kb = 1 - ka
        _fill_slot(
            kb, tb, delay_kind, delay_p, tab, uidx, uw, uphi, slot_t, slot_T, val, dval, ddval,
            psn, pcs, dly,
        )  # fmt: skip
        stime[S] = tb
        sslot[S] = kb
        ns = 2
        whole = seg_first and last  # a whole step [i h, (i + 1) h]
        for st in range(1 if i >= 0 else S, S):
            ts = ta + rk_c[st] * hs
            if ts == slot_t[ka]:
                k = ka
            elif ts == tb:
                k = kb
            else:
                k = 2
                while k < ns and slot_t[k] != ts:
                    k += 1
                if k == ns:
                    if whole:
                        _fill_slot_rotated(
                            k, ka, st, ts, delay_kind, delay_p, tab, uidx, rot, drot, slot_t,
                            slot_T, val, dval, ddval, psn, pcs, dly,
                        )  # fmt: skip
                    else:
                        _fill_slot(
                            k, ts, delay_kind, delay_p, tab, uidx, uw, uphi, slot_t, slot_T, val,
                            dval, ddval, psn, pcs, dly,
                        )  # fmt: skip
                    ns += 1
            stime[st] = ts
            sslot[st] = k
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
            arrived_a = a == 0 or _arrived(slot_t, slot_T, ka)
            rk = -1  # slot of the reference now in ref (-1: none yet)
            r_arrived = False  # ... and whether it was computed as arrived
            ref = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # qr1, qr2, qr1', qr2', qr1'', qr2''
            pay = pay_a
            scale1 = 1.0
            scale2 = 1.0
            uo1 = 0.0  # the control held before the node's update
            uo2 = 0.0
            am1 = 0.0  # the master's q''(tb-)
            am2 = 0.0
            # evaluations st = 1..S-1: stages 2..S of the step (stage 1 was evaluated at the
            # node ta); st = S: the node tb, whose evaluation is the first stage of the next
            # step, with the control update at a control instant. t = 0 has only the node.
            for st in range(1 if i >= 0 else S, S + 1):
                if st == S and i >= 0:  # complete the step
                    _advance(hs, rk_b, Ya, Ka, D)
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
                q1, q2, dq1, dq2 = _stage_q(kst, hs, rk_a, Ya, Ka)
                if st < S:
                    k = sslot[st]
                    arrived = arrived_a
                    control = continuous
                else:
                    k = kb
                    pay = _payload(payload_ev, a, tb)
                    arrived = a == 0 or _arrived(slot_t, slot_T, kb)
                    control = continuous or at_control
                if k != rk or arrived != r_arrived:
                    res = _reference(
                        a, stime[st], k, arrived, ref_source, tab, slot_T, val, dval, ddval, ht,
                        hq, hdq, hddq, hcount, hptr,
                    )  # fmt: skip
                    hptr = res[0]
                    ref = (res[1], res[2], res[3], res[4], res[5], res[6])
                    rk = k
                    r_arrived = arrived
                # trigonometric functions, shared by the nominal model and the plant: from
                # libm at the node, from the node's values at the stages of the step after it
                if kst == 0:
                    # the node: libm every NODE_ANCHOR-th node, else rotated from the last
                    # node (as a stage is), so rotation errors never build up over more
                    # than NODE_ANCHOR nodes
                    if NC[a] % NODE_ANCHOR == 0:
                        c1, s1, c2, s2 = trig2(model_kind, q1, q2)
                    else:
                        c1, s1, c2, s2 = trig2_near(
                            model_kind, q1, q2, NT[a, 0], NT[a, 1], NT[a, 2], NT[a, 3],
                            NT[a, 4], NT[a, 5],
                        )  # fmt: skip
                    NC[a] += 1
                    NT[a, 0] = q1
                    NT[a, 1] = q2
                    NT[a, 2] = c1
                    NT[a, 3] = s1
                    NT[a, 4] = c2
                    NT[a, 5] = s2
                else:
                    c1, s1, c2, s2 = trig2_near(
                        model_kind, q1, q2, NT[a, 0], NT[a, 1], NT[a, 2], NT[a, 3], NT[a, 4],
                        NT[a, 5],
                    )  # fmt: skip
                if st == S:
                    uo1 = ua[0]
                    uo2 = ua[1]
                if control:
                    if continuous:
                        x0, x1, x2 = _stage_xc(kst, hs, rk_a, Ya, Ka)
                    else:
                        x0, x1, x2 = Ya[4], Ya[5], Ya[6]
                    M11, M12, M22, C1, C2, G1, G2 = terms2(
                        model_kind, mp, 1.0, 1.0, 0.0, c1, s1, c2, s2, dq1, dq2
                    )
                    ua[0], ua[1], sa[0], sa[1], dxca[0], dxca[1], dxca[2] = control_law2(
                        ck, cp, x0, x1, x2, q1, q2, dq1, dq2, ref[0] - q1, ref[1] - q2,
                        ref[2] - dq1, ref[3] - dq2, ref[4], ref[5], M11, M12, M22, C1, C2, G1,
                        G2,
                    )  # fmt: skip
                # the plant: the true model, perturbed, with the disturbance and payload
                scale1 = 1.0 + val[k, mrow]
                scale2 = 1.0 + val[k, mrow + 1]
                M11, M12, M22, C1, C2, G1, G2 = terms2(
                    model_kind, mp, scale1, scale2, pay, c1, s1, c2, s2, dq1, dq2
                )
                acc1, acc2 = solve2(
                    M11,
                    M12,
                    M22,
                    ua[0] + val[k, drow] - C1 - G1,
                    ua[1] + val[k, drow + 1] - C2 - G2,
                )
                if a == 0 and st == S:
                    # the master's left limit q''(tb-) for the channel: where the control
                    # (zoh) or the payload jumped at tb, the node's acceleration under what
                    # held over [ta, tb]; elsewhere the acceleration is continuous
                    am1 = acc1
                    am2 = acc2
                    jump_u = at_control and not continuous
                    if i >= 0 and (jump_u or pay != pay_a):
                        if pay != pay_a:
                            M11, M12, M22, C1, C2, G1, G2 = terms2(
                                model_kind, mp, scale1, scale2, pay_a, c1, s1, c2, s2, dq1, dq2
                            )
                        ul1 = uo1 if jump_u else ua[0]
                        ul2 = uo2 if jump_u else ua[1]
                        am1, am2 = solve2(
                            M11,
                            M12,
                            M22,
                            ul1 + val[k, drow] - C1 - G1,
                            ul2 + val[k, drow + 1] - C2 - G2,
                        )
                Ks = Ka[kst]
                Ks[0] = dq1
                Ks[1] = dq2
                Ks[2] = acc1
                Ks[3] = acc2
                if continuous:
                    Ks[4] = dxca[0]
                    Ks[5] = dxca[1]
                    Ks[6] = dxca[2]
            if status != OK:
                break
            # node tb: logging, Euler update of xc at a control instant (zoh), history
            if do_log:
                _log_row(
                    a, r, jrow * Tc, slot_T[kb, 0], pay, Ya, ref, ua, sa, scale1, scale2, log_t,
                    log_T, log_q, log_dq, log_qr, log_dqr, log_u, log_s, log_xc, log_scale,
                    log_payload, log_all,
                )  # fmt: skip
                if a == 1:
                    n_logged = r + 1
            if at_control and not continuous:
                for c in range(NX):
                    Ya[2 * n + c] += Tc * dxca[c]
                project_state(ck, cp, Ya[2 * n :])
            if a == 0:
                _push_history(hcount, tb, Y, K, am1, am2, ht, hq, hdq, hddq)
                hcount += 1
        if status != OK:
            break
        ka = kb  # tb is the next ta
        ta = tb
        seg_first = last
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
    log_all: bool,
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
        Master's desired trajectory coefficients, ``c0 + c1 cos(c2 t + c3)`` (cosine form).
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
    log_all : bool
        Log every signal; if false only ``log_t, log_q, log_qr, log_u, log_xc`` are written
        (what :func:`teleopsim.sim._metrics.run_metrics` reads).
    dq_max : float
        Divergence bound on any joint speed (rad/s).
    log_* : ndarray
        Outputs, first axis arm (except ``log_t``, ``log_T``), then sample.
    ht, hq, hdq, hddq : ndarray
        Workspace for the channel history, at least ``nh = n_ctrl * n_sub + len(splits) + 1``
        rows: shapes (nh,), (nh, n), (nh, n) and (2, nh, n), the last holding both one-sided
        accelerations ``q''(t_k+)``, ``q''(t_k-)`` of each sample.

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
    if n != 2 or mass_pert.shape[1] != 2:
        raise ValueError("the compiled loop simulates two-joint arms with two masses")
    # every workspace of the loop is allocated here, so that the loop itself allocates nothing
    tab, uidx, uw, uphi = _sine_table(traj, mass_pert, dist)
    NS = S + 2  # slots: ta and tb (in turns), then the other stage times
    NU = uw.shape[0]
    # rotations of each phase and of the delay by each stage's c h (_fill_slot_rotated)
    rot = np.zeros((S, NU, 2))
    drot = np.zeros((S, 2))
    for st in range(S):
        ch = rk_c[st] * h
        for u in range(NU):
            rot[st, u, 0] = np.cos(uw[u] * ch)
            rot[st, u, 1] = np.sin(uw[u] * ch)
        if delay_kind == EXPONENTIAL:
            drot[st, 0] = np.exp(-delay_p[2] * ch)
        elif delay_kind == SINUSOID:
            drot[st, 0] = np.cos(delay_p[2] * ch)
            drot[st, 1] = np.sin(delay_p[2] * ch)
    slots = (
        np.full(NS, np.nan),  # slot_t: the time of each slot
        np.zeros((NS, 3)),  # slot_T: T, T', T''
        np.zeros((NS, tab.shape[0])),  # val: sine table rows
        np.zeros((NS, n)),  # dval: trajectory derivatives
        np.zeros((NS, n)),  # ddval
        np.zeros((NS, NU)),  # psn: sine of each distinct phase
        np.zeros((NS, NU)),  # pcs: its cosine
        np.zeros((NS, 2)),  # dly: the delay's exp(-p2 t), or the sine and cosine of its phase
        rot,
        drot,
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
        np.zeros((2, 6)),  # NT: its q and cos, sin of q at the last node
        np.zeros(2, dtype=np.int64),  # NC: its nodes so far
    )
    logs = (
        log_t, log_T, log_q, log_dq, log_qr, log_dqr, log_u, log_s, log_xc, log_scale,
        log_payload,
    )  # fmt: skip
    return _loop(
        model_kind, model_p, payload_ev, ctrl_kind, ctrl_p, ctrl_x0, delay_kind, delay_p,
        ref_source, q0, dq0, h, n_sub, n_ctrl, continuous, rk_a, rk_b, rk_c, splits, log_every,
        log_all, dq_max, logs, (ht, hq, hdq, hddq), (tab, uidx, uw, uphi), slots, state,
    )  # fmt: skip
