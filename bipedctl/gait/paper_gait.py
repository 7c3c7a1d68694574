r"""The seed paper's gait (sec. 3, eqs. 13–21) under reading R1 of docs/errata.md §3.

Positions are relative to the current stance foot, x forward, z up. One step
lasts :math:`T = T_S + T_D`: single support (SSP) for τ ∈ [0, T_S), then double
support (DSP) for τ ∈ [T_S, T]; the legs swap roles at the end of DSP.

**Swing foot** (13)–(15), SSP only. x is a cubic fixed by the four boundary
conditions

.. math:: x_a(0) = -S_L/2,\quad x_a(T_S) = S_L/2,\quad \dot x_a(0) = \dot x_a(T_S) = 0,

and the fifth condition of (14), :math:`x_a(T_m) = S_m`, is checked, not
imposed (it holds only for T_m = T_S/2, S_m = 0; the residual is
:attr:`PaperGait.swing_x_residual_m`). z is the quintic with

.. math:: z_a(0) = z_a(T_S) = 0,\quad \dot z_a(0) = \dot z_a(T_S) = 0,\quad
          z_a(T_m) = H_m,\quad \dot z_a(T_m) = 0.

**Hip** (16)–(18): height :math:`z_h = H_h`; x is the SSP cubic
:math:`x_{hS}(0) = -S_{S0}, \dot x_{hS}(0) = V_{h1}, x_{hS}(T_S) = S_{D0},
\dot x_{hS}(T_S) = V_{h2}` and the DSP cubic (time from DSP start)
:math:`x_{hD}(0) = S_{D0}, \dot x_{hD}(0) = V_{h2}, x_{hD}(T_D) = x_f - S_{S0},
\dot x_{hD}(T_D) = V_{h1}`, where :math:`x_f` is the front foot (S_L/2 as
planned, or the actual touchdown point). Defaults V = (S_L/2)/(T_S + T_D),
V_h1 = V_h2 = V, S_D0 = −S_S0 + V T_S make both cubics one straight line.

**Joint angles** (19)–(21): θ3 = 0 (torso upright); the stance leg (θ1, θ2)
and the swing leg (θ4, θ5; in DSP the front leg) by :mod:`bipedctl.gait.leg_ik`.
In DSP the labels are the pre-swap ones: link 1 is the rear leg, the front foot
is the old swing foot. All rates are analytic.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from bipedctl.errors import ConfigurationError
from bipedctl.gait.gait_check import FeasibilityReport, check_gait
from bipedctl.gait.leg_ik import LegSolution, PointMotion, solve_leg
from bipedctl.gait.polynomials import Condition, Polynomial
from bipedctl.model import Robot, check_side, load_robot, other_side
from bipedctl.model.phase import Phase

#: Two legs whose segment lengths differ by more than this are not symmetric [m].
_LEG_TOLERANCE_M = 1e-9
#: |x_a(T_m) − S_m| above this triggers the over-determination warning [m].
_RESIDUAL_TOLERANCE_M = 1e-9


@dataclass(frozen=True, kw_only=True)
class GaitParameters:
    """Parameters of :class:`PaperGait`, defaults of reading R1 (paper symbols in brackets).

    ``None`` means "derived", as stated per field.

    Attributes:
        step_length_m: [S_L] The swing foot travels from −S_L/2 to +S_L/2 relative to
            the stance foot [m].
        ssp_duration_s: [T_S] Single-support duration [s].
        dsp_duration_s: [T_D] Double-support duration [s].
        clearance_m: [H_m] Swing-foot height at ``clearance_time_s`` [m].
        clearance_time_s: [T_m] Time of the clearance in SSP [s]; default T_S/2.
        clearance_x_m: [S_m] Swing-foot x at T_m, checked, not imposed [m].
        hip_height_m: [H_h] Constant hip height above the feet [m].
        hip_start_m: [S_S0] The hip starts each step at x = −S_S0 [m].
        hip_speed_mps: [V] Nominal hip speed [m/s]; default (S_L/2)/(T_S + T_D).
        hip_dsp_start_m: [S_D0] Hip x at the start of DSP [m]; default −S_S0 + V·T_S.
        hip_speed_ssp_start_mps: [V_h1] Hip speed at the start of SSP (and end of
            DSP) [m/s]; default V.
        hip_speed_dsp_start_mps: [V_h2] Hip speed at the end of SSP (and start of
            DSP) [m/s]; default V.
        first_stance: Stance leg of step 0; the legs alternate every step.
    """

    step_length_m: float = 0.6
    ssp_duration_s: float = 0.6
    dsp_duration_s: float = 0.1
    clearance_m: float = 0.05
    clearance_time_s: float | None = None
    clearance_x_m: float = 0.0
    hip_height_m: float = 0.6
    hip_start_m: float = 0.12
    hip_speed_mps: float | None = None
    hip_dsp_start_m: float | None = None
    hip_speed_ssp_start_mps: float | None = None
    hip_speed_dsp_start_mps: float | None = None
    first_stance: Literal["left", "right"] = "left"

    def __post_init__(self) -> None:
        """Check every value; the error names the parameter."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name == "first_stance":
                check_side(value)
            elif value is not None and not (
                isinstance(value, int | float) and math.isfinite(value)
            ):
                raise ConfigurationError(
                    f"gait parameter {field.name} = {value!r} is not a finite number",
                    f"give {field.name} as a real number in SI units",
                )
        for name in (
            "step_length_m",
            "ssp_duration_s",
            "dsp_duration_s",
            "clearance_m",
            "hip_height_m",
        ):
            if getattr(self, name) <= 0:
                raise ConfigurationError(
                    f"gait parameter {name} = {getattr(self, name)} must be > 0",
                    f"give a positive {name}",
                )
        t_m = self.clearance_time_s
        if t_m is not None and not 0 < t_m < self.ssp_duration_s:
            raise ConfigurationError(
                f"gait parameter clearance_time_s = {t_m} s is outside (0, ssp_duration_s ="
                f" {self.ssp_duration_s} s)",
                "the highest swing-foot point must lie inside single support",
            )

    @property
    def step_duration_s(self) -> float:
        """T_S + T_D [s]."""
        return self.ssp_duration_s + self.dsp_duration_s

    def resolved(self) -> GaitParameters:
        """A copy with every derived (``None``) value filled in."""
        t_s, sl = self.ssp_duration_s, self.step_length_m
        speed = _default(self.hip_speed_mps, (sl / 2.0) / self.step_duration_s)
        return dataclasses.replace(
            self,
            clearance_time_s=_default(self.clearance_time_s, t_s / 2.0),
            hip_speed_mps=speed,
            hip_dsp_start_m=_default(self.hip_dsp_start_m, -self.hip_start_m + speed * t_s),
            hip_speed_ssp_start_mps=_default(self.hip_speed_ssp_start_mps, speed),
            hip_speed_dsp_start_mps=_default(self.hip_speed_dsp_start_mps, speed),
        )


