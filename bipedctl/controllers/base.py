"""The controller plug-in contract.

A controller is a small class: documented, unit-carrying parameters given as
keyword-only arguments, :meth:`Controller.reset`, and one
:meth:`Controller.compute` returning the generalized torque Tθ (paper
coordinates, 5 values [N·m]). The simulator maps Tθ to joint torques (single
support: the 5×5 actuator map; double support: the shared minimum-norm
allocation), so a controller never deals with actuators.

Internal states that should be logged (sliding variables, adaptive estimates)
are returned by :meth:`Controller.internals` as a dict of fixed keys and shapes;
:attr:`Controller.internal_units` says their units (figures label axes with them).
:meth:`Controller.parameters` needs no code: the base class records the
arguments every subclass's ``__init__`` was called with (defaults applied), so
``type(c)(**c.parameters())`` rebuilds ``c``.
"""

from __future__ import annotations

import copy
import functools
import inspect
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Protocol

import numpy as np

from bipedctl.controllers.observation import Observation


def computes_as(law: Controller, cls: type[Controller]) -> bool:
    """Whether ``law`` computes as ``cls`` does (compute() and internals() are ``cls``'s).

    A compiled twin is ``cls``'s law: a subclass that computes otherwise gets none.
    """
    return type(law).compute is cls.compute and type(law).internals is cls.internals


class CompiledTwin(Protocol):
    """A law's twin in the compiled core (:meth:`Controller.compiled_twin`).

    Attributes:
        core: The compiled law (a ``bipedctl.compiled`` ``LawTwin``).
    """

    core: Any

    def load(self) -> None:
        """Copy the Python law's state into the twin (before a stretch)."""

    def store(self) -> None:
        """Copy the twin's state back into the Python law (after a stretch)."""


class Controller(ABC):
    """Base class of every controller.

    Subclasses set ``name`` (registry key), take their parameters as keyword-only
    arguments with defaults, and implement :meth:`reset` and :meth:`compute`.
    """

    name: ClassVar[str] = ""
    #: Unit of each logged internal, by key: one per row (a vector is one row), e.g.
    #: ``{"S": ("rad",)}``; an internal not listed is drawn without a unit.
    internal_units: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    #: The constructor parameter that ``"name:VALUE"`` sets (the ``policy`` law's file:
    #: ``policy:FILE``); None: the name takes no value.
    reference_parameter: ClassVar[str | None] = None

    @classmethod
    def check_reference(cls, value: str) -> None:
        """Refuse a ``name:VALUE`` reference that cannot work, before any run.

        The default accepts every VALUE; the ``policy`` law checks its file.

        Raises:
            ControllerError: VALUE names nothing usable (the message says what to give).
        """
        return None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Record the constructor arguments of every subclass that defines ``__init__``."""
        super().__init_subclass__(**kwargs)
        if "__init__" in cls.__dict__:
            cls.__init__ = _recording_arguments(cls.__dict__["__init__"])  # type: ignore[method-assign]

    @abstractmethod
    def reset(self) -> None:
        """Return to the state right after construction (clear estimates, memory)."""

    @abstractmethod
    def compute(self, observation: Observation) -> np.ndarray:
        """Generalized torque Tθ (5,) [N·m] for this sample; called once per sample."""

    def internals(self) -> dict[str, np.ndarray]:
        """Internal states to log each sample: fixed keys, fixed shapes. Default: none."""
        return {}

    def use_compiled_core(self, enabled: bool) -> None:
        """Whether the loop that runs this law runs on the compiled core (default: ignored).

        The closed loop says it once it is built. A law whose arithmetic has a twin in
        the compiled core (the terminal sliding laws, the hzd law) computes with the
        twin when ``enabled`` and with its Python reference otherwise; the results agree
        to rounding (tests/test_compiled_sliding.py, tests/test_compiled_hzd.py).
        """
        return None

    def compiled_twin(self) -> CompiledTwin | None:
        """The law's state and arithmetic in the compiled core, for quiet stretches; None here.

        On the compiled core a frictional run hands the samples where no guard can fire
        to the core whole (:mod:`bipedctl.hybrid.stretch`), which needs the law there
        too: ANFTSM, NFTSM, SMC and CTC return their twins once ``use_compiled_core(True)``
        was said (and not for a subclass that computes otherwise: :func:`computes_as`).
        PD and a plug-in keep this default, and their samples stay in Python.
        """
        return None

    def parameters(self) -> dict[str, object]:
        """The arguments the constructor was called with, defaults applied (a copy).

        ``type(c)(**c.parameters())`` rebuilds ``c``; reports log them. Override only
        for a constructor whose arguments cannot be given back as keywords.
        """
        return copy.deepcopy(self.__dict__.get("_constructor_arguments", {}))


def _recording_arguments(init: Callable[..., None]) -> Callable[..., None]:
    """Wrap ``__init__`` to keep its bound arguments in ``_constructor_arguments``.

    The most derived class's call is the one kept (a subclass calling
    ``super().__init__`` does not overwrite it); ``**kwargs`` are flattened.
    """
    signature = inspect.signature(init)

    @functools.wraps(init)
    def __init__(self: Controller, *args: Any, **kwargs: Any) -> None:
        if "_constructor_arguments" not in self.__dict__:
            bound = signature.bind(self, *args, **kwargs)
            bound.apply_defaults()
            arguments: dict[str, object] = {}
            for name, value in list(bound.arguments.items())[1:]:  # without self
                kind = signature.parameters[name].kind
                if kind is inspect.Parameter.VAR_KEYWORD:
                    arguments.update(value)
                elif kind is not inspect.Parameter.VAR_POSITIONAL:
                    arguments[name] = value
            self.__dict__["_constructor_arguments"] = copy.deepcopy(arguments)
        init(self, *args, **kwargs)

    return __init__
