"""Provenance: what a run folder needs to be reproduced (the software it ran on)."""

from __future__ import annotations

import platform
from functools import cache
from importlib.metadata import PackageNotFoundError, version


@cache
def versions() -> dict[str, str]:
    """Versions of Python, bipedctl and the libraries that decide a run's numbers.

    Read from the installed distributions' metadata (``pin`` is Pinocchio's
    wheel); "not installed" where a distribution is absent.
    """
    found = {"python": platform.python_version()}
    for label, distribution in (("bipedctl", "bipedctl"), ("pinocchio", "pin"),
                                ("numpy", "numpy"), ("scipy", "scipy"),
                                ("quadprog", "quadprog")):  # fmt: skip
        try:
            found[label] = version(distribution)
        except PackageNotFoundError:
            found[label] = "not installed"
    return found
