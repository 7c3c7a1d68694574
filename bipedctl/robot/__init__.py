"""Robot descriptions: the spec beside a URDF, its validation, and the tools that write them.

A description is a URDF plus a small TOML spec naming what the URDF cannot (feet,
legs, sole, limits): :mod:`~bipedctl.robot.spec` reads it strictly,
:mod:`~bipedctl.robot.validation` checks the URDF's joint tree against it, and
:mod:`~bipedctl.robot.urdf_table` / :mod:`~bipedctl.robot.importer` write new ones.
The dynamics model built from a description is :class:`bipedctl.model.Robot`.
"""

from bipedctl.robot.spec import SIDES, LegSpec, RobotSpec, SoleSpec, load_spec

__all__ = ["SIDES", "LegSpec", "RobotSpec", "SoleSpec", "load_spec"]
