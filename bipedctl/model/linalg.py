"""Small dense solves at the control rate, without NumPy's per-call overhead.

``np.linalg.solve`` spends about 40k instructions on argument checks and
error-state handling around a 5×5 LAPACK solve; LAPACK's ``gesv`` called through
SciPy's LAPACK wrappers costs about 12k in all. The double-support maps solve
such 2×2 to 7×7 systems at every sample.

``scipy.linalg`` takes 0.2 s of CPU to import (all of its Python modules, and
NumPy's testing package through its array-API layer), for one function. The
wrapper module holding ``dgesv`` (``scipy.linalg._flapack``, the extension that
``scipy.linalg.lapack`` re-exports) is therefore loaded on first use from its
file alone, in 20 ms; where that file cannot be found or loaded on its own,
``scipy.linalg.lapack`` is imported instead. Either way the same LAPACK routine solves, bit for bit.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

#: The SciPy extension module that defines the LAPACK wrappers.
_FLAPACK = "scipy.linalg._flapack"


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a x = b by LU with partial pivoting (LAPACK gesv); a and b are not modified.

    Raises:
        numpy.linalg.LinAlgError: a is exactly singular.
    """
    _, _, x, info = _gesv()(a, b)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular matrix (LAPACK gesv info = {info})")
    return np.asarray(x)


@cache
def _gesv() -> Callable[..., Any]:
    module = sys.modules.get(_FLAPACK) or _load_flapack()
    if module is None:
        from scipy.linalg.lapack import dgesv

        return dgesv
    return module.dgesv


def _load_flapack() -> ModuleType | None:
    """``scipy.linalg._flapack`` from its file, without importing the ``scipy.linalg`` package."""
    scipy = importlib.util.find_spec("scipy")
    if scipy is None or not scipy.submodule_search_locations:
        return None
    for folder in scipy.submodule_search_locations:
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = Path(folder) / "linalg" / f"_flapack{suffix}"
            if not path.is_file():
                continue
            spec = importlib.util.spec_from_file_location(_FLAPACK, path)
            if spec is None or spec.loader is None:
                return None
            try:  # a wheel whose libraries scipy/__init__ must locate first (Windows)
                module = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(module)
            except ImportError:
                return None
            return module
    return None
