"""The compiled core: the per-sample work that is not the law, in C++ (``_core``).

``pip install .`` builds ``bipedctl.compiled._core`` from ``cpp/`` against the C++ API
of the Pinocchio it installs (the ``pin`` wheel's headers and libraries). It holds
twins of the Python reference implementations, each tested against its reference to
1e-10 at recorded states (``tests/test_compiled.py``):

* the frictional plant's time step (``CoulombStepper``: crba, aba, the point-contact
  constraints, the Delassus Cholesky factorisation, the ADMM solve, impulses, point
  forces and statuses) and the ideal plant's RK4 step (``IdealStepper``);
* the plant's landmarks (``Landmarks``) and the nominal reduced model
  (``RootedModel``: D, h, the swing foot, the center of mass);
* the actuation stage (``ActuationCore``: the foot servo, the paper's maps, the
  feasibility layer with its QPs by the dual active-set method quadprog uses,
  ``solve_qp``, and the motors' saturation);
* the terminal sliding torque (27)–(30) that ANFTSM and NFTSM share
  (``terminal_sliding_torque``; tests/test_compiled_sliding.py), which a law uses when
  its loop says so (:meth:`~bipedctl.controllers.Controller.use_compiled_core`).

The rest of the laws, the phase machine, metrics and reports stay Python. ``simulation.backend``
selects the path; :func:`core` imports the module on first use (``import bipedctl``
does not load it) and returns it, or None when it cannot be used: not
built (a source tree run without installing), or built against another version of
Pinocchio than the one imported (its C++ types would not match). Either way the
Python path runs, with one :class:`CompiledCoreWarning` saying why and what to do.
"""

from __future__ import annotations

import warnings
from functools import cache
from types import ModuleType


class CompiledCoreWarning(UserWarning):
    """The compiled core cannot be used; the (slower) Python path runs instead."""


@cache
def core() -> ModuleType | None:
    """The compiled core module, or None (with one warning) when it cannot be used."""
    import pinocchio

    try:
        import bipedctl.compiled._core as _core
    except ImportError as exc:
        _warn(f"the compiled core is not available ({exc})")
        return None
    if _core.pinocchio_version != pinocchio.__version__:
        _warn(
            f"the compiled core was built against Pinocchio {_core.pinocchio_version}, but"
            f" Pinocchio {pinocchio.__version__} is installed"
        )
        return None
    return _core


def _warn(problem: str) -> None:
    warnings.warn(
        f"{problem}: running the Python path (the same results to rounding, several times"
        ' slower); to build it, reinstall bipedctl with pip (pip install ".[test]" in its'
        ' source tree), or set simulation.backend = "python" to silence this',
        CompiledCoreWarning,
        stacklevel=3,
    )
