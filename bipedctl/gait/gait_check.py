"""Can the robot follow a planned gait? Reach, joint limits, knee branch, clearance.

The gait is sampled over one step (τ ∈ [0, T_S + T_D], every step is the same
in its own stance frame) and five constraints are checked at every sample:

* **reach**: both legs can span hip–foot, margin
  min(l_t + l_s − |d|, |d| − |l_t − l_s|) > 0 [m] (:mod:`bipedctl.gait.leg_ik`);
* **joint limits**: the position limits of the hip, knee and (with foot bodies,
  held level) ankle joints (the URDF's, or the spec's ``joint_limits_rad`` or
  ``[foot]``), for both legs in both roles:
  θ_d is mapped to joint angles by ``StanceCoordinates(robot, stance).to_generalized``;
* **paper limits**: ``robot.spec.paper_limits`` on θ, if the spec has them;
* **knee bend**: θ1 − θ2 and θ4 − θ5 ≥ 0, no hyper-extension;
* **swing height**: the swing foot stays at or above the ground in SSP
  (the polynomial z_a may dip below zero for an off-centre T_m).

Margins are positive when satisfied. An angle or height within 1e-9 of its
bound counts as satisfied; reach must be strictly positive because the leg
Jacobian is singular at full stretch.

The report is a pure function of the gait's parameters and the robot's
kinematics, so :func:`evaluate_gait` keeps the last :data:`CACHE_SIZE` reports,
keyed on the gait's given and resolved parameters, the robot's name and spec, its
joint and frame placements and its position limits (:func:`kinematic_key`); a
report is frozen, so callers share it safely.
"""

from __future__ import annotations

import math
import warnings
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from bipedctl.errors import GaitInfeasible
from bipedctl.model import Robot, other_side
from bipedctl.model.coordinates import StanceCoordinates

if TYPE_CHECKING:  # the gait calls its check (PaperGait.check): the types only, not a circle
    from bipedctl.gait.paper_gait import PaperGait, StepKinematics

#: Default sampling period of the check [s].
SAMPLE_PERIOD_S = 1e-3
#: Angles and heights within this of their bound are accepted [rad or m].
_TOLERANCE = 1e-9
#: Resolution of the largest-feasible-step-length search [m].
_STEP_LENGTH_RESOLUTION_M = 1e-4
_COARSE_STEPS = 16
#: Reports kept by :func:`evaluate_gait` (a step-length search evaluates about 20).
CACHE_SIZE = 64
_reports: OrderedDict[tuple[object, ...], FeasibilityReport] = OrderedDict()
#: A constraint's margin per sample and what each sample's margin refers to.
_Samples = tuple[np.ndarray, list[str]]


@dataclass(frozen=True)
class Margin:
    """The smallest margin of one constraint over the step; negative when violated.

    Times are τ within the step [s].

    Attributes:
        constraint: "reach", "joint limits", "paper limits", "knee bend" or "swing height".
        unit: "m" or "rad".
        minimum: Smallest margin over the step.
        time_s: τ of the smallest margin.
        where: What is closest to its bound there (leg, joint or angle).
        first_violation_s: First τ at which the constraint is violated, or None.
        first_violation_margin: The margin at that time (negative), or None.
        first_violation_where: What is violated at that time, or None.
        violated_intervals_s: (start, end) τ of each run of violating samples.
    """

    constraint: str
    unit: str
    minimum: float
    time_s: float
    where: str
    first_violation_s: float | None
    first_violation_margin: float | None
    first_violation_where: str | None
    violated_intervals_s: tuple[tuple[float, float], ...]

    @property
    def ok(self) -> bool:
        """Whether the constraint holds at every sample."""
        return self.first_violation_s is None


