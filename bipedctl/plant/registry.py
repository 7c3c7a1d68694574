"""The plant registry: contact-model names → :class:`~bipedctl.plant.interface.Plant` classes.

A contact model registers under its name with :func:`register_plant` (a class
decorator), or, when it needs an optional dependency, as a ``"module:Class"``
reference (:func:`register_plant_reference`) imported on first use, so that
``import bipedctl`` never needs it and a missing extra fails only when that plant
is asked for, saying which extra to install. A name is registered once; an
unknown name fails listing the registered ones.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from bipedctl.errors import BipedctlError
from bipedctl.plant.interface import Plant


class PlantError(BipedctlError):
    """A contact model that is not registered, registered twice, or cannot be loaded."""


_PLANTS: dict[str, type[Plant] | tuple[str, str]] = {}


def register_plant(name: str) -> Callable[[type[Plant]], type[Plant]]:
    """Class decorator: register a :class:`Plant` subclass as ``plant.contact = name``.

    Raises:
        PlantError: ``name`` is taken, or the class is not a Plant.
    """

    def register(cls: type[Plant]) -> type[Plant]:
        if not (isinstance(cls, type) and issubclass(cls, Plant)):
            raise PlantError(f"plant '{name}': {cls!r} is not a Plant subclass",
                             "register a subclass of bipedctl.plant.Plant")  # fmt: skip
        _claim(name)
        cls.name = name
        _PLANTS[name] = cls
        return cls

    return register


def register_plant_reference(name: str, reference: str, extra: str) -> None:
    """Register ``"module:Class"`` as ``name``, imported when the plant is first asked for.

    Args:
        name: The registry name.
        reference: ``"package.module:Class"``.
        extra: The pip extra that installs its dependency (named in the error).
    """
    _claim(name)
    _PLANTS[name] = (reference, extra)


def _claim(name: str) -> None:
    if not name or name != name.strip():
        raise PlantError(f"plant name {name!r} is empty or padded", "give a plain name")
    if name in _PLANTS:
        raise PlantError(f"a plant named '{name}' is already registered",
                         "choose another name for the new contact model")  # fmt: skip


def available_plants() -> tuple[str, ...]:
    """The registered contact-model names, in registration order."""
    return tuple(_PLANTS)


def plant_class(name: str) -> type[Plant]:
    """The :class:`Plant` class registered as ``name`` (imported now if registered by reference).

    Raises:
        PlantError: ``name`` is not registered (the message lists the registered ones),
            or its module cannot be imported (the message names the extra to install).
    """
    entry = _PLANTS.get(name)
    if entry is None:
        raise PlantError(
            f"plant.contact = {name!r} is not a registered contact model",
            f"use one of: {', '.join(_PLANTS)}",
        )
    if isinstance(entry, type):
        return entry
    reference, extra = entry
    module_name, _, class_name = reference.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise PlantError(
            f"the '{name}' plant needs a package that is not installed ({exc})",
            f'install it: pip install "bipedctl[{extra}]"',
        ) from exc
    cls = getattr(module, class_name)
    if not (isinstance(cls, type) and issubclass(cls, Plant)):  # pragma: no cover - a bug
        raise PlantError(f"'{reference}' is not a Plant subclass")
    cls.name = name
    _PLANTS[name] = cls
    return cls