@dataclass(frozen=True)
class Reference:
    """The gait at one time: paper coordinates and the Cartesian targets behind them.

    Positions are relative to the current stance foot (in DSP: the rear foot),
    world axes, x forward, z up.

    Attributes:
        t: Time [s].
        phase: "ssp" or "dsp".
        step: Step index k = floor(t / (T_S + T_D)).
        stance: Stance leg of this step ("left"/"right"); in DSP the rear leg.
        time_in_step_s: τ = t − k (T_S + T_D) [s].
        theta: θ_d, paper coordinates (5,) [rad]; DSP in pre-swap labels.
        dtheta: θ̇_d (5,) [rad/s].
        ddtheta: θ̈_d (5,) [rad/s²].
        hip_position_m: Hip (x, z) [m].
        hip_velocity_mps: Hip velocity [m/s].
        hip_acceleration_mps2: Hip acceleration [m/s²].
        foot_position_m: Swing foot (SSP) or front foot (DSP) (x, z) [m].
        foot_velocity_mps: Its velocity [m/s].
        foot_acceleration_mps2: Its acceleration [m/s²].
        reach_margin_m: Smaller reach margin of the two legs [m]; negative: a
            target is out of reach by that much and θ_d is the straight-leg
            approximation.
    """

    t: float
    phase: Phase
    step: int
    stance: str
    time_in_step_s: float
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    hip_position_m: np.ndarray
    hip_velocity_mps: np.ndarray
    hip_acceleration_mps2: np.ndarray
    foot_position_m: np.ndarray
    foot_velocity_mps: np.ndarray
    foot_acceleration_mps2: np.ndarray
    reach_margin_m: float


