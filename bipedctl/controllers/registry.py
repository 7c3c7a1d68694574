"""The controller registry: names → classes, ``"module:Class"`` plug-ins, entry points.

Shipped controllers register themselves with :func:`register_controller` when
:mod:`bipedctl.controllers` is imported. Third-party controllers need no
registration: :func:`make_controller` accepts ``"package.module:Class"``, and
:func:`load_entry_point_controllers` registers every controller a distribution
declares in the ``bipedctl.controllers`` entry-point group. Entry points are read
only by that explicit call, never at import, so an installed but broken plug-in
cannot break ``import bipedctl``.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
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

    Raises:
        ControllerError: Unknown name (the message lists the available ones), a
            module that does not import, a missing attribute, or a class that is
            not a concrete Controller subclass.
    """
    if ":" not in name_or_path:
        try:
            return _CONTROLLERS[name_or_path]
        except KeyError:
            raise ControllerError(
                f"no controller named '{name_or_path}'",
                f"use one of: {', '.join(available_controllers())}; or 'package.module:Class'",
            ) from None
    module_name, _, class_name = name_or_path.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ControllerError(
            f"cannot import module '{module_name}' of controller '{name_or_path}': {exc}",
            "check the module is importable (installed, or its folder on sys.path)",
        ) from exc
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


def make_controller(name_or_path: str, **params: Any) -> Controller:
    """Build a controller by registered name or ``"package.module:Class"``.

    Args:
        name_or_path: A name of :func:`available_controllers` or a class path.
        **params: Keyword parameters of the controller's constructor.

    Raises:
        ControllerError: Unknown controller (see :func:`controller_class`) or an
            unknown parameter (the message lists the valid ones).
    """
    cls = controller_class(name_or_path)
    valid = constructor_parameters(cls)
    if valid is not None:
        unknown = sorted(set(params) - set(valid))
        if unknown:
            raise ControllerError(
                f"controller '{name_or_path}' has no parameter(s) {', '.join(unknown)}",
                f"valid parameters: {', '.join(valid) or 'none'}",
            )
    return cls(**params)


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
