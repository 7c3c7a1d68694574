"""The viewer's errors and its lazy import of optional packages (meshcat)."""

from __future__ import annotations

import importlib
import importlib.util
import sys
import warnings
from types import ModuleType

from bipedctl.errors import BipedctlError


class VisualizationDependencyError(BipedctlError):
    """An optional package the Meshcat viewer needs is not installed."""


class ViewerError(BipedctlError):
    """A Meshcat viewer cannot do what was asked (open an offline window, start a server)."""


def require(module: str) -> ModuleType:
    """Import a module the viewer needs, or raise an error saying what to install.

    Raises:
        VisualizationDependencyError: The module, or one it imports, is missing.
    """
    try:
        with warnings.catch_warnings():
            # meshcat 0.3.2 imports a module pyzmq deprecates; not ours to act on.
            warnings.filterwarnings("ignore", "zmq.eventloop.ioloop", DeprecationWarning)
            return importlib.import_module(module)
    except ImportError as exc:
        missing = getattr(exc, "name", None) or module
        raise VisualizationDependencyError(
            f"the Meshcat viewer needs the Python package '{missing}', which is not installed"
            f" (importing {module} failed: {exc})",
            "pip install 'meshcat>=0.3.2' (it brings umsgpack, pyzmq, tornado, Pillow, IPython)",
        ) from exc


def pinocchio_visualize() -> ModuleType:
    """``pinocchio.visualize`` without the trimesh import its Viser viewer makes in vain.

    Pinocchio's ``viser_visualizer`` imports trimesh (which imports SciPy's spatial
    module: 0.8 s of CPU) before viser, and turns itself off if either is missing.
    Where viser is not installed that viewer is off whatever trimesh does, so
    trimesh is reported missing for the duration of the import; where viser is
    installed, or trimesh already imported, nothing changes.

    Raises:
        VisualizationDependencyError: As :func:`require`.
    """
    if (
        "pinocchio.visualize" in sys.modules
        or "trimesh" in sys.modules
        or importlib.util.find_spec("viser") is not None
    ):
        return require("pinocchio.visualize")
    sys.modules["trimesh"] = None  # type: ignore[assignment]  # import trimesh: ImportError
    try:
        return require("pinocchio.visualize")
    except VisualizationDependencyError:  # a Pinocchio that needs trimesh after all
        pass
    finally:
        if sys.modules.get("trimesh", ...) is None:
            del sys.modules["trimesh"]
    return require("pinocchio.visualize")
