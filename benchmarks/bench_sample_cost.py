"""Benchmark: a control sample against its own Pinocchio calls, and the ideal plant against MuJoCo.

Run on demand (not part of the test suite)::

    python benchmarks/bench_sample_cost.py [--rounds 7] [--budget] [--rtf] [--callgrind]

Everything is measured in one process, interleaved: each round times every item once,
in a fixed order, and the ratios are formed within the round; the table gives the
median of the rounds' ratios and their range (the 2-core machine is shared, so
absolute times move by ±30 % from round to round, ratios much less).

1. **Frictional sample / its Pinocchio calls.** ``paper-walk-physical`` (ANFTSM, the
   frictional plant, the feasibility layer): the whole run as the simulator runs it
   (``Simulator.run()``, per sample), on each backend, against the same samples'
   Pinocchio calls made alone from Python. Those calls are recorded from a Python-path
   run of the scenario and replayed at the recorded states, each with its recorded
   arguments: per plant step ``crba`` (WORLD), ``aba``, ``calc`` of the four point
   contacts, the Delassus Cholesky ``compute``, ``getConstraintsJacobian``,
   ``getDelassusOperatorCholeskyExpression``, ``setConstraintImpulseGuess`` (the
   recorded warm start), the ADMM ``solve`` (on the recorded right-hand side: the
   same iterations, checked), ``retrieveConstraintImpulses``, ``getInverseMassMatrix``;
   per landmark pass ``forwardKinematics`` and three ``updateFramePlacement``; per
   observation's reduced model ``computeAllTerms``, ``getFrameJacobian``,
   ``updateFramePlacement``, ``getFrameClassicalAcceleration``; per feasibility-layer
   sample ``centerOfMass`` and ``jacobianCenterOfMass``: 23 calls a sample.
2. **Ideal sample / MuJoCo sample, the same law.** ``paper-walk`` (ANFTSM, the paper's
   maps) on the ideal plant against ``paper-walk --plant mujoco`` over the samples both
   run (the MuJoCo run falls at 0.29 s: its soles cannot take the paper's start), and
   ``paper-walk-physical`` moved to the ideal plant against it on MuJoCo, whole walks
   (the feasibility layer in both).

3. **Where the compiled sample's time goes** (``--budget``): one more compiled run of
   ``paper-walk-physical`` with timers: the calls into the compiled core (the plant
   step, the reduced model, the actuation, the log row, each timed at the call through
   a proxy of its C++ object), and, exclusive of those, the law, the phase machine and
   its guards, the observation (coordinates, sensors, reference, observer); the rest of
   the run's wall time is the stages' Python glue (the timers' own cost included).
4. **Real-time factors** (``--rtf``): best of 3 whole runs of ``paper``,
   ``paper-walk-physical``, ``rabbit-hzd`` and ``talos-walk`` on each path.

``--callgrind`` also counts instructions (repeatable to 0.1 %) for item 1 over the first
``--callgrind-samples`` samples, under ``valgrind --tool=callgrind`` (the script runs
itself under valgrind, with a 3-line C helper that toggles the instrumentation).
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import math
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

import bipedctl as bc
from bipedctl.compiled import core
from bipedctl.model import StanceCoordinates
from bipedctl.plant import CoulombContacts, Plant
from bipedctl.plant.frictional import CompiledCoulombContacts

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def on(scenario: bc.Scenario, backend: str, plant: str | None = None) -> bc.Scenario:
    """``scenario`` on ``backend`` (and moved to ``plant``)."""
    if plant is not None:
        scenario = scenario.on_plant(plant)
    simulation = dataclasses.replace(scenario.simulation, backend=backend)
    return dataclasses.replace(scenario, simulation=simulation)


def seconds_per_sample(scenario: bc.Scenario, samples: int | None = None) -> float:
    """Wall time of a run per control sample (setup excluded); ``samples``: the first ones."""
    return run_samples(bc.Simulator(scenario), samples)


def run_samples(simulator: bc.Simulator, samples: int | None = None) -> float:
    """Seconds per sample of the simulator's run (``samples``: its first ones)."""
    start = time.perf_counter()
    if samples is None:
        count = len(simulator.run())
    else:
        loop = simulator.loop
        loop.begin()
        count = 0
        while count < samples and loop.step() is not None:
            count += 1
    return (time.perf_counter() - start) / count


