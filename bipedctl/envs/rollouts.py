"""One episode of a linear policy in an environment: what a training rollout returns.

:func:`rollout` is a plain function of plain values, so that a Dask worker runs
it (``client.map``): it builds the environment of the options once per process
(:func:`environment`), resets it with the rollout's seed, acts with the policy
until the episode ends, and returns the return, the outcome and the feature
sums that the running normalisation merges.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bipedctl.controllers.policy import Policy
from bipedctl.envs.biped_env import BipedEnv

_ENVIRONMENTS: dict[str, BipedEnv] = {}


@dataclass(frozen=True)
class Rollout:
    """What one episode gave.

    Attributes:
        episode_return: Σ r.
        steps: Control periods stepped.
        outcome: How the run ended ("walked", "fell" ...).
        physically_valid: The run's verdict.
        ise: Σ ‖θ − θ_d‖² T_c over the episode [rad²·s].
        feature_count, feature_sum, feature_squares: The features seen, for the
            running normalisation.
    """

    episode_return: float
    steps: int
    outcome: str
    physically_valid: bool
    ise: float
    feature_count: int
    feature_sum: np.ndarray
    feature_squares: np.ndarray

    @property
    def success(self) -> bool:
        """Walked and physically valid (a sweep's ``success``)."""
        return self.outcome == "walked" and self.physically_valid


def environment(options: dict[str, Any]) -> BipedEnv:
    """The environment of ``options`` (a :meth:`EnvOptions.to_mapping` table), one per process."""
    key = repr(sorted(options.items()))
    if key not in _ENVIRONMENTS:
        _ENVIRONMENTS[key] = BipedEnv(**options)
    return _ENVIRONMENTS[key]


def rollout(
    options: dict[str, Any],
    weights: np.ndarray,
    mean: np.ndarray,
    std: np.ndarray,
    seed: int,
) -> Rollout:
    """One episode under a = clip(W (f − μ) ⊘ σ, −1, 1) from ``reset(seed=seed)``."""
    env = environment(options)
    policy = Policy(weights, mean, std, env.residual_scale_Nm, law="rollout",
                    features=env.feature_names)  # fmt: skip
    features, _ = env.reset(seed=seed)
    total, steps = 0.0, 0
    count, sums, squares = 0, np.zeros_like(features), np.zeros_like(features)
    ise = 0.0
    period = env.simulator.loop.control_period_s
    info: dict[str, Any] = {}
    done = False
    while not done:
        count += 1
        sums += features
        squares += features**2
        features, reward, terminated, truncated, info = env.step(policy.action(features))
        total += reward
        steps += 1
        ise += info.get("reward_terms", {}).get("tracking", 0.0) * period
        done = terminated or truncated
    return Rollout(total, steps, info["outcome"], info["verdict"]["physically_valid"], ise,
                   count, sums, squares)  # fmt: skip
