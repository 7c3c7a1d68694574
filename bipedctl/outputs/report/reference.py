"""The report's gait section: the reference the run followed, how closely, within which limits."""

from __future__ import annotations

import numpy as np

from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.outputs.metrics import tracks_reference
from bipedctl.outputs.report.overview import gait_kind
from bipedctl.outputs.report.text import fmt, table
from bipedctl.outputs.summary import Summary


def section(summary: Summary, traj: Trajectory) -> list[str]:
    """The gait: its kind and parameters; tracking and limits for a law that follows it."""
    gait = traj.record.gait
    parameters = gait.parameters
    lines = ["## Gait", "", f"{gait_kind(traj)[0].upper()}{gait_kind(traj)[1:]}.", ""]
    if not tracks_reference(traj):
        return lines + [
            "The gait table sets only when the phase machine expects a touchdown (the SSP"
            " duration bounds the wait); the law does not track its θ_d (logged all the same)."
            " The law's own section below reports the run against its outputs.",
            "",
        ]
    lines += table(("parameter", "value"), [
        ("step length", f"{parameters.step_length_m:.3g} m"),
        ("single / double support", f"{parameters.ssp_duration_s:.3g} s /"
                                    f" {parameters.dsp_duration_s:.3g} s"),
        ("hip height", f"{fmt(parameters.hip_height_m)} m"),
        ("swing clearance", f"{fmt(parameters.clearance_m)} m"),
        ("planned hip speed", f"{fmt(parameters.hip_speed_mps)} m/s"),
        ("start", f"θ̇(0) = {'0' if gait.initial_velocity == 'zero' else 'θ̇_d(0)'}"
                  + (f", reference blended over {gait.reference_blend_s:g} s"
                     if gait.reference_blend_s else "")),
    ])  # fmt: skip
    header = ("θ_i", "max \\|e\\| SSP [rad]", "max \\|e\\| DSP [rad]", "ISE [rad²·s]")
    lines += ["", *table(header, [
        (f"θ{i + 1}", fmt(summary.max_abs_error_ssp[i]), fmt(summary.max_abs_error_dsp[i]),
         fmt(summary.ise_error[i])) for i in range(5)
    ])]  # fmt: skip
    lines += ["", f"Hip height within {summary.max_hip_height_error_m * 100:.2f} cm of its"
                  f" reference; mean hip speed {summary.mean_speed:.3f} m/s against the planned"
                  f" {fmt(parameters.hip_speed_mps)} m/s."]  # fmt: skip
    excess = summary.joint_limit_violation_rad
    beyond = {name: x for name, x in excess.items() if x > 0}
    lines += ["", "Joint limits (" + ("the URDF's" if gait.rule == "leg_length" else "the spec's")
              + f", {len(excess)} joints): "
              + ("all within." if not beyond else "beyond on " + ", ".join(
                  f"{name} by {x:.3g} rad" for name, x in beyond.items()) + ".")]  # fmt: skip
    peaks = np.asarray(summary.peak_joint_torque)
    limits = summary.torque_limits or ()
    nearest = [(name, peak / limit) for name, peak, limit
               in zip(summary.actuator_names, peaks, limits, strict=False)
               if limit not in (None, 0.0)]  # fmt: skip
    if nearest:
        name, share = max(nearest, key=lambda item: item[1])
        lines.append(f"Torques: the nearest to its limit is {name}, at {share * 100:.0f} % of it.")
    return lines + [""]
