r"""The stages of one control sample, each a small object with typed inputs and outputs.

::

    sense → observe → law → actuation → plant step → guards and the phase table → log

* :class:`Sensors` (sense): the measured θ, θ̇ (the true ones plus the scenario's
  Gaussian noise) and the foot force sensors' readings;
* :class:`Observer` (observe): the controller's :class:`~bipedctl.controllers.Observation`,
  with the NOMINAL model's reduced dynamics at the measured state;
* :class:`Law` (law): the controller's Tθ, checked to be five finite numbers;
* :class:`Actuation` (actuation): Tθ → joint torques u through the feasibility layer,
  or the paper's maps (single support's 5×5 map and the foot servo, double support's
  minimum-norm split), then the motors' saturation;
* :class:`Disturbances`: the plant-side events (payloads, external torques);
* :class:`Log` (log): one packed row per sample, unpacked into a Trajectory's columns.

The plant step, the guards and the phase table are
:class:`~bipedctl.hybrid.phase_machine.PhaseMachine` and
:class:`~bipedctl.hybrid.closed_loop.ClosedLoop`, which runs the stages in order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import ModuleType
from typing import NamedTuple

import numpy as np

from bipedctl.actuation import (
    FeasibilityLayer,
    FeasibilityStatus,
    FeasibleTorques,
    FootServo,
    allocate_double_support,
    double_support_plan,
    feasibility_layer,
    saturate,
    single_support_plan,
    single_support_torques,
    torque_maps,
)
from bipedctl.controllers import Controller, Observation
from bipedctl.errors import BipedctlError, ControllerError
from bipedctl.hybrid import events
from bipedctl.model import (
    SIDES,
    CompiledStanceCoordinates,
    NominalModel,
    Phase,
    Robot,
    StanceCoordinates,
    other_side,
)
from bipedctl.plant import Plant
from bipedctl.scenarios.scenario import EventsConfig, PayloadEvent, SensorNoise, TorqueEvent

_EVENT_EPS_S = 1e-9  # events scheduled at a sample instant fire at that sample


class CommandError(ControllerError):
    """The controller's command cannot go to the plant (it raised, or is not 5 finite numbers).

    Attributes:
        what: What the controller did ("raised ...", "returned Tθ = ...").
        cause: The exception it raised, if any.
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


# -- sense ---------------------------------------------------------------------------------


