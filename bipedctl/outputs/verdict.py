r"""Whether a run would have happened on a real floor: physics respected, plan held, margins.

Everything here reads the plant's own contact report (``traj.contact_point_forces_N``,
``traj.contact_point_status``, the touchdown impulses), on every sample where a foot
carries load, impacts included; the phase machine's belief (``traj.in_contact``)
decides only which feet the plan relies on.

**Physics respected** (:func:`physics_checks`): would a real floor and real motors
have given these forces and torques? On a plant that holds its feet (ideal) each
check is a finding: the ground may pull (*tension*: a held foot's normal force or
its impact impulse ≤ 0), a held foot may need more friction than μ (*friction*:
|F_x| > μ F_z, impacts included), a foot's centre of pressure may leave its sole
(*CoP*: the wrench a held foot needs, the ankle torque of a point foot against the
spec's sole), and without torque limits a motor may be asked beyond its limit
(*torque*). On a plant whose contacts are unilateral with Coulomb friction
(frictional, mujoco) the first three hold by construction, and torques clipped at the
limits hold by construction too: such checks pass and say so (they are not findings).

**Plan held** (:func:`plan_checks`): did the run go as its controller and gait
assumed, within stated tolerances?

* *unplanned lift-off*: no foot the phase relies on (``in_contact``) leaves the ground
  (every contact point open) for longer than the sensing time
  (``touchdown_debounce_s``) outside a sensed transition (held feet cannot lift: by
  construction);
* *slip*: no slide of a loaded foot longer than :data:`SLIP_TOLERANCE_M`, touchdown
  slides included (held feet cannot slide: by construction);
* *saturation*: no motor at its limit on more than :data:`SATURATION_SHARE` of the
  samples;
* *CoP margin*: no foot the phase relies on, carrying at least the sensing
  threshold, has its CoP within :data:`COP_TOLERANCE_M` of its toe or heel edge
  (it rolls) for longer than the sensing time: as for a lift-off, a shorter contact
  change is one the robot cannot sense (an impact's transient: a rear foot pivoting
  on its toe for 1-3 ms at the landing); point contacts have no sole to roll on,
  and held feet cannot roll (see CoP).

Samples of a **sensed transition** are not held against the plan: while a foot the
phase has in the air carries load (a landing not yet sensed: the sensing time), and
the sensing time before a sensed lift-off handover with the rear foot's roll-off onto
its edge that leads into it since the touchdown (:func:`handover_windows`), the plan
being followed is the one the robot could know, which the transition then changes.

**Margins** (:func:`margins`): friction use max |F_t|/(μ F_n) over loaded feet
(impacts included; 1 means a foot slid), the least CoP margin, the least torque
margin (limit − |u|) and the least load of a foot the phase relies on outside
sensed transitions.

``physically_valid`` is physics respected and plan held.
"""

from __future__ import annotations

import numpy as np

from bipedctl.hybrid import events
from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.outputs.summary import Check, Margins
from bipedctl.plant.interface import ContactStatus

#: Largest slide of a loaded foot in one slip [m] the plan allows.
SLIP_TOLERANCE_M = 0.005
#: Largest share of the samples a motor may spend at its limit.
SATURATION_SHARE = 0.05
#: Least distance of a relied-on foot's CoP inside its sole [m].
COP_TOLERANCE_M = 0.001
#: Slack of the force and torque comparisons (solver tolerances) [N, N·m].
FORCE_SLACK = 1e-6
_SIDES = ("left", "right")


# -- the plant's contact truth -----------------------------------------------------------


def point_columns(traj: Trajectory, side: str) -> list[int]:
    """Columns of the per-point arrays that belong to the foot on ``side``."""
    return [k for k, name in enumerate(traj.record.robot.contact_points)
            if name.startswith(f"{side}_")]  # fmt: skip


def feet_in_contact(traj: Trajectory) -> np.ndarray:
    """(N, 2): the feet the plant has on the ground.

    A held foot (the ideal plant) is on the ground while held, whatever its force;
    elsewhere a foot is on the ground when one of its points carries load.
    """
    if traj.record.plant.holds_feet:
        return traj.in_contact.copy()
    status = traj.contact_point_status
    return np.stack(
        [(status[:, point_columns(traj, side)] != ContactStatus.OPEN).any(axis=1)
         for side in _SIDES], axis=1,
    )  # fmt: skip


