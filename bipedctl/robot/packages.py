"""Locating robot descriptions shipped by other Python packages (example-robot-data).

A spec may name its URDF inside a package instead of by path::

    urdf_package = "example-robot-data"
    urdf = "bolt_description/robots/bolt.urdf"     # relative to the package's robots/

The package is found through its installed metadata (no hard-coded site-packages
path); the folder holding its ``package://`` mesh URIs is returned too.

``importlib.metadata`` is imported on first use, for a spec that names a package.
"""

from __future__ import annotations

import os
from pathlib import Path

from bipedctl.errors import RobotNotFoundError, SpecError

#: Packages a spec may name in ``urdf_package``.
KNOWN_PACKAGES = ("example-robot-data",)


def package_robots_dir(package: str) -> tuple[Path, Path]:
    """(robots folder, package:// root) of an installed robot-description package.

    For example-robot-data 6 the robots live in
    ``<site-packages>/cmeel.prefix/share/example-robot-data/robots`` and mesh URIs
    ``package://example-robot-data/robots/...`` resolve against ``.../share``. The
    environment variable ``EXAMPLE_ROBOT_DATA_MODEL_DIR`` (used by Pinocchio's own
    examples) overrides the metadata lookup.

    Raises:
        SpecError: The package is not one bipedctl knows how to search.
        RobotNotFoundError: The package is not installed or has no robots folder.
    """
    if package not in KNOWN_PACKAGES:
        raise SpecError(
            f"urdf_package = '{package}' is not a package bipedctl can search",
            f"use one of: {', '.join(KNOWN_PACKAGES)}, or give the URDF by path",
        )
    import importlib.metadata  # brings email and zipfile: only for a spec naming a package

    override = os.environ.get("EXAMPLE_ROBOT_DATA_MODEL_DIR")
    if override:
        robots = Path(override)
    else:
        try:
            distribution = importlib.metadata.distribution(package)
        except importlib.metadata.PackageNotFoundError as exc:
            raise RobotNotFoundError(
                f"the package '{package}' is not installed",
                f"pip install {package}",
            ) from exc
        robots = Path(str(distribution.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    if not robots.is_dir():
        raise RobotNotFoundError(
            f"'{package}' has no robots folder at {robots}",
            f"reinstall it (pip install --force-reinstall {package}) or set "
            "EXAMPLE_ROBOT_DATA_MODEL_DIR to its robots folder",
        )
    return robots, robots.parent.parent
