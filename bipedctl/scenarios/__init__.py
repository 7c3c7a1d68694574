"""Scenarios: one experiment as strict TOML (:mod:`~bipedctl.scenarios.scenario`); the shipped ones.

The shipped scenarios are the ``*.toml`` files of this package
(:func:`shipped_scenarios`); ``bc.load_scenario(name_or_path)`` loads one.
"""

from bipedctl.scenarios.scenario import (
    Scenario,
    ScenarioError,
    check_scenario,
    load_scenario,
    scenario_toml,
    shipped_scenarios,
)

__all__ = [
    "Scenario",
    "ScenarioError",
    "check_scenario",
    "load_scenario",
    "scenario_toml",
    "shipped_scenarios",
]