@dataclasses.dataclass
class Recording:
    """The Pinocchio work of a Python-path run, call by call, with its arguments."""

    samples: int = 0
    steps: list[tuple[Any, ...]] = dataclasses.field(default_factory=list)
    landmarks: list[tuple[Plant, np.ndarray]] = dataclasses.field(default_factory=list)
    reduced: list[tuple[StanceCoordinates, np.ndarray, np.ndarray]] = dataclasses.field(
        default_factory=list
    )
    com: list[tuple[StanceCoordinates, np.ndarray, np.ndarray]] = dataclasses.field(
        default_factory=list
    )
    iterations: list[int] = dataclasses.field(default_factory=list)


def record(scenario: bc.Scenario, samples: int | None = None) -> Recording:
    """Run ``scenario`` on the Python path, recording each Pinocchio call's arguments."""
    recording = Recording()
    originals: dict[str, Callable[..., Any]] = {
        "step": CoulombContacts.step,
        "landmarks": Plant.landmarks_m,
        "evaluate": StanceCoordinates.evaluate,
        "com": StanceCoordinates.center_of_mass,
    }

    def step(self: CoulombContacts, q: Any, v: Any, tau: Any, dt: float) -> Any:
        guess = self.impulses_Ns.copy()
        result = originals["step"](self, q, v, tau, dt)
        jacobian = pin.getConstraintsJacobian(self.model, self._data, self._models, self._datas)
        drift = jacobian.dot(self.free_velocity)
        drift[self._normal_rows] += self.heights_m / dt
        recording.steps.append((self, q.copy(), v.copy(), tau.copy(), guess, drift))
        recording.iterations.append(self.iterations)
        return result

    def landmarks(self: Plant, q: Any) -> Any:
        recording.landmarks.append((self, q.copy()))
        return originals["landmarks"](self, q)

    def evaluate(self: StanceCoordinates, theta: Any, dtheta: Any) -> Any:
        recording.reduced.append((self, np.array(theta), np.array(dtheta)))
        return originals["evaluate"](self, theta, dtheta)

    def com(self: StanceCoordinates, theta: Any, dtheta: Any) -> Any:
        recording.com.append((self, np.array(theta), np.array(dtheta)))
        return originals["com"](self, theta, dtheta)

    patches = {"step": step, "landmarks": landmarks, "evaluate": evaluate, "com": com}
    owners = {"step": CoulombContacts, "landmarks": Plant, "evaluate": StanceCoordinates,
              "com": StanceCoordinates}  # fmt: skip
    for key, function in patches.items():
        setattr(owners[key], originals[key].__name__, function)
    try:
        simulator = bc.Simulator(on(scenario, "python"))
        loop = simulator.loop
        loop.begin()
        while (samples is None or recording.samples < samples) and loop.step() is not None:
            recording.samples += 1
    finally:
        for key, function in originals.items():
            setattr(owners[key], function.__name__, function)
    return recording


def replay(recording: Recording) -> list[int]:
    """Make the recorded Pinocchio calls again; returns the ADMM iterations of each step."""
    iterations = []
    for contacts, q, v, tau, guess, drift in recording.steps:
        model, data = contacts.model, contacts._data
        models, datas = contacts._models, contacts._datas
        pin.crba(model, data, q, pin.Convention.WORLD)
        pin.aba(model, data, q, v, tau)
        for constraint, constraint_data in contacts._typed:
            constraint.calc(model, data, constraint_data)
        contacts._cholesky.compute(model, data, models, datas, contacts.settings.damping)
        pin.getConstraintsJacobian(model, data, models, datas)
        contacts._result.setConstraintImpulseGuess(guess)
        delassus = contacts._cholesky.getDelassusOperatorCholeskyExpression()
        contacts._solver.solve(delassus, drift, models, datas, contacts._solver_settings,
                               contacts._result)  # fmt: skip
        contacts._result.retrieveConstraintImpulses()
        contacts._cholesky.getInverseMassMatrix()
        iterations.append(int(contacts._result.iterations))
    for plant, q in recording.landmarks:
        model, data = plant.model, plant._kin_data
        pin.forwardKinematics(model, data, q)
        for frame in plant._landmark_frames:
            pin.updateFramePlacement(model, data, frame)
    for coords, theta, dtheta in recording.reduced:
        model, data, foot = coords._rooted, coords._rooted_data, coords._rooted_swing_foot
        to_rooted = coords._to_rooted
        pin.computeAllTerms(model, data, to_rooted.dot(theta) - coords._rooted_offset,
                            to_rooted.dot(dtheta))  # fmt: skip
        pin.getFrameJacobian(model, data, foot, _LWA)
        pin.updateFramePlacement(model, data, foot)
        pin.getFrameClassicalAcceleration(model, data, foot, _LWA)
    for coords, theta, dtheta in recording.com:
        model, data, to_rooted = coords._rooted, coords._com_data, coords._to_rooted
        q = to_rooted.dot(theta) - coords._rooted_offset
        pin.centerOfMass(model, data, q, to_rooted.dot(dtheta), np.zeros(model.nv))
        pin.jacobianCenterOfMass(model, data, q)
    return iterations


