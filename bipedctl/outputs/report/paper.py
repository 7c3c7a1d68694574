"""The report's paper section, for a scenario that reproduces the seed paper's experiment.

The paper's Table 3 beside ours, each of its claims marked **held**, **not held**
or **not checkable** with the number behind the mark and the criterion used, and
the readings taken where the printed paper contradicts itself (docs/errata.md).
Only a scenario with ``reproduces_paper = true`` gets it.
"""

from __future__ import annotations

import numpy as np

from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.outputs.report.laws import phase_ends
from bipedctl.outputs.report.text import cell, fmt
from bipedctl.outputs.summary import Summary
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
        ends = phase_ends(traj)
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
    pulls = ("the ground would have to pull" if traj.record.plant.holds_feet
             else "the foot was off the ground")  # fmt: skip
    slips = max(summary.max_slip_distance_m)
    held = normal is not None and normal > 0 and (friction or 0.0) <= (mu or np.inf)
    rows.append(
        (
            "no slip, no lift-off (assumed, sec. 2)",
            "held" if held and slips <= SLIP_TOLERANCE_M else "not held",
            f"min normal force {fmt(normal)} N (≤ 0 on "
            f"{summary.tensile_contact_fraction * 100:.0f} % of the foot-on-ground samples: "
            f"{pulls}); max |F_x|/F_z {fmt(friction)} where F_z > 0 (μ = {fmt(mu)}); largest"
            f" slide of a foot {slips * 100:.1f} cm",
        )
    )
    return rows


def section(summary: Summary, traj: Trajectory) -> list[str]:
    """Table 3 beside ours, the paper's claims, the readings (module docstring)."""
    lines = [
        "## The paper's experiment: Table 3",
        "",
        "ISE = ∫ x² dt over the run. The paper does not say which torque its τ_i are; we give "
        "both the generalized torque Tθ_i (conjugate to θ_i, what the control law outputs) and "
        "the joint torques u (what the motors apply).",
        "",
        "| | paper | ours |",
        "|---|---|---|",
    ]
    for i in range(5):
        lines.append(f"| e{i + 1} [rad²·s] | {fmt(PAPER_TABLE_3_ISE_ERROR[i])} | "
                     f"{fmt(summary.ise_error[i])} |")  # fmt: skip
    for i in range(5):
        paper = PAPER_TABLE_3_ISE_TORQUE[i]
        shown = "5.33×10^? (exponent illegible)" if paper is None else fmt(paper)
        lines.append(f"| Tθ{i + 1} [N²·m²·s] | {shown} | {fmt(summary.ise_torque[i])} |")
    for name, value in zip(summary.actuator_names, summary.ise_joint_torque, strict=False):
        lines.append(f"| u {name} [N²·m²·s] | — | {fmt(value)} |")
    lines += [
        "",
        "The paper's torque ISEs (up to 8.87e8 N²·m²·s) would need torques of tens of "
        "thousands of N·m over 0.7 s; they are consistent with β = 5.3, the inverse of a "
        "singular matrix or the infeasible gait, not with a walking robot.",
        "",
        f"Max |e_i| [rad]: {', '.join(fmt(x) for x in summary.max_abs_error)}.",
        "",
        "## The paper's claims",
        "",
        "| claim | verdict | evidence |",
        "|---|---|---|",
    ]
    lines += [f"| {cell(c)} | **{v}** | {cell(e)} |" for c, v, e in claims(summary, traj)]
    lines += ["", "## Readings that differ from the printed paper", ""]
    lines += [f"* {reading}" for reading in READINGS]
    return lines + ["", "Source: `docs/errata.md`; each reading is tested in `tests/`.", ""]
