"""``bipedctl new-controller NAME``: a ready controller plug-in package to start from.

The package holds the law (a working computed-torque PD with a docstring
template to replace), ``pyproject.toml`` declaring it in the
``bipedctl.controllers`` entry-point group, and a test that runs
``check_controller`` and walks the paper's scenario. After ``pip install -e .``
it is listed by ``bipedctl controllers --entry-points`` and runs as
``bipedctl run --controller NAME`` or ``bipedctl compare --controllers anftsm,NAME``.

The registry is imported on first use (to check the name): ``bipedctl --help`` does
not load the controllers.
"""

from __future__ import annotations

import importlib.util
import keyword
from pathlib import Path

from bipedctl.errors import ControllerError

_LAW = '''"""{title}: the control law.

Replace the computed-torque PD below with your law; keep the contract
(bipedctl's docs/controllers.md): keyword-only parameters with units in their
names, reset(), and compute() returning Tθ, five generalized torques [N·m].
"""

from __future__ import annotations

import numpy as np

from bipedctl.controllers import Controller, Observation, computed_torque, joint_gains


class {cls}(Controller):
    r"""One line saying what the law is.

    The equation it implements, e.g.

        Tθ = D₀(θ) v + h₀(θ, θ̇)  (h̄₀ in double support),
        v = θ̈_d − K_d ė − K_p e,   e = θ − θ_d.

    Args:
        kp_per_s2: K_p, one value or one per joint [1/s²].
        kd_per_s: K_d, one value or one per joint [1/s].
    """

    def __init__(self, *, kp_per_s2: float = 400.0, kd_per_s: float = 40.0) -> None:
        """Check and store the gains (parameters() records the arguments itself)."""
        self.kp_per_s2 = joint_gains(kp_per_s2, "kp_per_s2")
        self.kd_per_s = joint_gains(kd_per_s, "kd_per_s")

    def reset(self) -> None:
        """Clear every state (this law has none; an integral would be zeroed here)."""

    def compute(self, observation: Observation) -> np.ndarray:
        """Tθ for this sample [N·m] (``observation.dt_s`` is the time since the last one)."""
        acceleration = (
            observation.ddtheta_d
            - self.kd_per_s * observation.error_rate
            - self.kp_per_s2 * observation.error
        )
        return computed_torque(observation, acceleration)
'''

_INIT = '''"""{title}: a bipedctl controller plug-in."""

from {package}.law import {cls}

__all__ = ["{cls}"]
'''

_PYPROJECT = """[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "{dist}"
version = "0.1.0"
description = "{title}: a bipedctl controller plug-in"
requires-python = ">=3.11"
dependencies = ["bipedctl"]

[project.optional-dependencies]
test = ["pytest>=8"]

[project.entry-points."bipedctl.controllers"]
{name} = "{package}.law:{cls}"

[tool.setuptools]
packages = ["{package}"]
"""

_TEST = '''"""{cls} meets the controller contract and walks the paper's scenario."""

import bipedctl as bc
from {package} import {cls}


def test_the_contract_holds():
    bc.check_controller({cls})


def test_it_walks_the_paper_scenario():
    traj = bc.simulate(bc.load_scenario("paper"), controller={cls}())
    assert traj.outcome == "walked"
    assert abs(traj.error).max() < 0.2  # rad: replace with what your law promises
'''

_README = """# {dist}

{title}: a controller for [bipedctl](https://pypi.org/project/bipedctl/).

```bash
pip install -e ".[test]" && pytest          # the contract and a walk of the paper's scenario
bipedctl controllers --entry-points          # lists {name}
bipedctl compare paper --controllers anftsm,{name}
```
"""


def write_plugin(name: str, folder: Path) -> list[Path]:
    """Write the plug-in package ``folder/name``; returns the files written.

    Raises:
        ControllerError: ``name`` is not a lowercase Python identifier, is taken by a
            registered controller or by an importable module (the package would
            shadow it), or ``folder/name`` exists.
    """
    from bipedctl.controllers.registry import available_controllers

    if not (name.isidentifier() and name == name.lower() and not keyword.iskeyword(name)):
        raise ControllerError(
            f"controller name {name!r} is not a lowercase Python identifier",
            "use letters, digits and underscores, starting with a letter, e.g. my_law",
        )
    if name in available_controllers():
        raise ControllerError(f"controller name '{name}' is taken by a shipped controller",
                              "choose another name")  # fmt: skip
    found = importlib.util.find_spec(name)
    if found is not None:
        where = found.origin or ", ".join(found.submodule_search_locations or ()) or "built in"
        raise ControllerError(
            f"controller name '{name}' is the name of an importable module ({where}):"
            " once installed, the plug-in's package of that name would shadow it",
            f"choose a name no module has, e.g. {name}_law",
        )
    root = folder / name
    if root.exists():
        raise ControllerError(f"'{root}' exists", "choose another name or --dir")
    cls = "".join(part.capitalize() for part in name.split("_") if part) or "Law"
    values = {"name": name, "package": name, "cls": cls, "dist": f"bipedctl-{name}".replace(
        "_", "-"), "title": cls}  # fmt: skip
    files = {
        root / "pyproject.toml": _PYPROJECT,
        root / "README.md": _README,
        root / name / "__init__.py": _INIT,
        root / name / "law.py": _LAW,
        root / "tests" / f"test_{name}.py": _TEST,
    }
    written = []
    for path, template in files.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(template.format(**values), encoding="utf-8")
        written.append(path)
    return written