def replay_seconds_per_sample(recording: Recording) -> float:
    start = time.perf_counter()
    replay(recording)
    return (time.perf_counter() - start) / recording.samples


def summary(ratios: list[float]) -> str:
    return f"{statistics.median(ratios):6.2f}  ({min(ratios):.2f}–{max(ratios):.2f})"


def wall_time(rounds: int) -> None:
    physical = bc.load_scenario("paper-walk-physical")
    walk = bc.load_scenario("paper-walk")
    recording = record(physical)
    assert replay(recording) == recording.iterations, "the replay must solve as the run did"
    calls = (13 * len(recording.steps) + 4 * len(recording.landmarks)
             + 4 * len(recording.reduced) + 2 * len(recording.com)) / recording.samples  # fmt: skip
    mujoco_samples = len(bc.Simulator(on(walk, "python", "mujoco")).run())
    items: dict[str, Callable[[], float]] = {
        "pinocchio": lambda: replay_seconds_per_sample(recording),
        "frictional python": lambda: seconds_per_sample(on(physical, "python")),
        "frictional compiled": lambda: seconds_per_sample(on(physical, "compiled")),
        "walk ideal python": lambda: seconds_per_sample(on(walk, "python"), mujoco_samples),
        "walk ideal compiled": lambda: seconds_per_sample(on(walk, "compiled"), mujoco_samples),
        "walk mujoco": lambda: seconds_per_sample(on(walk, "compiled", "mujoco"), mujoco_samples),
        "physical ideal python": lambda: seconds_per_sample(on(physical, "python", "ideal")),
        "physical ideal compiled": lambda: seconds_per_sample(on(physical, "compiled", "ideal")),
        "physical mujoco": lambda: seconds_per_sample(on(physical, "compiled", "mujoco")),
    }
    times: dict[str, list[float]] = {name: [] for name in items}
    for round_ in range(rounds):
        for name, item in items.items():
            times[name].append(item())
        print(f"round {round_ + 1}/{rounds}: "
              + ", ".join(f"{name} {values[-1] * 1e6:.0f}" for name, values in times.items())
              + " µs/sample", flush=True)  # fmt: skip

    def ratio(top: str, bottom: str) -> list[float]:
        return [a / b for a, b in zip(times[top], times[bottom], strict=True)]

    print(f"\npaper-walk-physical: {recording.samples} samples, {calls:.1f} Pinocchio calls a"
          f" sample, ADMM {np.mean(recording.iterations):.1f} iterations a step (replayed: the"
          f" same); paper-walk on MuJoCo: {mujoco_samples} samples\n")  # fmt: skip
    print(f"{'ratio (median of the rounds, range)':58s} {'python':>20s} {'compiled':>20s}")
    rows = [
        ("frictional sample / its Pinocchio calls from Python", "frictional", "pinocchio"),
        ("paper-walk ideal sample / MuJoCo + the same law", "walk ideal", "walk mujoco"),
        ("paper-walk-physical ideal sample / MuJoCo", "physical ideal", "physical mujoco"),
    ]
    for label, top, bottom in rows:
        print(
            f"{label:58s} {summary(ratio(top + ' python', bottom)):>20s}"
            f" {summary(ratio(top + ' compiled', bottom)):>20s}"
        )
    speedup = ratio("frictional python", "frictional compiled")
    print(f"{'frictional sample: python / compiled':58s} {summary(speedup):>41s}")
    best = {name: min(values) * 1e6 for name, values in times.items()}
    print("\nbest round [µs/sample]: " + ", ".join(f"{k} {v:.0f}" for k, v in best.items()))