@dataclass(frozen=True)
class FeasibilityReport:
    """Margins of every constraint of a gait on a robot.

    Attributes:
        robot_name: The robot checked.
        gait: ``repr`` of the gait checked.
        sample_period_s: Sampling period of the check [s].
        margins: One :class:`Margin` per constraint checked.
        swing_x_residual_m: x_a(T_m) − S_m, the unimposed fifth swing-x condition [m]
            (recorded, not a failure).
    """

    robot_name: str
    gait: str
    sample_period_s: float
    margins: tuple[Margin, ...]
    swing_x_residual_m: float

    @property
    def feasible(self) -> bool:
        """Whether every constraint holds at every sample."""
        return all(m.ok for m in self.margins)

    @property
    def first_failure(self) -> Margin | None:
        """The violated constraint that fails first, or None if feasible."""
        failed = [m for m in self.margins if not m.ok]
        return min(failed, key=lambda m: m.first_violation_s or 0.0) if failed else None

    def margin(self, constraint: str) -> Margin:
        """The margin of ``constraint`` (KeyError if it was not checked)."""
        for m in self.margins:
            if m.constraint == constraint:
                return m
        raise KeyError(constraint)

    @property
    def min_reach_margin_m(self) -> float:
        """Smallest reach margin [m] (negative: the largest shortfall)."""
        return self.margin("reach").minimum

    @property
    def min_joint_limit_margin_rad(self) -> float:
        """Smallest distance of a hip or knee joint to its URDF limit [rad]."""
        return self.margin("joint limits").minimum

    @property
    def min_paper_limit_margin_rad(self) -> float | None:
        """Smallest distance of θ to the spec's paper limits [rad], None if it has none."""
        found = [m for m in self.margins if m.constraint == "paper limits"]
        return found[0].minimum if found else None

    @property
    def min_knee_bend_rad(self) -> float:
        """Smallest forward knee bend of either leg [rad]."""
        return self.margin("knee bend").minimum

    @property
    def min_swing_height_m(self) -> float:
        """Lowest swing-foot height in SSP [m] (0 at lift-off and touchdown)."""
        return self.margin("swing height").minimum

    def summary(self) -> str:
        """One line per constraint: minimum margin, where and when, violations."""
        lines = [f"{self.gait} on '{self.robot_name}', sampled every {self.sample_period_s:g} s:"]
        for m in self.margins:
            line = (
                f"  {m.constraint}: min margin {m.minimum:.4g} {m.unit} ({m.where},"
                f" τ = {m.time_s:.3f} s)"
            )
            if not m.ok:
                line += f", VIOLATED during {_intervals(m.violated_intervals_s)}"
            lines.append(line)
        lines.append(f"  swing x at T_m minus S_m (not imposed): {self.swing_x_residual_m:.3g} m")
        return "\n".join(lines)


def kinematic_key(robot: Robot) -> tuple[object, ...]:
    """Everything of ``robot`` a feasibility report depends on, as a hashable value.

    Its name and spec, and its model's joint placements, frame placements and
    position limits (not the inertias: the check is kinematic).
    """
    model = robot.model
    placements = [m.homogeneous for m in model.jointPlacements]
    placements += [frame.placement.homogeneous for frame in model.frames]
    return (
        robot.name,
        repr(robot.spec),
        np.concatenate([m.ravel() for m in placements]).tobytes(),
        model.lowerPositionLimit.tobytes(),
        model.upperPositionLimit.tobytes(),
    )


def evaluate_gait(gait: PaperGait, sample_period_s: float = SAMPLE_PERIOD_S) -> FeasibilityReport:
    """Margins of every constraint over one step of ``gait`` on its robot (never raises).

    Cached per (gait parameters, robot kinematics, sample period): see the module
    docstring.
    """
    key = (repr(gait.parameters), repr(gait.resolved), kinematic_key(gait.robot),
           float(sample_period_s))  # fmt: skip
    report = _reports.get(key)
    if report is None:
        report = _evaluate(gait, sample_period_s)
        _reports[key] = report
        if len(_reports) > CACHE_SIZE:
            _reports.popitem(last=False)
    else:
        _reports.move_to_end(key)
    return report


