"""Throughput of ``paper-montecarlo-v1`` (runs per second) on each sweep executor.

    python benchmarks/bench_sweeps.py                    # 2 x 50 draws, 1 and 2 workers, Dask
    python benchmarks/bench_sweeps.py --draws 100 --workers 1,2,4 --no-dask

Each configuration runs the built-in Monte Carlo (both paper controllers, masses within
+-10 %, payload time in [2, 15] s, 20 s runs at 1 ms) with ``--draws`` draws per controller
into a fresh directory, end to end as ``teleopsim sweep`` does: executor start-up, every
run persisted to the journal with fsync, and the final Parquet table. The compiled kernels are
loaded (or compiled) once before timing. Timing lives here, never in the tests; results go to
``benchmarks/sweeps_results.json`` with the machine they were measured on.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def _machine() -> dict[str, Any]:
    """benchmarks/run.py's machine record, plus the load average during this run."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import machine

    return {**machine(), "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None}


def _one(spec: Any, executor: str, workers: int, scheduler: str | None) -> dict[str, Any]:
    from teleopsim.sweeps import run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        s = run_sweep(
            spec,
            Path(tmp) / "sweep",
            workers=workers,
            scheduler=scheduler,
            executor=executor,
            progress=False,
        )
    return {
        "executor": s.executor,
        "kind": executor,
        "workers": workers,
        "runs": s.ran,
        "failed": s.failed,
        "seconds": round(s.elapsed, 3),
        "runs_per_s": round(s.ran / s.elapsed, 3),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--draws", type=int, default=50, help="draws per controller (default 50)")
    p.add_argument("--workers", default="1,2", help="worker counts (default 1,2)")
    p.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster")
    p.add_argument("--no-batch", action="store_true", help="skip the in-process batch")
    p.add_argument(
        "--out", default=str(Path(__file__).with_name("sweeps_results.json")), help="JSON file"
    )
    args = p.parse_args(argv)

    from teleopsim.sweeps import load_sweep
    from teleopsim.sweeps._worker import warm_up

    t0 = time.perf_counter()
    warm_up()
    print(f"kernels ready in {time.perf_counter() - t0:.1f} s", flush=True)
    spec = load_sweep("paper-montecarlo-v1", runs=args.draws)
    counts = [int(w) for w in args.workers.split(",")]
    rows = []
    configs: list[tuple[str, int, str | None]] = []
    for w in counts:
        configs.append(("pool" if w > 1 else "auto", w, None))
        if w > 1 and not args.no_batch:
            configs.append(("batch", w, None))
    if not args.no_dask:
        configs.extend(("dask", w, "local") for w in counts if w > 1)
    for kind, w, sched in configs:
        row = _one(spec, kind, w, sched)
        rows.append(row)
        print(
            f"{row['executor']:40s} {row['runs']:5d} runs in {row['seconds']:7.2f} s: "
            f"{row['runs_per_s']:6.2f} runs/s",
            flush=True,
        )
    doc = {
        "benchmark": "paper-montecarlo-v1",
        "draws_per_controller": args.draws,
        "run": "20 s horizon, 1 ms control period, RK4, zoh (the paper scenarios as shipped)",
        "measured": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": _machine(),
        "results": rows,
    }
    Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