@dataclass(frozen=True)
class StepKinematics:
    """The gait sampled over one step (arrays over the sample times τ).

    Attributes:
        time_in_step_s: τ (n,) [s].
        in_ssp: τ < T_S (n,).
        theta: θ_d (n, 5) [rad].
        dtheta: θ̇_d (n, 5) [rad/s].
        ddtheta: θ̈_d (n, 5) [rad/s²].
        hip: Hip motion (arrays (n, 2)).
        foot: Swing-foot (SSP) / front-foot (DSP) motion.
        stance_leg: Stance (DSP: rear) leg solution, θ1, θ2.
        swing_leg: Swing (DSP: front) leg solution, θ4, θ5.
    """

    time_in_step_s: np.ndarray
    in_ssp: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    hip: PointMotion
    foot: PointMotion
    stance_leg: LegSolution
    swing_leg: LegSolution


class PaperGait:
    """Reference generator for the paper's gait, planned with the robot's own leg lengths.

    Args:
        robot: Robot whose thigh and shank lengths are used; default the shipped
            ``five_link`` robot. Both legs must have the same lengths (the legs
            swap roles every step).
        **parameters: Any field of :class:`GaitParameters`.

    Attributes:
        robot: The robot the gait is planned for.
        parameters: The parameters as given (``None`` = derived).
        resolved: The parameters with every derived value filled in.
        thigh_length_m: Knee–hip length of both legs [m].
        shank_length_m: Foot–knee length of both legs [m].
        swing_x: x_a(τ), SSP [m].
        swing_z: z_a(τ), SSP [m].
        hip_x_ssp: x_hS(τ), SSP [m].
        hip_x_dsp: x_hD(τ − T_S), DSP, for the planned front foot at S_L/2 [m].
        swing_x_residual_m: x_a(T_m) − S_m, the unimposed fifth condition [m].

    Raises:
        ConfigurationError: An unknown or invalid parameter, or asymmetric legs.

    Warns:
        UserWarning: |x_a(T_m) − S_m| > 1e-9 m: the paper's swing-x conditions
            cannot all hold; the four boundary conditions are kept.
    """

    def __init__(self, robot: Robot | None = None, **parameters: Any) -> None:
        """Resolve the parameters, read the leg lengths and fit the polynomials."""
        allowed = {f.name for f in dataclasses.fields(GaitParameters)}
        unknown = sorted(set(parameters) - allowed)
        if unknown:
            raise ConfigurationError(
                f"unknown gait parameter '{unknown[0]}'",
                f"use one of: {', '.join(sorted(allowed))}",
            )
        self.robot = load_robot("five_link") if robot is None else robot
        self.parameters = GaitParameters(**parameters)
        self.resolved = self.parameters.resolved()
        self.thigh_length_m, self.shank_length_m = _symmetric_leg_lengths(self.robot)
        p = self.resolved
        t_s, sl = p.ssp_duration_s, p.step_length_m
        t_m = _value(p.clearance_time_s)
        rest = [Condition(0.0, 0.0, 1), Condition(t_s, 0.0, 1)]  # lift-off and touchdown at rest
        self.swing_x = Polynomial.from_conditions(
            [Condition(0.0, -sl / 2), Condition(t_s, sl / 2), *rest]
        )
        self.swing_z = Polynomial.from_conditions(
            [
                Condition(0.0, 0.0),
                Condition(t_s, 0.0),
                *rest,
                Condition(t_m, p.clearance_m),
                Condition(t_m, 0.0, 1),
            ]
        )
        self.swing_x_residual_m = self.swing_x.residual(Condition(t_m, p.clearance_x_m))
        if abs(self.swing_x_residual_m) > _RESIDUAL_TOLERANCE_M:
            warnings.warn(
                f"swing-foot x at clearance_time_s = {t_m} s is {float(self.swing_x(t_m)):.4g} m,"
                f" not clearance_x_m = {p.clearance_x_m} m (residual"
                f" {self.swing_x_residual_m:.3g} m): the cubic x_a keeps its four boundary"
                " conditions, which fix x_a(T_m) (S_m = 0 needs T_m = T_S/2)",
                UserWarning,
                stacklevel=2,
            )
        self.hip_x_ssp = _hip_cubic(
            t_s,
            (-p.hip_start_m, _value(p.hip_speed_ssp_start_mps)),
            (_value(p.hip_dsp_start_m), _value(p.hip_speed_dsp_start_mps)),
        )
        self.hip_x_dsp = self._dsp_hip(sl / 2)

    def __repr__(self) -> str:
        """Robot and the main parameters."""
        p = self.resolved
        return (
            f"PaperGait({self.robot.name!r}, step_length_m={p.step_length_m:g},"
            f" ssp_duration_s={p.ssp_duration_s:g}, dsp_duration_s={p.dsp_duration_s:g},"
            f" hip_height_m={p.hip_height_m:g})"
        )

    @property
    def step_duration_s(self) -> float:
        """T_S + T_D [s]."""
        return self.parameters.step_duration_s

    def with_parameters(self, **changes: Any) -> PaperGait:
        """The gait on the same robot with some parameters changed, derived ones re-derived."""
        return PaperGait(self.robot, **{**self._given(), **changes})

    def stance_side(self, step: int) -> str:
        """Stance leg of step ``step`` (``first_stance`` on even steps)."""
        first = self.parameters.first_stance
        return first if step % 2 == 0 else other_side(first)

    def reference(self, t: float, front_foot_x_m: float | None = None) -> Reference:
        """The reference at time ``t`` [s] ≥ 0.

        Args:
            t: Time since the start of step 0 [s].
            front_foot_x_m: In DSP, the actual x of the front foot relative to the
                rear foot [m] (the touchdown point); default S_L/2. The DSP hip
                then ends at x_f − S_S0, so the hip and the new stance leg start
                the next step as planned. Ignored in SSP.

        Raises:
            ConfigurationError: ``t`` is negative or not finite.
        """
        if not (math.isfinite(t) and t >= 0):
            raise ConfigurationError(f"reference time t = {t} s is not >= 0", "use a finite t >= 0")
        step_s = self.step_duration_s
        step = math.floor(t / step_s + 1e-12)
        tau = min(max(t - step * step_s, 0.0), step_s)
        k = self.kinematics(np.array([tau]), front_foot_x_m)
        return Reference(
            t=float(t),
            phase=Phase.SSP if bool(k.in_ssp[0]) else Phase.DSP,
            step=step,
            stance=self.stance_side(step),
            time_in_step_s=tau,
            theta=_frozen(k.theta[0]),
            dtheta=_frozen(k.dtheta[0]),
            ddtheta=_frozen(k.ddtheta[0]),
            hip_position_m=_frozen(k.hip.position_m[0]),
            hip_velocity_mps=_frozen(k.hip.velocity_mps[0]),
            hip_acceleration_mps2=_frozen(k.hip.acceleration_mps2[0]),
            foot_position_m=_frozen(k.foot.position_m[0]),
            foot_velocity_mps=_frozen(k.foot.velocity_mps[0]),
            foot_acceleration_mps2=_frozen(k.foot.acceleration_mps2[0]),
            reach_margin_m=float(
                min(k.stance_leg.reach_margin_m[0], k.swing_leg.reach_margin_m[0])
            ),
        )

    def kinematics(
        self,
        time_in_step_s: np.ndarray,
        front_foot_x_m: float | None = None,
        touchdown_time_s: float | None = None,
    ) -> StepKinematics:
        """The gait at times τ ∈ [0, T_S + T_D] within a step (vectorised).

        Args:
            time_in_step_s: Sample times τ (n,) [s].
            front_foot_x_m: Front-foot x in DSP [m], as in :meth:`reference`.
            touchdown_time_s: Actual touchdown time within SSP [s]; the DSP hip
                reference then starts from the SSP hip reference at that time
                (default: the planned T_S).

        Raises:
            ConfigurationError: A time outside [0, T_S + T_D].
        """
        tau = np.atleast_1d(np.asarray(time_in_step_s, dtype=float))
        if tau.ndim != 1 or not np.all((tau >= 0) & (tau <= self.step_duration_s)):
            raise ConfigurationError(
                "times in step must be a 1-D array within [0, T_S + T_D]"
                f" = [0, {self.step_duration_s}] s",
                "use reference(t) for times beyond one step",
            )
        p = self.resolved
        x_f = p.step_length_m / 2 if front_foot_x_m is None else float(front_foot_x_m)
        planned = front_foot_x_m is None and touchdown_time_s is None
        hip_dsp = self.hip_x_dsp if planned else self._dsp_hip(x_f, touchdown_time_s)
        in_ssp = tau < p.ssp_duration_s
        t_ssp = np.minimum(tau, p.ssp_duration_s)
        t_dsp = np.maximum(tau - p.ssp_duration_s, 0.0)
        zero = np.zeros_like(tau)
        hip_height = np.full_like(tau, p.hip_height_m)
        # Derivative order r = 0, 1, 2: position, velocity, acceleration.
        hip = PointMotion(
            *(
                _xz(
                    np.where(in_ssp, self.hip_x_ssp(t_ssp, r), hip_dsp(t_dsp, r)),
                    hip_height if r == 0 else zero,
                )
                for r in range(3)
            )
        )
        foot = PointMotion(
            *(
                _xz(
                    np.where(in_ssp, self.swing_x(t_ssp, r), x_f if r == 0 else 0.0),
                    np.where(in_ssp, self.swing_z(t_ssp, r), 0.0),
                )
                for r in range(3)
            )
        )
        return self._step_kinematics(tau, in_ssp, hip, foot)

    def touchdown_search(self, time_past_ssp_s: np.ndarray, speed_mps: float) -> StepKinematics:
        """Past the SSP's end without touchdown: the swing foot keeps going down.

        The hip is held where the SSP reference left it (at rest), the swing foot at
        its planned touchdown x, descending at ``speed_mps`` from the ground's
        height: what a robot that has not yet felt the ground does (docs/simulation.md).

        Args:
            time_past_ssp_s: Times since the SSP reference ended (n,) [s], ≥ 0.
            speed_mps: Descent speed [m/s], > 0.
        """
        past = np.atleast_1d(np.asarray(time_past_ssp_s, dtype=float))
        end = self.resolved.ssp_duration_s
        zero = np.zeros_like(past)
        hip_end = (float(self.hip_x_ssp(end)), self.resolved.hip_height_m)
        hip = PointMotion(_xz(zero + hip_end[0], zero + hip_end[1]), _xz(zero, zero),
                          _xz(zero, zero))  # fmt: skip
        foot = PointMotion(_xz(zero + float(self.swing_x(end)), -speed_mps * past),
                           _xz(zero, zero - speed_mps), _xz(zero, zero))  # fmt: skip
        return self._step_kinematics(end + past, np.ones_like(past, dtype=bool), hip, foot)

    def _step_kinematics(
        self, tau: np.ndarray, in_ssp: np.ndarray, hip: PointMotion, foot: PointMotion
    ) -> StepKinematics:
        """Both legs' inverse kinematics for a hip and a swing-foot motion (stance foot at 0)."""
        zero = np.zeros_like(tau)
        origin = PointMotion(*(_xz(zero, zero) for _ in range(3)))
        lengths = (self.thigh_length_m, self.shank_length_m)
        stance = solve_leg("stance", hip, origin, *lengths)
        swing = solve_leg("swing", hip, foot, *lengths)

        def assemble(stance_part: np.ndarray, swing_part: np.ndarray) -> np.ndarray:
            return np.column_stack([stance_part, zero, swing_part])

        return StepKinematics(
            time_in_step_s=tau,
            in_ssp=in_ssp,
            theta=assemble(stance.angles_rad, swing.angles_rad),
            dtheta=assemble(stance.rates_rad_s, swing.rates_rad_s),
            ddtheta=assemble(stance.accelerations_rad_s2, swing.accelerations_rad_s2),
            hip=hip,
            foot=foot,
            stance_leg=stance,
            swing_leg=swing,
        )

    def check(self, robot: Robot | None = None) -> FeasibilityReport:
        """Check the gait over a whole step; see :func:`bipedctl.gait.gait_check.check_gait`.

        Args:
            robot: Robot to check on (the gait is re-planned with its leg lengths);
                default the gait's own robot.

        Raises:
            GaitInfeasible: A target is out of reach or a limit is exceeded.
        """
        gait = self if robot is None or robot is self.robot else PaperGait(robot, **self._given())
        return check_gait(gait)

    def _given(self) -> dict[str, Any]:
        """The parameters as given, as keywords."""
        return dataclasses.asdict(self.parameters)

    def _dsp_hip(self, front_foot_x_m: float, touchdown_time_s: float | None = None) -> Polynomial:
        """x_hD for a front foot at ``front_foot_x_m``: ends at −S_S0 from that foot.

        It starts where the SSP hip reference is at the touchdown: at τ = T_S as
        planned (x = S_D0, ẋ = V_h2), or at an early touchdown time, so the hip
        reference stays continuous (C¹) across an off-nominal impact.
        """
        p = self.resolved
        if touchdown_time_s is None or touchdown_time_s >= p.ssp_duration_s:
            start = (_value(p.hip_dsp_start_m), _value(p.hip_speed_dsp_start_mps))
        else:
            tau = max(touchdown_time_s, 0.0)
            start = (float(self.hip_x_ssp(tau)), float(self.hip_x_ssp(tau, 1)))
        return _hip_cubic(
            p.dsp_duration_s,
            start,
            (front_foot_x_m - p.hip_start_m, _value(p.hip_speed_ssp_start_mps)),
        )