def _evaluate(gait: PaperGait, sample_period_s: float) -> FeasibilityReport:
    """:func:`evaluate_gait` without the cache."""
    n = max(1, math.ceil(gait.step_duration_s / sample_period_s - 1e-9))
    tau = np.linspace(0.0, gait.step_duration_s, n + 1)
    k = gait.kinematics(tau)
    checks: list[tuple[str, str, Callable[[PaperGait, StepKinematics], _Samples], float]] = [
        ("reach", "m", _reach, 0.0),
        ("joint limits", "rad", _joint_limits, -_TOLERANCE),
        ("knee bend", "rad", _knee_bend, -_TOLERANCE),
        ("swing height", "m", _swing_height, -_TOLERANCE),
    ]
    if gait.robot.spec.paper_limits is not None:
        checks.insert(2, ("paper limits", "rad", _paper_limits, -_TOLERANCE))
    margins = []
    for name, unit, function, bound in checks:
        values, labels = function(gait, k)
        violated = values <= bound if bound == 0.0 else values < bound
        margins.append(_margin(name, unit, tau, values, labels, violated))
    return FeasibilityReport(
        robot_name=gait.robot.name,
        gait=repr(gait),
        sample_period_s=float(tau[1] - tau[0]) if n else sample_period_s,
        margins=tuple(margins),
        swing_x_residual_m=gait.swing_x_residual_m,
    )


def check_gait(gait: PaperGait, sample_period_s: float = SAMPLE_PERIOD_S) -> FeasibilityReport:
    """The report of :func:`evaluate_gait`, raising if the gait is infeasible.

    Raises:
        GaitInfeasible: Naming, for each violated constraint, the first failing
            time, the amount (the reach shortfall in metres) and when it is
            violated, plus the largest feasible step length with the other
            parameters fixed.
    """
    report = evaluate_gait(gait, sample_period_s)
    if report.feasible:
        return report
    max_step = max_feasible_step_length_m(gait, sample_period_s)
    p = gait.resolved
    lines = [
        f"gait infeasible on robot '{report.robot_name}' (step_length_m = {p.step_length_m:g} m,"
        f" hip_height_m = {p.hip_height_m:g} m, ssp_duration_s = {p.ssp_duration_s:g} s,"
        f" dsp_duration_s = {p.dsp_duration_s:g} s); times are within the step:"
    ]
    for m in report.margins:
        if m.ok:
            continue
        phase = "SSP" if (m.first_violation_s or 0.0) < p.ssp_duration_s else "DSP"
        amount = -(m.first_violation_margin or 0.0)
        what = "short" if m.constraint == "reach" else "beyond the limit"
        lines.append(
            f"  {m.constraint}: first fails at t = {m.first_violation_s:.3f} s ({phase}),"
            f" {m.first_violation_where} {amount:.4g} {m.unit} {what}; worst {-m.minimum:.4g}"
            f" {m.unit} at t = {m.time_s:.3f} s ({m.where}); violated during"
            f" {_intervals(m.violated_intervals_s)}"
        )
    leg_m = gait.thigh_length_m + gait.shank_length_m
    reach = (
        f"a {leg_m:.4g} m leg at hip height {p.hip_height_m:g} m reaches"
        f" {math.sqrt(leg_m**2 - p.hip_height_m**2):.4g} m ahead of or behind the hip"
        if p.hip_height_m < leg_m
        else f"the hip height {p.hip_height_m:g} m is not below the leg length {leg_m:.4g} m"
    )
    if max_step is None:
        fix = (
            f"no step length in (0, {p.step_length_m:g}] m is feasible with the other parameters"
            f" fixed ({reach}); change hip_height_m, hip_start_m or the timing"
        )
    else:
        fix = (
            f"the largest feasible step length with the other parameters fixed is"
            f" step_length_m = {max_step:.4f} m ({reach}); or change hip_height_m or hip_start_m"
        )
    raise GaitInfeasible("\n".join(lines), fix, report=report, max_step_length_m=max_step)


def max_feasible_step_length_m(
    gait: PaperGait, sample_period_s: float = SAMPLE_PERIOD_S
) -> float | None:
    """Largest feasible step length ≤ the gait's, other given parameters fixed [m].

    Derived parameters (hip speed, S_D0 ... when not given) are re-derived for
    each step length. A coarse scan downward from the gait's step length finds
    the largest feasible grid value; bisection then refines the bracket to
    0.1 mm. Returns None if no grid value is feasible.
    """
    step = gait.resolved.step_length_m

    def feasible(step_length_m: float) -> bool:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            candidate = gait.with_parameters(step_length_m=step_length_m)
        return evaluate_gait(candidate, sample_period_s).feasible

    if feasible(step):
        return step
    grid = [step * i / _COARSE_STEPS for i in range(_COARSE_STEPS - 1, 0, -1)]
    low = next((s for s in grid if feasible(s)), None)
    if low is None:
        return None
    high = low + step / _COARSE_STEPS
    while high - low > _STEP_LENGTH_RESOLUTION_M:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if feasible(middle) else (low, middle)
    return low


