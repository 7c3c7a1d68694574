"""report.md of a run: the paper's Table 3 beside ours, its claims checked, the readings taken.

Every claim is marked **held**, **not held** or **not checkable**, with the number
behind the mark and the criterion used. Nothing here changes a result: the report
is a pure function of the metrics and the trajectory.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bipedctl.hybrid.trajectory import PHASE_CODES, Trajectory
from bipedctl.outputs.metrics import (
    contact_timeline,
    headline_figures,
    validity_verdict,
)
from bipedctl.outputs.summary import Summary
from bipedctl.outputs.tables import markdown_cell as _cell
from bipedctl.outputs.verdict import SLIP_TOLERANCE_M

#: Table 3 of the paper. τ3's exponent is illegible in the source ("5.33 × 10^∘").
PAPER_TABLE_3_ISE_ERROR = (0.0834, 0.0053, 6.7e-4, 2.9821, 0.375)
PAPER_TABLE_3_ISE_TORQUE: tuple[float | None, ...] = (8.87e8, 6.66e8, None, 1.04e7, 2.25e6)
#: The paper's hip-height claim (sec. 5): "the error of hip in y-direction was less than 1 cm".
PAPER_HIP_ERROR_BOUND_M = 0.01
#: Chattering criterion: total variation of u over that of u smoothed over this window.
SMOOTHING_WINDOW_S = 0.02
CHATTERING_RATIO_BOUND = 1.5

READINGS = (
    "Angles: absolute link angles with σ = (+1, +1, +1, −1, −1) (errata §1); Table 1's d_i "
    "measured from the joint nearer the stance foot; I_i read as kg·m² about the COM.",
    "Dynamics from Pinocchio, not eqs. (3)–(4): as printed they describe the robot hanging "
    "below its stance foot; the corrected closed form is checked against Pinocchio in the tests.",
    "Gait: reading R1, SL = 0.6 m (the printed SL = 0.7 m is out of the legs' reach for the "
    "first ~0.08 s of SSP), T_S = 0.6 s, T_D = 0.1 s, H_m = 0.05 m at T_S/2, hip at 0.6 m, "
    "S_S0 = 0.12 m, constant hip speed (SL/2)/(T_S + T_D) = 0.43 m/s (the paper's 1 m/s is "
    "unreachable with these legs and timings).",
    "θ4(0) = −0.1291 rad (the printed −0.01291 puts the swing foot 3.5 cm off); θ̇(0) = 0 as "
    "printed, so the run starts with a velocity error.",
    "ANFTSM: β_SSP = 5/3 (Table 2's 5.3 violates 1 < β < 2 and makes (30) singular); "
    "adaptation elementwise with δ̂(0) = 0; sign(S) literal.",
    "DSP: the commanded Tθ = T̄eq + T̄au is applied directly, never (I − L1L2)⁻¹ (a singular "
    "rank-3 projector); joint torques by minimum-norm allocation with the rear ankle free; the "
    "DSP reference is built from the actual touchdown point and time.",
    "Disturbances: +20 % on every mass and inertia (plant only), 5 kg at the torso COM from "
    "0.5 s, 5 N·m on the torso from 0.4 s for a stated duration (the paper gives no unit or "
    "duration); the torso torque enters inside the DSP constraint solve.",
    "Impact: plastic, both feet (double impact); both normal impulses are reported with sign.",
)


def _percent(value: float) -> str:
    """A percentage [%] to two significant digits: 0.31 %, 4.2 %, 54 %."""
    return "0 %" if value == 0 else f"{value:.2g} %" if value < 10 else f"{value:.0f} %"


def _fmt(value: float | None, digits: int = 3) -> str:
    if value is None:
        return "—"
    return f"{value:.{digits}g}"


def chattering_ratio(traj: Trajectory) -> np.ndarray:
    """Per actuator: total variation of u over that of u smoothed by a moving average.

    1 for a smooth signal; much larger when the torque switches at the control rate.
    """
    if len(traj) < 3:
        return np.ones(traj.u.shape[1])
    dt = float(np.median(np.diff(traj.t_s)))
    width = max(int(round(SMOOTHING_WINDOW_S / dt)), 1)
    kernel = np.ones(width) / width
    ratios = []
    for column in traj.u.T:
        padded = np.concatenate([np.full(width, column[0]), column, np.full(width, column[-1])])
        smooth = np.convolve(padded, kernel, mode="same")[width:-width]
        raw_tv = np.abs(np.diff(column)).sum()
        smooth_tv = np.abs(np.diff(smooth)).sum()
        ratios.append(raw_tv / smooth_tv if smooth_tv > 0 else 1.0)
    return np.array(ratios)


def claims(summary: Summary, traj: Trajectory) -> list[tuple[str, str, str]]:
    """(claim, verdict, evidence) for each of the paper's stated claims."""
    rows = []
    hip = summary.max_hip_height_error_m
    rows.append(
        (
            "hip z error < 1 cm (sec. 5)",
            "held" if hip < PAPER_HIP_ERROR_BOUND_M else "not held",
            f"max |z_hip − z_hip,d| = {hip * 100:.2f} cm",
        )
    )
    peaks = np.asarray(summary.peak_joint_torque)
    limits = np.asarray(summary.torque_limits or [np.inf] * len(peaks), dtype=float)
    names = summary.actuator_names or [str(i) for i in range(len(peaks))]
    over = [f"{n} {p:.0f} > {lim:.0f} N·m" for n, p, lim in zip(names, peaks, limits, strict=True)
            if p > lim]  # fmt: skip
    rows.append(
        (
            "torques within their allowable limits (sec. 5)",
            "not checkable against the paper",
            "the paper states no limits; against our spec's limits: "
            + ("all within" if not over else "exceeded: " + "; ".join(over))
            + f" (peaks {', '.join(f'{p:.0f}' for p in peaks)} N·m)",
        )
    )
    margin = summary.zmp_min_margin_m
    rows.append(
        (
            "ZMP always in the support polygon (sec. 1, 6)",
            "not checkable against the paper",
            "point feet, no foot size in the paper; against our assumed sole: "
            + ("no ZMP" if margin is None else
               f"min margin {margin * 100:.1f} cm, outside on "
               f"{(summary.zmp_outside_fraction or 0.0) * 100:.0f} % of the samples"),
        )
    )  # fmt: skip
    ratio = chattering_ratio(traj)
    rows.append(
        (
            "control inputs chattering-free (abstract, sec. 4)",
            "held" if ratio.max() < CHATTERING_RATIO_BOUND else "not held",
            f"total variation of u / of u smoothed over {SMOOTHING_WINDOW_S * 1e3:.0f} ms: "
            f"max {ratio.max():.2f} (criterion < {CHATTERING_RATIO_BOUND}); chattering "
            f"{', '.join(f'{c:.0f}' for c in summary.chattering)} N·m/s",
        )
    )
    rows.append(
        (
            "the robot walks at 1 m/s (sec. 5)",
            "not held",
            f"mean hip speed {summary.mean_speed:.3f} m/s; with these legs and timings the "
            "body advances SL/2 per step, 0.43 m/s under R1",
        )
    )
    if "S" in traj.internals:
        surfaces = np.abs(traj.internals["S"])
        ends = _phase_ends(traj)
        at_ends = ", ".join(f"{label} {surfaces[i].max():.2g}" for label, i in ends)
        converged = all(surfaces[i].max() < 1e-2 for _, i in ends)
        rows.append(
            (
                "sliding surfaces converge to zero fast (Fig. 8)",
                "held" if converged else "not held",
                f"max |S_i| at the end of each phase: {at_ends} (criterion < 0.01)",
            )
        )
    paper_excess = summary.paper_limit_violation_rad
    if paper_excess is not None:
        rows.append(
            (
                "joint angles within the sec. 3 limits",
                "held" if max(paper_excess) == 0.0 else "not held",
                "largest excursion beyond the limits per θ_i: "
                + ", ".join(f"{x:.3g}" for x in paper_excess)
                + " rad; URDF joints: "
                + ", ".join(f"{k} {v:.3g}" for k, v in summary.joint_limit_violation_rad.items())
                + " rad",
            )
        )
    normal = summary.min_normal_force
    friction = summary.max_friction_ratio
    mu = summary.friction_coefficient
    pulls = ("the ground would have to pull" if summary.contact_model == "ideal"
             else "the foot was off the ground")  # fmt: skip
    slips = max(summary.max_slip_distance_m)
    held = normal is not None and normal > 0 and (friction or 0.0) <= (mu or np.inf)
    rows.append(
        (
            "no slip, no lift-off (assumed, sec. 2)",
            "held" if held and slips <= SLIP_TOLERANCE_M else "not held",
            f"min normal force {_fmt(normal)} N (≤ 0 on "
            f"{summary.tensile_contact_fraction * 100:.0f} % of the foot-on-ground samples: "
            f"{pulls}); max |F_x|/F_z {_fmt(friction)} where F_z > 0 (μ = {_fmt(mu)}); largest"
            f" slide of a foot while down {slips * 100:.1f} cm",
        )
    )
    return rows