def _symmetric_leg_lengths(robot: Robot) -> tuple[float, float]:
    """(thigh, shank) lengths [m], the same on both legs."""
    left, right = robot.leg("left"), robot.leg("right")
    if (
        abs(left.thigh_length_m - right.thigh_length_m) > _LEG_TOLERANCE_M
        or abs(left.shank_length_m - right.shank_length_m) > _LEG_TOLERANCE_M
    ):
        raise ConfigurationError(
            f"robot '{robot.name}' has asymmetric legs: left thigh/shank"
            f" {left.thigh_length_m:.6g}/{left.shank_length_m:.6g} m, right"
            f" {right.thigh_length_m:.6g}/{right.shank_length_m:.6g} m",
            "PaperGait swaps the legs' roles every step and needs equal lengths on both legs",
        )
    return left.thigh_length_m, left.shank_length_m


def _hip_cubic(
    duration_s: float, start: tuple[float, float], end: tuple[float, float]
) -> Polynomial:
    """Cubic x(τ) with (x, ẋ) = ``start`` at τ = 0 and ``end`` at τ = ``duration_s``."""
    return Polynomial.from_conditions(
        [
            Condition(0.0, start[0]),
            Condition(0.0, start[1], 1),
            Condition(duration_s, end[0]),
            Condition(duration_s, end[1], 1),
        ]
    )


def _default(value: float | None, default: float) -> float:
    return default if value is None else value


def _value(value: float | None) -> float:
    """A resolved parameter (never None after :meth:`GaitParameters.resolved`)."""
    if value is None:
        raise AssertionError("unresolved gait parameter")
    return value


def _xz(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.stack([x, z], axis=-1)


def _frozen(array: np.ndarray) -> np.ndarray:
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out