# -- constraints: each returns (margin per sample, what it refers to per sample) ---------


def _reach(gait: PaperGait, k: StepKinematics) -> _Samples:
    legs = np.stack([k.stance_leg.reach_margin_m, k.swing_leg.reach_margin_m])
    names = np.array([["stance leg", "rear leg"], ["swing leg", "front leg"]])
    return _smallest(legs, lambda i, s: str(names[i, 0 if k.in_ssp[s] else 1]))


def _knee_bend(gait: PaperGait, k: StepKinematics) -> _Samples:
    bends = np.stack([k.stance_leg.knee_bend_rad, k.swing_leg.knee_bend_rad])
    names = np.array([["stance knee", "rear knee"], ["swing knee", "front knee"]])
    return _smallest(bends, lambda i, s: str(names[i, 0 if k.in_ssp[s] else 1]))


def _swing_height(gait: PaperGait, k: StepKinematics) -> _Samples:
    height = np.where(k.in_ssp, k.foot.position_m[:, 1], np.inf)
    return height, ["swing foot"] * len(height)


def _paper_limits(gait: PaperGait, k: StepKinematics) -> _Samples:
    limits = gait.robot.spec.paper_limits
    assert limits is not None
    lower, upper = np.asarray(limits.theta_lower_rad), np.asarray(limits.theta_upper_rad)
    rows = np.concatenate([(k.theta - lower).T, (upper - k.theta).T])
    return _smallest(rows, lambda i, s: f"θ{i % 5 + 1} {'lower' if i < 5 else 'upper'}")


def _joint_limits(gait: PaperGait, k: StepKinematics) -> _Samples:
    robot, model = gait.robot, gait.robot.model
    joints = robot.limited_joints()
    index = np.array([model.joints[model.getJointId(name)].idx_q for name in joints])
    lower, upper = model.lowerPositionLimit[index], model.upperPositionLimit[index]
    first = gait.parameters.first_stance
    rows, labels = [], []
    for stance in (first, other_side(first)):
        q = StanceCoordinates(robot, stance).joint_configurations(k.theta)[:, index]
        rows += [*(q - lower).T, *(upper - q).T]
        labels += [f"{j} {b} (stance {stance})" for b in ("lower", "upper") for j in joints]
    return _smallest(np.array(rows), lambda i, s: labels[i])


def _smallest(rows: np.ndarray, label: Callable[[int, int], str]) -> _Samples:
    """Per sample, the smallest row and what it refers to."""
    which = np.argmin(rows, axis=0)
    return rows[which, np.arange(rows.shape[1])], [label(int(i), s) for s, i in enumerate(which)]


def _margin(
    name: str,
    unit: str,
    tau: np.ndarray,
    values: np.ndarray,
    labels: list[str],
    violated: np.ndarray,
) -> Margin:
    worst = int(np.argmin(values))
    bad = np.flatnonzero(violated)
    first = int(bad[0]) if bad.size else None
    return Margin(
        constraint=name,
        unit=unit,
        minimum=float(values[worst]),
        time_s=float(tau[worst]),
        where=labels[worst],
        first_violation_s=None if first is None else float(tau[first]),
        first_violation_margin=None if first is None else float(values[first]),
        first_violation_where=None if first is None else labels[first],
        violated_intervals_s=_runs(tau, violated),
    )


def _runs(tau: np.ndarray, mask: np.ndarray) -> tuple[tuple[float, float], ...]:
    """(first, last) τ of each run of True samples."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return tuple((float(tau[a]), float(tau[b])) for a, b in zip(starts, ends, strict=True))


def _intervals(intervals: tuple[tuple[float, float], ...]) -> str:
    return ", ".join(f"[{a:.3f}, {b:.3f}] s" for a, b in intervals) or "none"
