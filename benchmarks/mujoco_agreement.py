"""Benchmark: how far the MuJoCo plant drifts from the frictional plant under the same torques.

Run on demand (not part of the test suite)::

    python benchmarks/mujoco_agreement.py [--window-ms 100] [--stride-ms 10]
        [--set impratio=1 --set timeconst_s=0.02 ...] [--no-walk]

It walks ``paper-walk-physical`` on the frictional plant, then, from the recorded
(q, v) at a window start every ``stride`` ms, replays the recorded motor torques
open loop (τ = S u, plus the scenario's torso torque and payload where the window
crosses them, as the simulator applies them) for ``window`` ms on a fresh
FrictionalPlant and a fresh MujocoPlant of the same plant robot, both from the
recorded state at the scenario's plant step (the frictional replay reproduces the
recording to rounding: the replay's check). Per window it reports the largest difference
between the two runs of the paper's five link angles θ (torso, thighs, shanks) and,
apart, of every angle of q (θ plus the feet) [mrad]. Windows are grouped by where
they start: in single support with no touchdown within the window, in single
support with the touchdown within it, or in double support (which holds the
lift-off of the rear foot).

Step costs are the mean wall time of the two plants' ``step`` calls in these
replays, in this process, interleaved. Finally (unless ``--no-walk``) the scenario
walks closed loop on the MuJoCo plant.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable

import numpy as np

import bipedctl as bc
from bipedctl.hybrid.events import Touchdown
from bipedctl.hybrid.trajectory import PHASE_CODES
from bipedctl.model.robot import ROOT_Z
from bipedctl.plant import FrictionalPlant, FrictionalSettings, Plant
from bipedctl.plant.mujoco import MujocoPlant, MujocoSettings

SCENARIO = "paper-walk-physical"
_EPS_S = 1e-9  # the simulator's: an event scheduled at a sample fires at that sample


def _settings(pairs: list[str], mu: float) -> MujocoSettings:
    """MujocoSettings with μ and the ``--set name=value`` overrides (typed as the defaults)."""
    defaults = MujocoSettings(friction_coefficient=mu)
    changes = {}
    for pair in pairs:
        name, value = pair.split("=", 1)
        changes[name] = type(getattr(defaults, name))(value)
    return dataclasses.replace(defaults, **changes)


class _Replay:
    """The recorded run and what the simulator applied to its plant at each sample."""

    def __init__(self, scenario: bc.Scenario, traj: bc.Trajectory) -> None:
        simulator = bc.Simulator(scenario)
        if simulator.substeps != 1:
            raise SystemExit("the replay assumes one plant step per control sample")
        self.dt_s = simulator.dt_plant_s
        self.robot = simulator.plant_robot
        self.payloads = [e for e in scenario.events.payloads if e.mass_kg > 0.0]
        self.torques = list(scenario.events.torques)
        self.coords = bc.StanceCoordinates(simulator.nominal, "left")
        self.selection = self.coords.actuator_selection
        self.traj = traj

    def robot_at(self, t_s: float) -> bc.Robot:
        """The plant robot at time t (with every payload due by then)."""
        robot = self.robot
        for event in self.payloads:
            if event.t_s <= t_s + _EPS_S:
                robot = robot.with_payload(event.link, event.mass_kg, event.offset_m)
        return robot

    def tau(self, n: int, plant: Plant) -> np.ndarray:
        """τ of sample n: S u plus the external torques active at its time."""
        t = self.traj.t_s[n]
        tau = self.selection.dot(self.traj.u[n])
        for torque in self.torques:
            if torque.t_s - _EPS_S <= t < torque.t_s + torque.duration_s - _EPS_S:
                tau = tau + plant.link_torque(torque.link, torque.torque_Nm)
        return tau

    def run(
        self, make: Callable[[bc.Robot], Plant], n: int, samples: int
    ) -> tuple[np.ndarray, float]:
        """States q after each of ``samples`` steps from the state of sample n; time in step()."""
        robot = self.robot_at(self.traj.t_s[n])
        plant = make(robot)
        q, v = self.traj.q[n], self.traj.v[n]
        states = np.zeros((samples, q.size))
        spent = 0.0
        for k in range(n, n + samples):
            due = self.robot_at(self.traj.t_s[k])
            if due.name != robot.name:  # a payload lands at this sample
                robot, plant = due, plant.with_robot(due)
            tau = self.tau(k, plant)
            begin = time.perf_counter()
            q, v = plant.step(q, v, tau, self.dt_s)
            spent += time.perf_counter() - begin
            states[k - n] = q
        return states, spent

    def theta(self, states: np.ndarray) -> np.ndarray:
        """The paper's link angles θ of each q in ``states`` (left-stance labels) [rad]."""
        rest = np.zeros(states.shape[1])
        return np.array([self.coords.from_generalized(q, rest)[0] for q in states])

    def group(self, n: int, samples: int, touchdowns: np.ndarray) -> str:
        """Where the window from sample n starts."""
        t0, t1 = self.traj.t_s[n], self.traj.t_s[n + samples]
        if self.traj.phase[n] == PHASE_CODES["dsp"]:
            return "DSP (holds the rear foot's lift-off)"
        if ((touchdowns > t0) & (touchdowns <= t1)).any():
            return "SSP, touchdown in the window"
        return "SSP, no touchdown in the window"


