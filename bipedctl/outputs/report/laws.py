r"""The report's law section: what each control law contributes about itself.

A law's section is looked up by its registry name (:data:`SECTIONS`); a law
without one (a plug-in) gets none, its tracking being the gait section's.

* sliding-mode laws (``anftsm``, ``nftsm``, ``smc``): the sliding surfaces at the end
  of each phase, and ANFTSM's adaptive estimates at the end of the run;
* ``hzd``: the run against its orbit: the virtual-constraint outputs y and ẏ, the
  speed, step length and duration against the design, the step-to-step
  convergence of the step duration against the designed Poincaré eigenvalue
  (T_k − T* shrinks by the restricted map's |λ| per step, to first order), the
  cost of transport against the design's, and the stance ankle's torque (none: the
  ankles have no motor).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bipedctl.hybrid import events
from bipedctl.hybrid.trajectory import PHASE_CODES, Trajectory
from bipedctl.hzd.hzd_gait import load_gait
from bipedctl.outputs.metrics import mechanical_work_J, sample_weights_s
from bipedctl.outputs.report.text import fmt, table
from bipedctl.outputs.summary import Summary

Section = Callable[[Summary, Trajectory], list[str]]


def phase_ends(traj: Trajectory) -> list[tuple[str, int]]:
    """(phase, last sample) of every phase of the run, in order."""
    changes = np.flatnonzero(np.diff(traj.phase) != 0)
    ends = [(("SSP" if traj.phase[i] == PHASE_CODES["ssp"] else "DSP"), int(i)) for i in changes]
    if len(traj):
        last = "SSP" if traj.phase[-1] == PHASE_CODES["ssp"] else "DSP"
        ends.append((last, len(traj) - 1))
    return ends


def sliding(summary: Summary, traj: Trajectory) -> list[str]:
    """The sliding surfaces S at each phase's end; ANFTSM's estimates at the run's end."""
    if "S" not in traj.internals:
        return []
    surfaces = np.abs(traj.internals["S"])
    ends = phase_ends(traj)
    lines = [f"## The law: {traj.record.controller.name}", "",
             "Largest |S_i| at the end of each phase (a surface reached stays at 0):",
             ""]  # fmt: skip
    lines += table(
        ("phase end", "t [s]", "max \\|S_i\\|"),
        [(label, f"{traj.t_s[i]:.3f}", fmt(surfaces[i].max())) for label, i in ends],
    )
    estimates = {k: v for k, v in traj.internals.items() if k.startswith("delta")}
    if estimates:
        lines += ["", "Adaptive estimates at the end of the run: " + "; ".join(
            f"{name} {np.round(np.asarray(value[-1]).ravel(), 3).tolist()}"
            for name, value in estimates.items()) + "."]  # fmt: skip
    return lines + [""]


def step_durations_s(traj: Trajectory) -> np.ndarray:
    """Durations of the steps between successive leg swaps [s]."""
    swaps = [swap.t_s for swap in traj.events_of(events.Swap)]
    return np.diff(swaps)


def step_lengths_m(traj: Trajectory) -> np.ndarray:
    """Front foot minus rear foot x at each leg swap [m]."""
    lengths = []
    for swap in traj.events_of(events.Swap):
        n = min(int(np.searchsorted(traj.t_s, swap.t_s)), len(traj) - 1)
        new = ("left", "right").index(swap.new_stance)
        lengths.append(traj.feet_position_m[n, new, 0] - traj.feet_position_m[n, 1 - new, 0])
    return np.array(lengths)


def convergence_rate(deviations: np.ndarray) -> float | None:
    """Per-step factor r of |d_k| ≈ C r^k (least squares on log |d_k|); None below 3 steps."""
    magnitude = np.abs(deviations)
    usable = magnitude > 1e-9
    if usable.sum() < 3:
        return None
    k = np.flatnonzero(usable)
    slope = np.polyfit(k, np.log(magnitude[usable]), 1)[0]
    return float(np.exp(slope))


def cost_of_transport(traj: Trajectory) -> float | None:
    """Mechanical work per weight and distance, ∫ Σ|u φ̇| dt / (m g Δx_hip)."""
    distance = float(traj.hip_position_m[-1, 0] - traj.hip_position_m[0, 0]) if len(traj) else 0.0
    if distance <= 0:
        return None
    work = mechanical_work_J(traj, sample_weights_s(traj))
    return work / (traj.record.robot.total_mass_kg * 9.81 * distance)


def hzd(summary: Summary, traj: Trajectory) -> list[str]:
    """The run against its HZD orbit (module docstring)."""
    gait_name = traj.record.controller.parameters.get("gait", "auto")
    gait = load_gait(traj.record.robot.name if gait_name == "auto" else str(gait_name))
    design = gait.design
    y, dy = np.asarray(traj.internals["y"]), np.asarray(traj.internals["dy"])
    durations, lengths = step_durations_s(traj), step_lengths_m(traj)
    target = float(design.get("step_duration_s", np.nan))
    rate = convergence_rate(durations - target) if durations.size else None
    eigenvalue = design.get("restricted_eigenvalue")
    names = traj.record.robot.actuator_names
    ankles = [names.index(f"{side}_ankle") for side in ("left", "right")]
    last = traj.t_s >= traj.t_s[-1] - (durations[-1] if durations.size else 0.0)
    cot = cost_of_transport(traj)
    lines = ["## The law: hzd, against its orbit", "",
             f"Gait `{gait_name}` (designed for {gait.robot}; `bipedctl hzd check` recomputes"
             " its orbit).", ""]  # fmt: skip
    rows = [
        ("speed [m/s]", fmt(design.get("speed_mps")), f"{summary.mean_speed:.3g}"),
        ("step length [m]", fmt(design.get("step_length_m")),
         fmt(float(np.mean(lengths[1:]))) if lengths.size > 1 else "—"),
        ("step duration [s]", fmt(target),
         fmt(float(np.mean(durations[1:]))) if durations.size > 1 else "—"),
        ("step-to-step factor of T_k − T*", f"|λ| = {fmt(abs(eigenvalue))}"
         if eigenvalue is not None else "—", fmt(rate)),
        ("cost of transport", fmt(design.get("cost_of_transport")), fmt(cot)),
    ]  # fmt: skip
    lines += table(("", "design", "this run"), rows)
    lines += [
        "",
        f"Outputs y = H₀θ − h_d(s): max |y| {np.abs(y).max():.3g} rad over the run,"
        f" {np.abs(y[last]).max():.3g} rad over the last step; max |ẏ|"
        f" {np.abs(dy).max():.3g} rad/s ({np.abs(dy[last]).max():.3g} over the last step).",
        f"Stance ankle torque: max |u| {np.abs(traj.u[:, ankles]).max():.3g} N·m (the ankles"
        " have no motor).",
        "",
    ]
    return lines


#: The law sections by registry name.
SECTIONS: dict[str, Section] = {"anftsm": sliding, "nftsm": sliding, "smc": sliding, "hzd": hzd}


def section(summary: Summary, traj: Trajectory) -> list[str]:
    """The law's own section, if it has one."""
    contribute = SECTIONS.get(traj.record.controller.name)
    return contribute(summary, traj) if contribute is not None else []
