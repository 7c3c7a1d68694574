"""Benchmark: what one ``bipedctl run paper`` costs end to end, and where it goes.

Run on demand (not part of the test suite)::

    python benchmarks/bench_cli.py [--rounds 5] [--scenario paper] [--no-bytecode]

Four processes are timed side by side, interleaved over the rounds (so a busy
host slows them alike), by their CPU time (user + system of the process and its
children, ``RUSAGE_CHILDREN``) and wall time:

* ``bipedctl run SCENARIO --out DIR``: the full command (figures, animation, the
  physical-floor companion), and the wall time until it prints its ``verdict:``
  line (the ratio "to verdict / import" is that time over the import's wall);
* ``python -c "import bipedctl"``;
* a bare simulate: ``import bipedctl`` and ``bc.simulate(bc.load_scenario(...))``;
* ``python -c "import pinocchio, numpy"``: what bipedctl cannot do without.

The ratios (full / import, full / bare simulate, import / pinocchio and NumPy)
are taken per round, then their minimum and median printed. The split then runs
``run_command``'s steps one by one in a fresh process per round, timed with
``time.process_time``: import, setup (Simulator: robot, gait check, controller),
simulate, the physical companion (setup and run), metrics, the written files
(trajectory.npz, metrics.json, report.md), figures (with matplotlib's import) and
the animation (with meshcat's). Last, the per-run setup of a repeated scenario in
one process.

Bytecode: with ``PYTHONDONTWRITEBYTECODE`` set (as on the development machine) a
source checkout never gets ``__pycache__``, and every process compiles
bipedctl's sources again (about 60 ms of each import); an installed package has
its bytecode. Before timing, the benchmark compiles bipedctl's sources
(``compileall``); with ``--no-bytecode`` it removes bipedctl's ``__pycache__``
folders instead and runs every process with ``PYTHONDONTWRITEBYTECODE=1``, as a
source checkout on such a host runs.
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "bipedctl"

#: The per-part split, run as ``python bench_cli.py --split SCENARIO OUT``.
PARTS = ("import", "setup", "simulate", "physical companion", "metrics", "files", "figures",
         "animation")  # fmt: skip


def _timed(command: list[str]) -> tuple[float, float]:
    """(CPU, wall) seconds of one process and its children."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return cpu, wall


def _timed_to_verdict(command: list[str]) -> tuple[float, float, float]:
    """(CPU, wall, wall until the ``verdict:`` line is printed) of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    verdict = float("nan")
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                          text=True) as process:  # fmt: skip
        assert process.stdout is not None
        for line in process.stdout:
            if line.startswith("verdict:") and verdict != verdict:
                verdict = time.perf_counter() - start
    wall = time.perf_counter() - start
    if process.returncode not in (0, 1):  # 1: the run did not walk, still a run
        raise subprocess.CalledProcessError(process.returncode, command)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return cpu, wall, verdict


def _bipedctl_command() -> list[str]:
    script = shutil.which("bipedctl", path=str(Path(sys.executable).parent))
    return [script] if script else [sys.executable, "-m", "bipedctl"]


def _stats(values: list[float]) -> str:
    return f"min {min(values):7.3f}  median {statistics.median(values):7.3f}"


def _cpu_s() -> float:
    """CPU seconds of this process and its waited-for children (the forked figure writer)."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                          resource.RUSAGE_CHILDREN))  # fmt: skip
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def split(scenario_name: str, out: Path) -> dict[str, tuple[float, float]]:
    """(CPU, wall) seconds of each step of ``bipedctl run`` in this (fresh) process."""
    parts: dict[str, tuple[float, float]] = {}
    clock = (_cpu_s(), time.perf_counter())

    def lap(name: str) -> None:
        nonlocal clock
        now = (_cpu_s(), time.perf_counter())
        parts[name] = (now[0] - clock[0], now[1] - clock[1])
        clock = now

    import bipedctl as bc

    lap("import")
    from bipedctl.hybrid.trajectory import run_robot
    from bipedctl.outputs import metrics, report
    from bipedctl.outputs.artifacts import strict_json

    scenario = bc.load_scenario(scenario_name)
    simulator = bc.Simulator(scenario)
    lap("setup")
    traj = simulator.run()
    lap("simulate")
    physical = bc.simulate(scenario.on_physical_floor())
    lap("physical companion")
    summary, physical_summary = metrics.summarize(traj), metrics.summarize(physical)
    lap("metrics")
    (out / "physical").mkdir(parents=True, exist_ok=True)
    traj.save(out / "trajectory.npz")
    physical.save(out / "physical" / "trajectory.npz")
    (out / "metrics.json").write_text(strict_json(summary))
    (out / "physical" / "metrics.json").write_text(strict_json(physical_summary))
    robot = run_robot(traj)
    text = report.render(summary, traj, [], physical=(physical_summary, physical))
    (out / "report.md").write_text(text)
    lap("files")
    from bipedctl.outputs import plots

    plots.write_all(traj, robot, out / "figures")
    lap("figures")
    from bipedctl.visualization import write_html

    write_html(robot, traj, out / "animation.html", rate_hz=scenario.outputs.animation_rate_hz)
    lap("animation")
    return parts


