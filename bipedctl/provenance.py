"""Provenance: what a run folder needs to be reproduced (the software it ran on).

The version of bipedctl names its code (setuptools-scm: a tag, or the distance
from one and the commit), and ``bipedctl_commit`` names the commit itself: the
checkout's ``HEAD`` when bipedctl runs from one (an editable install, whose
installed version was fixed when it was installed), with ``-dirty`` if files
differ from it, else the commit the installed package was built from.

``importlib.metadata`` (it brings email, zipfile and csv) and the git call are
imported and made on first use: ``import bipedctl`` reads only the version.
"""

from __future__ import annotations

import platform
import subprocess
from functools import cache
from pathlib import Path

try:  # written by setuptools-scm when bipedctl is built or installed (pyproject.toml)
    from bipedctl._version import __version__
except ImportError:  # a source tree imported without installing it
    __version__ = "0+unknown"


@cache
def versions() -> dict[str, str]:
    """Versions of Python, bipedctl and the libraries that decide a run's numbers.

    Read from the installed distributions' metadata (``pin`` is Pinocchio's
    wheel); "not installed" where a distribution is absent. ``bipedctl_commit``
    is :func:`source_commit`.
    """
    from importlib.metadata import PackageNotFoundError, version

    found = {"python": platform.python_version()}
    for label, distribution in (("bipedctl", "bipedctl"), ("pinocchio", "pin"),
                                ("numpy", "numpy"), ("scipy", "scipy"),
                                ("quadprog", "quadprog")):  # fmt: skip
        try:
            found[label] = version(distribution)
        except PackageNotFoundError:
            found[label] = "not installed"
        if label == "bipedctl":
            found["bipedctl_commit"] = source_commit()
    return found


def source_commit() -> str:
    """The git commit of the bipedctl code running (module docstring), or why it is unknown."""
    package = Path(__file__).resolve().parent
    checkout = _git(package, "rev-parse", "--show-toplevel", "HEAD")
    if checkout is not None and len(checkout.split()) == 2:
        root, head = checkout.split()
        if Path(root).resolve() == package.parent:  # bipedctl's own checkout, not a project's
            changed = _git(package, "status", "--porcelain", "--untracked-files=no")
            return head + ("-dirty" if changed else "")
    try:
        from bipedctl._version import __commit_id__
    except ImportError:
        return "unknown (a source tree without git, not installed)"
    return str(__commit_id__ or "unknown (built without git metadata)")


def _git(folder: Path, *words: str) -> str | None:
    """``git -C folder words...``'s output, or None if git is absent or fails there."""
    try:
        done = subprocess.run(["git", "-C", str(folder), *words], capture_output=True,
                              text=True, timeout=30, check=False)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None
