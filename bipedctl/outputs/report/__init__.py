"""report.md of a run, assembled from the sections of the components that ran.

* the head (:mod:`~bipedctl.outputs.report.overview`): the verdict first, then the
  robot, plant, gait and law, and the outcome;
* the verdict (:mod:`~bipedctl.outputs.report.physics`): every check with its number,
  the margins, the motors and the feasibility layer, what happened in order;
* the gait (:mod:`~bipedctl.outputs.report.reference`): its kind (the paper's reading,
  the leg-length rule, an HZD orbit), and for a law that tracks it, how closely and
  within which joint and torque limits;
* the law (:mod:`~bipedctl.outputs.report.laws`): what the law that ran says about
  itself (sliding surfaces, adaptive estimates; an HZD law: the run against its orbit);
* the physical floor (:mod:`~bipedctl.outputs.report.companion`): an ideal-plant run
  beside the same experiment on a real floor, when it was run;
* the paper (:mod:`~bipedctl.outputs.report.paper`): Table 3, the paper's claims and
  the readings taken, only for a scenario that reproduces the paper's experiment;
* the events (:mod:`~bipedctl.outputs.report.event_log`) and the figures.

Nothing here changes a result: the report is a pure function of the summary and
the trajectory.
"""

from __future__ import annotations

from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.outputs.report import (
    companion,
    event_log,
    laws,
    overview,
    paper,
    physics,
    reference,
)
from bipedctl.outputs.report.physics import failure_lines
from bipedctl.outputs.summary import Summary

__all__ = ["failure_lines", "render"]


def render(
    summary: Summary,
    traj: Trajectory,
    figures: list[str] | None = None,
    physical: tuple[Summary, Trajectory] | str | None = None,
) -> str:
    """The report as Markdown; ``physical``: the same scenario on a real floor, or why not."""
    lines = [
        *overview.section(summary, traj),
        *physics.section(summary, traj),
        *reference.section(summary, traj),
        *laws.section(summary, traj),
        *(companion.section(summary, traj, physical) if physical is not None else []),
        *(paper.section(summary, traj) if traj.record.reproduces_paper else []),
        *event_log.section(traj),
    ]
    if figures:
        lines += ["## Figures", ""] + [f"![{f}](figures/{f})" for f in figures]
    return "\n".join(lines).rstrip("\n") + "\n"