def failure_lines(
    name: str, summary: Summary, traj: Trajectory, markdown: bool = True
) -> list[str]:
    """Bullets: why the run ``name`` fell or is not physical (none if neither).

    Markdown (the name in bold, pipes escaped), or plain text for a terminal.
    """
    cell = _cell if markdown else str
    who = f"**{name}**" if markdown else name
    lines = []
    if summary.fell:
        lines.append(f"* {who} fell at t = {summary.sim_time:.3f} s:"
                     f" {cell(str(summary.fall_reason))}")  # fmt: skip
    elif summary.outcome != "walked":
        why = f": {summary.stop_reason}" if summary.stop_reason else ""
        lines.append(f"* {who} {summary.outcome} at t = {summary.sim_time:.3f} s{why}")
    lines += [f"* {who} not physical: {cell(reason)}" for reason in
              summary.validity_reasons]  # fmt: skip
    if lines:
        binding = summary.actuation.binding
        if binding:
            top, stats = next(iter(binding.items()))
            share = _percent(100 * stats.fraction)
            lines.append(
                f"  * the feasibility layer was bound most by {cell(top)} ({share} of the"
                f" samples, first at t = {stats['first_t_s']:.3f} s)"
            )
        timeline = contact_timeline(traj)
        if timeline:
            t_s, what = timeline[0]
            lines.append(f"  * first: {cell(what)} at t = {t_s:.3f} s")
    return lines


