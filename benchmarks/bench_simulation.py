"""Benchmark: real-time factor of the shipped scenarios and the cost of one control step.

Run on demand (not part of the test suite)::

    python benchmarks/bench_simulation.py [--repeat 5]
        [--cases paper:ideal,paper-walk:ideal,paper-walk:frictional,paper-walk-physical]

A case is a shipped scenario, optionally moved to a plant (``:ideal`` or
``:frictional``, ``Scenario.on_plant``). Real-time factor = simulated time / wall
time of ``Simulator.run()`` (setup, i.e. loading the robot, planning and checking
the gait, is reported separately); the ratios at the end compare RTFs measured
side by side in this run. The split per control step times the stages of the
closed loop (the plant step, the law, the actuation, the log) with
``time.perf_counter`` wrappers around the loop's public stage methods in a
separate instrumented run; "other" is the rest of the loop (sensing, observation,
guards at samples, events).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

import bipedctl as bc
from bipedctl.hybrid.stages import Log


def _timed(function: Callable[..., Any], totals: dict[str, float], key: str) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - start

    return wrapper


def instrumented_split(scenario: bc.Scenario) -> tuple[dict[str, float], int]:
    """Seconds per stage of one run, timed by wrapping the stages' public methods.

    The plant step (the contact model, guard localisation included), the law, the
    actuation (torque maps, feasibility layer, saturation) and the log; the rest of
    the loop (sensing, observation, guards at samples, events) is "other". The
    plant and the log are built anew at every run (and a payload replaces the
    plant), so their classes' methods are wrapped for the run's duration.
    """
    totals = {"plant": 0.0, "law": 0.0, "actuation": 0.0, "log": 0.0, "loop": 0.0}
    simulator = bc.Simulator(scenario)
    loop = simulator.loop
    loop.law.command = _timed(loop.law.command, totals, "law")  # type: ignore[method-assign]
    loop.actuation.actuate = _timed(  # type: ignore[method-assign]
        loop.actuation.actuate, totals, "actuation"
    )
    wrapped = [(type(loop.plant), "step", "plant"), (Log, "record", "log")]
    originals = [getattr(cls, name) for cls, name, _ in wrapped]
    try:
        for (cls, name, key), original in zip(wrapped, originals, strict=True):
            setattr(cls, name, _timed(original, totals, key))
        start = time.perf_counter()
        traj = simulator.run()
        totals["loop"] = time.perf_counter() - start
    finally:
        for (cls, name, _), original in zip(wrapped, originals, strict=True):
            setattr(cls, name, original)
    return totals, len(traj)


def main() -> None:
    """Print the real-time factors and the per-step split as a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument(
        "--cases", default="paper:ideal,paper-walk:ideal,paper-walk:frictional,paper-walk-physical"
    )
    args = parser.parse_args()
    print(f"{'scenario':24s} {'sim [s]':>8s} {'setup [ms]':>10s} {'run [ms]':>9s} "
          f"{'RTF':>6s} {'RTF+setup':>9s} {'median RTF':>10s} {'µs/sample':>9s}")  # fmt: skip
    splits, factors = {}, {}
    for name in args.cases.split(","):
        scenario_name, _, plant = name.partition(":")
        scenario = bc.load_scenario(scenario_name)
        if plant:
            scenario = scenario.on_plant(plant)  # type: ignore[arg-type]
        setups, runs, sim_time = [], [], 0.0
        for _ in range(args.repeat):
            start = time.perf_counter()
            simulator = bc.Simulator(scenario)
            setups.append(time.perf_counter() - start)
            start = time.perf_counter()
            traj = simulator.run()
            runs.append(time.perf_counter() - start)
            sim_time = traj.result.sim_time_s
        setup, run = min(setups), min(runs)
        factors[name] = sim_time / run
        print(f"{name:24s} {sim_time:8.3f} {setup * 1e3:10.1f} {run * 1e3:9.1f} "
              f"{sim_time / run:6.1f} {sim_time / (run + setup):9.1f} "
              f"{sim_time / statistics.median(runs):10.1f} {run / len(traj) * 1e6:9.1f}"
              f"  ({traj.outcome})")  # fmt: skip
        splits[name] = instrumented_split(scenario)
    print()
    print(f"{'per control step [µs]':24s} {'plant':>11s} {'law':>10s} "
          f"{'actuation':>11s} {'log':>8s} {'other':>6s} {'total':>6s}")  # fmt: skip
    for name, (totals, samples) in splits.items():
        parts = ("plant", "law", "actuation", "log")
        other = totals["loop"] - sum(totals[part] for part in parts)
        cells = [*(totals[part] for part in parts), other, totals["loop"]]
        print(
            f"{name:24s} "
            + " ".join(
                f"{1e6 * c / samples:>{w}.1f}"
                for c, w in zip(cells, (11, 10, 11, 8, 6, 6), strict=True)
            )
        )
    print()
    reference = factors.get("paper-walk:ideal")
    for name, factor in factors.items():
        if reference and name != "paper-walk:ideal" and name.startswith("paper-walk"):
            print(f"{name}: RTF / paper-walk:ideal RTF = {factor / reference:.2f}")
    print(
        f"\n(setup and run: minimum of {args.repeat} runs, the machine's speed without the"
        " noise of a shared host; median RTF: the median run; the split: one instrumented"
        " run, whose timers inflate the total)"
    )


if __name__ == "__main__":
    main()
