"""Small dense solves at the control rate, without NumPy's per-call overhead.

``np.linalg.solve`` spends about 40k instructions on argument checks and
error-state handling around a 5×5 LAPACK solve; LAPACK's ``gesv`` called through
``scipy.linalg.lapack`` costs about 12k in all. The double-support maps solve
such 2×2 to 7×7 systems at every sample. SciPy's LAPACK module takes 0.2 s to
import, so it is imported on first use.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np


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
    from scipy.linalg.lapack import dgesv

    return dgesv
