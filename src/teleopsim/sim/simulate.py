"""Run a scenario: pack it into arrays, call the compiled loop, unpack a result."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from teleopsim._cache import announce_compile
from teleopsim.controllers import _kernels as ck
from teleopsim.sim import _kernel
from teleopsim.sim.integrators import get_integrator
from teleopsim.sim.result import SimulationResult
from teleopsim.sim.scenario import Scenario

__all__ = ["kink_times", "pack", "simulate"]

ARMS = ("master", "slave")


def kink_times(scenario: Scenario) -> np.ndarray:
    """Times inside ``(0, t_end)`` where some input of the loop has a kink (SPEC 4).

    The first arrival of the master's first sample at the slave, payload steps (and, for a
    master payload, the arrival of that instant at the slave), and the knots of a
    piecewise-linear delay. The integrator splits its step at each.
    """
    t_end = scenario.simulation.t_end
    delay = scenario.channel.delay
    times = [delay.arrival_time(0.0)]
    for p in scenario.payload:
        times.append(p.time)
        if p.arm == "master":
            times.append(delay.arrival_time(p.time))
    times.extend(delay.kinks())
    arr = np.unique(np.asarray([t for t in times if 0.0 < t < t_end], dtype=float))
    return arr


def pack(scenario: Scenario) -> dict[str, Any]:
    """The scenario as the keyword arguments of :func:`teleopsim.sim._kernel.run_kernel`.

    Output buffers are not included; see :func:`simulate`.
    """
    sim = scenario.simulation
    arms = (scenario.master, scenario.slave)
    n = scenario.n_joints
    table = get_integrator(sim.integrator)
    nm = len(arms[0].model.mass_names)
    events = np.array(
        [[p.arm_index, p.mass, p.time] for p in scenario.payload], dtype=float
    ).reshape(-1, 3)
    return {
        "model_kind": int(arms[0].model.kernel_id),
        "model_p": np.stack([a.model.kernel_params() for a in arms]),
        "mass_pert": np.stack([a.uncertainty.coefficients(nm, k) for k, a in enumerate(arms)]),
        "dist": np.stack([a.disturbance.coefficients(n) for a in arms]),
        "payload_ev": events,
        "ctrl_kind": np.array([a.controller.kernel_id for a in arms], dtype=np.int64),
        "ctrl_p": np.stack([a.controller.kernel_params() for a in arms]),
        "ctrl_x0": np.stack([a.controller.initial_state() for a in arms]),
        "traj": scenario.trajectory.coefficients(n),
        "delay_kind": int(scenario.channel.delay.kernel_id),
        "delay_p": scenario.channel.delay.kernel_params().astype(float),
        "ref_source": _kernel.REF_MASTER
        if scenario.channel.reference == "master"
        else _kernel.REF_DESIRED,
        "q0": np.array([a.q0 for a in arms], dtype=float),
        "dq0": np.array([a.dq0 for a in arms], dtype=float),
        "h": sim.step,
        "n_sub": int(sim.substeps),
        "n_ctrl": int(sim.n_control),
        "continuous": sim.controller_mode == "continuous",
        "rk_a": table.A,
        "rk_b": table.b,
        "rk_c": table.c,
        "splits": kink_times(scenario),
        "log_every": int(sim.log_every),
        "log_all": True,
        "dq_max": float(sim.max_joint_speed),
    }


def _zeros(shape: int | tuple[int, ...]) -> np.ndarray:
    """A zero-filled array whose memory is already written.

    ``np.zeros`` gets lazily mapped pages from the OS, so the first write to each page (a page
    fault that also clears it) would happen inside the compiled loop and be timed as logging;
    filling here takes that cost out of the loop.
    """
    a = np.empty(shape)
    a.fill(0.0)
    return a


def _buffers(args: dict[str, Any]) -> dict[str, np.ndarray]:
    n = args["q0"].shape[1]
    nl = args["n_ctrl"] // args["log_every"] + 1
    nm = args["mass_pert"].shape[1]
    nh = args["n_ctrl"] * args["n_sub"] + len(args["splits"]) + 1
    return {
        "log_t": _zeros(nl),
        "log_T": _zeros(nl),
        "log_q": _zeros((2, nl, n)),
        "log_dq": _zeros((2, nl, n)),
        "log_qr": _zeros((2, nl, n)),
        "log_dqr": _zeros((2, nl, n)),
        "log_u": _zeros((2, nl, n)),
        "log_s": _zeros((2, nl, n)),
        "log_xc": _zeros((2, nl, ck.NX)),
        "log_scale": _zeros((2, nl, nm)),
        "log_payload": _zeros((2, nl)),
        "ht": _zeros(nh),
        "hq": _zeros((nh, n)),
        "hdq": _zeros((nh, n)),
        "hddq": _zeros((2, nh, n)),  # q''(t_k+) and q''(t_k-) of each sample
    }


def simulate(scenario: Scenario, *, raise_on_failure: bool = False) -> SimulationResult:
    """Simulate ``scenario`` and return its logged signals, status and metrics.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (see :func:`teleopsim.load_scenario`).
    raise_on_failure : bool, optional
        Raise :class:`teleopsim.SimulationDiverged` instead of returning a failed result.

    Returns
    -------
    SimulationResult
        ``status`` is ``"ok"`` or ``"diverged"``; a diverged run keeps every sample logged
        before the failure and says in ``message`` when and why it stopped.

    Examples
    --------
    >>> from teleopsim import load_scenario, simulate
    >>> res = simulate(load_scenario("paper-anftsmc-v1", simulation__t_end=1.0))
    >>> res.status, res.t.shape
    ('ok', (1001,))
    """
    args = pack(scenario)
    bufs = _buffers(args)
    announce_compile(_kernel.run_kernel)
    t0 = time.perf_counter()
    status, n_logged, t_fail, fail_arm = _kernel.run_kernel(**args, **bufs)
    wall = time.perf_counter() - t0
    res = SimulationResult.from_buffers(
        scenario, bufs, int(status), int(n_logged), float(t_fail), int(fail_arm), wall
    )
    if raise_on_failure and res.status != "ok":
        from teleopsim.sim.result import SimulationDiverged

        raise SimulationDiverged(res.message, res)
    return res
