"""HZD gait files: the virtual constraints of one robot's periodic walk, as TOML.

A gait file holds what defines the walk (the robot's name, H₀, the phase weights
c, the phase range θ⁺ … θ⁻ and the Bézier coefficients, α_0 and α_1 included) and,
for information, what the design measured (speed, step length, cost, eigenvalue);
everything else (the fixed point, torques, forces) is recomputed from it by
:meth:`HZDGait.orbit`. Designed gaits for the shipped robots live in
``bipedctl/hzd/gaits/<robot>.toml``.

Example::

    robot = "rabbit"
    degree = 5
    output_matrix = [[0, 1, 0, 0, 0], ...]        # H₀: rows of θ
    phase_weights = [0.5, 0.5, 0, 0, 0]            # c
    theta_plus_rad = -0.25
    theta_minus_rad = 0.25
    alpha = [[...], [...], [...], [...]]           # 4 × (degree + 1)

    [design]                                       # informational
    command = "bipedctl hzd design rabbit --speed 0.7 ..."  # what wrote the file
    speed_mps = 0.7 ...
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from bipedctl.config import mapping_toml
from bipedctl.errors import BipedctlError
from bipedctl.hzd.bezier import Bezier
from bipedctl.hzd.impact import ImpactMap
from bipedctl.hzd.virtual_constraints import VirtualConstraints
from bipedctl.hzd.zero_dynamics import Orbit, ZeroDynamics
from bipedctl.model import Robot
from bipedctl.model.coordinates import StanceCoordinates

_KEYS = {"robot", "degree", "output_matrix", "phase_weights", "theta_plus_rad",
         "theta_minus_rad", "alpha", "design"}  # fmt: skip


class GaitFileError(BipedctlError):
    """An HZD gait file is missing, malformed, or for another robot."""


@dataclass(frozen=True)
class HZDGait:
    """One robot's HZD gait.

    Attributes:
        robot: Name of the robot it was designed for (``robot.name``).
        constraints: The virtual constraints.
        design: What the design measured (informational: speed, cost, ...).
    """

    robot: str
    constraints: VirtualConstraints
    design: dict[str, Any] = field(default_factory=dict)

    def check_robot(self, robot: Robot) -> None:
        """Raise GaitFileError unless the gait was designed for ``robot``."""
        if robot.name != self.robot:
            raise GaitFileError(
                f"this HZD gait was designed for robot '{self.robot}', not '{robot.name}'",
                f"design one for '{robot.name}' with `bipedctl hzd design {robot.name} --speed V"
                " --out GAIT.toml` and pass that file, or use the robot the gait names",
            )

    def orbit(self, robot: Robot, intervals: int = 200) -> Orbit:
        """The periodic orbit of its zero dynamics on ``robot`` (the left stance).

        Raises:
            GaitFileError: The gait is for another robot.
            NoPeriodicWalk: Its zero dynamics have no periodic walk (the phase stalls).
        """
        self.check_robot(robot)
        coords = StanceCoordinates(robot, "left")
        orbit = ZeroDynamics(coords, self.constraints).orbit(ImpactMap(robot, "left"), intervals)
        orbit.check(robot.name)
        return orbit

    def to_toml(self) -> str:
        """The gait file's text."""
        vc = self.constraints
        table: dict[str, Any] = {
            "robot": self.robot,
            "degree": vc.bezier.degree,
            "output_matrix": vc.output_matrix.tolist(),
            "phase_weights": vc.phase_weights.tolist(),
            "theta_plus_rad": vc.theta_plus_rad,
            "theta_minus_rad": vc.theta_minus_rad,
            "alpha": vc.bezier.alpha.tolist(),
        }
        if self.design:
            table["design"] = self.design
        header = (
            f"HZD gait for robot '{self.robot}' (bipedctl hzd; docs/hzd.md).\n`bipedctl"
            " hzd check` on this file recomputes its orbit and Poincaré eigenvalues;\nthe"
            " [design] command, where recorded, writes this file again byte for byte."
        )
        return mapping_toml(table, header)

    def save(self, path: str | Path) -> None:
        """Write the gait file."""
        Path(path).write_text(self.to_toml(), encoding="utf-8")


def shipped_gaits() -> dict[str, Path]:
    """{robot name: gait file} of the gaits shipped in the package."""
    folder = resources.files("bipedctl.hzd") / "gaits"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if p.name.endswith(".toml")}


def load_gait(name_or_path: str | Path) -> HZDGait:
    """A shipped gait by robot name, or a gait file by path.

    Raises:
        GaitFileError: No such gait, unknown or missing keys, wrong shapes.
    """
    shipped = shipped_gaits()
    path = shipped.get(str(name_or_path), Path(name_or_path))
    if not path.is_file():
        raise GaitFileError(
            f"no HZD gait '{name_or_path}': not a shipped robot's gait nor a file",
            f"use one of {', '.join(sorted(shipped))} or the path of a gait TOML written by"
            " `bipedctl hzd design`",
        )
    try:
        table = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise GaitFileError(f"gait file {path} is not valid TOML: {exc}", "fix its syntax") from exc
    unknown = sorted(set(table) - _KEYS)
    missing = sorted(_KEYS - {"design"} - set(table))
    if unknown or missing:
        raise GaitFileError(
            f"gait file {path}: unknown keys {unknown}, missing keys {missing}",
            f"a gait file has exactly the keys {', '.join(sorted(_KEYS))} (design optional)",
        )
    try:
        alpha = np.array(table["alpha"], dtype=float)
        if alpha.shape != (4, int(table["degree"]) + 1):
            raise ValueError(f"alpha has shape {alpha.shape}, degree {table['degree']}")
        constraints = VirtualConstraints(
            np.array(table["output_matrix"], dtype=float),
            np.array(table["phase_weights"], dtype=float),
            float(table["theta_plus_rad"]),
            float(table["theta_minus_rad"]),
            Bezier(alpha),
        )
    except (ValueError, TypeError, BipedctlError) as exc:
        raise GaitFileError(
            f"gait file {path} does not define virtual constraints: {exc}",
            "write it with `bipedctl hzd design` (H₀ 4×5, c of 5, alpha 4 × (degree + 1))",
        ) from exc
    return HZDGait(str(table["robot"]), constraints, dict(table.get("design", {})))
