"""Time the compiled simulation loop per integrator step, and the cold compile.

Usage::

    python benchmarks/profile_kernel.py              # ns/step table (warm, min of repeats)
    python benchmarks/profile_kernel.py --compile    # also the cold compile time
    python benchmarks/profile_kernel.py --repeat 9 --t-end 5

The loop time is ``SimulationResult.wall_time`` (the compiled call only, logging included,
packing and unpacking excluded) divided by the number of integrator steps. Each scenario is run
once first so that compilation is excluded; the minimum over the repeats is reported because
other processes make timings noisy. The cold compile time is measured in a subprocess with an
empty ``NUMBA_CACHE_DIR`` (first ``simulate`` call, minus the same call once compiled).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

CASES = (
    ("paper-anftsmc-v1", 1e-3),
    ("paper-nftsmc-v1", 1e-3),
    ("paper-anftsmc-v1", 1e-4),
    ("paper-nftsmc-v1", 1e-4),
)


def _overrides(period: float, t_end: float, mode: str) -> dict[str, object]:
    return {
        "simulation.control_period": period,
        "simulation.t_end": t_end,
        "simulation.controller_mode": mode,
    }


def time_per_step(scenario_id: str, period: float, t_end: float, mode: str, repeat: int) -> float:
    """Minimum over ``repeat`` runs of the loop's wall time per integrator step (ns)."""
    import teleopsim

    sc = teleopsim.load_scenario(scenario_id, _overrides(period, t_end, mode))
    n_steps = sc.simulation.n_control * sc.simulation.substeps
    teleopsim.simulate(sc)  # warm up: compile or load from the cache
    best = float("inf")
    for _ in range(repeat):
        best = min(best, teleopsim.simulate(sc).wall_time)
    return best / n_steps * 1e9


_COLD = """
import time
t0 = time.perf_counter()
import teleopsim
sc = teleopsim.load_scenario("paper-anftsmc-v1", {"simulation.t_end": 0.01})
t1 = time.perf_counter()
teleopsim.simulate(sc)
t2 = time.perf_counter()
teleopsim.simulate(sc)
t3 = time.perf_counter()
print((t2 - t1) - (t3 - t2), t1 - t0)
"""


def cold_compile_time() -> tuple[float, float]:
    """(compile seconds of the first simulate call, import seconds) with an empty cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run(
            [sys.executable, "-c", _COLD], env=env, capture_output=True, text=True, check=True
        )
    comp, imp = (float(x) for x in out.stdout.split()[-2:])
    return comp, imp


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--mode", default="zoh", choices=("zoh", "continuous"))
    ap.add_argument("--compile", action="store_true", help="also time a cold compile")
    args = ap.parse_args(argv)

    import numba

    print(f"numba {numba.__version__}, python {sys.version.split()[0]}, mode {args.mode}")
    print(f"{'scenario':<20}{'period (s)':>12}{'steps':>10}{'ns/step':>12}")
    for sid, period in CASES:
        t0 = time.perf_counter()
        ns = time_per_step(sid, period, args.t_end, args.mode, args.repeat)
        steps = round(args.t_end / period)
        print(f"{sid:<20}{period:>12g}{steps:>10d}{ns:>12.1f}   ({time.perf_counter() - t0:.1f} s)")
    if args.compile:
        comp, imp = cold_compile_time()
        print(f"cold compile (empty NUMBA_CACHE_DIR): {comp:.2f} s  (import {imp:.2f} s)")


if __name__ == "__main__":
    main()
