"""Benchmark: the frictional plant's solver tolerance, accuracy against speed.

Run on demand (not part of the test suite)::

    python benchmarks/bench_contact_tolerance.py [--tolerances 1e-6,1e-8,1e-10,1e-12]
        [--reference 1e-12] [--scenarios paper-walk-physical,rabbit-hzd,talos-walk]
        [--rounds 3]

Each scenario runs on the frictional plant (``Scenario.on_plant``) with
``[plant.settings] tolerance_Ns`` set to each tolerance, and once at the reference
tolerance with a *shadow* solver per candidate tolerance beside it.

* **Step error** (the shadow): at every step of the reference run, a second
  :class:`~bipedctl.plant.frictional.CoulombContacts` at the candidate tolerance
  solves the same (q, v, τ, dt) from the same warm start; the largest |v⁺ − v⁺_ref|
  [m/s or rad/s] and |F − F_ref| [N] of each body's resultant contact force over
  the run. This is the solver's own error,
  before any drift of the trajectory.
* **Run** at each tolerance: mean ADMM iterations per step, steps at the iteration
  limit, the verdict line (equal to the reference's or not), the largest
  |q − q_ref| over the samples both runs share, the difference of the base's final x.
* **Cost**: wall time of ``simulate`` per control sample, rounds interleaved over
  the tolerances so that the machine's load falls on all of them alike; reported
  as the ratio to the reference tolerance's (the best round of each).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import bipedctl as bc
from bipedctl.plant.frictional import CoulombContacts, FrictionalSettings


def _on_floor(name: str, tolerance: float) -> bc.Scenario:
    scenario = bc.load_scenario(name)
    if scenario.plant.contact != "frictional":
        scenario = scenario.on_plant("frictional")
    settings = {**scenario.plant.settings, "tolerance_Ns": tolerance}
    # The Python path: the shadow solvers replay its CoulombContacts.step (the compiled
    # twin solves the same problem to 1e-10, tests/test_compiled.py).
    simulation = dataclasses.replace(scenario.simulation, backend="python")
    return scenario.with_changes(
        plant=dataclasses.replace(scenario.plant, settings=settings), simulation=simulation
    )


def _per_body(contacts: CoulombContacts) -> np.ndarray:
    """(x, z) force of each body's points summed [N].

    A sole's heel/toe split of F_x is not unique (four rows on three degrees of
    freedom); the body's resultant is.
    """
    forces = contacts.point_forces_N
    return np.array([forces[rows].sum(axis=0) for _, rows in contacts.point_groups])


class _Counting:
    """Wraps CoulombContacts.step: iterations per step; shadows at other tolerances."""

    def __init__(self, shadows: tuple[float, ...] = ()) -> None:
        self.iterations: list[int] = []
        self.shadow_tolerances = shadows
        self.shadows: dict[int, dict[float, CoulombContacts]] = {}
        self.step_error = {tol: 0.0 for tol in shadows}
        self.force_error = {tol: 0.0 for tol in shadows}
        self.original: Callable[..., Any] = CoulombContacts.step

    def __enter__(self) -> _Counting:
        counter, original = self, self.original

        def step(contacts: CoulombContacts, q, v, tau, dt_s):  # type: ignore[no-untyped-def]
            guess = contacts.impulses_Ns.copy()
            result = original(contacts, q, v, tau, dt_s)
            counter.iterations.append(contacts.iterations)
            for tolerance, shadow in counter._shadows_of(contacts).items():
                shadow.impulses_Ns = guess
                _, v_shadow = original(shadow, q, v, tau, dt_s)
                counter.step_error[tolerance] = max(
                    counter.step_error[tolerance], float(np.abs(v_shadow - result[1]).max())
                )
                counter.force_error[tolerance] = max(
                    counter.force_error[tolerance],
                    float(np.abs(_per_body(shadow) - _per_body(contacts)).max()),
                )
            return result

        CoulombContacts.step = step  # type: ignore[method-assign]
        return self

    def __exit__(self, *exc: object) -> None:
        CoulombContacts.step = self.original  # type: ignore[method-assign]

    def _shadows_of(self, contacts: CoulombContacts) -> dict[float, CoulombContacts]:
        if not self.shadow_tolerances:
            return {}
        key = id(contacts)
        if key not in self.shadows:
            self.shadows[key] = {
                tol: CoulombContacts(contacts.model, contacts.points,
                                     dataclasses.replace(contacts.settings, tolerance_Ns=tol))
                for tol in self.shadow_tolerances
            }  # fmt: skip
        return self.shadows[key]


def measure(name: str, tolerances: list[float], reference: float, rounds: int) -> list[str]:
    """The table rows of one scenario (Markdown)."""
    candidates = tuple(t for t in tolerances if t != reference)
    with _Counting(candidates) as shadowed:
        bc.simulate(_on_floor(name, reference))
    runs: dict[float, Any] = {}
    iterations: dict[float, list[int]] = {}
    for tolerance in tolerances:
        with _Counting() as counted:
            runs[tolerance] = bc.simulate(_on_floor(name, tolerance))
        iterations[tolerance] = counted.iterations
    cost = {tol: float("inf") for tol in tolerances}
    for _ in range(rounds):
        for tolerance in tolerances:
            scenario = _on_floor(name, tolerance)
            start = time.perf_counter()
            traj = bc.simulate(scenario)
            cost[tolerance] = min(cost[tolerance], (time.perf_counter() - start) / len(traj.t_s))
    ref = runs[reference]
    ref_summary = bc.summarize(ref)
    rows = []
    for tolerance in tolerances:
        traj, its = runs[tolerance], np.array(iterations[tolerance])
        summary = bc.summarize(traj)
        n = min(len(traj.t_s), len(ref.t_s))
        dq = float(np.abs(traj.q[:n] - ref.q[:n]).max())
        limit = FrictionalSettings().max_iterations
        step_v = shadowed.step_error.get(tolerance, 0.0)
        step_f = shadowed.force_error.get(tolerance, 0.0)
        same = "same" if summary.verdict == ref_summary.verdict else summary.verdict
        rows.append(
            f"| {name} | {tolerance:.0e} | {its.mean():.1f} | {int((its >= limit).sum())} | "
            f"{step_v:.1e} | {step_f:.1e} | {dq:.1e} | "
            f"{abs(traj.q[-1, 0] - ref.q[-1, 0]) * 1e3:.3f} | {same} | "
            f"{cost[tolerance] / cost[reference]:.2f} |"
        )
    return rows


def main() -> None:
    """Print the accuracy and cost table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tolerances", default="1e-6,1e-8,1e-10,1e-12")
    parser.add_argument("--reference", type=float, default=1e-12)
    parser.add_argument("--scenarios", default="paper-walk-physical,rabbit-hzd,talos-walk")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    tolerances = [float(t) for t in args.tolerances.split(",")]
    if args.reference not in tolerances:
        tolerances.append(args.reference)
    print("| scenario | tolerance [N·s] | iterations/step | at limit | step max |Δv⁺| "
          "| step max |ΔF_body| [N] | run max |Δq| | Δ final x [mm] | verdict "
          "| cost/sample |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.scenarios.split(","):
        for row in measure(name, tolerances, args.reference, args.rounds):
            print(row, flush=True)


if __name__ == "__main__":
    main()