class Sensors:
    """What the robot measures: θ, θ̇ with noise, and each foot's ground force.

    The noise is Gaussian with the scenario's standard deviations, drawn from a
    generator seeded per run (every run repeats). The foot force sensors read the
    plant's foot forces after each plant step (:meth:`read_feet`); the touchdown
    guard debounces the swing foot's normal force over the last samples
    (:attr:`window_N`, :meth:`push`).

    Args:
        noise: The scenario's sensor noise.
        debounce_samples: Samples the swing foot's force must stay above the threshold.
    """

    def __init__(self, noise: SensorNoise, debounce_samples: int) -> None:
        """Allocate the readings; :meth:`reset` seeds the noise."""
        self.noise = noise
        self._quiet = noise.theta_rad == 0.0 and noise.dtheta_rad_s == 0.0
        self.rng = np.random.default_rng(0)
        #: Foot forces of the last plant step, rows (left, right), (x, z) [N].
        self.foot_forces_N = np.zeros((2, 2))
        #: The swing foot's normal force at the last few samples [N].
        self.window_N = np.zeros(max(1, debounce_samples))

    @property
    def quiet(self) -> bool:
        """Whether there is no noise: the measured θ, θ̇ are the true ones."""
        return self._quiet

    def reset(self, seed: int) -> None:
        """A new run: the noise generator seeded, the readings cleared."""
        self.rng = np.random.default_rng(seed)
        self.foot_forces_N = np.zeros((2, 2))
        self.window_N[:] = 0.0

    def measure(self, theta: np.ndarray, dtheta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured θ [rad], θ̇ [rad/s] of the true ones."""
        if self._quiet:
            return theta, dtheta
        noise = self.noise
        return (
            theta + self.rng.normal(0.0, noise.theta_rad, 5),
            dtheta + self.rng.normal(0.0, noise.dtheta_rad_s, 5),
        )

    def read_feet(self, plant: Plant) -> None:
        """The foot force sensors' reading after a plant step."""
        self.foot_forces_N = plant.foot_forces_N()

    def push(self, row: int) -> None:
        """Add this sample's normal-force reading of the foot in ``row`` to the window."""
        window = self.window_N
        window[:-1] = window[1:]
        window[-1] = self.foot_forces_N[row, 1]


# -- observe -------------------------------------------------------------------------------


class Observer:
    """The controller's observation of a measured state.

    Args:
        coords: The NOMINAL robot's stance coordinates per side.
    """

    def __init__(self, coords: dict[str, StanceCoordinates]) -> None:
        """Keep the coordinates the nominal model is evaluated in."""
        self.coords = coords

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
        """The observation at ``t_s`` of the measured (θ, θ̇) and the reference."""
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


# -- law -----------------------------------------------------------------------------------


class Law:
    """The controller's command, checked before it reaches the motors.

    Args:
        controller: The control law.
    """

    def __init__(self, controller: Controller) -> None:
        """Keep the controller."""
        self.controller = controller

    def command(self, observation: Observation) -> np.ndarray:
        """Tθ (5) [N·m] of the controller at ``observation``.

        Raises:
            CommandError: The controller raised, or returned something else than five
                finite numbers.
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


# -- actuation -----------------------------------------------------------------------------


class Actuated(NamedTuple):
    """The actuation stage's output at one sample.

    Attributes:
        u_command: Joint torques asked of the motors (6, actuator order) [N·m].
        u: Joint torques applied: ``u_command`` within the motors' limits [N·m].
        feasibility: The feasibility layer's answer (None without the layer).
    """

    u_command: np.ndarray
    u: np.ndarray
    feasibility: FeasibleTorques | None


class Actuation:
    """Tθ → the joint torques the motors apply, and what the feasibility layer did.

    Args:
        coords: The NOMINAL robot's stance coordinates per side.
        feasibility: The feasibility layer, or None for the paper's maps.
        foot_servo: The servo holding a swing foot body level, or None.
        torque_limits_Nm: The motors' limits, or None for none.

    Attributes:
        status: The layer's :class:`~bipedctl.actuation.FeasibilityStatus` at the last sample.
        binding_code: The code (index into :attr:`bindings`) of the constraint that
            bound most at the last sample; -1 for none.
        bindings: The constraints that have bound so far, by first appearance.
    """

    def __init__(
        self,
        coords: dict[str, StanceCoordinates],
        feasibility: FeasibilityLayer | None,
        foot_servo: FootServo | None,
        torque_limits_Nm: np.ndarray | None,
    ) -> None:
        """Keep the maps; :meth:`reset` clears what the layer did."""
        self.coords = coords
        self.feasibility = feasibility
        self.foot_servo = foot_servo
        self.torque_limits_Nm = torque_limits_Nm
        self.reset()

    def reset(self) -> None:
        """A new run: no constraint has bound."""
        self.status = FeasibilityStatus.EXACT
        self.binding_code = -1
        self._codes: dict[str | None, int] = {None: -1}

    @property
    def bindings(self) -> list[str]:
        """Names of the constraints that bound, in the order of their codes."""
        return [name for name in self._codes if name is not None]

    def actuate(
        self, observation: Observation, T_theta: np.ndarray, q: np.ndarray, v: np.ndarray
    ) -> Actuated:
        """(u_command, u, the layer's answer): Tθ through the actuation and the motors' limits.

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
        return Actuated(u_command, u, result)

    def track(self, result: FeasibleTorques | None, t_s: float, log: list[events.Event]) -> None:
        """Record what the layer did at ``t_s`` (an infeasible stretch's first sample: an event)."""
        if result is None:
            return
        infeasible = result.status == FeasibilityStatus.INFEASIBLE
        if infeasible and self.status != FeasibilityStatus.INFEASIBLE:
            log.append(events.ActuationInfeasible(t_s, result.binding, result.violation))
        self.status = result.status
        self.binding_code = self._codes.setdefault(result.binding, len(self._codes) - 1)


class CompiledActuation(Actuation):
    """:class:`Actuation` in one call of the compiled core (``bipedctl.compiled``).

    The foot servo, the paper's maps or the feasibility layer (its QPs by the same
    dual active-set method as quadprog), and the saturation, on the same inputs; the
    rare cases the compiled core does not answer (a command it must refuse, a
    degenerate double-support Jacobian) run the Python path.

    Args:
        coords: The NOMINAL robot's compiled stance coordinates per side.
        feasibility: The feasibility layer, or None for the paper's maps.
        foot_servo: The servo holding a swing foot body level, or None.
        torque_limits_Nm: The motors' limits, or None for none.
        core: The compiled core module.
    """

    def __init__(
        self,
        coords: dict[str, CompiledStanceCoordinates],
        feasibility: FeasibilityLayer | None,
        foot_servo: FootServo | None,
        torque_limits_Nm: np.ndarray | None,
        core: ModuleType,
    ) -> None:
        """Hand the maps, the servo, the limits and the layer's constants to the core."""
        super().__init__(dict(coords), feasibility, foot_servo, torque_limits_Nm)
        robot = coords["left"].robot
        stances = []
        for side in SIDES:
            maps = coords[side]
            ssp, dsp = single_support_plan(maps), double_support_plan(maps)
            stances.append(core.StanceMaps(
                maps.actuation_matrix, ssp.torque_map, ssp.swing_column, ssp.stance_ankle,
                ssp.swing_ankle, dsp.kkt, dsp.torque_map,
                maps.moving_mass_kg, maps.rooted_model,
            ))  # fmt: skip
        servo = foot_servo
        nv = robot.model.nv
        limits = np.zeros(6) if torque_limits_Nm is None else torque_limits_Nm
        self._core = core.ActuationCore(
            stances, robot.spec.ankle_actuated, servo is not None,
            np.zeros((2, nv)) if servo is None else servo.pitch_rows,
            np.zeros(2) if servo is None else servo.kp_Nm_per_rad,
            np.zeros(2) if servo is None else servo.kd_Nms_per_rad,
            np.zeros(2) if servo is None else servo.weight_moment_Nm,
            [0, 0] if servo is None else [servo.ankle_index(side) for side in SIDES],
            torque_limits_Nm is not None, limits, feasibility is not None,
            0.0 if feasibility is None else feasibility.settings.effort_weight,
            0.0 if feasibility is None
            else feasibility.total_mass_kg * feasibility.gravity_mps2,
            feasibility_layer.FEASIBLE_SLACK, feasibility_layer.INFEASIBLE_SLACK_N,
            feasibility_layer.RANK_TOLERANCE, torque_maps.ANKLE_TOLERANCE,
            torque_maps.ROW_RANK_TOLERANCE,
        )  # fmt: skip
        self._plan_ids: dict[tuple[Phase, str, tuple[int, ...]], tuple[int, list[str]]] = {}

    @property
    def core(self) -> object:
        """The compiled ``ActuationCore`` (a quiet stretch calls it directly)."""
        return self._core

    def actuate(
        self, observation: Observation, T_theta: np.ndarray, q: np.ndarray, v: np.ndarray
    ) -> Actuated:
        """:meth:`Actuation.actuate`, compiled."""
        phase, stance = observation.phase, observation.stance
        ssp = phase is Phase.SSP
        plan_id, names = -1, None
        if self.feasibility is not None:
            key = self._plan_key(phase, stance)
            plan_id, names = self._plan_ids.get(key) or self._register(*key)
        state = observation.model.reduced
        u_command, u, status, binding, violation = self._core.actuate(
            ssp, _SIDE_INDEX[stance], plan_id, state.D, state.h, state.swing_foot_jacobian,
            state.swing_foot_drift, observation.theta, observation.dtheta, T_theta, q, v,
        )  # fmt: skip
        if u_command is None:  # a case the Python path answers (or refuses, saying why)
            return super().actuate(observation, T_theta, q, v)
        if names is None:
            return Actuated(u_command, u, None)
        result = FeasibleTorques(u_command, status, None if binding < 0 else names[binding],
                                 violation)  # fmt: skip
        return Actuated(u_command, u, result)

    def registered_plan(self, phase: Phase, stance: str) -> tuple[int, list[int]] | None:
        """The layer's plan for (phase, stance) as the core knows it, if it was handed over.

        Returns:
            (plan id, the log code of each constraint the plan names, -2 for one that
            has not bound yet); (-1, []) without the layer; None before its first use.
        """
        if self.feasibility is None:
            return -1, []
        entry = self._plan_ids.get(self._plan_key(phase, stance))
        if entry is None:
            return None
        plan_id, names = entry
        return plan_id, [self._codes.get(name, -2) for name in names]

    def _plan_key(self, phase: Phase, stance: str) -> tuple[Phase, str, tuple[int, ...]]:
        """(phase, stance, the actuators the foot servo fixes) of a layer plan."""
        servo = self.foot_servo
        fixed: tuple[int, ...] = ()
        if servo is not None and phase is Phase.SSP:
            fixed = (servo.ankle_index(other_side(stance)),)
        return phase, stance, fixed

    def _register(self, phase: Phase, stance: str, fixed: tuple[int, ...]) -> tuple[int, list[str]]:
        """Hand the layer's plan of (phase, stance, fixed actuators) to the core, once."""
        assert self.feasibility is not None
        plan = self.feasibility.plan(phase.value, stance, fixed)
        plan_id = self._core.add_plan(
            phase is Phase.SSP, _SIDE_INDEX[stance], plan.free.tolist(), plan.coefficients,
            plan.constants, plan.moment_rows, plan.moment_offsets, plan.upper, plan.bounds_C,
            plan.bounds_b,
        )  # fmt: skip
        entry = self._plan_ids[(phase, stance, fixed)] = (plan_id, plan.names)
        return entry


_SIDE_INDEX = {side: index for index, side in enumerate(SIDES)}


# -- disturbances --------------------------------------------------------------------------


class Disturbances:
    """The plant-side events of a scenario: payloads (a new plant robot) and external torques.

    At each sample (:meth:`at_sample`) the payloads due join the plant robot and the
    external torques due start or end; :attr:`torque` is then the sum of the active
    torques' generalized forces. Nothing can change before :attr:`quiet_until_s`,
    so most samples cost one comparison.

    Args:
        config: The scenario's events.
    """

    def __init__(self, config: EventsConfig) -> None:
        """Keep the schedule; :meth:`reset` arms it on a plant."""
        self.config = config
        self.torque = np.zeros(0)
        self.active: set[int] = set()

    def reset(self, plant: Plant) -> None:
        """A new run on ``plant``: every event pending, no torque active."""
        self.pending: list[PayloadEvent] = sorted(self.config.payloads, key=lambda e: e.t_s)
        self.torques: list[tuple[TorqueEvent, np.ndarray]] = [
            (event, plant.link_torque(event.link, event.torque_Nm)) for event in self.config.torques
        ]
        self.active = set()
        self.torque = np.zeros(plant.model.nv)
        self.quiet_until_s = -math.inf

    def at_sample(self, t: float, plant: Plant, log: list[events.Event]) -> Plant:
        """Apply the events due at ``t``; returns the plant (a new one after a payload)."""
        if t < self.quiet_until_s:
            return plant
        eps = _EVENT_EPS_S
        changed = False
        while self.pending and self.pending[0].t_s <= t + eps:
            event = self.pending.pop(0)
            if event.mass_kg == 0.0:  # a sweep's "no payload" draw
                continue
            robot = plant.robot.with_payload(link=event.link, mass=event.mass_kg,
                                             offset=event.offset_m)  # fmt: skip
            plant = plant.with_robot(robot)
            self.torques = [(e, plant.link_torque(e.link, e.torque_Nm)) for e, _ in self.torques]
            log.append(events.Payload(t, event.link, event.mass_kg, event.t_s))
            changed = True
        for index, (torque, _) in enumerate(self.torques):
            active = torque.t_s - eps <= t < torque.t_s + torque.duration_s - eps
            if active and index not in self.active:
                self.active.add(index)
                log.append(events.TorqueStart(t, torque.link, torque.torque_Nm))
            elif not active and index in self.active:
                self.active.discard(index)
                log.append(events.TorqueEnd(t, torque.link))
            else:
                continue
            changed = True
        if changed:
            self._sum(plant)
        self.quiet_until_s = self._next_change_s(t)
        return plant

    def _sum(self, plant: Plant) -> None:
        tau = np.zeros(plant.model.nv)
        for index in self.active:
            tau += self.torques[index][1]
        self.torque = tau

    def _next_change_s(self, t: float) -> float:
        """A time before which :meth:`at_sample` cannot change anything (after t)."""
        eps = _EVENT_EPS_S
        times = [math.inf]
        if self.pending:
            times.append(self.pending[0].t_s - eps)
        for index, (torque, _) in enumerate(self.torques):
            end = torque.t_s + torque.duration_s - eps
            if index in self.active:
                times.append(end)
            elif t < end:  # starts later
                times.append(torque.t_s - eps)
        return min(times) - eps


# -- log -----------------------------------------------------------------------------------


class Log:
    """Preallocated log: one packed float row per sample, one :meth:`record` call each.

    Writing one concatenated row costs a fraction of writing twenty arrays; the
    columns are unpacked once at the end (:meth:`columns`). The controller's
    internals follow the logged fields; their keys and shapes are fixed by the
    first sample.

    Args:
        n_max: Most samples.
        nq, nv: The plant model's sizes.
        points: Contact points.
        core: The compiled core, whose ``write_row`` packs a row (the same numbers as
            ``np.concatenate``), or None.
    """

    def __init__(
        self, n_max: int, nq: int, nv: int, points: int, core: ModuleType | None = None
    ) -> None:
        """Declare the fields; the rows are allocated at the first sample."""
        self.n_max = n_max
        self._core = core
        self.count = 0
        self.fields: list[tuple[str, tuple[int, ...]]] = [
            ("header", (6,)), ("q", (nq,)), ("v", (nv,)), ("theta", (5,)), ("dtheta", (5,)),
            ("theta_d", (5,)), ("dtheta_d", (5,)), ("ddtheta_d", (5,)), ("T_theta", (5,)),
            ("u", (6,)), ("u_command", (6,)), ("in_contact", (2,)), ("feet", (2, 2)),
            ("hip", (2,)), ("hip_ref", (2,)), ("foot_ref", (2,)), ("forces", (2, 2)),
            ("moments", (2,)), ("point_forces", (points, 2)), ("point_status", (points,)),
        ]  # fmt: skip
        self.internal_fields: list[tuple[str, tuple[int, ...]]] = []
        self.rows: np.ndarray | None = None

    def record(
        self, n: int, values: Sequence[np.ndarray], internals: dict[str, np.ndarray]
    ) -> None:
        """Write sample n: ``values`` in :attr:`fields` order, then the controller internals."""
        parts = [*values, *(value.ravel() for value in internals.values())]
        if self.rows is None:
            self.internal_fields = [(name, np.shape(value)) for name, value in internals.items()]
            width = sum(int(np.prod(shape)) for _, shape in self.fields + self.internal_fields)
            self.rows = np.zeros((self.n_max, width))
        if self._core is not None:
            self._core.write_row(self.rows, n, parts)
        else:
            np.concatenate(parts, out=self.rows[n])
        self.count = n + 1

    def columns(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The recorded samples unpacked: (logged fields, controller internals)."""
        rows = np.zeros((0, 0)) if self.rows is None else self.rows[: self.count]
        unpacked: list[dict[str, np.ndarray]] = [{}, {}]
        start = 0
        for target, fields in ((0, self.fields), (1, self.internal_fields)):
            for name, shape in fields:
                size = int(np.prod(shape))
                block = rows[:, start : start + size] if len(rows) else np.zeros((0, size))
                unpacked[target][name] = block.reshape(len(block), *shape).copy()
                start += size
        return unpacked[0], unpacked[1]


def virtual_ankle_map(robot: Robot) -> np.ndarray:
    """(2 × actuators): the ankle torque a point foot's ground takes while it is down.

    With the virtual ankle a point foot's ankle torque acts between ground and
    shank; the logged ground moment on that foot is this map · u.
    """
    names = robot.actuator_names
    ankle_map = np.zeros((2, len(names)))
    for row, side in enumerate(("left", "right")):
        if not robot.leg(side).has_sole:
            ankle_map[row, names.index(f"{side}_ankle")] = 1.0
    return ankle_map
