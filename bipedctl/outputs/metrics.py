r"""Metrics: pure functions of a :class:`~bipedctl.hybrid.trajectory.Trajectory`.

Integrals over the run use the control samples with the zero-order-hold weight of
each sample (its interval to the next one, the last one up to the end of the run):
:math:`\mathrm{ISE}(x) = \sum_n x_n^2 Δt_n`. :func:`summarize` gives the dict
written to ``metrics.json``.

**Physical validity** (:func:`validity_reasons`): whether the run would have
happened on a real floor with real motors. Each reason names what failed, by how
much and when first:

* *tension*: a foot the phase has on the ground carries a normal force ≤ 0 (the
  ideal plant's ground pulling; on the frictional plant, a foot counted on that
  has left the ground);
* *friction*: |F_x|/F_z of a foot beyond the floor's μ;
* *torque over limit*: an applied joint torque beyond its limit (runs without
  torque limits);
* *CoP outside the sole*: the ZMP outside the support interval of the soles down
  (ideal plant: its feet take any moment; on the frictional plant each foot's
  CoP lies between its loaded contact points by construction);
* *slip*: a foot the phase has down slides more than :data:`SLIP_TOLERANCE_M`
  during one contact interval.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from bipedctl.actuation.feasibility_layer import FeasibilityStatus
from bipedctl.gait.zmp import support_interval_m, zmp_margin_m, zmp_x
from bipedctl.hybrid import events
from bipedctl.hybrid.trajectory import PHASE_CODES, Trajectory
from bipedctl.outputs.summary import (
    FORMAT_VERSION,
    ActuationSummary,
    BindingUse,
    Summary,
    TouchdownSummary,
)
from bipedctl.plant.interface import ContactStatus
from bipedctl.robot.spec import SoleSpec

#: Largest slide of a foot over one contact interval a physical run allows [m].
SLIP_TOLERANCE_M = 0.005
#: Slack on the force and torque comparisons (solver tolerances) [N, N·m].
_FORCE_SLACK = 1e-6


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


def unsensed_handover(traj: Trajectory) -> np.ndarray:
    """(N, 2): touchdowns that happened but are not sensed yet.

    True where a foot the phase has down carries no load while the other foot, in
    the air for the phase, carries the robot. On the frictional plant the landing
    foot takes the weight inside a plant step and the rear foot may lift at once (an
    instantaneous double support), while the phase machine learns of the touchdown
    only at a later control sample (a force sensor).
    Those samples are a sensing latency, not a floor that pulls: they are counted
    (``handover_samples``) and left out of the tension check. A normal force < 0
    (the ideal plant's bilateral feet pulling) is never one.
    """
    normals = traj.contact_forces_N[..., 1]
    down = traj.in_contact
    loaded_in_air = (normals > 0.0) & ~down
    return down & (normals == 0.0) & loaded_in_air[:, ::-1]


def normal_forces_in_contact(traj: Trajectory) -> np.ndarray:
    """Normal forces of the feet on the ground (but unsensed handovers), flattened [N]."""
    return traj.contact_forces_N[..., 1][traj.in_contact & ~unsensed_handover(traj)]


def friction_ratios(traj: Trajectory) -> np.ndarray:
    """|F_x| / F_z of the feet on the ground pressing on it (F_z > 0), flattened.

    Where F_z ≤ 0 the ratio means nothing: such samples are counted by
    :func:`tensile_contact_fraction` instead.
    """
    forces = traj.contact_forces_N[traj.in_contact]
    pressing = forces[forces[:, 1] > 0]
    return np.abs(pressing[:, 0]) / pressing[:, 1]


def tensile_contact_fraction(traj: Trajectory) -> float:
    """Fraction of foot-on-ground samples whose normal force is ≤ 0 (the ground pulls)."""
    normals = normal_forces_in_contact(traj)
    return float(np.mean(normals <= 0.0)) if normals.size else 0.0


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


def torque_at_limit(traj: Trajectory) -> np.ndarray:
    """(samples, actuators): the applied torque is at its limit, or beyond it.

    At the limit: the motor clipped the command, or the feasibility layer held it
    there; beyond it only in runs without torque limits (the paper's replica). A joint
    whose limit is 0 has no motor (a point foot's ankle): it is never "at its limit".
    """
    limits = np.asarray(traj.record.robot.limits_Nm, dtype=float)
    return (np.abs(traj.u) >= limits - _FORCE_SLACK) & (limits > 0.0)


def saturation_fraction(traj: Trajectory) -> np.ndarray:
    """Per actuator, the fraction of samples with its torque at (or beyond) its limit."""
    if len(traj) == 0:
        return np.zeros(traj.u.shape[1])
    return torque_at_limit(traj).mean(axis=0)


def _point_columns(traj: Trajectory, side: str) -> list[int]:
    """Columns of the contact-point arrays that belong to the foot on ``side``."""
    points = traj.record.robot.contact_points
    return [k for k, name in enumerate(points) if name.startswith(f"{side}_")]


def _intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of the runs of True in a boolean vector."""
    edges = np.diff(np.concatenate(([0], mask.astype(int), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def slip_distances_m(traj: Trajectory) -> list[float]:
    """Per foot (left, right): the largest slide during one interval the phase has it down [m].

    The slide is the foot frame's horizontal travel over the samples where one of
    its contact points slips (status SLIP); a held ideal foot never slips.
    """
    result = []
    for side_index, side in enumerate(("left", "right")):
        columns = _point_columns(traj, side)
        slipping = (traj.contact_point_status[:, columns] == ContactStatus.SLIP).any(axis=1)
        x = traj.feet_position_m[:, side_index, 0]
        travel = np.abs(np.diff(x, append=x[-1:] if len(x) else x))
        worst = 0.0
        for start, stop in _intervals(traj.in_contact[:, side_index]):
            worst = max(worst, float((travel[start:stop] * slipping[start:stop]).sum()))
        result.append(worst)
    return result


def validity_reasons(traj: Trajectory, summary: Summary | None = None) -> list[str]:
    """Why the run would not happen on a real floor with real motors (empty: it would).

    Args:
        traj: The run.
        summary: Its :func:`summarize` dict if already computed (to reuse its numbers).
    """
    s = summary if summary is not None else summarize(traj)
    reasons = []
    t = traj.t_s
    counted = traj.in_contact & ~unsensed_handover(traj)
    normals = np.where(counted, traj.contact_forces_N[..., 1], np.inf)
    if normals.size and normals.min() <= 0.0:
        n, foot = np.unravel_index(int(np.argmin(normals)), normals.shape)
        first = int(np.argmax((normals <= 0.0).any(axis=1)))
        side = ("left", "right")[foot]
        kind = "the ground would have to pull" if normals.min() < 0 else "it left the ground"
        reasons.append(
            f"tension: a foot the phase has down carries no load ({kind}); min normal force"
            f" {normals.min():.1f} N ({side} foot, t = {t[n]:.3f} s), first at t = {t[first]:.3f}"
            f" s, on {s.tensile_contact_fraction * 100:.0f} % of the foot-down samples"
        )
    mu = traj.record.plant.friction_coefficient
    ratio = s.max_friction_ratio
    if ratio is not None and ratio > mu + 1e-9:
        reasons.append(f"friction: max |F_x|/F_z = {ratio:.3g} > μ = {mu:g}")
    limits = np.asarray(traj.record.robot.limits_Nm, dtype=float)
    if limits.size:
        peaks = np.asarray(s.peak_joint_torque)
        over = [f"{name} {peak:.0f} > {limit:.0f} N·m"
                for name, peak, limit in zip(s.actuator_names, peaks, limits, strict=True)
                if peak > limit + _FORCE_SLACK]  # fmt: skip
        if over:
            reasons.append("torque over limit: " + "; ".join(over))
    if traj.record.plant.holds_feet and s.zmp_outside_fraction:
        assert s.zmp_min_margin_m is not None
        reasons.append(
            f"CoP outside the sole: ZMP up to {-s.zmp_min_margin_m * 100:.1f} cm outside the"
            f" support interval, on {s.zmp_outside_fraction * 100:.0f} % of the samples"
        )
    for side, slide in zip(("left", "right"), s.max_slip_distance_m, strict=True):
        if slide > SLIP_TOLERANCE_M:
            reasons.append(
                f"slip: the {side} foot slid {slide * 100:.1f} cm while down"
                f" (tolerance {SLIP_TOLERANCE_M * 100:g} cm)"
            )
    return reasons


def contact_timeline(traj: Trajectory) -> list[tuple[float, str]]:
    """(t, what) of the first contact and motor events a run had: what happened, when.

    The first time a foot the phase has down rolls (some of its contact points open),
    leaves the ground (all open), slips, and the first saturation of each actuator.
    """
    events = []
    status = traj.contact_point_status
    for side_index, side in enumerate(("left", "right")):
        columns = _point_columns(traj, side)
        down = traj.in_contact[:, side_index]
        opened = status[:, columns] == ContactStatus.OPEN
        checks = [("leaves the ground", opened.all(axis=1)),
                  ("slips", (status[:, columns] == ContactStatus.SLIP).any(axis=1))]  # fmt: skip
        if len(columns) > 1:
            checks.insert(
                0, ("rolls (a sole point lifts)", opened.any(axis=1) & ~opened.all(axis=1))
            )
        for what, mask in checks:
            hits = np.flatnonzero(down & mask)
            if hits.size:
                events.append(
                    (float(traj.t_s[hits[0]]), f"the {side} foot, which the phase has down, {what}")
                )
    limits = np.asarray(traj.record.robot.limits_Nm, dtype=float)
    names = traj.record.robot.actuator_names
    if limits.size and traj.record.plant.torque_limits_applied:
        at_limit = torque_at_limit(traj)
        for k, name in enumerate(names):
            hits = np.flatnonzero(at_limit[:, k])
            if hits.size:
                n = hits[0]
                asked = abs(traj.u_command[n, k])
                if asked > limits[k] + _FORCE_SLACK:
                    why = f"{asked:.0f} N·m asked, {limits[k]:.0f} N·m given"
                else:
                    why = f"held at its {limits[k]:.0f} N·m limit by the feasibility layer"
                events.append((float(traj.t_s[n]), f"{name} saturates: {why}"))
    return sorted(events)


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
    normals = normal_forces_in_contact(traj)
    ratios = friction_ratios(traj)
    margins = zmp_margins_m(traj, record.robot.sole)
    in_dsp = traj.phase == PHASE_CODES["dsp"]
    touchdowns = traj.events_of(events.Touchdown)
    hip_error = hip_height_error_m(traj)
    finite_margins = margins[np.isfinite(margins)]
    summary = Summary(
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
        min_normal_force=float(normals.min()) if normals.size else None,
        max_friction_ratio=float(ratios.max()) if ratios.size else None,
        tensile_contact_fraction=tensile_contact_fraction(traj),
        handover_samples=int(unsensed_handover(traj).any(axis=1).sum()),
        max_slip_distance_m=tuple(slip_distances_m(traj)),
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
        physically_valid=True,
        validity_reasons=(),
    )
    reasons = validity_reasons(traj, summary)
    return replace(summary, physically_valid=not reasons, validity_reasons=tuple(reasons))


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
    """The verdict line: yes, or no and the reasons, of a run's summary."""
    if summary.physically_valid:
        return "yes"
    return "no: " + "; ".join(summary.validity_reasons)
