r"""Polynomials in time fixed by value and derivative conditions.

A condition says that the ``order``-th time derivative of p equals ``value`` at
``time_s``. With n conditions the polynomial has degree n − 1,

.. math:: p(t) = \sum_{j=0}^{n-1} c_j t^j, \qquad
          p^{(r)}(t) = \sum_{j \ge r} \frac{j!}{(j-r)!}\, c_j\, t^{j-r},

and the coefficients solve the square linear system
:math:`\sum_j \frac{j!}{(j-r_k)!} t_k^{j-r_k} c_j = v_k`, one row per
condition k. Derivatives are evaluated from the coefficients (analytically).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from math import factorial

import numpy as np
from numpy.polynomial import polynomial as npoly

from bipedctl.errors import ConfigurationError


@dataclass(frozen=True)
class Condition:
    """The ``order``-th time derivative of a polynomial equals ``value`` at ``time_s``.

    Attributes:
        time_s: Time of the condition [s].
        value: Required value (units of the polynomial per s^order).
        order: Derivative order: 0 value, 1 rate, 2 acceleration ...
    """

    time_s: float
    value: float
    order: int = 0


@dataclass(frozen=True)
class Polynomial:
    """p(t) = Σ c_j t^j with ascending coefficients ``coefficients`` (c_0 first).

    Attributes:
        coefficients: c_0 .. c_n.
    """

    coefficients: tuple[float, ...]

    @classmethod
    def from_conditions(cls, conditions: Sequence[Condition]) -> Polynomial:
        """The unique polynomial of degree ``len(conditions) − 1`` meeting the conditions.

        Raises:
            ConfigurationError: No conditions, a negative order, or conditions
                that do not determine the polynomial (e.g. a repeated one).
        """
        n = len(conditions)
        if n == 0 or any(c.order < 0 for c in conditions):
            raise ConfigurationError(
                f"cannot fit a polynomial to the conditions {list(conditions)}",
                "give at least one condition, each with a derivative order >= 0",
            )
        matrix = np.array([_derivative_row(c.time_s, c.order, n) for c in conditions])
        values = np.array([c.value for c in conditions], dtype=float)
        if np.linalg.matrix_rank(matrix) < n:
            raise ConfigurationError(
                f"the conditions {list(conditions)} do not determine a degree-{n - 1} polynomial",
                "use distinct conditions (times or orders)",
            )
        return cls(tuple(float(c) for c in np.linalg.solve(matrix, values)))

    @property
    def degree(self) -> int:
        """Polynomial degree (length of the coefficients minus one)."""
        return len(self.coefficients) - 1

    def __call__(self, t: float | np.ndarray, order: int = 0) -> np.ndarray:
        """The ``order``-th derivative d^r p/dt^r at ``t`` (scalar or array)."""
        return np.asarray(npoly.polyval(t, _derivative_coefficients(self.coefficients, order)))

    def residual(self, condition: Condition) -> float:
        """p^{(r)}(t) − value for a condition the polynomial was not fitted to."""
        return float(self(condition.time_s, condition.order)) - condition.value


@lru_cache(maxsize=1024)
def _derivative_coefficients(coefficients: tuple[float, ...], order: int) -> np.ndarray:
    """Coefficients of the ``order``-th derivative (read-only; cached: polyder is slow)."""
    derivative = npoly.polyder(np.asarray(coefficients), order)
    derivative.setflags(write=False)
    return np.asarray(derivative)


def _derivative_row(t: float, order: int, n: int) -> np.ndarray:
    """Row of j!/(j−r)! t^(j−r) for j = 0 .. n−1 (zero for j < r)."""
    row = np.zeros(n)
    for j in range(order, n):
        row[j] = factorial(j) / factorial(j - order) * t ** (j - order)
    return row


def blend_offset(
    offset: np.ndarray, rate: np.ndarray, duration_s: float, times_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""A quintic offset that starts at (offset, rate) and dies out at ``duration_s``.

    δ(0) = δ₀, δ̇(0) = δ̇₀, δ̈(0) = 0 and δ = δ̇ = δ̈ = 0 at T, with s = t/T ∈ [0, 1]:

    .. math:: δ(t) = δ_0 (1 - 10 s^3 + 15 s^4 - 6 s^5) + \dot δ_0 T (s - 6 s^3 + 8 s^4 - 3 s^5),

    and zero for t ≥ T. Added to a reference, it makes the reference start at a
    measured state and join the planned one smoothly (C²).

    Args:
        offset: δ₀, per coordinate (n,).
        rate: δ̇₀ (n,).
        duration_s: T > 0 [s].
        times_s: Times (m,) [s], ≥ 0.

    Returns:
        (δ, δ̇, δ̈), each (m, n).
    """
    s = np.clip(np.asarray(times_s, dtype=float) / duration_s, 0.0, 1.0)[:, None]
    s2, s3 = s * s, s * s * s
    b1 = 1 - 10 * s3 + 15 * s3 * s - 6 * s3 * s2
    d1 = (-30 * s2 + 60 * s3 - 30 * s3 * s) / duration_s
    dd1 = (-60 * s + 180 * s2 - 120 * s3) / duration_s**2
    b2 = duration_s * (s - 6 * s3 + 8 * s3 * s - 3 * s3 * s2)
    d2 = 1 - 18 * s2 + 32 * s3 - 15 * s3 * s
    dd2 = (-36 * s + 96 * s2 - 60 * s3) / duration_s
    return offset * b1 + rate * b2, offset * d1 + rate * d2, offset * dd1 + rate * dd2
