r"""Inverse dynamics of the nominal robot along one step of a gait: torques, forces, ZMP.

The reference θ_d(τ) of :class:`~bipedctl.gait.paper_gait.PaperGait` is followed
exactly by the nominal robot if it gets the joint torques of the inverse
dynamics. In stance coordinates rooted at the stance (DSP: rear) foot, with the
reduced model D θ̈ + h = Tθ (:class:`~bipedctl.model.coordinates.StanceCoordinates`):

* **SSP**: :math:`T_θ = D\,\ddot θ_d + h` and u = ``single_support_torques(coords, Tθ)``
  (swing ankle zero, the stance ankle carries u1 = Σ σ_i Tθ_i);
* **DSP**: with the front-foot Jacobian J, L₁ = Jᵀ(J D⁻¹ Jᵀ)⁻¹ and
  :math:`\bar h = P h + L_1 \dot J \dot θ` (P = I − L₁ J D⁻¹),
  :math:`T_θ = D\,\ddot θ_d + \bar h` and u =
  :func:`~bipedctl.actuation.torque_maps.allocate_double_support` (θ_d, Tθ): the
  minimum-norm joint torques with the rear ankle free (docs/errata.md §4).
  This is right because the DSP reference keeps the front foot still,
  J θ̈_d + J̇ θ̇_d = 0. (Using h instead of h̄ gives the same u: they differ by
  Jᵀ(J D⁻¹ Jᵀ)⁻¹(J D⁻¹ h − J̇θ̇) ∈ range Jᵀ, which the allocation ignores.)

The ground forces then come from the plant's own constrained forward dynamics
(:meth:`~bipedctl.plant.IdealPlant.forward`) at the reference state
(q, v) = ``to_generalized(θ_d, θ̇_d)`` with τ = S u and the stance foot (SSP) or
both feet (DSP) held where they are. The q̈ it returns must be the reference
acceleration q̈_d = Φ θ̈_d + q̈₀ (Φ = ∂q/∂θ, q̈₀ the base acceleration that keeps
the stance foot still); :attr:`ReferenceAnalysis.forward_residual` records the
difference, ~1e-12, which checks the inverse dynamics. From the forces:

* normal forces F_z and friction ratios |F_x|/F_z of the feet on the ground;
* the ZMP :math:`p = Σ(x_i F_{z,i} - z_i F_{x,i} - u_i)/Σ F_{z,i}`
  (:func:`~bipedctl.gait.zmp.zmp_x`), cross-checked against the whole-body form
  :math:`p = c_x - (c_z f_x + \dot L_y)/f_z` of (q, v, q̈_d)
  (:func:`~bipedctl.gait.zmp.whole_body_zmp_x`);
* the support interval: the hull of the soles on the ground, the spec's
  ``[sole]`` around each point foot (an assumption, the paper has point feet),
  and the ZMP's signed margin inside it.

Everything is in the world frame of the step: stance foot at the origin, x
forward, z up; times are τ within the step.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bipedctl.actuation import single_support_torques
from bipedctl.actuation.torque_maps import allocate_double_support
from bipedctl.gait.gait_check import FeasibilityReport, check_gait, evaluate_gait
from bipedctl.gait.paper_gait import PaperGait
from bipedctl.gait.zmp import support_interval_m, whole_body_zmp_x, zmp_margin_m, zmp_x
from bipedctl.model import SIDES, NominalModel, Robot
from bipedctl.model.coordinates import StanceCoordinates
from bipedctl.model.phase import Phase
from bipedctl.model.robot import ROOT_X, ROOT_Z
from bipedctl.plant import IdealPlant
from bipedctl.robot.spec import SoleSpec

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_XZ = slice(0, 3, 2)
_BASE = np.array([ROOT_X, ROOT_Z])
_PHASES: tuple[Phase, ...] = (Phase.SSP, Phase.DSP)


@dataclass(frozen=True)
class ReferenceAnalysis:
    """Inverse dynamics, ground forces and ZMP of the nominal robot over one step.

    Arrays are over the n samples τ_k (read-only). Foot arrays have rows
    (left, right) as in :data:`bipedctl.robot.SIDES`; quantities of a foot off
    the ground are NaN.

    Attributes:
        robot_name: The robot whose nominal dynamics were inverted.
        gait: ``repr`` of the gait.
        stance: Stance leg of the step (DSP: the rear leg, pre-swap labels).
        actuator_names: Order of ``u_Nm``'s columns.
        sole: Sole assumed around each point foot for the support interval.
        feasibility: Feasibility report of the gait (reach and limit margins).
        walking_speed_mps: (S_L/2)/(T_S + T_D) [m/s].
        time_s: τ (n,) [s].
        phase: "ssp" or "dsp" (n,).
        theta_rad: θ_d (n, 5) [rad].
        q: Generalized configuration (n, nq), stance foot at the origin.
        v: Generalized velocity (n, nv).
        a: Reference generalized acceleration q̈_d = Φ θ̈_d + q̈₀ (n, nv).
        T_theta_Nm: Generalized torque Tθ of the inverse dynamics (n, 5) [N·m].
        u_Nm: Joint torques (n, 6) [N·m]; the swing (SSP) and rear (DSP) ankle are 0.
        in_contact: Feet on the ground (n, 2).
        feet_position_m: World (x, z) of the feet (n, 2, 2) [m].
        contact_forces_N: Ground force ON each foot, (x, z), (n, 2, 2) [N]; 0 off
            the ground.
        normal_forces_N: F_z of each foot (n, 2) [N].
        friction_ratio: |F_x|/F_z of each foot (n, 2) (inf if F_z ≤ 0).
        zmp_x_m: ZMP from the contact forces and ankle torques (n,) [m].
        whole_body_zmp_x_m: ZMP from the centroidal dynamics of (q, v, q̈_d) (n,) [m].
        support_lower_m: Heel of the support interval (n,) [m].
        support_upper_m: Toe of the support interval (n,) [m].
        zmp_margin_m: Signed distance of the ZMP inside the support interval (n,)
            [m]; negative: outside.
        forward_residual: max_j |q̈_forward − q̈_d| of each sample (n,)
            [m/s², rad/s²].
    """

    robot_name: str
    gait: str
    stance: str
    actuator_names: tuple[str, ...]
    sole: SoleSpec
    feasibility: FeasibilityReport
    walking_speed_mps: float
    time_s: np.ndarray
    phase: np.ndarray
    theta_rad: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    T_theta_Nm: np.ndarray
    u_Nm: np.ndarray
    in_contact: np.ndarray
    feet_position_m: np.ndarray
    contact_forces_N: np.ndarray
    normal_forces_N: np.ndarray
    friction_ratio: np.ndarray
    zmp_x_m: np.ndarray
    whole_body_zmp_x_m: np.ndarray
    support_lower_m: np.ndarray
    support_upper_m: np.ndarray
    zmp_margin_m: np.ndarray
    forward_residual: np.ndarray

    def mask(self, phase: Phase | None = None) -> np.ndarray:
        """Samples of ``phase`` ("ssp", "dsp"; None: all) (n,)."""
        if phase is None:
            return np.ones(len(self.time_s), dtype=bool)
        if phase not in ("ssp", "dsp"):
            raise ValueError(f"phase must be 'ssp', 'dsp' or None, not {phase!r}")
        return self.phase == phase

    def zmp_range_m(self, phase: Phase | None = None) -> tuple[float, float]:
        """(min, max) of the ZMP x over the samples of ``phase`` [m]."""
        values = self.zmp_x_m[self.mask(phase)]
        return float(np.nanmin(values)), float(np.nanmax(values))

    def support_range_m(self, phase: Phase | None = None) -> tuple[float, float]:
        """(min heel, max toe) of the support interval over ``phase`` [m]."""
        m = self.mask(phase)
        return float(self.support_lower_m[m].min()), float(self.support_upper_m[m].max())

    def min_zmp_margin_m(self, phase: Phase | None = None) -> float:
        """Smallest signed ZMP margin over ``phase`` [m] (negative: the ZMP leaves the soles)."""
        return float(np.nanmin(self.zmp_margin_m[self.mask(phase)]))

    def min_normal_force_N(self, phase: Phase | None = None) -> float:
        """Smallest normal force of a foot on the ground over ``phase`` [N]."""
        return float(np.nanmin(self.normal_forces_N[self.mask(phase)]))

    def max_friction_ratio(self, phase: Phase | None = None) -> float:
        """Largest |F_x|/F_z of a foot on the ground over ``phase`` (the μ needed)."""
        return float(np.nanmax(self.friction_ratio[self.mask(phase)]))

    @property
    def max_zmp_disagreement_m(self) -> float:
        """Largest |contact-force ZMP − whole-body ZMP| over the step [m]."""
        return float(np.nanmax(np.abs(self.zmp_x_m - self.whole_body_zmp_x_m)))

    @property
    def max_forward_residual(self) -> float:
        """Largest |q̈_forward − q̈_d| over the step: the inverse-dynamics check."""
        return float(self.forward_residual.max())

    @property
    def min_reach_margin_m(self) -> float:
        """Smallest reach margin of either leg [m] (from :attr:`feasibility`)."""
        return self.feasibility.min_reach_margin_m

    @property
    def min_joint_limit_margin_rad(self) -> float:
        """Smallest distance of a hip or knee to its URDF limit [rad]."""
        return self.feasibility.min_joint_limit_margin_rad

    def summary(self) -> str:
        """The analysis in a few lines: speed, ZMP vs the soles, margins, forces."""
        lines = [f"{self.gait} on '{self.robot_name}', nominal inverse dynamics over one step:"]
        lines.append(f"  walking speed: {self.walking_speed_mps:.4g} m/s")
        sole = self.sole
        lines.append(
            f"  ZMP x (stance-foot frame), sole {sole.length_m:g} m with the ankle"
            f" {sole.heel_to_ankle_m:g} m ahead of the heel:"
        )
        for phase in _PHASES:
            low, high = self.zmp_range_m(phase)
            heel, toe = self.support_range_m(phase)
            margin = np.where(self.mask(phase), self.zmp_margin_m, np.nan)
            worst = int(np.nanargmin(margin))
            outside, samples = self.time_s[margin < 0], int(np.isfinite(margin).sum())
            where = (
                f"; outside the support at {outside.size} of {samples} samples,"
                f" τ ∈ [{outside[0]:.3f}, {outside[-1]:.3f}] s"
                if outside.size
                else "; inside the support throughout"
            )
            lines.append(
                f"    {phase.upper()}: [{low:.4f}, {high:.4f}] m in support [{heel:.4f},"
                f" {toe:.4f}] m; min margin {margin[worst]:.4f} m at"
                f" τ = {self.time_s[worst]:.3f} s{where}"
            )
        lines.append("  feasibility margins (times τ within the step):")
        lines += ["  " + line for line in self.feasibility.summary().splitlines()[1:]]
        for phase in _PHASES:
            lines.append(
                f"  {phase.upper()}: min normal force {self.min_normal_force_N(phase):.2f} N,"
                f" max friction ratio |F_x|/F_z {self.max_friction_ratio(phase):.4f}"
            )
        peak = np.abs(self.u_Nm).max(axis=0)
        lines.append(
            "  peak |u| [N·m]: "
            + ", ".join(
                f"{name} {value:.2f}" for name, value in zip(self.actuator_names, peak, strict=True)
            )
        )
        lines.append(
            f"  checks: max |q̈_forward − q̈_d| = {self.max_forward_residual:.2g},"
            f" max |ZMP contact − whole body| = {self.max_zmp_disagreement_m:.2g} m"
        )
        return "\n".join(lines)


def analyze_reference(
    gait: PaperGait,
    robot: Robot | None = None,
    dt_s: float = 1e-3,
    *,
    require_feasible: bool = True,
) -> ReferenceAnalysis:
    """Inverse dynamics of the nominal robot along one step of ``gait``, with forces and ZMP.

    Args:
        gait: The gait; its first step (stance ``first_stance``) is analysed.
        robot: Nominal robot whose dynamics are inverted; default the gait's. A
            different robot gets the gait re-planned with its own leg lengths
            (as :meth:`PaperGait.check`).
        dt_s: Sampling period [s]; the samples are τ = 0, …, T_S + T_D.
        require_feasible: Raise if the gait is infeasible. If False, an
            infeasible gait is analysed along its straight-leg approximation and
            the forward-dynamics residual shows where the reference breaks the
            contact constraints.

    Returns:
        The :class:`ReferenceAnalysis`.

    Raises:
        GaitInfeasible: ``require_feasible`` and a target is out of reach or a
            limit is exceeded (the message gives the largest feasible step length).
    """
    if robot is not None and robot is not gait.robot:
        gait = PaperGait(robot, **dataclasses.asdict(gait.parameters))
    robot = gait.robot
    report = check_gait(gait, dt_s) if require_feasible else evaluate_gait(gait, dt_s)
    n = max(1, math.ceil(gait.step_duration_s / dt_s - 1e-9))
    tau = np.linspace(0.0, gait.step_duration_s, n + 1)
    k = gait.kinematics(tau)

    stance = gait.parameters.first_stance
    coords = StanceCoordinates(robot, stance)
    plant = IdealPlant(robot)
    model = robot.model
    data = model.createData()
    selection = coords.actuator_selection
    in_contact = np.column_stack([~k.in_ssp | (side == stance) for side in SIDES])

    rows: dict[str, list[np.ndarray]] = {
        key: [] for key in ("q", "v", "a", "T", "u", "feet", "forces", "residual", "wb")
    }
    for i in range(len(tau)):
        theta, dtheta, ddtheta = k.theta[i], k.dtheta[i], k.ddtheta[i]
        nominal = NominalModel(coords, theta, dtheta)
        q, v = coords.to_generalized(theta, dtheta)
        if k.in_ssp[i]:
            T_theta = nominal.D @ ddtheta + nominal.h
            u = single_support_torques(coords, T_theta)
        else:
            T_theta = nominal.D @ ddtheta + nominal.constrained_h
            u = allocate_double_support(
                coords, theta, T_theta, jacobian=nominal.swing_foot_jacobian
            )
        a = _generalized_acceleration(coords, data, theta, ddtheta, q, v)
        plant.hold(q, [s for s, on in zip(SIDES, in_contact[i], strict=True) if on])
        ddq = plant.forward(q, v, selection @ u)
        for key, value in (
            ("q", q),
            ("v", v),
            ("a", a),
            ("T", T_theta),
            ("u", u),
            ("feet", plant.feet_positions_m(q)),
            ("forces", plant.foot_forces_N()),
            ("residual", np.array(np.abs(ddq - a).max())),
            ("wb", np.array(whole_body_zmp_x(model, q, v, a, data=data))),
        ):
            rows[key].append(value)

    arrays = {key: np.array(value) for key, value in rows.items()}
    feet, forces, u_all = arrays["feet"], arrays["forces"], arrays["u"]
    ankles = [robot.actuator_names.index(f"{side}_ankle") for side in SIDES]
    normal = np.where(in_contact, forces[..., 1], np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(normal > 0, np.abs(forces[..., 0]) / normal, np.inf)
    ratio = np.where(in_contact, ratio, np.nan)
    zmp = zmp_x(feet, forces, u_all[:, ankles], in_contact)
    sole = robot.spec.sole
    lower, upper = support_interval_m(feet[..., 0], in_contact, sole)
    p = gait.resolved
    return ReferenceAnalysis(
        robot_name=robot.name,
        gait=repr(gait),
        stance=stance,
        actuator_names=tuple(robot.actuator_names),
        sole=sole,
        feasibility=report,
        walking_speed_mps=(p.step_length_m / 2.0) / p.step_duration_s,
        time_s=_frozen(tau),
        phase=_frozen(np.where(k.in_ssp, "ssp", "dsp")),
        theta_rad=_frozen(k.theta),
        q=_frozen(arrays["q"]),
        v=_frozen(arrays["v"]),
        a=_frozen(arrays["a"]),
        T_theta_Nm=_frozen(arrays["T"]),
        u_Nm=_frozen(u_all),
        in_contact=_frozen(in_contact),
        feet_position_m=_frozen(feet),
        contact_forces_N=_frozen(forces),
        normal_forces_N=_frozen(normal),
        friction_ratio=_frozen(ratio),
        zmp_x_m=_frozen(zmp),
        whole_body_zmp_x_m=_frozen(arrays["wb"]),
        support_lower_m=_frozen(lower),
        support_upper_m=_frozen(upper),
        zmp_margin_m=_frozen(zmp_margin_m(zmp, lower, upper)),
        forward_residual=_frozen(arrays["residual"]),
    )


def _generalized_acceleration(
    coords: StanceCoordinates,
    data: pin.Data,
    theta: np.ndarray,
    ddtheta: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
) -> np.ndarray:
    """q̈_d = Φ θ̈_d + q̈₀: q̈₀ moves the base so that the stance foot does not accelerate.

    ``to_generalized``'s velocity map is Φ(θ), linear in its second argument, so
    it gives Φ θ̈. The planar root translates along world x and z, so the base
    rows of q̈ shift every point's acceleration by the same vector: subtracting
    the stance foot's classical acceleration at (q, v, Φ θ̈) zeroes it.
    """
    model = coords.robot.model
    a = coords.to_generalized(theta, ddtheta)[1]
    pin.forwardKinematics(model, data, q, v, a)
    frame = coords.robot.leg(coords.stance).foot_frame_id
    a[_BASE] -= pin.getFrameClassicalAcceleration(model, data, frame, _LWA).linear[_XZ]
    return a


def _frozen(array: np.ndarray) -> np.ndarray:
    out = np.array(array)
    out.setflags(write=False)
    return out
