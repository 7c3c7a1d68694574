"""The report's events section: every event of the run, in time order, with its fields."""

from __future__ import annotations

from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.outputs.report.text import cell, event_details


def section(traj: Trajectory) -> list[str]:
    """A table of the run's events."""
    lines = ["## Events", "", "| t [s] | event | details |", "|---|---|---|"]
    for event in traj.events:
        details = {k: v for k, v in event.as_dict().items() if k not in ("kind", "t_s")}
        lines.append(f"| {event.t_s:.4f} | {event.kind} | {cell(event_details(details))} |")
    return lines + [""]
