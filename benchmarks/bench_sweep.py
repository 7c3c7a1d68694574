"""Benchmark: a sweep on a local Dask cluster against a serial in-process loop of the same runs.

Run on demand (not part of the test suite)::

    python benchmarks/bench_sweep.py [--sweep paper-robustness] [--samples 20] [--workers 2]

Both executors run the same run ids into fresh results folders: the serial one
calls :func:`bipedctl.sweeps.runner.run_one` in this process, one run after the
other; the Dask one is ``bipedctl sweep`` (a LocalCluster of ``--workers``
processes, one thread each, started inside the timing). Reported: wall time and
throughput of both, their ratio (the speed-up), the per-run overhead beyond the
simulation loop (setup, metrics, the row: mean of ``run_s − simulate_s`` over the
runs, measured inside the workers), the cluster's own cost (wall time × workers
minus the summed ``run_s``, per run), and that both tables are equal.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bipedctl.sweeps import load_sweep
from bipedctl.sweeps.runner import execute, execute_serial
from bipedctl.sweeps.sweep_report import success_rates

TIMINGS = ("run_s", "simulate_s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", default="paper-robustness")
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    spec = load_sweep(args.sweep).with_samples(args.samples)
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        serial = execute_serial(spec, Path(folder) / "serial").table()
        serial_s = time.perf_counter() - started
        started = time.perf_counter()
        parallel = execute(spec, Path(folder) / "dask", workers=args.workers,
                           progress=False).table()  # fmt: skip
        parallel_s = time.perf_counter() - started
    runs = serial.num_rows
    columns = parallel.to_pydict()
    run_s = np.array(columns["run_s"])
    simulate_s = np.array([np.nan if v is None else v for v in columns["simulate_s"]])
    same = {k: v for k, v in serial.to_pydict().items() if k not in TIMINGS} == {
        k: v for k, v in columns.items() if k not in TIMINGS
    }
    print(f"{spec.name}: {runs} runs ({args.samples} draws × {len(spec.controllers)} laws)")
    print(f"  serial loop        {serial_s:8.1f} s   {runs / serial_s:6.2f} runs/s")
    print(
        f"  dask, {args.workers} workers    {parallel_s:8.1f} s   {runs / parallel_s:6.2f} runs/s"
    )
    print(f"  speed-up           {serial_s / parallel_s:8.2f} ×")
    print(f"  per run: mean run_s {1e3 * run_s.mean():.1f} ms, simulation loop"
          f" {1e3 * np.nanmean(simulate_s):.1f} ms, overhead beyond it"
          f" {1e3 * np.nanmean(run_s - simulate_s):.1f} ms")  # fmt: skip
    cluster_s = parallel_s * args.workers - run_s.sum()
    print(
        f"  cluster cost (start-up, scheduling, transfer): {cluster_s:.1f} worker·s in all,"
        f" {1e3 * cluster_s / runs:.1f} ms per run"
    )
    print(f"  tables equal (but timings): {same}")
    for row in success_rates(parallel, spec):
        rate = "—" if not row["runs"] else f"{100 * row['rate']:.1f} %"
        print(
            f"    {row['group']:36s} {row['success']:5d}/{row['runs']:<5d} {rate}"
            f" [{100 * row['low']:.1f}, {100 * row['high']:.1f}]"
        )


if __name__ == "__main__":
    main()
