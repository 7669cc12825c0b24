"""Per-evaluation cost of the Panda's forward dynamics: teleopsim's kernels against Pinocchio.

A standalone script (``python benchmarks/bench_rigid_body.py``), not part of ``make bench`` yet.
teleopsim's ABA and CRBA + Cholesky are timed inside one compiled loop of many evaluations
(as the simulation loop will call them; compilation excluded), Pinocchio's ``pin.aba`` from
Python. Each figure is the minimum over many short timed calls (200 evaluations, about 0.3 ms),
interleaved between the variants: on a shared machine a short call often runs undisturbed, so
the minimum is close to the unloaded cost, and interleaving exposes every variant to the same
load. The states vary from one evaluation to the next so that nothing is hoisted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from teleopsim.models import _rigid_kernels as rk
from teleopsim.models.rigid_body import ROBOTS, load_robot, robot_urdf_path


@njit(cache=True, _nrt=False)
def _loop_aba(ji, jf, inert, grav, Q, DQ, TAU, ddq, ws, wm) -> float:
    s = 0.0
    for k in range(Q.shape[0]):
        rk.aba(ji, jf, inert, grav, Q[k], DQ[k], TAU[k], ddq, ws, wm)
        s += ddq[0]
    return s


@njit(cache=True, _nrt=False)
def _loop_crba(ji, jf, inert, grav, Q, DQ, TAU, ddq, M, ws, wm) -> float:
    s = 0.0
    for k in range(Q.shape[0]):
        rk.forward_dynamics_crba(ji, jf, inert, grav, Q[k], DQ[k], TAU[k], ddq, M, ws, wm)
        s += ddq[0]
    return s


@njit(cache=True, _nrt=False)
def _loop_rnea(ji, jf, inert, grav, Q, DQ, TAU, tau, ws, wm) -> float:
    s = 0.0
    for k in range(Q.shape[0]):
        rk.rnea(ji, jf, inert, grav, Q[k], DQ[k], TAU[k], tau, ws, wm)
        s += tau[0]
    return s


@njit(cache=True, _nrt=False)
def _loop_kin(ji, jf, Q, ws) -> float:
    s = 0.0
    for k in range(Q.shape[0]):
        rk.kinematics(ji, jf, Q[k], ws)
        s += ws[0, 0]
    return s


@njit(cache=True, _nrt=False)
def _loop_kin_trig(ji, jf, Q, ws) -> float:
    s = 0.0
    for k in range(Q.shape[0]):
        rk.kinematics_from_trig(ji, jf, Q[k], ws)
        s += ws[0, 0]
    return s


@njit(cache=True, _nrt=False)
def _loop_aba_passes(ji, inert, grav, DQ, TAU, ddq, ws, wm) -> float:
    s = 0.0
    for k in range(DQ.shape[0]):
        rk.aba_after_kinematics(ji, inert, grav, DQ[k], TAU[k], ddq, ws, wm)
        s += ddq[0]
    return s


def _best(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    """Run the comparison and print a table (us per evaluation, minimum of repeats)."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--evals", type=int, default=200, help="evaluations per timed call")
    ap.add_argument("--repeats", type=int, default=1000, help="timed calls; the minimum is kept")
    ap.add_argument("--robot", default="panda", choices=sorted(ROBOTS))
    args = ap.parse_args()

    import pinocchio as pin

    arm = load_robot(args.robot)
    n, N = arm.n_joints, args.evals
    ji, jf, inert, grav = arm.kernel_arrays()
    ws, wm = rk.workspaces(n)
    rng = np.random.default_rng(0)
    Q, DQ, TAU = (rng.uniform(-1.0, 1.0, (N, n)) for _ in range(3))
    ddq, M = np.empty(n), np.empty((n, n))
    # compile (excluded from the timings)
    _loop_aba(ji, jf, inert, grav, Q[:2], DQ[:2], TAU[:2], ddq, ws, wm)
    _loop_crba(ji, jf, inert, grav, Q[:2], DQ[:2], TAU[:2], ddq, M, ws, wm)
    _loop_rnea(ji, jf, inert, grav, Q[:2], DQ[:2], TAU[:2], ddq, ws, wm)
    _loop_kin(ji, jf, Q[:2], ws)
    _loop_kin_trig(ji, jf, Q[:2], ws)
    _loop_aba_passes(ji, inert, grav, DQ[:2], TAU[:2], ddq, ws, wm)

    model = pin.buildModelFromUrdf(str(robot_urdf_path(args.robot)))
    locked = ROBOTS[args.robot].locked
    if locked:
        ids = [model.getJointId(j) for j in locked]
        q_ref = pin.neutral(model)
        model = pin.buildReducedModel(model, ids, q_ref)
    data = model.createData()
    Np = min(N, 200)

    def pin_aba() -> None:
        for k in range(Np):
            pin.aba(model, data, Q[k], DQ[k], TAU[k])

    calls = {
        "teleopsim ABA, compiled loop": (
            lambda: _loop_aba(ji, jf, inert, grav, Q, DQ, TAU, ddq, ws, wm),
            N,
        ),
        "teleopsim CRBA + Cholesky, compiled loop": (
            lambda: _loop_crba(ji, jf, inert, grav, Q, DQ, TAU, ddq, M, ws, wm),
            N,
        ),
        "teleopsim RNEA (inverse dynamics), compiled loop": (
            lambda: _loop_rnea(ji, jf, inert, grav, Q, DQ, TAU, ddq, ws, wm),
            N,
        ),
        "forward kinematics alone": (lambda: _loop_kin(ji, jf, Q, ws), N),
        "forward kinematics, sin/cos given": (lambda: _loop_kin_trig(ji, jf, Q, ws), N),
        "ABA passes alone (kinematics shared)": (
            lambda: _loop_aba_passes(ji, inert, grav, DQ, TAU, ddq, ws, wm),
            N,
        ),
        "Pinocchio pin.aba from Python": (pin_aba, Np),
    }
    best = dict.fromkeys(calls, np.inf)
    for _ in range(args.repeats):
        for key, (fn, _count) in calls.items():
            best[key] = min(best[key], _best(fn, 1))
    rows = [(key, best[key] / calls[key][1]) for key in calls]
    print(f"{args.robot} ({n} joints) forward dynamics, us per evaluation (min of {args.repeats})")
    for name, t in rows:
        print(f"  {name:<50s} {t * 1e6:7.3f}")
    print("  target (issue 10): <= 1.0 us; anchors: Pinocchio Python 4.5, C++ 2.3, Numba ABA 2.7")


if __name__ == "__main__":
    main()