def repeated_setup_ms(scenario_name: str, repeats: int = 20) -> list[float]:
    """CPU milliseconds of ``Simulator(scenario)`` after a first one in this process."""
    import bipedctl as bc

    scenario = bc.load_scenario(scenario_name)
    bc.Simulator(scenario)
    times = []
    for _ in range(repeats):
        start = time.process_time()
        bc.Simulator(scenario)
        times.append((time.process_time() - start) * 1e3)
    return times


def main() -> None:
    """Time the processes side by side, then the split and the repeated setup."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--no-bytecode", action="store_true",
                        help="time bipedctl compiled from source at every import")  # fmt: skip
    parser.add_argument("--split", nargs=2, metavar=("SCENARIO", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.split:
        print(json.dumps(split(args.split[0], Path(args.split[1]))))
        return
    if args.no_bytecode:
        os.environ["PYTHONDONTWRITEBYTECODE"] = "1"  # inherited by every timed process
        for cache in PACKAGE.rglob("__pycache__"):
            shutil.rmtree(cache)
    else:
        compileall.compile_dir(PACKAGE, quiet=1)
    bytecode = any(PACKAGE.rglob("*.pyc"))
    print(f"scenario {args.scenario}, {args.rounds} rounds, bipedctl bytecode "
          f"{'present' if bytecode else 'absent (compiled at every import)'}")  # fmt: skip
    python = sys.executable
    commands = {
        "full run": None,
        "import bipedctl": [python, "-c", "import bipedctl"],
        "bare simulate": [
            python,
            "-c",
            f"import bipedctl as bc; bc.simulate(bc.load_scenario({args.scenario!r}))",
        ],  # fmt: skip
        "import pinocchio, numpy": [python, "-c", "import pinocchio, numpy"],
    }
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
    parts: dict[str, list[tuple[float, float]]] = {name: [] for name in PARTS}
    to_verdict: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            commands["full run"] = [*_bipedctl_command(), "run", args.scenario, "--out",
                                    str(Path(tmp) / f"run{k}")]  # fmt: skip
            for name, command in commands.items():
                assert command is not None
                if name == "full run":
                    cpu, wall, verdict = _timed_to_verdict(command)
                    times[name].append((cpu, wall))
                    to_verdict.append(verdict)
                else:
                    times[name].append(_timed(command))
            out = subprocess.run(
                [
                    python,
                    __file__,
                    "--split",
                    args.scenario,
                    str(Path(tmp) / f"split{k}"),
                ],  # fmt: skip
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            for name, (cpu, wall) in json.loads(out.splitlines()[-1]).items():
                parts[name].append((cpu, wall))
    print("\nprocess                     CPU [s]                     wall [s]")
    for name, pairs in times.items():
        cpu, wall = [p[0] for p in pairs], [p[1] for p in pairs]
        print(f"  {name:24s}  {_stats(cpu)}   {_stats(wall)}")
    print("\nratio (per round)           CPU                         wall")
    for label, top, bottom in (("full / import bipedctl", "full run", "import bipedctl"),
                               ("full / bare simulate", "full run", "bare simulate"),
                               ("import bipedctl / pin+np", "import bipedctl",
                                "import pinocchio, numpy")):  # fmt: skip
        ratios = [[a[i] / b[i] for a, b in zip(times[top], times[bottom], strict=True)]
                  for i in (0, 1)]  # fmt: skip
        print(f"  {label:24s}  {_stats(ratios[0])}   {_stats(ratios[1])}")
    imports = [wall for _, wall in times["import bipedctl"]]
    verdict_ratio = [v / i for v, i in zip(to_verdict, imports, strict=True)]
    print(f"  {'to verdict / import':24s}  {'':27s}   {_stats(verdict_ratio)}"
          f"   (verdict printed at {_stats(to_verdict)} s)")  # fmt: skip
    print("\nsplit of one run [s] (fresh process per round)")
    print(f"  {'part':20s}  {'CPU':27s} {'share':>6s}   wall")
    rounds = list(zip(*parts.values(), strict=True))
    cpu_total = [sum(p[0] for p in parts_of_round) for parts_of_round in rounds]
    wall_total = [sum(p[1] for p in parts_of_round) for parts_of_round in rounds]
    for name, pairs in parts.items():
        cpu, wall = [p[0] for p in pairs], [p[1] for p in pairs]
        share = statistics.median(cpu) / statistics.median(cpu_total)
        print(f"  {name:20s}  {_stats(cpu)} {share:6.1%}   {_stats(wall)}")
    print(f"  {'total':20s}  {_stats(cpu_total)}         {_stats(wall_total)}")
    setup = repeated_setup_ms(args.scenario)
    print(f"\nrepeated setup in one process [ms CPU]: {_stats(setup)}")


if __name__ == "__main__":
    main()
