"""The process's mesh cache: a URDF's mesh files are read once, by whoever builds geometry.

Reading a humanoid's meshes costs 0.3 s (iCub) to 1.1 s (G1) of CPU, and the same
files are read by every :meth:`bipedctl.Robot.visual_model` (a replay builds it
twice, once for its ghost) and by ``bipedctl robots import``. coal's
``CachedMeshLoader`` keeps each loaded mesh by file and scale, and reads the file
again when its modification time changes; pass :func:`mesh_loader` as the
``mesh_loader`` of Pinocchio's ``buildGeomFromUrdf*``. The geometry objects of two
builds then share their meshes, which nothing in bipedctl changes (a COLLADA
turn is set on the object's placement, :mod:`bipedctl.robot.collada`). coal is
imported on first use, as by :mod:`bipedctl.model.robot`.
"""

from __future__ import annotations

from functools import cache
from typing import Any


@cache
def mesh_loader() -> Any:
    """The one ``coal.CachedMeshLoader`` of this process."""
    import coal

    return coal.CachedMeshLoader()