class _Proxy:
    """Forwards to ``target``, timing the calls of ``methods`` into ``budget[category]``."""

    def __init__(self, target: Any, methods: tuple[str, ...], budget: _Budget, category: str):
        self._target = target
        for name in methods:
            setattr(self, name, budget.timed(category, getattr(target, name)))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._target, name)


class _Budget:
    """Exclusive wall time per category: a timed call inside another is its own category's."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._stack: list[float] = []  # the time the enclosing timed calls' children took

    def timed(self, category: str, function: Callable[..., Any]) -> Callable[..., Any]:
        seconds, stack = self.seconds, self._stack
        seconds.setdefault(category, 0.0)

        def wrapper(*args: Any, **kwargs: Any) -> Any:
            stack.append(0.0)
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                children = stack.pop()
                seconds[category] += elapsed - children
                if stack:
                    stack[-1] += elapsed

        return wrapper


def budget() -> None:
    """Per sample of a compiled ``paper-walk-physical`` run: where its wall time goes."""
    from bipedctl.hybrid.phase_machine import PhaseMachine
    from bipedctl.hybrid.references import PhaseReference
    from bipedctl.hybrid.stages import Law, Log, Observer, Sensors

    physical = on(bc.load_scenario("paper-walk-physical"), "compiled")
    plain = min(seconds_per_sample(physical) for _ in range(3))
    times = _Budget()
    python_methods = [
        (Law, ("command",), "law"),
        (PhaseMachine, ("at_sample", "timed", "after_step", "apply", "track"),
         "phase machine and guards"),
        (StanceCoordinates, ("from_generalized",), "observation"),
        (Sensors, ("measure", "read_feet", "push"), "observation"),
        (Observer, ("observe",), "observation"),
        (PhaseReference, ("at",), "observation"),
        (Log, ("record",), "log (Python part)"),
    ]  # fmt: skip
    originals = [(cls, name, getattr(cls, name)) for cls, names, _ in python_methods
                 for name in names]  # fmt: skip
    for cls, names, category in python_methods:
        for name in names:
            setattr(cls, name, times.timed(category, getattr(cls, name)))
    compiled = core()
    write_row = compiled.write_row  # type: ignore[union-attr]
    step_and_report = CompiledCoulombContacts.step_and_report
    CompiledCoulombContacts.step_and_report = times.timed(  # type: ignore[method-assign]
        "core: plant step (Pinocchio, ADMM, forces, landmarks)", step_and_report
    )
    compiled.write_row = times.timed("core: log row", write_row)  # type: ignore[union-attr]
    try:
        simulator = bc.Simulator(physical)
        loop = simulator.loop
        stretch = loop.stretch
        if stretch is not None:  # built (with the real core objects) before the proxies
            loop.begin()
            stretch.build()
            stretch._stretch = _Proxy(stretch._stretch, ("run",), times,
                                      "core: quiet stretches (their samples whole)")  # fmt: skip
            stretch.run = times.timed(  # type: ignore[method-assign]
                "quiet stretches (Python: the checks, the state handed back)", stretch.run
            )
        for coords in loop.setup.coords.values():
            coords.rooted_model = _Proxy(
                coords.rooted_model,
                ("evaluate", "center_of_mass"),
                times,
                "core: reduced model (Pinocchio)",
            )
        loop.actuation._core = _Proxy(
            loop.actuation._core,
            ("actuate",),
            times,
            "core: actuation (servo, layer QP, saturation)",
        )
        start = time.perf_counter()
        samples = len(simulator.run())
        total = time.perf_counter() - start
    finally:
        for cls, name, function in originals:
            setattr(cls, name, function)
        CompiledCoulombContacts.step_and_report = step_and_report  # type: ignore[method-assign]
        compiled.write_row = write_row  # type: ignore[union-attr]
    in_core = 0 if stretch is None else stretch.samples_run
    print(f"\ncompiled paper-walk-physical, {samples} samples ({in_core} in quiet stretches):"
          f" {plain * 1e6:.0f} µs a sample (best of 3), {total / samples * 1e6:.0f} µs with the"
          " timers:")  # fmt: skip
    rest = total - sum(times.seconds.values())
    for name, seconds in [*sorted(times.seconds.items(), key=lambda item: -item[1]),
                          ("the stages' Python glue (and the timers)", rest)]:  # fmt: skip
        print(f"  {name:58s} {seconds / samples * 1e6:7.1f} µs  {seconds / total:6.1%}")


def real_time_factors(repeat: int = 3) -> None:
    """Best-of-``repeat`` real-time factor of whole runs, Python path and compiled."""
    print(f"\nreal-time factor, best of {repeat} (simulated time / wall time of the run):")
    for name in ("paper", "paper-walk-physical", "rabbit-hzd", "talos-walk"):
        scenario = bc.load_scenario(name)
        factors = {}
        for backend in ("python", "compiled"):
            best = math.inf
            for _ in range(repeat):
                simulator = bc.Simulator(on(scenario, backend))
                start = time.perf_counter()
                trajectory = simulator.run()
                best = min(best, time.perf_counter() - start)
            factors[backend] = trajectory.result.sim_time_s / best
        print(f"  {name:22s} {factors['python']:6.1f} → {factors['compiled']:6.1f}"
              f"  (×{factors['compiled'] / factors['python']:.2f})")  # fmt: skip


_HELPER = """
#include <valgrind/callgrind.h>
void bench_start(void) { CALLGRIND_ZERO_STATS; CALLGRIND_START_INSTRUMENTATION; }
void bench_stop(const char *name) { CALLGRIND_STOP_INSTRUMENTATION; CALLGRIND_DUMP_STATS_AT(name); }
"""


def counted(samples: int, helper: str) -> None:
    """Under callgrind: dump the instruction counts of each item (see :func:`callgrind`)."""
    library = ctypes.CDLL(helper)
    physical = bc.load_scenario("paper-walk-physical")
    recording = record(physical, samples)
    python, compiled = bc.Simulator(on(physical, "python")), bc.Simulator(on(physical, "compiled"))
    for simulator in (python, compiled):  # warm: the first run pays one-time costs
        run_samples(simulator, 10)
    items: dict[str, Callable[[], object]] = {
        "pinocchio": lambda: replay(recording),
        "python": lambda: run_samples(python, samples),
        "compiled": lambda: run_samples(compiled, samples),
    }
    for name, item in items.items():
        library.bench_start()
        item()
        library.bench_stop(name.encode())


def callgrind(samples: int) -> None:
    """Instruction counts of item 1 over the first ``samples`` samples."""
    with tempfile.TemporaryDirectory() as folder:
        source, helper = Path(folder, "helper.c"), Path(folder, "helper.so")
        source.write_text(_HELPER)
        subprocess.run(["cc", "-shared", "-fPIC", "-o", str(helper), str(source)], check=True)
        out = Path(folder, "callgrind.out")
        subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no",
                        f"--callgrind-out-file={out}", sys.executable, __file__,
                        "--counted", str(samples), str(helper)], check=True,
                       capture_output=True)  # fmt: skip
        counts = {}
        for dump in Path(folder).glob("callgrind.out*"):
            text = dump.read_text(errors="replace")
            trigger = next((line.split(":", 1)[1].strip() for line in text.splitlines()
                            if line.startswith("desc: Trigger:")), "")  # fmt: skip
            totals = [line for line in text.splitlines() if line.startswith("totals:")]
            name = trigger.split()[-1].strip("'") if trigger else ""
            if name in ("pinocchio", "python", "compiled") and totals:
                counts[name] = int(totals[0].split()[1]) / samples
    print(f"\ncallgrind, first {samples} samples of paper-walk-physical [instructions/sample]:")
    for name, count in counts.items():
        print(f"  {name:10s} {count:12,.0f}")
    if {"pinocchio", "python", "compiled"} <= set(counts):
        print(
            f"  python / pinocchio {counts['python'] / counts['pinocchio']:.2f},"
            f" compiled / pinocchio {counts['compiled'] / counts['pinocchio']:.2f}"
        )


def main() -> None:
    """Print the ratio table (and the instruction counts with --callgrind)."""
    if len(sys.argv) > 1 and sys.argv[1] == "--counted":
        counted(int(sys.argv[2]), sys.argv[3])
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--budget", action="store_true")
    parser.add_argument("--rtf", action="store_true")
    parser.add_argument("--callgrind", action="store_true")
    parser.add_argument("--callgrind-samples", type=int, default=700)
    args = parser.parse_args()
    if core() is None:
        sys.exit("the compiled core is not built: pip install . first")
    wall_time(args.rounds)
    if args.budget:
        budget()
    if args.rtf:
        real_time_factors()
    if args.callgrind:
        callgrind(args.callgrind_samples)


if __name__ == "__main__":
    main()
