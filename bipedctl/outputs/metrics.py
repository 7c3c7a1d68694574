r"""Metrics: pure functions of a :class:`~bipedctl.hybrid.trajectory.Trajectory`.

Integrals over the run use the control samples with the zero-order-hold weight of
each sample (its interval to the next one, the last one up to the end of the run):
:math:`\mathrm{ISE}(x) = \sum_n x_n^2 Δt_n`. :func:`summarize` gives the dict
written to ``metrics.json``.

**Physical validity** is :mod:`bipedctl.outputs.verdict`'s: physics respected (a
finding on a plant that holds its feet, by construction on a floor), plan held
(within stated tolerances) and margins, all from the plant's contact report.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bipedctl.actuation.feasibility_layer import FeasibilityStatus
from bipedctl.gait.zmp import support_interval_m, zmp_margin_m, zmp_x
from bipedctl.hybrid import events
from bipedctl.hybrid.trajectory import PHASE_CODES, Trajectory
from bipedctl.outputs import verdict
from bipedctl.outputs.summary import (
    FORMAT_VERSION,
    ActuationSummary,
    BindingUse,
    Summary,
    TouchdownSummary,
)
from bipedctl.plant.interface import ContactStatus
from bipedctl.robot.spec import SoleSpec

#: Slack on the force and torque comparisons (solver tolerances) [N, N·m].
_FORCE_SLACK = verdict.FORCE_SLACK


def sample_weights_s(traj: Trajectory) -> np.ndarray:
    """Δt_n of each sample [s]: the hold interval up to the next sample / the end."""
    if len(traj) == 0:
        return np.zeros(0)
    end = traj.result.sim_time_s
    return np.diff(traj.t_s, append=max(end, float(traj.t_s[-1])))


def ise(signal: np.ndarray, weights_s: np.ndarray) -> np.ndarray:
    """Integral of the square of each column: Σ x² Δt."""
    return (np.square(signal) * weights_s[:, None]).sum(axis=0)


def max_abs(signal: np.ndarray) -> np.ndarray:
    """Largest |x| of each column (zeros for an empty signal)."""
    return np.abs(signal).max(axis=0) if len(signal) else np.zeros(signal.shape[1:])


def rms(signal: np.ndarray, weights_s: np.ndarray) -> np.ndarray:
    """Root mean square of each column over the run."""
    duration = weights_s.sum()
    return np.sqrt(ise(signal, weights_s) / duration) if duration > 0 else max_abs(signal)


def chattering(signal: np.ndarray, duration_s: float) -> np.ndarray:
    """Total variation per second of each column: Σ|x_{n+1} − x_n| / T."""
    if len(signal) < 2 or duration_s <= 0:
        return np.zeros(signal.shape[1:])
    return np.abs(np.diff(signal, axis=0)).sum(axis=0) / duration_s


def mechanical_work_J(traj: Trajectory, weights_s: np.ndarray) -> float:
    """Actuator work ∫ Σ_i |u_i φ̇_i| dt [J] (positive and negative work both cost)."""
    return float((np.abs(traj.u * traj.actuator_velocity).sum(axis=1) * weights_s).sum())


def zmp(traj: Trajectory) -> np.ndarray:
    """ZMP x [m] of each sample, from the feet's ground forces and moments."""
    return zmp_x(
        traj.feet_position_m, traj.contact_forces_N, traj.contact_moments_Nm, traj.in_contact
    )


def zmp_margins_m(traj: Trajectory, sole: SoleSpec) -> np.ndarray:
    """Signed ZMP distance inside the support interval of each sample [m]."""
    lower, upper = support_interval_m(traj.feet_position_m[..., 0], traj.in_contact, sole)
    return zmp_margin_m(zmp(traj), lower, upper)


