r"""Augmented random search (Mania, Guy & Recht 2018, ARS V2-t): a linear policy, no gradients.

The policy is a = clip(W (f − μ) ⊘ σ, −1, 1) (:class:`~bipedctl.controllers.policy.Policy`).
Each iteration draws N directions δ_k (standard normal, the shape of W), runs the
policies W ± ν δ_k (one episode each, the pair on the same draw of the
randomisation) for returns r_k^±, keeps the b directions with the largest
max(r_k^+, r_k^−), and steps

    W ← W + α / (b σ_R) Σ_{k ≤ b} (r_k^+ − r_k^−) δ_k,

σ_R the standard deviation of the 2b returns kept. μ and σ are the running mean
and standard deviation of every feature the rollouts visited (V2's state
normalisation), fixed within an iteration. This module is the method alone: the
rollouts are run by whoever calls it (examples/train_residual.py: on the sweep's
Dask cluster).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipedctl.errors import ConfigurationError


@dataclass(frozen=True)
class ARSSettings:
    """The hyper-parameters of ARS.

    Attributes:
        directions: N, directions per iteration (2N rollouts).
        top: b ≤ N, directions kept for the step.
        step_size: α.
        noise: ν, the exploration scale in normalised feature units.
        min_std: Floor of σ per feature (a feature that barely varies is not blown up).
    """

    directions: int = 8
    top: int = 4
    step_size: float = 0.02
    noise: float = 0.03
    min_std: float = 1e-2

    def __post_init__(self) -> None:
        """Refuse settings the method cannot use.

        Raises:
            ConfigurationError: N < 1, b not in 1..N, α, ν or the floor ≤ 0.
        """
        if self.directions < 1 or not 1 <= self.top <= self.directions:
            raise ConfigurationError(
                f"directions = {self.directions}, top = {self.top}", "give 1 ≤ top ≤ directions"
            )
        if min(self.step_size, self.noise, self.min_std) <= 0.0:
            raise ConfigurationError(
                f"step_size = {self.step_size}, noise = {self.noise}, min_std = {self.min_std}",
                "give positive values",
            )


class RunningStats:
    """Mean and variance of vectors, merged from batches (Chan et al.'s parallel update).

    Args:
        size: The vectors' length.
    """

    def __init__(self, size: int) -> None:
        """No sample yet: mean 0, σ 1."""
        self.count = 0
        self.mean = np.zeros(size)
        self._m2 = np.zeros(size)

    def merge(self, count: int, total: np.ndarray, total_squares: np.ndarray) -> None:
        """Add a batch given by its count, sum and sum of squares."""
        if count == 0:
            return
        batch_mean = total / count
        batch_m2 = total_squares - count * batch_mean**2
        delta = batch_mean - self.mean
        merged = self.count + count
        self.mean = self.mean + delta * count / merged
        self._m2 = self._m2 + np.maximum(batch_m2, 0.0) + delta**2 * self.count * count / merged
        self.count = merged

    def std(self, floor: float) -> np.ndarray:
        """The standard deviation per entry, at least ``floor`` (1 before two samples)."""
        if self.count < 2:
            return np.ones_like(self.mean)
        return np.maximum(np.sqrt(self._m2 / self.count), floor)


class ARS:
    """The state of an ARS run: the weights, the feature statistics, the generator.

    Args:
        shape: (actions, features) of W.
        settings: The hyper-parameters.
        seed: Seed of the directions.

    Attributes:
        weights: W (starts at zero: the policy's action is zero everywhere).
        stats: The running feature statistics (μ, σ).
    """

    def __init__(self, shape: tuple[int, int], settings: ARSSettings, seed: int = 0) -> None:
        """W = 0, no statistics."""
        self.settings = settings
        self.weights = np.zeros(shape)
        self.stats = RunningStats(shape[1])
        self.rng = np.random.default_rng(seed)

    def normalisation(self) -> tuple[np.ndarray, np.ndarray]:
        """(μ, σ) for this iteration's rollouts."""
        return self.stats.mean.copy(), self.stats.std(self.settings.min_std)

    def directions(self) -> np.ndarray:
        """N directions δ_k, shape (N, actions, features)."""
        return self.rng.standard_normal((self.settings.directions, *self.weights.shape))

    def candidates(self, deltas: np.ndarray) -> list[np.ndarray]:
        """The 2N weights to roll out: W + ν δ_k, W − ν δ_k, for k in order."""
        noise = self.settings.noise
        return [self.weights + sign * noise * delta for delta in deltas for sign in (1.0, -1.0)]

    def update(self, deltas: np.ndarray, returns: np.ndarray) -> float:
        """The ARS step from the candidates' returns (in :meth:`candidates`' order).

        Returns:
            σ_R, the spread of the returns kept (0 leaves W unchanged).
        """
        settings = self.settings
        pairs = np.asarray(returns, dtype=float).reshape(settings.directions, 2)
        order = np.argsort(-pairs.max(axis=1), kind="stable")[: settings.top]
        kept = pairs[order]
        spread = float(kept.std())
        if spread > 0.0:
            difference = kept[:, 0] - kept[:, 1]
            step = np.tensordot(difference, deltas[order], axes=1)
            self.weights = self.weights + settings.step_size / (settings.top * spread) * step
        return spread
