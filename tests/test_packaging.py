"""The wheel ships every subpackage: `pip install .` (the README's commands) is not editable."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_subpackage_is_listed_in_pyproject() -> None:
    """A package missing from [tool.setuptools].packages is absent from the installed wheel."""
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    source = ROOT / "bipedctl"
    found = {
        ".".join(("bipedctl", *init.parent.relative_to(source).parts))
        for init in source.rglob("__init__.py")
    }
    assert found - listed == set(), f"add {sorted(found - listed)} to pyproject.toml's packages"