def unsensed_landing(traj: Trajectory) -> np.ndarray:
    """(N,): a foot the phase has in the air carries load (a landing not yet sensed)."""
    loaded = traj.contact_forces_N[..., 1] > 0.0
    return (loaded & ~traj.in_contact).any(axis=1)


def handover_windows(traj: Trajectory) -> np.ndarray:
    """(N, 2): the rear foot's samples of a sensed lift-off handover.

    The phase machine hands over to the front foot once the rear foot's load has
    stayed below the threshold for the sensing time: those samples are the
    transition, and so is the rear foot's roll-off that leads into them without a
    break since the touchdown that began the double support (its CoP on its toe or
    heel edge, or unloaded: a foot that pivots on its edge at the impact and leaves
    is leaving, not standing on its edge).
    """
    window = np.zeros(traj.in_contact.shape, dtype=bool)
    period = traj.t_s[1] - traj.t_s[0] if len(traj) > 1 else 0.0
    samples = _sensing_samples(traj)
    cop = foot_cop_margins_m(traj)
    touchdowns = [e.t_s for e in traj.events_of(events.Touchdown)]
    for swap in traj.events_of(events.Swap):
        if swap.cause != "lift-off":
            continue
        end = int(np.searchsorted(traj.t_s, swap.t_s - 0.5 * period))  # the swap's sample
        rear = _SIDES.index(_SIDES[1 - _SIDES.index(swap.new_stance)])
        start = max(0, end - samples)
        began = [t for t in touchdowns if t <= swap.t_s]
        if cop is not None and began:
            first = int(np.searchsorted(traj.t_s, began[-1] - 0.5 * period))
            while start > first and not cop[start - 1, rear] >= COP_TOLERANCE_M:  # NaN: unloaded
                start -= 1
        window[start : end + 1, rear] = True
    return window


def _sensing_samples(traj: Trajectory) -> int:
    """Control samples of the sensing time (the debounce window), at least one."""
    period = traj.t_s[1] - traj.t_s[0] if len(traj) > 1 else 1.0
    return max(1, round(traj.record.plant.sensing_time_s / period))


def relied_on(traj: Trajectory) -> np.ndarray:
    """(N, 2): feet the plan relies on, outside sensed transitions."""
    return traj.in_contact & ~unsensed_landing(traj)[:, None] & ~handover_windows(traj)


def foot_cop_margins_m(traj: Trajectory) -> np.ndarray | None:
    """(N, 2): each loaded foot's CoP distance inside its sole [m] (NaN unloaded).

    A sole's CoP is Σ x_i F_z,i / Σ F_z,i over its heel and toe (their foot-frame x),
    exact for any tilt; a held point foot's is −u/F_z, u the ankle torque the ground
    takes (the virtual ankle), judged against the spec's sole. None for point feet
    that take no ankle torque (no motor, or a floor's point contact): the point
    itself is the CoP.
    """
    record = traj.record
    sole = record.robot.sole
    heel_x, toe_x = sole.heel_m[0], sole.toe_m[0]
    forces = traj.contact_point_forces_N[..., 1]
    margins = np.full(traj.in_contact.shape, np.nan)
    for foot, side in enumerate(_SIDES):
        columns = point_columns(traj, side)
        if len(columns) == 2:
            heel, toe = columns
            load = forces[:, heel] + forces[:, toe]
            offset_x = heel_x * forces[:, heel] + toe_x * forces[:, toe]
        elif record.plant.holds_feet and _ankle_limit(traj, side) > 0:
            load = traj.contact_forces_N[:, foot, 1]
            offset_x = -traj.contact_moments_Nm[:, foot]
        else:
            return None
        with np.errstate(divide="ignore", invalid="ignore"):
            cop = offset_x / load
            margins[:, foot] = np.where(load > 0, np.minimum(cop - heel_x, toe_x - cop), np.nan)
    return margins


def _ankle_limit(traj: Trajectory, side: str) -> float:
    robot = traj.record.robot
    return robot.limits_Nm[robot.actuator_names.index(f"{side}_ankle")]


