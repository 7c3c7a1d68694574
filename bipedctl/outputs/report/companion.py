"""The report's physical-floor section: an ideal-plant run beside the same experiment on a floor."""

from __future__ import annotations

from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.outputs.metrics import headline_figures
from bipedctl.outputs.report.physics import failure_lines
from bipedctl.outputs.report.text import cell, fmt, percent
from bipedctl.outputs.summary import Summary


def section(summary: Summary, ideal: Trajectory, physical: tuple[Summary, Trajectory] | str
            ) -> list[str]:  # fmt: skip
    """Markdown lines: this (ideal) run beside the same scenario on a physical floor."""
    lines = ["## On a physical floor", ""]
    if isinstance(physical, str):
        return lines + [f"Not run: {cell(physical)}", ""]
    other, traj = physical
    lines += [
        "The same controller, gait and disturbances on the frictional plant: soles (heel and"
        f" toe), Coulomb friction μ = {fmt(other.friction_coefficient)}, the motors'"
        " torque limits, the feasibility layer between the law and the motors"
        + (
            "; the robot enters the first step walking (θ̇(0) = θ̇_d(0)): from rest, its COM"
            " behind the stance heel, once the rear foot lifts it topples backwards"
            if ideal.record.gait.initial_velocity == "zero"
            and traj.record.gait.initial_velocity == "reference"
            else ""
        )
        + " (`physical/`).",
        "",
        "| | ideal plant (this run) | physical floor |",
        "|---|---|---|",
    ]
    columns = [_cells(summary), _cells(other)]
    for (label, ideal_cell), (_, physical_cell) in zip(*columns, strict=True):
        lines.append(f"| {label} | {ideal_cell} | {physical_cell} |")
    return lines + [""] + failure_lines("physical floor", other, traj) + [""]


def _cells(summary: Summary) -> list[tuple[str, str]]:
    """(row label, cell) of one run for the side-by-side table."""
    figures = headline_figures(summary)
    return [
        ("verdict", cell(summary.verdict or summary.outcome)),
        ("ISE e, Σ over θ_i [rad²·s]", fmt(figures["ise_total"])),
        ("max abs e [rad]", fmt(figures["max_error"])),
        ("max hip z error [cm]", f"{figures['hip_z_error_cm']:.2f}"),
        ("peak abs u [N·m]", fmt(figures["peak_u"])),
        ("least load of a relied-on foot [N]", fmt(figures["min_normal"])),
        ("max abs F_x / F_z", fmt(figures["friction"])),
        ("torque at or over its limit (max over motors)", percent(figures["saturated"])),
        ("command changed by the layer", percent(figures["changed"])),
    ]
