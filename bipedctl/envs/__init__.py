"""Gymnasium environments over the closed loop (extra ``bipedctl[gym]``; docs/learning.md).

Importing this package registers one id per shipped scenario,
``bipedctl/<ScenarioName>-v0`` (``bipedctl/PaperWalkPhysical-v0``,
``bipedctl/RabbitHzd-v0``, ``bipedctl/TalosWalk-v0`` ...), for ``gymnasium.make``;
:func:`make` builds one from any scenario name or file. ``import bipedctl`` does
not import this package (nor Gymnasium).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from bipedctl.envs.biped_env import BipedEnv
from bipedctl.envs.options import EnvOptions, RewardWeights
from bipedctl.scenarios.scenario import shipped_scenarios

__all__ = ["BipedEnv", "EnvOptions", "RewardWeights", "environment_ids", "make"]

#: The namespace of the registered ids.
NAMESPACE = "bipedctl"


def environment_id(scenario: str) -> str:
    """The registered id of a shipped scenario.

    ``paper-walk-physical`` → ``bipedctl/PaperWalkPhysical-v0``.
    """
    words = scenario.replace("_", "-").split("-")
    return f"{NAMESPACE}/{''.join(word.capitalize() for word in words)}-v0"


def environment_ids() -> dict[str, str]:
    """``{id: scenario}`` of the registered environments."""
    return {environment_id(name): name for name in shipped_scenarios()}


def make(scenario: str = "paper-walk-physical", **options: Any) -> BipedEnv:
    """The environment of a scenario (shipped name or TOML path) with ``options``.

    ``options`` are :class:`BipedEnv`'s (the fields of :class:`EnvOptions`,
    ``render_mode``, ``render_path``). Unlike ``gymnasium.make`` it returns the
    environment itself, without Gymnasium's checking wrappers.
    """
    return BipedEnv(scenario, **options)


for _id, _scenario in environment_ids().items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point="bipedctl.envs.biped_env:BipedEnv",
                     kwargs={"scenario": _scenario})  # fmt: skip
