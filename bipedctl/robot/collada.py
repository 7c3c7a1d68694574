"""The up axis of COLLADA (.dae) meshes, which Pinocchio's mesh loaders ignore.

A COLLADA file states which of its axes points up (``<asset><up_axis>``: ``Z_UP``,
``Y_UP`` or ``X_UP``). URDF meshes are read as Z-up, and neither coal (collision
geometry) nor meshcat's loader (visuals) converts the others, so a ``Y_UP`` mesh
(iCub's) comes out lying on its side. :func:`up_axis_rotation` gives the rotation
that takes the file's vertices into the Z-up frame the URDF's ``<origin>`` assumes;
the importer applies it to the vertices it bounds, ``Robot.visual_model`` to the
mesh placements.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

import numpy as np

#: Rotation taking a file's up axis to +z. Y_UP (COLLADA's default: y up, z toward the
#: viewer) maps (x, y, z) → (x, −z, y); checked on iCub's feet, whose toes then point
#: along +x and whose soles lie on the URDF's ``l_sole`` frame. X_UP files are left
#: as they are (none ships with example-robot-data's bipeds).
_TO_Z_UP = {
    "Z_UP": np.eye(3),
    "Y_UP": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
}
_UP_AXIS = re.compile(rb"<up_axis>\s*([YZ]_UP)\s*</up_axis>")


@functools.cache
def up_axis_rotation(mesh_path: str) -> np.ndarray:
    """3×3 rotation from the mesh file's frame to Z-up (identity for non-COLLADA files).

    Only the file's first 4 KiB are read (``<asset>`` comes first in COLLADA).
    """
    path = Path(mesh_path)
    if path.suffix.lower() != ".dae" or not path.is_file():
        return np.eye(3)
    with path.open("rb") as file:
        match = _UP_AXIS.search(file.read(4096))
    return _TO_Z_UP[match.group(1).decode()] if match else np.eye(3)