def slip_events(traj: Trajectory) -> list[tuple[str, float, float]]:
    """(side, start t [s], slide [m]) of every slip: a loaded foot with a point sliding.

    The slide is the foot frame's horizontal travel over the slip's samples; every
    sample counts, touchdowns included (the landing foot may slide before the phase
    senses it).
    """
    found = []
    for foot, side in enumerate(_SIDES):
        status = traj.contact_point_status[:, point_columns(traj, side)]
        slipping = (status == ContactStatus.SLIP).any(axis=1)
        x = traj.feet_position_m[:, foot, 0]
        travel = np.abs(np.diff(x, append=x[-1:] if len(x) else x))
        for start, stop in _runs(slipping):
            found.append((side, float(traj.t_s[start]), float(travel[start:stop].sum())))
    return sorted(found, key=lambda event: event[1])


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of the runs of True in a boolean vector."""
    edges = np.diff(np.concatenate(([0], mask.astype(int), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def friction_use(traj: Trajectory) -> np.ndarray:
    """(N, 2): |F_x|/(μ F_z) of each loaded foot (NaN where it carries no load)."""
    forces = traj.contact_forces_N
    mu = traj.record.plant.friction_coefficient
    pressing = feet_in_contact(traj) & (forces[..., 1] > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(pressing, np.abs(forces[..., 0]) / (mu * forces[..., 1]), np.nan)


def impact_friction_use(traj: Trajectory) -> list[tuple[float, str, float]]:
    """(t [s], side, |p_x|/(μ p_z)) of each pressing impulse p of an (ideal) touchdown."""
    mu = traj.record.plant.friction_coefficient
    return [(e.t_s, side, abs(p[0]) / (mu * p[1]))
            for e in traj.events_of(events.Touchdown) if e.impulses_Ns is not None
            for side in _SIDES if (p := e.impulses_Ns[side])[1] > 0]  # fmt: skip


def torque_at_limit(traj: Trajectory) -> np.ndarray:
    """(samples, actuators): the applied torque is at its limit, or beyond it.

    A joint whose limit is 0 has no motor (a point foot's ankle): never at its limit.
    """
    limits = np.asarray(traj.record.robot.limits_Nm, dtype=float)
    return (np.abs(traj.u) >= limits - FORCE_SLACK) & (limits > 0.0)


# -- the checks --------------------------------------------------------------------------


def physics_checks(traj: Trajectory) -> tuple[Check, ...]:
    """Tension, friction, CoP and torque (module docstring)."""
    record = traj.record
    held = record.plant.holds_feet
    t = traj.t_s
    down = feet_in_contact(traj)
    normals = np.where(down, traj.contact_forces_N[..., 1], np.inf)
    impulses = [(e.t_s, side, np.asarray(e.impulses_Ns[side]))
                for e in traj.events_of(events.Touchdown) if e.impulses_Ns is not None
                for side in _SIDES if np.any(e.impulses_Ns[side])]  # fmt: skip
    checks = []
    least = float(normals.min()) if normals.size else np.inf
    pulled = [(ti, side, float(impulse[1])) for ti, side, impulse in impulses if impulse[1] < 0]
    failed = held and (least <= 0.0 or bool(pulled))
    first = _first_time(t, (normals <= 0.0).any(axis=1)) if least <= 0.0 else None
    if pulled and (first is None or pulled[0][0] < first):
        first = pulled[0][0]
    checks.append(Check(
        "tension", "physics", not failed, not held, None if not np.isfinite(least) else least,
        0.0, "N", first if failed else None,
        (f"least normal force of a foot on the ground {least:.1f} N" if np.isfinite(least)
         else "no foot on the ground")
        + (f"; the ground pulls a foot at {len(pulled)} impact(s), first the {pulled[0][1]}"
           f" foot at t = {pulled[0][0]:.3f} s (normal impulse {pulled[0][2]:.3g} N·s)"
           if pulled else ""),
    ))  # fmt: skip
    use = friction_use(traj)
    impact_use = [use_of for _, _, use_of in impact_friction_use(traj)]
    worst = np.nanmax(use) if np.isfinite(use).any() else None
    worst_impact = max(impact_use) if impact_use else None
    highest = max([x for x in (worst, worst_impact) if x is not None], default=None)
    failed = held and highest is not None and highest > 1.0 + 1e-9
    checks.append(Check(
        "friction", "physics", not failed, not held, highest, 1.0, "of μ",
        _first_time(t, (use > 1.0 + 1e-9).any(axis=1)) if failed else None,
        f"friction use max |F_x|/(μ F_z) = {_text(highest)}"
        + (f" (impacts: {_text(worst_impact)})" if worst_impact is not None else ""),
    ))  # fmt: skip
    cop = foot_cop_margins_m(traj)
    if cop is None:
        checks.append(Check("CoP", "physics", True, True, None, 0.0, "m", None,
                            "point contacts: the point is the centre of pressure"))  # fmt: skip
    else:
        on_ground = np.where(down, cop, np.nan)
        least_cop = float(np.nanmin(on_ground)) if np.isfinite(on_ground).any() else None
        failed = held and least_cop is not None and least_cop < -FORCE_SLACK * 1e-3
        checks.append(Check(
            "CoP", "physics", not failed, not held, least_cop, 0.0, "m",
            _first_time(t, (on_ground < -FORCE_SLACK * 1e-3).any(axis=1)) if failed else None,
            "least CoP margin inside the sole "
            + ("—" if least_cop is None else f"{least_cop * 1e3:.1f} mm"),
        ))  # fmt: skip
    limits = np.asarray(record.robot.limits_Nm, dtype=float)
    peaks = np.abs(traj.u).max(axis=0) if len(traj) else np.zeros(len(limits))
    excess = peaks - limits
    clipped = record.plant.torque_limits_applied
    over = [f"{name} {peak:.0f} > {limit:.0f} N·m" for name, peak, limit
            in zip(record.robot.actuator_names, peaks, limits, strict=True)
            if peak > limit + FORCE_SLACK]  # fmt: skip
    finite = np.isfinite(excess)
    checks.append(Check(
        "torque", "physics", not over, clipped,
        float(excess[finite].max()) if finite.any() else None, 0.0, "N·m",
        _first_time(t, (np.abs(traj.u) > limits + FORCE_SLACK).any(axis=1)) if over else None,
        "; ".join(over) if over
        else "applied torques within the motors' limits"
        + (" (the motors clip at them)" if clipped else ""),
    ))  # fmt: skip
    return tuple(checks)


def plan_checks(traj: Trajectory) -> tuple[Check, ...]:
    """Unplanned lift-off, slip, saturation and CoP margin (module docstring)."""
    record = traj.record
    held = record.plant.holds_feet
    t = traj.t_s
    threshold = record.plant.touchdown_force_N
    relied = relied_on(traj)
    load = traj.contact_forces_N[..., 1]
    checks = []
    light = relied & ~feet_in_contact(traj)
    samples = _sensing_samples(traj)
    runs = [(int(start), int(stop)) for foot in range(2) for start, stop in _runs(light[:, foot])]
    longest = max((stop - start for start, stop in runs), default=0)
    failed = not held and longest > samples
    first = min((start for start, stop in runs if stop - start > samples), default=None)
    checks.append(Check(
        "unplanned lift-off", "plan", not failed, held, longest * _period(traj),
        samples * _period(traj), "s", None if first is None or not failed else float(t[first]),
        "held feet cannot lift (see tension)" if held
        else "longest a relied-on foot was off the ground:"
        f" {longest * _period(traj) * 1e3:.0f} ms (sensing time {samples * _period(traj) * 1e3:.0f}"
        " ms)",
    ))  # fmt: skip
    slips = slip_events(traj)
    worst = max(slips, key=lambda event: event[2], default=None)
    failed = worst is not None and worst[2] > SLIP_TOLERANCE_M
    over = [event for event in slips if event[2] > SLIP_TOLERANCE_M]
    checks.append(Check(
        "slip", "plan", not failed, held, 0.0 if worst is None else worst[2], SLIP_TOLERANCE_M,
        "m", over[0][1] if failed else None,
        "held feet cannot slide" if held
        else f"{len(slips)} slips; longest {0.0 if worst is None else worst[2] * 1e3:.1f} mm"
        + ("" if worst is None else f" ({worst[0]} foot, t = {worst[1]:.3f} s)")
        + (f"; {len(over)} over {SLIP_TOLERANCE_M * 1e3:g} mm" if over else ""),
    ))  # fmt: skip
    at_limit = torque_at_limit(traj)
    share = at_limit.mean(axis=0) if len(traj) else np.zeros(at_limit.shape[1])
    worst_motor = int(np.argmax(share)) if share.size else 0
    failed = bool(share.size) and float(share.max()) > SATURATION_SHARE
    checks.append(Check(
        "saturation", "plan", not failed, False, float(share.max()) if share.size else 0.0,
        SATURATION_SHARE, "of samples",
        _first_time(t, at_limit[:, worst_motor]) if failed else None,
        f"most at its limit: {record.robot.actuator_names[worst_motor]} on"
        f" {100 * float(share.max()):.1f} % of the samples" if share.size else "no motors",
    ))  # fmt: skip
    cop = foot_cop_margins_m(traj)
    if cop is None or held:
        checks.append(Check("CoP margin", "plan", True, True, None, COP_TOLERANCE_M, "m", None,
                            "held feet cannot roll (see CoP)" if held
                            else "point contacts: no sole to roll on"))  # fmt: skip
    else:
        judged = np.where(relied & (load >= threshold), cop, np.nan)
        least = float(np.nanmin(judged)) if np.isfinite(judged).any() else None
        edge = [(int(start), int(stop)) for foot in range(2)
                for start, stop in _runs(judged[:, foot] < COP_TOLERANCE_M)]  # fmt: skip
        longest = max((stop - start for start, stop in edge), default=0)
        failed = longest > samples
        first = min((start for start, stop in edge if stop - start > samples), default=None)
        checks.append(Check(
            "CoP margin", "plan", not failed, False, longest * _period(traj),
            samples * _period(traj), "s", None if first is None else float(t[first]),
            "least CoP margin of a relied-on foot "
            + ("—" if least is None else f"{least * 1e3:.1f} mm")
            + (f"; longest on its edge (within {COP_TOLERANCE_M * 1e3:g} mm)"
               f" {longest * _period(traj) * 1e3:.0f} ms (sensing time"
               f" {samples * _period(traj) * 1e3:.0f} ms)" if edge else ""),
        ))  # fmt: skip
    return tuple(checks)


def margins(traj: Trajectory) -> Margins:
    """Friction use, CoP, torque and load margins (module docstring)."""
    use = friction_use(traj)
    impact = [use_of for _, _, use_of in impact_friction_use(traj)]
    candidates = ([float(np.nanmax(use))] if np.isfinite(use).any() else []) + impact
    relied = relied_on(traj)
    load = traj.contact_forces_N[..., 1]
    cop = foot_cop_margins_m(traj)
    cop_margin = None
    if cop is not None:
        judged = np.where(relied & (load >= traj.record.plant.touchdown_force_N), cop, np.nan)
        cop_margin = float(np.nanmin(judged)) if np.isfinite(judged).any() else None
    limits = np.asarray(traj.record.robot.limits_Nm, dtype=float)
    spare = limits - np.abs(traj.u)
    finite = np.isfinite(spare) & (limits > 0)
    loads = load[relied]
    return Margins(
        friction_use=max(candidates) if candidates else None,
        cop_margin_m=cop_margin,
        torque_margin_Nm=float(spare[finite].min()) if finite.any() else None,
        min_normal_force_N=float(loads.min()) if loads.size else None,
    )


def verdict_line(outcome: str, steps: int, checks: tuple[Check, ...], held: bool) -> str:
    """The verdict's first line: how the run ended first, then physics and plan."""
    physics = [c for c in checks if c.group == "physics"]
    plan = [c for c in checks if c.group == "plan"]
    head = f"{outcome}, {steps} step{'s' if steps != 1 else ''}"
    failed_physics = [c.name for c in physics if not c.passed]
    if failed_physics:
        physics_text = "physics NOT respected (" + ", ".join(failed_physics) + ")"
    elif held:
        physics_text = "physics respected"
    else:
        physics_text = "physics respected by construction"
    failed_plan = [c.name for c in plan if not c.passed]
    plan_text = "plan NOT held (" + ", ".join(failed_plan) + ")" if failed_plan else "plan held"
    return f"{head}; {physics_text}; {plan_text}"


def _first_time(t: np.ndarray, mask: np.ndarray | np.bool_) -> float | None:
    hits = np.flatnonzero(mask)
    return float(t[hits[0]]) if hits.size else None


def _period(traj: Trajectory) -> float:
    return 1.0 / traj.record.plant.control_rate_hz


def _text(value: float | None) -> str:
    return "—" if value is None else f"{value:.3g}"