def joint_limit_violation_rad(traj: Trajectory) -> dict[str, float]:
    """Largest excursion of each hip, knee and ankle beyond its limits [rad] (0: within).

    The plant does not stop a joint at its limit; this says whether it had to.
    """
    result = {}
    for name, (index, lower, upper) in traj.record.robot.joint_limits_rad.items():
        angle = traj.q[:, int(index)]
        excess = np.maximum(lower - angle, angle - upper)
        result[name] = float(max(excess.max(), 0.0)) if len(angle) else 0.0
    return result


def paper_limit_violation_rad(traj: Trajectory) -> list[float] | None:
    """Largest excursion of each θ_i beyond the spec's sec. 3 limits [rad]; None without."""
    limits = traj.record.robot.paper_theta_limits_rad
    if limits is None or len(traj) == 0:
        return None
    lower, upper = np.asarray(limits[0]), np.asarray(limits[1])
    excess = np.maximum(lower - traj.theta, traj.theta - upper).max(axis=0)
    return np.maximum(excess, 0.0).tolist()


def actuation_summary(traj: Trajectory) -> ActuationSummary:
    """What the feasibility layer did: fractions of samples, and what bound, first when.

    ``changed_fraction``: the command was not deliverable and was replaced, by the
    closest deliverable one or, where none was, by the least-violation one
    (``infeasible_fraction``, a part of it); ``binding``: per constraint the fraction
    of samples it bound most and the first time it did.
    """
    n_log = len(traj)
    n = max(n_log, 1)
    status = traj.actuation_status
    names = traj.result.actuation_bindings
    binding = {}
    for code, name in enumerate(names):
        hits = np.flatnonzero(traj.actuation_binding == code)
        if hits.size:
            binding[name] = BindingUse(hits.size / n, float(traj.t_s[hits[0]]))
    return ActuationSummary(
        layer=traj.record.controller.actuation,
        changed_fraction=float(np.mean(status != FeasibilityStatus.EXACT)) if n_log else 0.0,
        infeasible_fraction=float(np.mean(status == FeasibilityStatus.INFEASIBLE))
        if n_log
        else 0.0,
        binding=dict(sorted(binding.items(), key=lambda item: -item[1].fraction)),
    )


def saturation_fraction(traj: Trajectory) -> np.ndarray:
    """Per actuator, the fraction of samples with its torque at (or beyond) its limit."""
    if len(traj) == 0:
        return np.zeros(traj.u.shape[1])
    return verdict.torque_at_limit(traj).mean(axis=0)


def contact_timeline(traj: Trajectory) -> list[tuple[float, str]]:
    """(t, what) of the first contact and motor events a run had: what happened, when.

    The first time a foot the plan relies on (:func:`bipedctl.outputs.verdict.relied_on`)
    rolls (some of its contact points open) or leaves the ground (all open), the
    first slip of each foot (:func:`~bipedctl.outputs.verdict.slip_events`), and the
    first saturation of each actuator.
    """
    found = []
    status = traj.contact_point_status
    relied = verdict.relied_on(traj)
    for side_index, side in enumerate(("left", "right")):
        columns = verdict.point_columns(traj, side)
        opened = status[:, columns] == ContactStatus.OPEN
        checks = [("leaves the ground", opened.all(axis=1))]
        if len(columns) > 1:
            checks.insert(
                0, ("rolls (a sole point lifts)", opened.any(axis=1) & ~opened.all(axis=1))
            )
        for what, mask in checks:
            hits = np.flatnonzero(relied[:, side_index] & mask)
            if hits.size:
                found.append((float(traj.t_s[hits[0]]),
                              f"the {side} foot, which the plan relies on, {what}"))  # fmt: skip
        slips = [event for event in verdict.slip_events(traj) if event[0] == side]
        if slips:
            found.append((slips[0][1], f"the {side} foot slips ({slips[0][2] * 1e3:.1f} mm)"))
    limits = np.asarray(traj.record.robot.limits_Nm, dtype=float)
    names = traj.record.robot.actuator_names
    if limits.size and traj.record.plant.torque_limits_applied:
        at_limit = verdict.torque_at_limit(traj)
        for k, name in enumerate(names):
            hits = np.flatnonzero(at_limit[:, k])
            if hits.size:
                n = hits[0]
                asked = abs(traj.u_command[n, k])
                if asked > limits[k] + _FORCE_SLACK:
                    why = f"{asked:.0f} N·m asked, {limits[k]:.0f} N·m given"
                else:
                    why = f"held at its {limits[k]:.0f} N·m limit by the feasibility layer"
                found.append((float(traj.t_s[n]), f"{name} saturates: {why}"))
    return sorted(found)