def physics_section(summary: Summary, traj: Trajectory) -> list[str]:
    """Markdown lines: the plant, whether the run is physically valid and why, what happened."""
    model = summary.contact_model
    feet = "soles (heel and toe)" if traj.record.robot.soles else "point feet"
    plant = (
        "ideal: bilateral feet held by the phase machine, plastic impacts (the paper's model)"
        if model == "ideal"
        else "frictional: unilateral contact points with Coulomb friction"
    )
    limits = "on" if summary.torque_limits_applied else "off (the paper states none)"
    actuation = summary.actuation
    if actuation.layer == "feasibility layer":
        layer = (
            "the feasibility layer between the controller and the motors (it changed the"
            f" command on {_percent(100 * actuation.changed_fraction)} of the samples; none"
            f" deliverable on {_percent(100 * actuation.infeasible_fraction)})"
        )
    else:
        layer = "the paper's maps (Tθ to joint torques, the DSP split of least norm)"
    lines = [
        "## Physics",
        "",
        f"Plant {plant}; {feet}; μ = {_fmt(summary.friction_coefficient)};"
        f" torque limits {limits}; actuation: {layer}.",
        "",
        "**Physically valid: " + ("yes**" if summary.physically_valid else "no**"),
    ]
    solver = summary.contact_solver
    if solver and solver.unconverged_steps:
        lines.insert(3, (
            f"Contact solver: {solver.unconverged_steps} of {solver.steps} steps stopped at"
            " the iteration limit short of the solver's tolerance"
            + (f" ({solver.tolerance_Ns:g} N·s; worst residual {solver.worst_residual:.2g})"
               if solver.tolerance_Ns is not None and solver.worst_residual is not None else "")
            + "."
        ))  # fmt: skip
    lines += [f"* {_cell(reason)}" for reason in summary.validity_reasons]
    names = summary.actuator_names
    at_limit = "at its limit" if summary.torque_limits_applied else "over its limit"
    lines += ["", "| actuator | peak asked [N·m] | peak applied [N·m] | limit [N·m]"
              f" | {at_limit} |", "|---|---|---|---|---|"]  # fmt: skip
    for k, name in enumerate(names):
        limit = (summary.torque_limits or [None] * len(names))[k]
        lines.append(
            f"| {name} | {summary.peak_joint_torque_command[k]:.1f} |"
            f" {summary.peak_joint_torque[k]:.1f} | {_fmt(limit)} |"
            f" {_percent(100 * summary.saturation_fraction[k])} |"
        )
    if actuation.binding:
        lines += ["", "| constraint the layer held | samples | first at [s] |", "|---|---|---|"]
        for name, stats in list(actuation.binding.items())[:6]:
            lines.append(f"| {_cell(name)} | {_percent(100 * stats['fraction'])} |"
                         f" {stats['first_t_s']:.3f} |")  # fmt: skip
    timeline = contact_timeline(traj)
    if timeline or traj.fell:
        lines += ["", "What happened, in order (first occurrences):", ""]
        lines += [f"* t = {t_s:.3f} s: {_cell(what)}" for t_s, what in timeline]
        if traj.fell:
            lines.append(f"* t = {summary.sim_time:.3f} s: fell ({summary.fall_reason})")
    return lines + [""]


