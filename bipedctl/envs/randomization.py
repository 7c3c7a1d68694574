"""The scenario an episode runs: the base, or a draw of a sweep's parameter table.

An environment with ``randomization`` draws, at every reset, one value of each of
the sweep's ``[[parameters]]`` from the environment's generator (seeded by
``reset(seed=...)``), applies them to its scenario as a sweep applies a draw
(:func:`~bipedctl.sweeps.sweep_spec.apply_values`: dotted keys, the
``physical_floor`` pseudo-key) and gives the sensor noise a seed of the same
generator. The draw is reproducible: one seed, one scenario.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from bipedctl.scenarios import Scenario
from bipedctl.sweeps.sweep_spec import SweepSpec, apply_values, draw_values, load_sweep


class Randomization:
    """A sweep's parameter table drawn on a base scenario.

    Args:
        sweep: A shipped sweep's name or a sweep TOML path (its base, controllers and
            samples are not used: only its parameters).
        base: The scenario the draws perturb.

    Raises:
        SweepError: The sweep does not load, or a key it sets is not one of ``base``'s.
    """

    def __init__(self, sweep: str, base: Scenario) -> None:
        """Load the sweep and check its extreme values on ``base``."""
        self.spec: SweepSpec = load_sweep(sweep)
        self.base = base
        for parameter in self.spec.parameters:  # the sweep checked them on its own base
            for value in _bounds(parameter):
                apply_values(base, {parameter.name: value}, self.spec, f"randomization '{sweep}'")

    def draw(self, rng: np.random.Generator) -> tuple[Scenario, dict[str, Any]]:
        """(the scenario, the drawn values) of one draw from ``rng``."""
        values = draw_values(self.spec, rng)
        scenario = apply_values(self.base, values, self.spec, f"randomization {values}")
        return replace(scenario, seed=int(rng.integers(2**31))), values


def _bounds(parameter: Any) -> list[Any]:
    """The values bounding a parameter's distribution (the ones checked on the base)."""
    if parameter.kind == "uniform":
        return [parameter.low, parameter.high]
    if parameter.kind == "normal":
        return [parameter.mean]
    return list(parameter.values)