def tracks_reference(traj: Trajectory) -> bool:
    """Whether the law tracked the gait's θ_d: a law with its own outputs logs them as y, ẏ.

    Such a law (the hzd law, or a plug-in that logs internals ``y`` and ``dy``) is
    reported and drawn against those outputs, not against θ_d.
    """
    return not {"y", "dy"} <= set(traj.internals)


def hip_height_error_m(traj: Trajectory) -> np.ndarray:
    """Hip z minus its reference [m]."""
    return traj.hip_position_m[:, 1] - traj.hip_reference_m[:, 1]


def mean_speed_mps(traj: Trajectory) -> float:
    """Hip advance over the run divided by its duration [m/s]."""
    duration = traj.result.sim_time_s
    if len(traj) < 2 or duration <= 0:
        return 0.0
    hip_x = traj.hip_position_m[:, 0]
    return float((hip_x[-1] - hip_x[0]) / (traj.t_s[-1] - traj.t_s[0]))


def stop_reason(traj: Trajectory) -> str | None:
    """Why an incomplete run stopped (a failing controller, Ctrl-C); None for a complete run."""
    stops = traj.events_of(events.ControllerFailed) + traj.events_of(events.Interrupted)
    return stops[-1].reason if stops else None


def summarize(traj: Trajectory) -> Summary:
    """The metrics of a run (the content of ``metrics.json``): a :class:`Summary`.

    Units: errors rad, ISE of errors rad²·s, of torques N²·m²·s, torques N·m,
    forces N, chattering N·m/s, work J, speeds m/s, times s. Per-actuator values
    follow ``record.robot.actuator_names``; per-coordinate values are θ1..θ5.
    """
    record, result = traj.record, traj.result
    weights = sample_weights_s(traj)
    duration = result.sim_time_s
    margins = zmp_margins_m(traj, record.robot.sole)
    in_dsp = traj.phase == PHASE_CODES["dsp"]
    touchdowns = traj.events_of(events.Touchdown)
    hip_error = hip_height_error_m(traj)
    finite_margins = margins[np.isfinite(margins)]
    checks = verdict.physics_checks(traj) + verdict.plan_checks(traj)
    contact = verdict.margins(traj)
    relied = verdict.relied_on(traj)
    relied_loads = traj.contact_forces_N[..., 1][relied]
    slides = [0.0, 0.0]
    for side, _, slide in verdict.slip_events(traj):
        slides[("left", "right").index(side)] = max(slides[("left", "right").index(side)], slide)
    transition = verdict.unsensed_landing(traj) | verdict.handover_windows(traj).any(axis=1)
    physics = all(c.passed for c in checks if c.group == "physics")
    plan = all(c.passed for c in checks if c.group == "plan")
    friction = contact.friction_use
    return Summary(
        format_version=FORMAT_VERSION,
        scenario=record.scenario,
        controller=record.controller.name,
        robot=record.robot.name,
        contact_model=record.plant.contact_model,
        friction_coefficient=record.plant.friction_coefficient,
        outcome=result.outcome,
        complete=result.complete,
        stop_reason=stop_reason(traj),
        fell=result.fell,
        fall_reason=result.fall_reason,
        steps_completed=result.steps_completed,
        sim_time=duration,
        wall_time=result.wall_time_s,
        real_time_factor=duration / result.wall_time_s if result.wall_time_s else None,
        mean_speed=mean_speed_mps(traj),
        ise_error=_floats(ise(traj.error, weights)),
        ise_torque=_floats(ise(traj.T_theta, weights)),
        ise_joint_torque=_floats(ise(traj.u, weights)),
        max_abs_error=_floats(max_abs(traj.error)),
        max_abs_error_ssp=_floats(max_abs(traj.error[~in_dsp])),
        max_abs_error_dsp=_floats(max_abs(traj.error[in_dsp])),
        max_hip_height_error_m=float(np.abs(hip_error).max()) if len(traj) else 0.0,
        peak_joint_torque=_floats(max_abs(traj.u)),
        peak_joint_torque_command=_floats(max_abs(traj.u_command)),
        saturation_fraction=_floats(saturation_fraction(traj)),
        torque_limits_applied=record.plant.torque_limits_applied,
        rms_joint_torque=_floats(rms(traj.u, weights)),
        peak_torque=_floats(max_abs(traj.T_theta)),
        torque_limits=record.robot.torque_limits_Nm,
        chattering=_floats(chattering(traj.u, duration)),
        mechanical_work_J=mechanical_work_J(traj, weights),
        min_normal_force=contact.min_normal_force_N,
        max_friction_ratio=None
        if friction is None
        else friction * record.plant.friction_coefficient,
        tensile_contact_fraction=float(np.mean(relied_loads <= 0.0)) if relied_loads.size else 0.0,
        handover_samples=int(transition.sum()),
        max_slip_distance_m=tuple(slides),
        actuation=actuation_summary(traj),
        contact_solver=result.contact_solver,
        joint_limit_violation_rad=joint_limit_violation_rad(traj),
        paper_limit_violation_rad=None
        if (violation := paper_limit_violation_rad(traj)) is None
        else tuple(violation),
        zmp_min_margin_m=float(finite_margins.min()) if finite_margins.size else None,
        zmp_outside_fraction=float(np.mean(finite_margins < 0)) if finite_margins.size else None,
        touchdowns=tuple(
            TouchdownSummary(
                event.t_s,
                event.timing,
                _finite_or_none(event.foot_height_m),
                None
                if event.impulses_Ns is None
                else {side: tuple(impulse) for side, impulse in event.impulses_Ns.items()},
            )  # fmt: skip
            for event in touchdowns
        ),
        actuator_names=record.robot.actuator_names,
        versions=None,  # the software's, filled in by the writer (artifacts.write_run)
        physics_respected=physics,
        plan_held=plan,
        margins=contact,
        checks=checks,
        verdict=verdict.verdict_line(
            result.outcome, result.steps_completed, checks, record.plant.holds_feet
        ),  # fmt: skip
        physically_valid=physics and plan,
        validity_reasons=tuple(f"{c.name}: {c.detail}" for c in checks if not c.passed),
    )


