r"""Bézier polynomials: the desired outputs h_d(s) of the virtual constraints.

A Bézier polynomial of degree M with coefficient columns α_0 … α_M (one row per
output) is

.. math:: b(s) = \sum_{k=0}^{M} α_k \binom{M}{k} s^k (1 - s)^{M-k}, \qquad s ∈ [0, 1],

so b(0) = α_0, b(1) = α_M, b'(0) = M (α_1 − α_0) and b'(1) = M (α_M − α_{M−1}):
the end columns fix the values and slopes at the ends of the step, which is what
makes the impact conditions of hybrid zero dynamics linear in α (Westervelt,
Grizzle & Koditschek 2003). Derivatives are Bézier polynomials of the differences,

.. math:: b'(s) = M \sum_{k=0}^{M-1} (α_{k+1} - α_k) B_{k,M-1}(s), \quad
          b''(s) = M (M-1) \sum_{k=0}^{M-2} (α_{k+2} - 2α_{k+1} + α_k) B_{k,M-2}(s).

Outside [0, 1] the same polynomial is evaluated (an extrapolation: a step that
runs slightly long keeps a smooth command).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from math import comb

import numpy as np

from bipedctl.errors import ConfigurationError


def bernstein(degree: int, s: float) -> np.ndarray:
    """The Bernstein basis B_{k,M}(s) = C(M, k) s^k (1 − s)^(M−k), k = 0 … M."""
    binomials, k, rest = _basis_terms(degree)
    return binomials * s**k * (1.0 - s) ** rest


@cache
def _basis_terms(degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """C(M, k) [float], k and M − k for k = 0 … M: the same at every s, built once per M."""
    k = np.arange(degree + 1)
    terms = (np.array([comb(degree, i) for i in k], dtype=float), k, degree - k)
    for array in terms:
        array.setflags(write=False)
    return terms


@dataclass(frozen=True)
class Bezier:
    """A vector Bézier polynomial b(s) with coefficients ``alpha`` (outputs × (M + 1)).

    Attributes:
        alpha: Coefficient matrix, one row per output, M + 1 columns.
    """

    alpha: np.ndarray

    def __post_init__(self) -> None:
        """Check the shape: at least degree 3 (value and slope at both ends are free)."""
        alpha = np.array(self.alpha, dtype=float)
        if alpha.ndim != 2 or alpha.shape[1] < 4 or not np.isfinite(alpha).all():
            raise ConfigurationError(
                f"Bézier coefficients of shape {alpha.shape} (finite: "
                f"{bool(np.isfinite(alpha).all())}) are not an outputs × (M + 1) matrix, M ≥ 3",
                "give one row of M + 1 ≥ 4 finite coefficients per output",
            )
        # The differences of b' and b'' are taken once: the law evaluates both every sample.
        first, second = np.diff(alpha, axis=1), np.diff(alpha, n=2, axis=1)
        for array in (alpha, first, second):
            array.setflags(write=False)
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "_first_differences", first)
        object.__setattr__(self, "_second_differences", second)

    @property
    def degree(self) -> int:
        """M."""
        return int(self.alpha.shape[1] - 1)

    def value(self, s: float) -> np.ndarray:
        """b(s)."""
        return self.alpha.dot(bernstein(self.degree, s))

    def derivative(self, s: float) -> np.ndarray:
        """b'(s) = db/ds."""
        m = self.degree
        return m * self._first_differences.dot(bernstein(m - 1, s))  # type: ignore[attr-defined]

    def second_derivative(self, s: float) -> np.ndarray:
        """b''(s) = d²b/ds²."""
        m = self.degree
        differences = self._second_differences  # type: ignore[attr-defined]
        return m * (m - 1) * differences.dot(bernstein(m - 2, s))
