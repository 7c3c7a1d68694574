"""The closed-loop sample, defined once: observe → compute → actuate → integrate.

At every control sample the plant state (q, v) becomes the controller's
:class:`~bipedctl.controllers.Observation` (paper coordinates of the current
stance, the reference, the NOMINAL model), the controller returns Tθ, the
actuation turns it into motor torques, and the plant integrates the held torque
over one control period (zero-order hold):

    θ, θ̇ = φ⁻¹(q, v);   Tθ = controller(θ, θ̇, θ_d, θ̇_d, θ̈_d, model);
    u = sat(A(Tθ)),     τ = S u;     (q, v) ← plant over T_c with τ held.

A is the feasibility layer (the closest torques the feet and motors can deliver)
or, without it, the paper's maps (single support: the 5×5 actuator map plus the
foot servo on a swing foot body; double support: the minimum-norm split), and sat
the motors' limits. :class:`~bipedctl.hybrid.simulator.Simulator` runs these
parts with the phase machine's guards and resets between them;
:func:`closed_loop` runs them in one fixed phase, the contacts held, so a law can
be evaluated at a chosen state in three lines::

    loop = bc.closed_loop("paper", "anftsm")              # the scenario's robots and plant
    loop.start("ssp", theta=theta_0)                       # stance foot held where it is
    sample = loop.step()                                   # .observation, .T_theta, .u, ...
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from bipedctl.actuation.foot_servo import FootServo
from bipedctl.actuation.torque_maps import allocate_double_support, saturate, single_support_torques
from bipedctl.controllers import Controller, Observation
from bipedctl.errors import BipedctlError, ConfigurationError, ControllerError
from bipedctl.model import SIDES, NominalModel, Robot, check_side, other_side
from bipedctl.model.coordinates import StanceCoordinates
from bipedctl.model.phase import Phase
from bipedctl.plant import Plant

if TYPE_CHECKING:
    from bipedctl.actuation.feasibility_layer import FeasibilityLayer, FeasibleTorques

#: θ_d, θ̇_d, θ̈_d at a time [s] (a fixed-phase loop's reference).
ReferenceFunction = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


class CommandError(ControllerError):
    """The controller's command cannot go to the plant (it raised, or is not 5 finite numbers).

    Attributes:
        what: What the controller did ("raised ...", "returned Tθ = ...").
    """

    def __init__(
        self, what: str, cause: BaseException | None = None, fix: str | None = None
    ) -> None:
        """Keep ``what`` for the caller's message (which adds the time and the phase).

        ``fix`` is the controller's own when it raised a bipedctl error on purpose
        (e.g. the hzd law on a robot it has no gait for), else the generic one.
        """
        super().__init__(
            what, fix or "fix the controller's compute() (check_controller exercises it)"
        )
        self.what = what
        self.cause = cause


@dataclass(frozen=True)
class Sample:
    """One closed-loop sample: what the controller saw and what the motors applied.

    Attributes:
        observation: The controller's input.
        T_theta: Its command Tθ (5) [N·m].
        u_command: Joint torques asked of the motors (6) [N·m].
        u: Joint torques applied (``u_command`` within the motors' limits) (6) [N·m].
        feasibility: The feasibility layer's result (None without the layer).
        forces_N: Ground force on each foot at the sample, (left, right) × (x, z) [N].
        moments_Nm: Ground moment on each foot about its foot frame [N·m].
        q, v: The plant state at the sample (before the step).
    """

    observation: Observation
    T_theta: np.ndarray
    u_command: np.ndarray
    u: np.ndarray
    feasibility: FeasibleTorques | None
    forces_N: np.ndarray
    moments_Nm: np.ndarray
    q: np.ndarray
    v: np.ndarray


class ClosedLoop:
    """The closed loop of one controller, one nominal model and one plant.

    Args:
        nominal: The robot the controller knows (its model is in the observation).
        plant: The plant it controls (its robot may differ: a perturbed copy).
        controller: The law.
        control_period_s: Control period T_c [s].
        plant_dt_s: Plant step [s]; a divisor of T_c.
        feasibility: The feasibility layer, or None for the paper's maps.
        torque_limits_Nm: The motors' limits per actuator, or None for none.
        foot_servo: The servo holding a swing foot body level (robots with soles).
        coords: The nominal robot's stance coordinates per side (built if not given).
    """

    def __init__(
        self,
        nominal: Robot,
        plant: Plant,
        controller: Controller,
        *,
        control_period_s: float = 1e-3,
        plant_dt_s: float = 1e-3,
        feasibility: FeasibilityLayer | None = None,
        torque_limits_Nm: np.ndarray | None = None,
        foot_servo: FootServo | None = None,
        coords: dict[str, StanceCoordinates] | None = None,
    ) -> None:
        """Check the rates; the loop is placed in a phase by :meth:`start`."""
        substeps = round(control_period_s / plant_dt_s)
        if substeps < 1 or abs(substeps * plant_dt_s - control_period_s) > 1e-12:
            raise ConfigurationError(
                f"plant_dt_s = {plant_dt_s} s does not divide control_period_s ="
                f" {control_period_s} s",
                "give plant_dt_s = control_period_s / n for a whole n >= 1",
            )
        self.nominal = nominal
        self.plant = plant
        self.controller = controller
        self.control_period_s = control_period_s
        self.substeps = substeps
        self.plant_dt_s = control_period_s / substeps
        self.feasibility = feasibility
        self.torque_limits_Nm = torque_limits_Nm
        self.foot_servo = foot_servo
        self.coords = coords or {side: StanceCoordinates(nominal, side) for side in SIDES}
        self.selection = self.coords["left"].actuator_selection
        self._state: tuple[np.ndarray, np.ndarray] | None = None

    # -- the parts of a sample (the simulator runs these between its guards) -------------

    def observe(
        self,
        t_s: float,
        phase: Phase,
        stance: str,
        theta: np.ndarray,
        dtheta: np.ndarray,
        reference: tuple[np.ndarray, np.ndarray, np.ndarray],
        dt_s: float,
    ) -> Observation:
        """The controller's observation of the measured (θ, θ̇) and the reference."""
        return Observation(
            t_s=t_s,
            phase=phase,
            stance=stance,
            theta=theta,
            dtheta=dtheta,
            theta_d=reference[0],
            dtheta_d=reference[1],
            ddtheta_d=reference[2],
            model=NominalModel(self.coords[stance], theta, dtheta),
            dt_s=dt_s,
        )

    def command(self, observation: Observation) -> np.ndarray:
        """The controller's Tθ, checked to be five finite numbers.

        Raises:
            CommandError: The controller raised, or returned something else.
        """
        try:
            T_theta = np.asarray(self.controller.compute(observation), dtype=float)
        except BipedctlError as exc:  # raised on purpose, with its own fix
            raise CommandError(f"refused: {exc.problem}", exc, exc.fix) from exc
        except Exception as exc:  # a plug-in may raise anything
            raise CommandError(f"raised {exc!r}", exc) from exc
        if T_theta.shape != (5,) or not np.isfinite(T_theta).all():
            what = (f"shape {T_theta.shape}, not five numbers" if T_theta.shape != (5,)
                    else "not five finite numbers")  # fmt: skip
            raise CommandError(f"returned Tθ = {np.array2string(T_theta, precision=4)}: {what};"
                               " the plant was not given it")  # fmt: skip
        return T_theta

    def actuate(
        self, observation: Observation, T_theta: np.ndarray, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, FeasibleTorques | None]:
        """(u_command, u, the layer's result): Tθ through the actuation and the motors' limits.

        Raises:
            CommandError: A finite Tθ whose joint torques are not finite (an overflow).
        """
        phase, coords = observation.phase, self.coords[observation.stance]
        swing = other_side(observation.stance)
        swing_ankle, fixed, result = 0.0, None, None
        if self.foot_servo is not None and phase is Phase.SSP:
            swing_ankle = self.foot_servo.torque_Nm(q, v, swing)
            fixed = {self.foot_servo.ankle_index(swing): swing_ankle}
        if self.feasibility is not None:
            result = self.feasibility.joint_torques(phase.value, observation.model, T_theta, fixed)
            u_command = result.u
        elif phase is Phase.DSP:
            # J is kinematic: the nominal model's, at the measured θ, is the plant's too.
            jacobian = observation.model.swing_foot_jacobian
            u_command = allocate_double_support(coords, observation.theta, T_theta,
                                                jacobian=jacobian)  # fmt: skip
        else:
            u_command = single_support_torques(coords, T_theta, swing_ankle)
        if not np.isfinite(u_command).all():
            raise CommandError(
                f"returned Tθ = {np.array2string(T_theta, precision=4)}: its joint torques"
                f" {np.array2string(u_command, precision=4)} are not finite; the plant was not"
                " given it"
            )
        limits = self.torque_limits_Nm
        u = u_command if limits is None else saturate(u_command, limits)
        return u_command, u, result

    def generalized_force(self, u: np.ndarray) -> np.ndarray:
        """τ = S u: the motors' torques on the plant's generalized coordinates."""
        return self.selection.dot(u)

    # -- a fixed phase ---------------------------------------------------------------------

    def start(
        self,
        phase: Phase | str,
        *,
        theta: np.ndarray,
        dtheta: np.ndarray | None = None,
        stance: str = "left",
        reference: ReferenceFunction | None = None,
    ) -> Observation:
        """Place the plant at (θ, θ̇) in ``phase`` and hold its contacts; returns the observation.

        The stance foot (SSP) or both feet (DSP) are held where they are on the
        ideal plant; the frictional plant holds what friction holds. ``reference``
        gives θ_d, θ̇_d, θ̈_d at each time (default: hold θ). The controller is reset.

        Raises:
            ConfigurationError: A phase other than "ssp"/"dsp", a bad side or state.
        """
        if phase not in (Phase.SSP, Phase.DSP):
            raise ConfigurationError(f"phase {phase!r} is not ssp or dsp", "use 'ssp' or 'dsp'")
        check_side(stance)
        theta = np.asarray(theta, dtype=float)
        dtheta = np.zeros(5) if dtheta is None else np.asarray(dtheta, dtype=float)
        if reference is None:
            held, zeros = theta.copy(), np.zeros(5)
            reference = lambda t_s: (held, zeros, zeros)  # noqa: E731
        ankle_height = -self.nominal.spec.sole.height_m if self.nominal.has_soles else 0.0
        q, v = self.coords[stance].to_generalized(theta, dtheta, (0.0, ankle_height))
        self.plant.hold(q, [stance] if phase == Phase.SSP else list(SIDES))
        self.phase, self.stance, self.reference = Phase(phase), stance, reference
        self.t_s, self._state, self._t_previous_s = 0.0, (q, v), 0.0
        self.controller.reset()
        return self.observe_now()

    def observe_now(self) -> Observation:
        """The observation at the current state and time (nothing is stepped)."""
        if self._state is None:
            raise ConfigurationError("the loop has not started", "call start(phase, theta=...)")
        q, v = self._state
        theta, dtheta = self.coords[self.stance].from_generalized(q, v)
        return self.observe(self.t_s, self.phase, self.stance, theta, dtheta,
                            self.reference(self.t_s), self.t_s - self._t_previous_s)  # fmt: skip

    def step(self) -> Sample:
        """One control period: observe, compute, actuate, integrate; returns the sample."""
        observation = self.observe_now()
        q, v = self._state  # type: ignore[misc]
        T_theta = self.command(observation)
        u_command, u, result = self.actuate(observation, T_theta, q, v)
        tau = self.generalized_force(u)
        forces = moments = None
        q_next, v_next = q, v
        for substep in range(self.substeps):
            q_next, v_next = self.plant.step(q_next, v_next, tau, self.plant_dt_s)
            if substep == 0:  # the forces of the first step: at the control instant
                forces, moments = self.plant.foot_forces_N(), self.plant.foot_moments_Nm()
        self._t_previous_s = self.t_s
        self.t_s += self.control_period_s
        self._state = (q_next, v_next)
        return Sample(observation, T_theta, u_command, u, result, np.array(forces),
                      np.array(moments), q, v)  # fmt: skip

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The plant's current (q, v)."""
        if self._state is None:
            raise ConfigurationError("the loop has not started", "call start(phase, theta=...)")
        return self._state