def _row(label: str, theta: list[float], every: list[float]) -> str:
    gaps = np.array(theta)
    return (f"| {label} | {gaps.size} | {np.median(gaps):.2f} | {np.percentile(gaps, 90):.2f}"
            f" | {gaps.max():.2f} | {max(every):.2f} |")  # fmt: skip


def main() -> None:
    """Print the agreement table (Markdown), the step costs and the closed-loop walk."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window-ms", type=float, default=100.0)
    parser.add_argument("--stride-ms", type=float, default=10.0)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override a MujocoSettings field")  # fmt: skip
    parser.add_argument("--no-walk", action="store_true")
    args = parser.parse_args()
    scenario = bc.load_scenario(SCENARIO)
    mu = scenario.plant.friction_coefficient
    settings = _settings(args.set, mu)
    frictional = FrictionalSettings(friction_coefficient=mu)
    traj = bc.simulate(scenario)
    replay = _Replay(scenario, traj)
    samples = round(args.window_ms * 1e-3 / replay.dt_s)
    stride = round(args.stride_ms * 1e-3 / replay.dt_s)
    touchdowns = np.array([e.t_s for e in traj.events if isinstance(e, Touchdown)])
    theta_gaps: dict[str, list[float]] = {}
    angle_gaps: dict[str, list[float]] = {}
    fidelity = []
    seconds = {"frictional": 0.0, "mujoco": 0.0}
    windows = range(0, len(traj.t_s) - samples - 1, stride)
    for n in windows:
        reference, spent_f = replay.run(lambda r: FrictionalPlant(r, frictional), n, samples)
        candidate, spent_m = replay.run(lambda r: MujocoPlant(r, settings), n, samples)
        seconds["frictional"] += spent_f
        seconds["mujoco"] += spent_m
        fidelity.append(float(np.abs(reference - traj.q[n + 1 : n + samples + 1]).max()))
        theta_gap = 1e3 * float(np.abs(replay.theta(candidate) - replay.theta(reference)).max())
        group = replay.group(n, samples, touchdowns)
        theta_gaps.setdefault(group, []).append(theta_gap)
        angle_gaps.setdefault(group, []).append(
            1e3 * float(np.abs(candidate[:, ROOT_Z + 1 :] - reference[:, ROOT_Z + 1 :]).max())
        )
    defaults = MujocoSettings(friction_coefficient=mu)
    changed = {f.name: getattr(settings, f.name) for f in dataclasses.fields(settings)
               if getattr(settings, f.name) != getattr(defaults, f.name)}  # fmt: skip
    print(f"{SCENARIO} ({traj.meta['outcome']}, {len(traj.t_s)} samples): {len(windows)}"
          f" windows of {samples} plant steps every {stride} samples;"
          f" MuJoCo settings changed from the defaults: {changed or 'none'}\n")  # fmt: skip
    print("| window starts | windows | max \\|Δθ\\| median | 90th pct | max | feet too: max |")
    print("|---|---|---|---|---|---|")
    for group in sorted(theta_gaps):
        print(_row(group, theta_gaps[group], angle_gaps[group]))
    print(_row("all", sum(theta_gaps.values(), []), sum(angle_gaps.values(), [])))
    print(f"\n[mrad]; the frictional replay vs the recording (the replay's check): max"
          f" {max(fidelity):.1e} rad")  # fmt: skip
    steps = len(windows) * samples
    per_step = {name: 1e6 * s / steps for name, s in seconds.items()}
    print(f"step cost: frictional {per_step['frictional']:.1f} µs, MuJoCo"
          f" {per_step['mujoco']:.1f} µs: MuJoCo/frictional"
          f" {per_step['mujoco'] / per_step['frictional']:.2f} ({steps} steps each)")  # fmt: skip
    if not args.no_walk:
        _walk(scenario, settings, traj)


def _walk(scenario: bc.Scenario, settings: MujocoSettings, frictional: bc.Trajectory) -> None:
    """The scenario closed loop on the MuJoCo plant, against its frictional run."""
    plants: list[MujocoPlant] = []  # every plant of the run, the payload's last

    class _Tracked(MujocoPlant):
        def with_robot(self, robot: bc.Robot) -> MujocoPlant:
            plants.append(super().with_robot(robot))
            return plants[-1]

    class _OnMujoco(bc.Simulator):
        def make_plant(self, robot: bc.Robot) -> Plant:
            plants.append(_Tracked(robot, settings))
            return plants[-1]

    begin = time.perf_counter()
    walk = _OnMujoco(scenario).run()
    wall = time.perf_counter() - begin
    begin = time.perf_counter()
    bc.simulate(scenario)
    wall_frictional = time.perf_counter() - begin
    print(f"closed loop on MuJoCo: {walk.meta['outcome']}, {walk.meta['steps_completed']} steps"
          f" in {walk.meta['sim_time_s']:.3f} s (frictional: {frictional.meta['sim_time_s']:.3f}"
          f" s), hip x at the end {walk.q[-1, 0]:.4f} m (frictional {frictional.q[-1, 0]:.4f} m),"
          f" MuJoCo steps at the iteration limit: {plants[-1].contacts.unconverged_steps};"
          f" wall {wall:.1f} s (frictional {wall_frictional:.1f} s, run after it)")  # fmt: skip


if __name__ == "__main__":
    main()
