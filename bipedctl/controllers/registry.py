"""The controller registry: names → classes, ``"module:Class"`` plug-ins, entry points.

Shipped controllers register themselves with :func:`register_controller` when
:mod:`bipedctl.controllers` is imported. Third-party controllers need no
registration: :func:`make_controller` accepts ``"package.module:Class"`` (a
module of the current folder is found too) and ``"path/to/file.py:Class"``; a
registered controller with a ``reference_parameter`` takes ``"name:VALUE"`` (the
``policy`` law: ``policy:FILE``, :func:`split_reference`), which comes before
``module:Class``; and
:func:`load_entry_point_controllers` registers every controller a distribution
declares in the ``bipedctl.controllers`` entry-point group. Entry points are read
only by that explicit call, never at import, so an installed but broken plug-in
cannot break ``import bipedctl``.

``importlib.metadata`` is imported on first use of the entry points: it brings
email, zipfile and csv, a third of what ``import bipedctl`` would otherwise add.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

from bipedctl.controllers.base import Controller
from bipedctl.errors import ControllerError

#: Entry-point group read by :func:`load_entry_point_controllers`.
ENTRY_POINT_GROUP = "bipedctl.controllers"

_CONTROLLERS: dict[str, type[Controller]] = {}

C = TypeVar("C", bound=type[Controller])


def register_controller(name: str) -> Callable[[C], C]:
    """Class decorator registering a :class:`Controller` subclass under ``name``.

    The decorator sets ``cls.name = name``.

    Raises:
        ControllerError: ``name`` is empty or already taken, or the class is not a
            Controller subclass.
    """
    if not isinstance(name, str) or not name or ":" in name:
        raise ControllerError(
            f"controller name {name!r} is not usable",
            "use a non-empty name without ':' (':' separates module and class)",
        )

    def decorate(cls: C) -> C:
        _check_controller_class(cls, name)
        if name in _CONTROLLERS:
            other = _CONTROLLERS[name]
            raise ControllerError(
                f"controller name '{name}' is already registered by "
                f"{other.__module__}.{other.__qualname__}",
                f"register {cls.__module__}.{cls.__qualname__} under another name",
            )
        cls.name = name
        _CONTROLLERS[name] = cls
        return cls

    return decorate


def available_controllers() -> list[str]:
    """Names of the registered controllers, sorted."""
    return sorted(_CONTROLLERS)


def controller_class(name_or_path: str) -> type[Controller]:
    """The class behind a registered name or a ``"package.module:Class"`` path.

    A name not registered yet is looked up among the installed plug-ins' entry
    points (:func:`load_entry_point_controllers`) before it is refused.

    Raises:
        ControllerError: Unknown name (the message lists the available ones), a
            module that does not import, a missing attribute, or a class that is
            not a concrete Controller subclass.
    """
    if not isinstance(name_or_path, str) or not name_or_path.strip():
        raise ControllerError(
            f"controller name {name_or_path!r} is empty",
            f"use one of: {', '.join(available_controllers())}; or 'package.module:Class'",
        )
    referenced = split_reference(name_or_path)
    if referenced is not None:
        registered = _CONTROLLERS[referenced[0]]
        registered.check_reference(referenced[1])
        return registered
    if ":" not in name_or_path:
        if name_or_path not in _CONTROLLERS:  # perhaps an installed plug-in's
            load_entry_point_controllers()
        try:
            return _CONTROLLERS[name_or_path]
        except KeyError:
            raise ControllerError(
                f"no controller named '{name_or_path}'",
                f"use one of: {', '.join(available_controllers())}; or 'package.module:Class'",
            ) from None
    module_name, _, class_name = name_or_path.rpartition(":")
    if not module_name.strip() or not class_name.strip():
        raise ControllerError(
            f"controller '{name_or_path}' is not 'package.module:Class' (empty"
            f" {'module' if not module_name.strip() else 'class'} name)",
            "give both parts, e.g. 'my_package.my_law:MyLaw', or a registered name:"
            f" {', '.join(available_controllers())}",
        )
    module = _plugin_module(module_name, name_or_path)
    cls = getattr(module, class_name, None)
    if cls is None:
        found = [
            n
            for n, obj in vars(module).items()
            if inspect.isclass(obj) and issubclass(obj, Controller) and obj is not Controller
        ]
        raise ControllerError(
            f"module '{module_name}' has no attribute '{class_name}'",
            f"controllers defined there: {', '.join(found) or 'none'}",
        )
    _check_controller_class(cls, name_or_path)
    return cls


def split_reference(name_or_path: str) -> tuple[str, str] | None:
    """(name, VALUE) of ``"name:VALUE"`` where ``name`` is a registered controller taking one.

    ``policy:runs/walk.json`` is ("policy", "runs/walk.json"); a name whose class has
    no :attr:`~bipedctl.controllers.Controller.reference_parameter`, or no
    registered name before the first ``:``, gives None (``module:Class``).
    """
    name, colon, value = name_or_path.partition(":")
    cls = _CONTROLLERS.get(name)
    if not colon or cls is None or cls.reference_parameter is None:
        return None
    return name, value


def _plugin_module(module_name: str, label: str) -> ModuleType:
    """The module of a ``module:Class`` or ``file.py:Class`` controller path.

    A ``.py`` path is loaded from that file (once per file); a module name is
    imported, from the current folder too (a console script does not search it).
    """
    if module_name.endswith(".py") or "/" in module_name or os.sep in module_name:
        path = Path(module_name).expanduser().resolve()
        if not path.is_file():
            raise ControllerError(
                f"controller '{label}': file '{module_name}' does not exist",
                "give the path of the Python file that defines the class, e.g. ./my_law.py:MyLaw",
            )
        key = f"bipedctl_plugin_{path.stem}_{abs(hash(str(path))):x}"
        if key not in sys.modules:
            spec = importlib.util.spec_from_file_location(key, path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            sys.modules[key] = module
            try:
                spec.loader.exec_module(module)
            except Exception as exc:  # the plug-in's own code may raise anything
                del sys.modules[key]
                raise ControllerError(
                    f"controller file '{module_name}' failed to load: {exc!r}",
                    "fix the error in that file (run it with python to see the traceback)",
                ) from exc
        return sys.modules[key]
    try:
        try:
            return importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            here = str(Path.cwd())
            if exc.name != module_name.split(".")[0] or here in sys.path:
                raise
            sys.path.append(here)  # python -c/-m put it first; console scripts do not
            return importlib.import_module(module_name)
    except ImportError as exc:
        raise ControllerError(
            f"cannot import module '{module_name}' of controller '{label}': {exc}",
            "check the module is importable (installed, in the current folder, or its folder"
            " on sys.path), or give a file: path/to/file.py:Class",
        ) from exc


def make_controller(name_or_path: str, **params: Any) -> Controller:
    """Build a controller by registered name or ``"package.module:Class"``.

    Args:
        name_or_path: A name of :func:`available_controllers`, a class path, or
            ``name:VALUE`` for a controller with a reference parameter (``policy:FILE``).
        **params: Keyword parameters of the controller's constructor.

    Raises:
        ControllerError: Unknown controller (see :func:`controller_class`) or an
            unknown parameter (the message lists the valid ones).
    """
    cls = controller_class(name_or_path)
    referenced = split_reference(name_or_path)
    if referenced is not None:
        parameter = cls.reference_parameter
        assert parameter is not None  # split_reference checked
        if parameter in params:
            raise ControllerError(
                f"controller '{name_or_path}' sets {parameter}, and so do its parameters",
                f"give {parameter} once: '{referenced[0]}:VALUE' or {parameter} = VALUE",
            )
        params = {parameter: referenced[1], **params}
    valid = constructor_parameters(cls)
    if valid is not None:
        unknown = sorted(set(params) - set(valid))
        if unknown:
            raise ControllerError(
                f"controller '{name_or_path}' has no parameter(s) {', '.join(unknown)}",
                f"valid parameters: {', '.join(valid) or 'none'}",
            )
    try:
        return cls(**params)
    except ControllerError:
        raise
    except Exception as exc:  # a plug-in's constructor may raise anything on bad values
        raise ControllerError(
            f"controller '{name_or_path}' could not be built with parameters {params}: {exc!r}",
            "check the values of [controller.params] against the controller's docstring",
        ) from exc


def constructor_parameters(cls: type[Controller]) -> list[str] | None:
    """Keyword parameters of ``cls.__init__``, or None if it takes ``**kwargs``."""
    names = []
    for parameter in inspect.signature(cls.__init__).parameters.values():
        if parameter.kind is inspect.Parameter.VAR_KEYWORD:
            return None
        if parameter.name != "self" and parameter.kind in (
            inspect.Parameter.KEYWORD_ONLY,
            inspect.Parameter.POSITIONAL_OR_KEYWORD,
        ):
            names.append(parameter.name)
    return names


def entry_points(*, group: str) -> Any:
    """``importlib.metadata.entry_points(group=group)``, importing it on first use.

    importlib.metadata brings email, zipfile and csv with it: a third of what
    ``import bipedctl`` would otherwise add to Pinocchio and NumPy.
    """
    from importlib import metadata

    return metadata.entry_points(group=group)


def load_entry_point_controllers(group: str = ENTRY_POINT_GROUP) -> list[str]:
    """Register the controllers that installed distributions declare in ``group``.

    A distribution declares one in its ``pyproject.toml``::

        [project.entry-points."bipedctl.controllers"]
        my_law = "my_package.my_module:MyController"

    Loading twice is harmless: an entry point whose name is already registered
    to the same class is skipped.

    Returns:
        The names registered by this call, sorted.

    Raises:
        ControllerError: An entry point fails to import, is not a Controller
            subclass, or takes a name registered to another class.
    """
    added = []
    for entry_point in entry_points(group=group):
        try:
            cls = entry_point.load()
        except Exception as exc:  # a plug-in may raise anything on import
            raise ControllerError(
                f"entry point '{entry_point.name} = {entry_point.value}' of group "
                f"'{group}' failed to load: {exc!r}",
                "fix or uninstall the distribution that declares it",
            ) from exc
        if _CONTROLLERS.get(entry_point.name) is cls:
            continue
        register_controller(entry_point.name)(cls)
        added.append(entry_point.name)
    return sorted(added)


def _check_controller_class(cls: object, label: str) -> None:
    if not (inspect.isclass(cls) and issubclass(cls, Controller)):
        raise ControllerError(
            f"'{label}' is {cls!r}, not a subclass of bipedctl.controllers.Controller",
            "derive the class from Controller and implement reset() and compute()",
        )
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise ControllerError(
            f"controller class '{label}' does not implement {missing}",
            "implement every abstract method of Controller",
        )
