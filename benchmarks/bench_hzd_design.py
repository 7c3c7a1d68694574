"""Benchmark: the HZD gait NLP with stacked constraints against the shipped separate ones.

Run on demand (not part of the test suite)::

    python benchmarks/bench_hzd_design.py [--robot five_link] [--iterations 2] [--rounds 3]
        [--baseline e066e43]

The baseline is ``bipedctl/hzd/design.py`` as it was at git revision ``--baseline``
(read with ``git show``, so run it from a git checkout): SLSQP got the 14 named
constraints as separate dicts, and SciPy's finite differences of each one moved x
column by column, past the one-x cache of the orbit, so every point of a gradient
was evaluated once per constraint (and the cost). The current code gives SLSQP one
equality and one inequality vector served, with the cost, from one evaluation per
point (:mod:`bipedctl.hzd.design`).

Both designs run in this process, interleaved over the rounds (a busy host slows
them alike), with the same robot, speed and SLSQP budget. Reported per run: wall
and CPU time, SLSQP iterations and the evaluations (zero-dynamics orbits computed);
then whether SLSQP's final x is bitwise equal and, when both designs succeed,
whether the gait files are byte for byte equal.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

import bipedctl as bc
from bipedctl.hzd import design as stacked
from bipedctl.hzd.zero_dynamics import ZeroDynamics

ROOT = Path(__file__).resolve().parents[1]
SPEEDS_MPS = {"rabbit": 0.6, "bolt": 0.3, "five_link": 0.5}


#: Modules the old design.py imports that have moved since e066e43.
MOVED_MODULES = {
    "bipedctl.coordinates": "bipedctl.model.coordinates",
    "bipedctl.hzd.gait": "bipedctl.hzd.hzd_gait",
    "bipedctl.robot": "bipedctl.model",
}


def baseline_module(revision: str, folder: Path) -> ModuleType:
    """``bipedctl/hzd/design.py`` at ``revision``, imported as module ``design_baseline``."""
    source = subprocess.run(["git", "show", f"{revision}:bipedctl/hzd/design.py"], cwd=ROOT,
                            check=True, capture_output=True, text=True).stdout  # fmt: skip
    for old, new in MOVED_MODULES.items():  # the revision's imports, in today's layout
        source = source.replace(f"from {old} import", f"from {new} import")
    path = folder / "design_baseline.py"
    path.write_text(source, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("design_baseline", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["design_baseline"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def design_once(module: Any, robot: bc.Robot, speed_mps: float,
                iterations: int) -> dict[str, Any]:  # fmt: skip
    """One design with ``module``'s design_gait: times, counts, SLSQP's x and the gait text."""
    results: list[Any] = []
    minimize = module.minimize

    def recording(*args: Any, **kwargs: Any) -> Any:
        results.append(minimize(*args, **kwargs))
        return results[-1]

    orbits = [0]
    orbit = ZeroDynamics.orbit

    def counting(self: ZeroDynamics, *args: Any, **kwargs: Any) -> Any:
        orbits[0] += 1
        return orbit(self, *args, **kwargs)

    module.minimize = recording
    ZeroDynamics.orbit = counting  # type: ignore[method-assign]
    settings = module.DesignSettings(speed_mps=speed_mps, max_iterations=iterations)
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        text = module.design_gait(robot, settings).to_toml()
    except module.GaitDesignFailed:
        text = None
    finally:
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        module.minimize = minimize
        ZeroDynamics.orbit = orbit  # type: ignore[method-assign]
    return {"wall_s": wall, "cpu_s": cpu, "iterations": int(results[-1].nit),
            "evaluations": orbits[0], "x": results[-1].x, "gait": text}  # fmt: skip


def main() -> None:
    """Interleave the baseline and the stacked design; print times, counts and equality."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="five_link", choices=sorted(SPEEDS_MPS))
    parser.add_argument("--iterations", type=int, default=2, help="SLSQP maxiter")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline", default="e066e43", help="git revision of the baseline")
    args = parser.parse_args()
    robot = bc.load_robot(args.robot)
    with tempfile.TemporaryDirectory() as folder:
        designs = {"separate": baseline_module(args.baseline, Path(folder)), "stacked": stacked}
        runs: dict[str, list[dict[str, Any]]] = {name: [] for name in designs}
        for round_ in range(args.rounds):
            order = list(designs) if round_ % 2 == 0 else list(designs)[::-1]
            for name in order:
                run = design_once(designs[name], robot, SPEEDS_MPS[args.robot], args.iterations)
                runs[name].append(run)
                print(f"  round {round_ + 1} {name:8s} {run['wall_s']:7.1f} s wall"
                      f" {run['cpu_s']:7.1f} s CPU, {run['iterations']} iterations,"
                      f" {run['evaluations']} evaluations", flush=True)  # fmt: skip
    print(f"{args.robot} at {SPEEDS_MPS[args.robot]} m/s, maxiter {args.iterations},"
          f" {args.rounds} rounds (baseline {args.baseline})")  # fmt: skip
    for name, done in runs.items():
        print(f"  {name:8s} median {statistics.median(r['wall_s'] for r in done):7.1f} s wall,"
              f" {statistics.median(r['cpu_s'] for r in done):7.1f} s CPU,"
              f" {done[0]['evaluations']} evaluations")  # fmt: skip
    pairs = list(zip(runs["separate"], runs["stacked"], strict=True))
    ratios = [a["wall_s"] / b["wall_s"] for a, b in pairs]
    first, second = pairs[0]
    print(f"  speed-up (wall, per round): min {min(ratios):.1f} ×, median"
          f" {statistics.median(ratios):.1f} ×; evaluations"
          f" {first['evaluations'] / second['evaluations']:.1f} ×")  # fmt: skip
    print(f"  SLSQP's x bitwise equal: {first['x'].tobytes() == second['x'].tobytes()}"
          f" (max |Δx| {np.abs(first['x'] - second['x']).max():.3g})")  # fmt: skip
    if first["gait"] is not None and second["gait"] is not None:
        print(f"  gait files byte for byte equal: {first['gait'] == second['gait']}")


if __name__ == "__main__":
    main()
