"""report.md names only what applies to the run, and its numbers are the trajectory's.

One test per kind of run: the paper's experiment, an HZD walk, a humanoid on the
leg-length gait. Each recomputes from the trajectory the numbers the report states.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.hybrid.events import Swap
from bipedctl.outputs import metrics, report
from bipedctl.outputs.report.text import fmt

PAPER_ONLY = ("Table 3", "The paper's claims", "reading R1", "β_SSP", "1 m/s")


def _short(simulated, name: str, steps: int):
    scenario = bc.load_scenario(name)
    scenario = replace(scenario, simulation=replace(scenario.simulation, steps=steps))
    traj = simulated(scenario)
    return traj, bc.summarize(traj)


def _figures(traj) -> list[str]:
    from bipedctl.outputs.plots import _builders

    return [name for name, _ in _builders(traj, bc.load_robot(traj.record.robot.source), None)]


def test_the_papers_experiment_is_reported_against_the_paper(simulated):
    traj, summary = _short(simulated, "paper", 1)
    text = report.render(summary, traj)
    first = text.splitlines()[2]
    assert first == f"**{summary.verdict}**" and first.startswith("**walked, 1 step; physics NOT")
    for part in PAPER_ONLY[:4]:
        assert part in text, part
    e1 = float(np.sum(traj.error[:, 0] ** 2 * metrics.sample_weights_s(traj)))
    assert f"| e1 [rad²·s] | 0.0834 | {fmt(e1)} |" in text
    assert "| physics | tension | **fails** |" in text  # the ideal plant's finding


@pytest.mark.slow
def test_an_hzd_walk_is_reported_against_its_orbit_not_the_paper(simulated):
    traj, summary = _short(simulated, "rabbit-hzd", 3)  # a mean step length over two steps
    text = report.render(summary, traj, _figures(traj))
    for part in PAPER_ONLY:
        assert part not in text, part
    assert "## The law: hzd, against its orbit" in text
    assert "the law does not track its θ_d" in text
    hip = traj.hip_position_m[:, 0]
    speed = (hip[-1] - hip[0]) / (traj.t_s[-1] - traj.t_s[0])
    assert f"| speed [m/s] | 0.6 | {speed:.3g} |" in text
    swaps = traj.events_of(Swap)
    lengths = []
    for swap in swaps[1:]:
        n = min(int(np.searchsorted(traj.t_s, swap.t_s)), len(traj) - 1)
        new = ("left", "right").index(swap.new_stance)
        lengths.append(traj.feet_position_m[n, new, 0] - traj.feet_position_m[n, 1 - new, 0])
    assert f"| step length [m] | 0.385 | {fmt(float(np.mean(lengths)))} |" in text
    y_max = np.abs(traj.internals["y"]).max()
    assert f"max |y| {y_max:.3g} rad over the run" in text
    ankles = np.abs(traj.u[:, 4:]).max()
    assert ankles == 0.0 and "Stance ankle torque: max |u| 0 N·m" in text
    figures = _figures(traj)
    assert "outputs.png" in figures and "fig3_tracking_errors.png" not in figures


@pytest.mark.slow
def test_a_humanoid_walk_is_reported_against_its_gait_rule_and_its_urdf_limits(simulated):
    traj, summary = _short(simulated, "talos-walk", 2)
    text = report.render(summary, traj)
    for part in PAPER_ONLY:
        assert part not in text, part
    assert "scaled to the robot's legs (the leg-length rule)" in text
    assert "Joint limits (the URDF's, 6 joints)" in text
    assert "| physics | tension | holds by construction |" in text
    assert "say nothing about the controller or the gait" in text
    limits = np.asarray(bc.load_robot("talos").torque_limits_Nm())
    share = np.abs(traj.u).max(axis=0) / limits
    nearest = int(np.argmax(share))
    name = traj.record.robot.actuator_names[nearest]
    assert f"the nearest to its limit is {name}, at {share[nearest] * 100:.0f} % of it" in text
    step_length = traj.record.gait.parameters.step_length_m
    assert re.search(rf"\| step length \| {step_length:.3g} m \|", text)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-walk-physical"])
def test_on_a_floor_the_report_says_the_physics_checks_are_not_findings(simulated, name):
    traj, summary = _short(simulated, name, 1)
    text = report.render(summary, traj)
    assert "hold by construction. They pass, and say nothing about the controller" in text
    assert summary.verdict.endswith("physics respected by construction; plan held")
