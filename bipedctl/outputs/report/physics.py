"""The report's verdict: every check with its number, the margins, the motors, what happened."""

from __future__ import annotations

from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.outputs.metrics import contact_timeline
from bipedctl.outputs.report.text import cell, fmt, percent, table
from bipedctl.outputs.summary import Check, Summary

#: Why a check that holds by construction is not a finding, per plant kind.
BY_CONSTRUCTION = (
    "On this plant the contact model keeps every contact unilateral and inside its "
    "friction cone at every point, and the motors clip at their limits: tension, friction, "
    "CoP and torque hold by construction. They pass, and say nothing about the controller "
    "or the gait; the plan checks and the margins do."
)


def _quantity(x: float | None, unit: str, mm_format: str, other_format: str) -> str:
    """A check's number in its unit: metres as mm, seconds as ms, a share in %."""
    if x is None:
        return "—"
    if unit == "m":
        return f"{x * 1e3:{mm_format}} mm"
    if unit == "s":
        return f"{x * 1e3:.0f} ms"
    if unit == "of samples":
        return percent(100 * x)
    return f"{x:{other_format}} {unit}"


def _value(check: Check) -> str:
    return _quantity(check.value, check.unit, ".2f", ".3g")


def _limit(check: Check) -> str:
    return _quantity(check.limit, check.unit, "g", "g")


def _result(check: Check) -> str:
    if check.by_construction:
        return "holds by construction"
    return "holds" if check.passed else "**fails**"


def section(summary: Summary, traj: Trajectory) -> list[str]:
    """The three parts of the verdict, the motors, the feasibility layer, what happened."""
    checks = summary.checks or ()
    margins = summary.margins
    physics = [c for c in checks if c.group == "physics"]
    lines = ["## Verdict", ""]
    if summary.physics_respected is not None:
        lines += [
            f"* **Physics respected: {'yes' if summary.physics_respected else 'no'}**"
            + (" (by construction on this plant)" if physics and all(
                c.by_construction for c in physics) else ""),
            f"* **Plan held: {'yes' if summary.plan_held else 'no'}**",
            f"* **Physically valid: {'yes' if summary.physically_valid else 'no'}** (physics"
            " respected and plan held)",
            "",
        ]  # fmt: skip
    if physics and all(c.by_construction for c in physics):
        lines += [BY_CONSTRUCTION, ""]
    rows = [(c.group, c.name, _result(c), _value(c), _limit(c), c.detail) for c in checks]
    lines += table(("part", "check", "result", "value", "limit", "what was found"), rows)
    if margins is not None:
        cop = "—" if margins.cop_margin_m is None else f"{margins.cop_margin_m * 1e3:.1f} mm"
        lines += [
            "",
            f"Margins: friction use {fmt(margins.friction_use)} (1: a foot slid), CoP"
            f" {cop} inside the sole, torque {fmt(margins.torque_margin_Nm)} N·m below the"
            f" nearest limit, least load of a relied-on foot {fmt(margins.min_normal_force_N)} N.",
        ]
    solver = summary.contact_solver
    if solver and solver.unconverged_steps:
        lines += ["", (
            f"Contact solver: {solver.unconverged_steps} of {solver.steps} steps stopped at the"
            " iteration limit short of its tolerance"
            + (f" ({solver.tolerance_Ns:g} N·s; worst residual {solver.worst_residual:.2g})"
               if solver.tolerance_Ns is not None and solver.worst_residual is not None else "")
            + "."
        )]  # fmt: skip
    lines += _motors(summary) + _layer(summary)
    timeline = contact_timeline(traj)
    if timeline or traj.fell:
        lines += ["", "What happened, in order (first occurrences):", ""]
        lines += [f"* t = {t_s:.3f} s: {cell(what)}" for t_s, what in timeline]
        if traj.fell:
            lines.append(f"* t = {summary.sim_time:.3f} s: fell ({summary.fall_reason})")
    return lines + [""]


def _motors(summary: Summary) -> list[str]:
    at_limit = "at its limit" if summary.torque_limits_applied else "over its limit"
    limits = summary.torque_limits or (None,) * len(summary.actuator_names)
    rows = [(name, f"{summary.peak_joint_torque_command[k]:.1f}",
             f"{summary.peak_joint_torque[k]:.1f}", fmt(limits[k]),
             percent(100 * summary.saturation_fraction[k]))
            for k, name in enumerate(summary.actuator_names)]  # fmt: skip
    header = ("actuator", "peak asked [N·m]", "peak applied [N·m]", "limit [N·m]", at_limit)
    return ["", *table(header, rows)]


def _layer(summary: Summary) -> list[str]:
    actuation = summary.actuation
    if actuation.layer != "feasibility layer":
        return ["", "Actuation: the paper's maps (Tθ to joint torques, the DSP split of least"
                    " norm), which ask nothing of the floor."]  # fmt: skip
    lines = ["", f"The feasibility layer changed the command on"
                 f" {percent(100 * actuation.changed_fraction)} of the samples (none deliverable"
                 f" on {percent(100 * actuation.infeasible_fraction)})."]  # fmt: skip
    if actuation.binding:
        rows = [(name, percent(100 * use.fraction), f"{use.first_t_s:.3f}")
                for name, use in list(actuation.binding.items())[:6]]  # fmt: skip
        lines += ["", *table(("constraint the layer held", "samples", "first at [s]"), rows)]
    return lines


def failure_lines(
    name: str, summary: Summary, traj: Trajectory, markdown: bool = True
) -> list[str]:
    """Bullets: why the run ``name`` fell or is not physically valid (none if neither).

    Markdown (the name in bold, pipes escaped), or plain text for a terminal.
    """
    text = cell if markdown else str
    who = f"**{name}**" if markdown else name
    lines = []
    if summary.fell:
        lines.append(f"* {who} fell at t = {summary.sim_time:.3f} s:"
                     f" {text(str(summary.fall_reason))}")  # fmt: skip
    elif summary.outcome != "walked":
        why = f": {summary.stop_reason}" if summary.stop_reason else ""
        lines.append(f"* {who} {summary.outcome} at t = {summary.sim_time:.3f} s{why}")
    lines += [f"* {who} not physically valid: {text(reason)}"
              for reason in summary.validity_reasons]  # fmt: skip
    if lines:
        binding = summary.actuation.binding
        if binding:
            top, use = next(iter(binding.items()))
            share = percent(100 * use.fraction)
            lines.append(
                f"  * the feasibility layer was bound most by {text(top)} ({share} of the"
                f" samples, first at t = {use.first_t_s:.3f} s)"
            )
        timeline = contact_timeline(traj)
        if timeline:
            t_s, what = timeline[0]
            lines.append(f"  * first: {text(what)} at t = {t_s:.3f} s")
    return lines
