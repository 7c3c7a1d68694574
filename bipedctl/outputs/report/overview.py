"""The report's head: the verdict first, then what ran (robot, plant, gait, law) and the outcome."""

from __future__ import annotations

from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.outputs.report.text import cell, fmt, table
from bipedctl.outputs.summary import Summary


def gait_kind(traj: Trajectory) -> str:
    """What the run's reference is: the paper's reading, the leg-length rule, an HZD orbit."""
    record = traj.record
    if record.controller.name == "hzd":
        return "an HZD orbit (the hzd law's gait; the gait table only times the phases)"
    if record.gait.rule == "leg_length":
        return "the paper's polynomial gait scaled to the robot's legs (the leg-length rule)"
    if record.reproduces_paper:
        return "the paper's polynomial gait, reading R1 (docs/errata.md)"
    return "the paper's polynomial gait with the scenario's parameters"


def plant_text(traj: Trajectory) -> str:
    """The plant in one phrase: contact model, feet, floor, motors."""
    record = traj.record
    plant = record.plant
    contacts = (
        "bilateral feet held by the phase machine, plastic impacts"
        if plant.holds_feet
        else "unilateral contact points with Coulomb friction, decided by the contact model"
    )
    feet = "soles (heel and toe)" if record.robot.soles else "point feet"
    limits = (
        "the motors clip at their limits" if plant.torque_limits_applied else "no torque limits"
    )
    return (f"{plant.contact_model} ({contacts}); {feet}; μ = {fmt(plant.friction_coefficient)};"
            f" {limits}")  # fmt: skip


def section(summary: Summary, traj: Trajectory) -> list[str]:
    """Title, verdict line, what ran and the outcome table."""
    record = traj.record
    plant = record.plant
    integrator = "RK4" if plant.holds_feet else "contact time step"
    outcome = summary.outcome + (f" ({summary.fall_reason})" if summary.fell else "")
    if summary.stop_reason:
        outcome += f" ({summary.stop_reason}; the run is incomplete)"
    lines = [
        f"# {record.scenario}: {record.controller.name} on {record.robot.name}",
        "",
        f"**{summary.verdict or summary.outcome}**",
        "",
        f"* Robot: {record.robot.name} (the controller's model); plant robot"
        f" {record.robot.plant_robot}.",
        f"* Plant: {plant_text(traj)}.",
        f"* Gait: {gait_kind(traj)}.",
        f"* Law: {record.controller.name}, behind {record.controller.actuation}.",
        f"* Rates: control {plant.control_rate_hz:g} Hz (zero-order hold), plant {integrator}"
        f" {plant.plant_dt_s * 1e3:g} ms.",
        "",
    ]
    rows = [
        ("outcome", outcome),
        ("steps completed", f"{summary.steps_completed} of {record.steps_requested}"),
        ("simulated time", f"{summary.sim_time:.3f} s"),
        ("wall time", f"{summary.wall_time:.3f} s"),
        ("mean hip speed", f"{summary.mean_speed:.3f} m/s"),
    ]
    return lines + table(("", "value"), [(label, cell(value)) for label, value in rows]) + [""]