def _floats(values: np.ndarray) -> tuple[float, ...]:
    return tuple(float(x) for x in values)


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def headline_figures(summary: Summary) -> dict[str, Any]:
    """One run's scalar figures (sums and maxima over joints and actuators) from its summary.

    What ``bipedctl compare`` tabulates per controller and the report sets side by
    side for the two plants.
    """
    return {
        "outcome": summary.outcome,
        "valid": summary.physically_valid,
        "friction": summary.max_friction_ratio,
        "saturated": 100 * max(summary.saturation_fraction),
        "changed": 100 * summary.actuation.changed_fraction,
        "steps": summary.steps_completed,
        "ise_total": float(np.sum(summary.ise_error)),
        "max_error": float(np.max(summary.max_abs_error)),
        "hip_z_error_cm": 100 * summary.max_hip_height_error_m,
        "peak_u": float(np.max(summary.peak_joint_torque)),
        "rms_u": float(np.sqrt(np.mean(np.square(summary.rms_joint_torque)))),
        "chattering": float(np.sum(summary.chattering)),
        "work": summary.mechanical_work_J,
        "min_normal": summary.min_normal_force,
    }


def validity_verdict(summary: Summary) -> str:
    """Physically valid: yes, or no and the reasons, of a run's summary."""
    if summary.physically_valid:
        return "yes"
    return "no: " + "; ".join(summary.validity_reasons)