def _phase_ends(traj: Trajectory) -> list[tuple[str, int]]:
    changes = np.flatnonzero(np.diff(traj.phase) != 0)
    ends = [(("SSP" if traj.phase[i] == PHASE_CODES["ssp"] else "DSP"), int(i)) for i in changes]
    if len(traj):
        last = "SSP" if traj.phase[-1] == PHASE_CODES["ssp"] else "DSP"
        ends.append((last, len(traj) - 1))
    return ends


def physical_floor_section(
    summary: Summary, ideal: Trajectory, physical: tuple[Summary, Trajectory] | str
) -> list[str]:
    """Markdown lines: this (ideal) run beside the same scenario on a physical floor."""
    lines = ["## On a physical floor", ""]
    if isinstance(physical, str):
        return lines + [f"Not run: {_cell(physical)}", ""]
    other, traj = physical
    lines += [
        "The same controller, gait and disturbances on the frictional plant: soles (heel and"
        f" toe), Coulomb friction μ = {_fmt(other.friction_coefficient)}, the motors'"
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

    columns = [_side_by_side_cells(summary), _side_by_side_cells(other)]
    for (label, ideal_cell), (_, physical_cell) in zip(*columns, strict=True):
        lines.append(f"| {label} | {ideal_cell} | {physical_cell} |")
    lines += [""] + failure_lines("physical floor", other, traj) + [""]
    return lines


def _side_by_side_cells(summary: Summary) -> list[tuple[str, str]]:
    """(row label, cell) of one run for the "On a physical floor" table."""
    figures = headline_figures(summary)
    fell = f" ({_cell(str(summary.fall_reason))})" if summary.fell else ""
    return [
        ("outcome", summary.outcome + fell),
        ("steps completed", str(figures["steps"])),
        ("physically valid", _cell(validity_verdict(summary))),
        ("ISE e, Σ over θ_i [rad²·s]", _fmt(figures["ise_total"])),
        ("max abs e [rad]", _fmt(figures["max_error"])),
        ("max hip z error [cm]", f"{figures['hip_z_error_cm']:.2f}"),
        ("peak abs u [N·m]", _fmt(figures["peak_u"])),
        ("min normal force [N]", _fmt(figures["min_normal"])),
        ("max abs F_x / F_z", _fmt(figures["friction"])),
        ("torque at or over its limit (max over motors)", _percent(figures["saturated"])),
        ("command changed by the layer", _percent(figures["changed"])),
    ]


def render(
    summary: Summary,
    traj: Trajectory,
    figures: list[str] | None = None,
    physical: tuple[Summary, Trajectory] | str | None = None,
) -> str:
    """The report as Markdown; ``physical``: the same scenario on a real floor, or why not."""
    record = traj.record
    integrator = "RK4" if record.plant.holds_feet else "contact time step"
    lines = [
        f"# {record.scenario}: {record.controller.name} on {record.robot.name}",
        "",
        f"Plant: {record.robot.plant_robot}, {summary.contact_model} contacts. Control"
        f" {record.plant.control_rate_hz:g} Hz (zero-order hold), plant {integrator}"
        f" {record.plant.plant_dt_s * 1e3:g} ms.",
        "",
        "| outcome | value |",
        "|---|---|",
        f"| outcome | {summary.outcome}"
        + (f" ({summary.fall_reason})" if summary.fell else "")
        + (f" ({_cell(summary.stop_reason)}; the run is incomplete)" if summary.stop_reason else "")
        + " |",
        "| physically valid | " + ("yes" if summary.physically_valid else "no") + " |",
        f"| steps completed | {summary.steps_completed} of {record.steps_requested} |",
        f"| simulated time | {summary.sim_time:.3f} s |",
        f"| wall time | {summary.wall_time:.3f} s |",
        f"| mean hip speed | {summary.mean_speed:.3f} m/s |",
        "",
        *physics_section(summary, traj),
        *(physical_floor_section(summary, traj, physical) if physical is not None else []),
        "## Table 3: integral square errors and torques",
        "",
        "ISE = ∫ x² dt over the run. The paper does not say which torque its τ_i are; we give "
        "both the generalized torque Tθ_i (conjugate to θ_i, what the control law outputs) and "
        "the joint torques u (what the motors apply).",
        "",
        "| | paper | ours |",
        "|---|---|---|",
    ]
    for i in range(5):
        lines.append(f"| e{i + 1} [rad²·s] | {_fmt(PAPER_TABLE_3_ISE_ERROR[i])} | "
                     f"{_fmt(summary.ise_error[i])} |")  # fmt: skip
    for i in range(5):
        paper = PAPER_TABLE_3_ISE_TORQUE[i]
        shown = "5.33×10^? (exponent illegible)" if paper is None else _fmt(paper)
        lines.append(f"| Tθ{i + 1} [N²·m²·s] | {shown} | {_fmt(summary.ise_torque[i])} |")
    names = summary.actuator_names
    for name, value in zip(names, summary.ise_joint_torque, strict=False):
        lines.append(f"| u {name} [N²·m²·s] | — | {_fmt(value)} |")
    lines += [
        "",
        "The paper's torque ISEs (up to 8.87e8 N²·m²·s) would need torques of tens of "
        "thousands of N·m over 0.7 s; they are consistent with β = 5.3, the inverse of a "
        "singular matrix or the infeasible gait, not with a walking robot.",
        "",
        f"Max |e_i| [rad]: {', '.join(_fmt(x) for x in summary.max_abs_error)}.",
        "",
        "## The paper's claims",
        "",
        "| claim | verdict | evidence |",
        "|---|---|---|",
    ]
    lines += [f"| {_cell(c)} | **{v}** | {_cell(e)} |" for c, v, e in claims(summary, traj)]
    lines += ["", "## Events", "", "| t [s] | event | details |", "|---|---|---|"]
    for event in traj.events:
        details = {k: v for k, v in event.as_dict().items() if k not in ("kind", "t_s")}
        lines.append(f"| {event.t_s:.4f} | {event.kind} | {_cell(_event_details(details))} |")
    lines += ["", "## Readings that differ from the printed paper", ""]
    lines += [f"* {reading}" for reading in READINGS]
    lines += ["", "Source: `docs/errata.md`; each reading is tested in `tests/`."]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{f}](figures/{f})" for f in figures]
    return "\n".join(lines) + "\n"


def _event_details(details: dict[str, Any]) -> str:
    parts = []
    for key, value in details.items():
        if isinstance(value, float):
            parts.append(f"{key} {value:.4g}")
        elif isinstance(value, dict):
            inner = ", ".join(f"{k} {np.round(v, 4).tolist()}" for k, v in value.items())
            parts.append(f"{key}: {inner}")
        elif isinstance(value, list):
            parts.append(f"{key} {np.round(value, 4).tolist()}")
        else:
            parts.append(f"{key} {value}")
    return "; ".join(parts)
