"""What a sweep's tasks carry, so that a worker needs no file of the client.

A Dask worker may run on another machine, in another folder, sharing no disk
with the client. The client resolves everything a run names and ships it in the
task; a worker needs only bipedctl and the plug-ins' packages installed:

* the base scenario and every draw: :class:`~bipedctl.scenarios.scenario.Scenario` objects
  built on the client (:func:`bipedctl.sweeps.runner.plan_tasks`);
* a robot given by path (spec ``.toml`` or ``.urdf``): the spec and the URDF as
  text (:func:`ship_robot`). A spec naming its URDF inside a package
  (``urdf_package``) travels alone, and the worker finds the package installed; a
  shipped robot's name travels as a name. Meshes are not shipped: a run needs none.
* a controller given as a file (``path/law.py:Class``), or as a module that is a
  loose file outside the installed packages (``law:Class`` found in the client's
  folder): the file's source (:func:`ship_controller`). A controller of an
  installed package (a registered name, an entry point, ``package.module:Class``)
  travels as its name and must be installed on the workers too
  (:func:`worker_report` checks before the first run).
* a controller that takes a file by reference (``policy:FILE``, a trained
  policy): the file's text; ``policy:NAME`` of a shipped policy travels as it is.

On the worker :meth:`ShippedFiles.unpack` writes the files into a folder of the
temporary directory named by their hash (once per worker), and the task's
scenario is pointed at it; :meth:`ShippedFiles.restore` turns the worker's paths
in messages back into the names the client gave.

The robot model and the controllers are imported on first use, when a robot or a
controller is shipped.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path

from bipedctl.config import mapping_toml, read_toml
from bipedctl.errors import ControllerError, SpecError
from bipedctl.provenance import __version__

#: The file name of a shipped robot's spec on the worker.
ROBOT_SPEC = "robot.toml"


@dataclass(frozen=True)
class ShippedFiles:
    """Files a task carries, and how the client named what they replace.

    Attributes:
        files: (file name, text) pairs, written side by side on the worker.
        entry: The file the scenario names (the spec, or the controller's module).
        suffix: Appended to the entry's path to name it (``":Class"`` for a controller).
        origin: What the client called it (a robot or controller reference).
        prefix: Put before the entry's path (``"policy:"`` for a policy file).
    """

    files: tuple[tuple[str, str], ...]
    entry: str
    suffix: str
    origin: str
    prefix: str = ""

    @property
    def digest(self) -> str:
        """A hash of the files: the name of their folder on a worker."""
        content = hashlib.sha256()
        for name, text in self.files:
            content.update(f"{len(name)}:{name}{len(text)}:".encode())
            content.update(text.encode())
        return content.hexdigest()[:20]

    def folder(self) -> Path:
        """Where :meth:`unpack` writes the files (in this machine's temporary directory)."""
        user = os.getuid() if hasattr(os, "getuid") else "user"
        return Path(tempfile.gettempdir()) / f"bipedctl-shipped-{user}" / self.digest

    def unpack(self) -> str:
        """Write the files (once per machine) and return the reference that replaces the origin."""
        folder = self.folder()
        for name, text in self.files:
            path = folder / name
            if path.is_file() and path.read_text(encoding="utf-8") == text:
                continue
            folder.mkdir(parents=True, exist_ok=True)
            partial = folder / f".{name}.partial-{os.getpid()}"
            partial.write_text(text, encoding="utf-8")
            os.replace(partial, path)  # several worker processes may unpack at once
        return f"{self.prefix}{folder / self.entry}{self.suffix}"

    def restore(self, text: str) -> str:
        """``text`` with the worker's paths of these files turned back into the origin."""
        unpacked = f"{self.prefix}{self.folder() / self.entry}{self.suffix}"
        return text.replace(unpacked, self.origin).replace(str(self.folder()), "<shipped>")


def ship_robot(reference: str) -> ShippedFiles | None:
    """The files a worker needs to build the robot ``reference``; None for a shipped name.

    The robot is built here first, so that a bad one fails before any run.

    Raises:
        RobotNotFoundError, SpecError, URDFError: From :func:`~bipedctl.robot.load_robot`.
    """
    from bipedctl.model import load_robot, shipped_robot_specs

    if reference in shipped_robot_specs():
        return None
    spec = load_robot(reference).spec
    assert spec.source is not None  # set by load_spec
    table = read_toml(spec.source, SpecError)
    files = []
    if spec.urdf_package:
        table.pop("packages", None)  # the worker's own package gives the meshes
    else:
        urdf = spec.urdf_path
        table.update(urdf=urdf.name)
        table.pop("urdf_package", None)
        table.pop("packages", None)  # meshes: not needed to simulate
        files.append((urdf.name, urdf.read_text(encoding="utf-8")))
    files.append((ROBOT_SPEC, mapping_toml(table, f"Shipped by a sweep: {reference}")))
    return ShippedFiles(tuple(files), ROBOT_SPEC, "", reference)


def ship_controller(reference: str) -> ShippedFiles | None:
    """The source of a file plug-in controller; None for one a worker imports by name.

    ``path/law.py:Class`` is shipped, and so is ``law:Class`` when ``law`` is a
    top-level module that is a single file outside the installed packages (the
    client's folder, a ``PYTHONPATH`` entry), and so is the file of ``name:FILE``
    (:func:`~bipedctl.controllers.split_reference`: ``policy:FILE``). Call after
    :func:`~bipedctl.controllers.controller_class` has checked the reference.
    """
    if ":" not in reference:
        return None
    from bipedctl.controllers import split_reference

    referenced = split_reference(reference)
    if referenced is not None:
        name, value = referenced
        referenced_file = Path(value).expanduser()
        if not referenced_file.is_file():
            return None  # a shipped policy's name: the worker's bipedctl has it
        text = referenced_file.read_text(encoding="utf-8")
        return ShippedFiles(((referenced_file.name, text),), referenced_file.name, "", reference,
                            f"{name}:")  # fmt: skip
    module_name, _, class_name = reference.rpartition(":")
    if module_name.endswith(".py") or "/" in module_name or os.sep in module_name:
        path = Path(module_name).expanduser().resolve()
    else:
        if "." in module_name:
            return None  # a package's module: installed, imported by name
        file = getattr(importlib.import_module(module_name), "__file__", None)
        if file is None or Path(file).name == "__init__.py" or _installed(Path(file)):
            return None
        path = Path(file)
    name = path.name if path.suffix == ".py" else f"{path.stem}.py"
    return ShippedFiles(
        ((name, path.read_text(encoding="utf-8")),), name, f":{class_name}", reference
    )


def _installed(path: Path) -> bool:
    """Whether ``path`` lies in this interpreter's library folders (stdlib or site-packages)."""
    roots = {sysconfig.get_paths()[key] for key in ("stdlib", "platstdlib", "purelib", "platlib")}
    resolved = path.resolve()
    return any(resolved.is_relative_to(Path(root).resolve()) for root in roots)


def worker_report(controllers: list[str]) -> tuple[str, list[str]]:
    """This worker's bipedctl version, and the controllers it cannot import.

    Runs on each worker (``client.run``) before the first task.

    Returns:
        (version, one line per controller that does not load, naming it).
    """
    from bipedctl.controllers import controller_class

    problems = []
    for name in controllers:
        try:
            controller_class(name)
        except ControllerError as exc:
            problems.append(f"controller '{name}': {exc.problem}")
    return __version__, problems
