"""Trajectory: everything a run logged, one row per control sample, plus events.

Arrays are sampled at the control rate (the value at the sample instant; torques
are the values held over the following interval; contact forces are the ideal
plant's at the instant, the frictional plant's mean over the following plant
step). Feet and contact forces are in world axes; rows of per-foot arrays are
(left, right); per-point arrays follow ``record.robot.contact_points``. Save/load as
``.npz``: the arrays, the record of what ran and how it ended and the event list
(as JSON), and the file's format version (:data:`FORMAT_VERSION`).
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, BinaryIO, TypeVar

import numpy as np

from bipedctl.errors import BipedctlError
from bipedctl.hybrid.events import Event, event_from_dict
from bipedctl.hybrid.record import (
    RecordError,
    RunRecord,
    RunResult,
    record_from_json,
    record_from_legacy_meta,
    record_to_json,
)
from bipedctl.model import Robot, load_robot

E = TypeVar("E", bound=Event)

#: Integer codes of the ``phase`` array.
PHASE_CODES = {"ssp": 0, "dsp": 1, "fallen": 2}
#: Integer codes of the ``stance`` array (DSP: the rear foot, pre-swap label).
SIDE_CODES = {"left": 0, "right": 1}
#: The ``trajectory.npz`` format this version writes: 2 stores the typed record
#: (``record_json``, ``result_json``); 1 (no ``format_version``) a flat ``meta_json``.
FORMAT_VERSION = 2


class TrajectoryFileError(BipedctlError):
    """A trajectory file is missing, not a bipedctl trajectory, or incomplete."""


@dataclass
class Trajectory:
    """A logged run.

    Attributes:
        t_s: Sample times (N,) [s].
        q, v: Generalized state (N, nq), (N, nv).
        theta, dtheta: Paper coordinates of the current stance (N, 5) [rad, rad/s].
        theta_d, dtheta_d, ddtheta_d: Reference (N, 5).
        T_theta: Commanded generalized torque (N, 5) [N·m].
        u: Joint torques the motors apply (N, 6) [N·m], actuator order
            ``actuator_names``: ``u_command`` saturated at the torque limits.
        u_command: Joint torques asked of the motors (N, 6) [N·m].
        actuator_velocity: φ̇ conjugate to u (N, 6) [rad/s].
        contact_forces_N: Ground force on each foot (N, 2, 2): [sample, foot, (x, z)].
        contact_moments_Nm: Ground moment about +y on each foot about its foot frame
            origin (N, 2) [N·m]: a sole's contact forces, or a point foot's ankle
            torque (the virtual ankle) while it is on the ground.
        contact_point_forces_N: Ground force on each contact point (N, P, 2) [N].
        contact_point_status: Each point's :class:`~bipedctl.plant.ContactStatus`
            code (N, P): 0 open, 1 stick, 2 slip.
        in_contact: Whether the phase has each foot on the ground (N, 2).
        feet_position_m: World (x, z) of each foot (N, 2, 2).
        hip_position_m: World (x, z) of the hip point (N, 2).
        hip_reference_m: World (x, z) hip reference (N, 2).
        swing_foot_reference_m: World (x, z) swing-foot reference (N, 2) (DSP: front foot).
        phase: Phase codes (N,) (:data:`PHASE_CODES`).
        stance: Stance side codes (N,) (:data:`SIDE_CODES`).
        step: Step index (N,).
        actuation_status: What the feasibility layer did per sample (N,): 0 passed
            the command unchanged, 1 changed it to the closest deliverable one, 2 none
            was deliverable (least violation); all 0 without the layer.
        actuation_binding: The constraint that bound most at each sample (N,), an
            index into ``result.actuation_bindings`` (-1: none).
        record: What ran: robot, plant, gait, controller, scenario, software.
        result: How it ended: outcome, steps, times.
        internals: Controller internals, name → (N, ...).
        events: Touchdowns, swaps, payloads, torques, falls ... (typed,
            :mod:`bipedctl.hybrid.events`), in time order.
    """

    t_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    theta_d: np.ndarray
    dtheta_d: np.ndarray
    ddtheta_d: np.ndarray
    T_theta: np.ndarray
    u: np.ndarray
    u_command: np.ndarray
    actuator_velocity: np.ndarray
    contact_forces_N: np.ndarray
    contact_moments_Nm: np.ndarray
    contact_point_forces_N: np.ndarray
    contact_point_status: np.ndarray
    in_contact: np.ndarray
    feet_position_m: np.ndarray
    hip_position_m: np.ndarray
    hip_reference_m: np.ndarray
    swing_foot_reference_m: np.ndarray
    phase: np.ndarray
    stance: np.ndarray
    step: np.ndarray
    actuation_status: np.ndarray
    actuation_binding: np.ndarray
    record: RunRecord
    result: RunResult
    internals: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.t_s.shape[0])

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = θ − θ_d (N, 5) [rad]."""
        return self.theta - self.theta_d

    @property
    def fell(self) -> bool:
        """Whether the run ended FALLEN."""
        return self.result.fell

    @property
    def outcome(self) -> str:
        """How the run ended: walked, fell, truncated, controller failed or interrupted."""
        return self.result.outcome

    def events_of(self, kind: type[E]) -> list[E]:
        """Events of one type (e.g. ``events_of(Touchdown)``), in time order."""
        return [event for event in self.events if isinstance(event, kind)]

    def save(self, path: str | Path) -> Path:
        """Write a compressed ``.npz``; returns the path written.

        Written to a temporary file beside ``path`` and renamed onto it, so a crash
        or Ctrl-C mid-write never leaves a truncated file under the final name.
        """
        path = Path(path)
        partial = path.with_name(f".{path.name}.partial-{os.getpid()}")
        try:
            with partial.open("wb") as stream:
                self.write_npz(stream)
            os.replace(partial, path)
        finally:
            partial.unlink(missing_ok=True)
        return path

    def write_npz(self, stream: BinaryIO) -> None:
        """Write the compressed ``.npz`` of :meth:`save` to an open binary stream."""
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if _is_array_field(f.name)}
        arrays.update({f"internals/{k}": value for k, value in self.internals.items()})
        events = [event.as_dict() for event in self.events]
        arrays["events_json"] = np.array(json.dumps(events, default=_json_default))
        arrays["record_json"] = np.array(json.dumps(record_to_json(self.record)))
        arrays["result_json"] = np.array(json.dumps(record_to_json(self.result)))
        arrays["format_version"] = np.array(FORMAT_VERSION)
        np.savez_compressed(stream, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`save`.

        Files of every format up to :data:`FORMAT_VERSION` load (format 1: the flat
        ``meta`` of bipedctl before typed records).

        Raises:
            TrajectoryFileError: The file is missing, damaged, not a ``.npz``, lacks an
                array, or was written in a newer format.
        """
        path = Path(path)
        if not path.is_file():
            raise TrajectoryFileError(
                f"trajectory file '{path}' does not exist",
                "give the trajectory.npz written by 'bipedctl run'",
            )
        try:
            return cls._read(path)
        except (OSError, EOFError, ValueError, zipfile.BadZipFile, json.JSONDecodeError,
                RecordError) as exc:  # fmt: skip
            raise TrajectoryFileError(
                f"'{path}' is not a readable bipedctl trajectory ({type(exc).__name__}: {exc})",
                "the file is damaged or not a trajectory: re-run the scenario to write it again",
            ) from exc

    @classmethod
    def _read(cls, path: Path) -> Trajectory:
        with np.load(path, allow_pickle=False) as data:
            version = int(data["format_version"]) if "format_version" in data else 1
            if version > FORMAT_VERSION:
                raise TrajectoryFileError(
                    f"'{path}' is a trajectory of format {version}, written by a newer"
                    f" bipedctl; this one reads formats 1 to {FORMAT_VERSION}",
                    "upgrade bipedctl (pip install -U bipedctl), or re-run the scenario here",
                )
            names = [f.name for f in fields(cls) if _is_array_field(f.name)]
            stored = ("meta_json",) if version == 1 else ("record_json", "result_json")
            missing = [n for n in (*names, "events_json", *stored) if n not in data]
            if missing:
                raise TrajectoryFileError(
                    f"'{path}' is not a complete bipedctl trajectory (missing {missing[0]})",
                    "re-run the scenario to write it again",
                )
            arrays = {name: data[name] for name in names}
            internals = {
                key.removeprefix("internals/"): data[key]
                for key in data.files
                if key.startswith("internals/")
            }
            events = [event_from_dict(e) for e in json.loads(str(data["events_json"]))]
            if version == 1:
                record, result = record_from_legacy_meta(json.loads(str(data["meta_json"])))
            else:
                record = record_from_json(RunRecord, json.loads(str(data["record_json"])))
                result = record_from_json(RunResult, json.loads(str(data["result_json"])))
        return cls(**arrays, record=record, result=result, internals=internals, events=events)


def run_robot(traj: Trajectory) -> Robot:
    """The nominal robot of a logged run, with the feet it walked on (plots, animations).

    ``bc.load_robot(traj.record.robot.source)``, with its foot bodies if the run
    used soles.
    """
    robot = load_robot(traj.record.robot.source)
    return robot.with_feet() if traj.record.robot.soles else robot


def _is_array_field(name: str) -> bool:
    return name not in ("internals", "events", "record", "result")


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__} in a trajectory")
