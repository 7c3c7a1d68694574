"""What happens during a run, as typed events (frozen dataclasses) in time order.

Every event has a ``kind`` (its class's tag) and a time ``t_s`` [s]; the rest
are its own fields, with units in their names. A trajectory stores them as
JSON (:meth:`Event.as_dict`) and reads them back typed (:func:`event_from_dict`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

from bipedctl.errors import BipedctlError


@dataclass(frozen=True)
class Event:
    """Base of every event: its kind and time."""

    kind: ClassVar[str] = ""
    t_s: float

    def as_dict(self) -> dict[str, Any]:
        """The event as a JSON-ready dict, ``kind`` first."""
        return {"kind": self.kind, **dataclasses.asdict(self)}


@dataclass(frozen=True)
class Touchdown(Event):
    """The swing foot landed (ideal plant: with the plastic double impact).

    Attributes:
        step: Step index.
        side: The foot that landed.
        timing: "early", "on_time", "late" (vs the planned SSP duration) or "fallback".
        guard: The guard that fired.
        time_in_ssp_s: Time since the SSP began [s].
        foot_height_m: Height of the foot above the stance foot at the event [m].
        foot_velocity_mps: Its (ẋ, ż) before the impact [m/s].
        kinetic_energy_before_J, kinetic_energy_after_J: Around the impact [J].
        impulses_Ns: Ideal plant: the impulse on each foot, {side: [x, z]} [N·s].
        sensed_normal_force_N: Frictional plant: the force that triggered it [N].
    """

    kind: ClassVar[str] = "touchdown"
    step: int
    side: str
    timing: str
    guard: str
    time_in_ssp_s: float
    foot_height_m: float
    foot_velocity_mps: list[float]
    kinetic_energy_before_J: float
    kinetic_energy_after_J: float
    impulses_Ns: dict[str, list[float]] | None = None
    sensed_normal_force_N: float | None = None


@dataclass(frozen=True)
class Swap(Event):
    """Double support ended: the front foot is the new stance foot.

    Attributes:
        step: The step that ended.
        new_stance: The new stance side.
        theta_before, dtheta_before: θ, θ̇ in the old stance's coordinates.
        theta_after, dtheta_after: The same state in the new stance's coordinates.
        cause: "timed" (the DSP reference ended), "lift-off" (the rear foot's sensed
            load stayed below the threshold: an early handover) or "touchdown" (no
            double support: the legs swap at the landing).
    """

    kind: ClassVar[str] = "swap"
    step: int
    new_stance: str
    theta_before: list[float]
    dtheta_before: list[float]
    theta_after: list[float]
    dtheta_after: list[float]
    cause: str = "timed"


@dataclass(frozen=True)
class Payload(Event):
    """A payload joined the plant (the controller was not told).

    Attributes:
        link: The link carrying it.
        mass_kg: Its mass [kg].
        scheduled_t_s: The scenario's time (applied at the first sample at or after) [s].
    """

    kind: ClassVar[str] = "payload"
    link: str
    mass_kg: float
    scheduled_t_s: float


@dataclass(frozen=True)
class TorqueStart(Event):
    """An external torque began. Attributes: ``link``, ``torque_Nm`` about +y [N·m]."""

    kind: ClassVar[str] = "torque_start"
    link: str
    torque_Nm: float


@dataclass(frozen=True)
class TorqueEnd(Event):
    """An external torque ended. Attributes: ``link``."""

    kind: ClassVar[str] = "torque_end"
    link: str


@dataclass(frozen=True)
class ActuationInfeasible(Event):
    """The feasibility layer found no deliverable torque (the first sample of a stretch).

    Attributes:
        binding: The constraint that bound most.
        violation_N: How far the least-violation torques miss it [N].
    """

    kind: ClassVar[str] = "actuation_infeasible"
    binding: str | None
    violation_N: float


@dataclass(frozen=True)
class RunEnd(Event):
    """The run stopped before walking every step. Attributes: ``reason``."""

    reason: str


@dataclass(frozen=True)
class Fallen(RunEnd):
    """The run fell."""

    kind: ClassVar[str] = "fallen"


@dataclass(frozen=True)
class Truncated(RunEnd):
    """The time limit came first."""

    kind: ClassVar[str] = "truncated"


@dataclass(frozen=True)
class ControllerFailed(RunEnd):
    """The controller raised or returned a bad command."""

    kind: ClassVar[str] = "controller_failed"


@dataclass(frozen=True)
class Interrupted(RunEnd):
    """Ctrl-C stopped the run."""

    kind: ClassVar[str] = "interrupted"


#: Every event class by its kind.
EVENT_TYPES: dict[str, type[Event]] = {
    cls.kind: cls
    for cls in (
        Touchdown,
        Swap,
        Payload,
        TorqueStart,
        TorqueEnd,
        ActuationInfeasible,
        Fallen,
        Truncated,
        ControllerFailed,
        Interrupted,
    )  # fmt: skip
}


def event_from_dict(data: dict[str, Any]) -> Event:
    """The typed event of an :meth:`Event.as_dict` dict.

    Raises:
        BipedctlError: An unknown kind or missing fields (a file from another version).
    """
    fields = dict(data)
    kind = fields.pop("kind", None)
    cls = EVENT_TYPES.get(str(kind))
    if cls is None:
        raise BipedctlError(f"event kind {kind!r} is not one of {', '.join(EVENT_TYPES)}",
                            "re-run the scenario with this version of bipedctl")  # fmt: skip
    try:
        return cls(**fields)
    except TypeError as exc:
        raise BipedctlError(
            f"event {kind!r} {fields} does not fit {cls.__name__}: {exc}",
            "re-run the scenario with this version of bipedctl",
        ) from exc
