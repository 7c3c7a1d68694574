r"""The options of a :class:`~bipedctl.envs.BipedEnv`: what it runs, what it acts on, its reward.

Frozen dataclasses, as a scenario's tables: a policy file records them
(:meth:`EnvOptions.to_mapping`) and an environment is rebuilt from them
(:meth:`EnvOptions.from_mapping`, unknown keys refused).

The reward of one control period T_c (docs/learning.md):

    r = T_c (w_alive − w_tracking ‖θ − θ_d‖² − w_torque Σ (u_j/ū_j)² − w_energy Σ |u_j φ̇_j|)
        + w_progress Δx − w_fall [fell] − w_invalid [the run ended not physically valid]

so that over an episode the tracking term sums to −w_tracking · ISE (the sweeps'
``ise_total``, rad²·s) and the alive term to w_alive × the time survived [s].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from bipedctl.config import from_mapping, to_mapping
from bipedctl.errors import ConfigurationError


@dataclass(frozen=True)
class RewardWeights:
    """The weights of the reward's terms (module docstring).

    Attributes:
        alive: Per second the robot is up [1/s].
        tracking: Per rad²·s of tracking error (ISE) [1/(rad²·s)].
        torque: Per second of Σ (u_j/ū_j)², torques relative to the limits [1/s].
        energy: Per joule of Σ |u_j φ̇_j| T_c, the motors' absolute work [1/J].
        progress: Per metre the base moves forward (+x) [1/m].
        fall: Once, when the robot falls.
        invalid: Once, at the end of a run that is not physically valid (the
            summary's verdict, :func:`~bipedctl.envs.verdict.plan_verdict`).
    """

    alive: float = 1.0
    tracking: float = 100.0
    torque: float = 0.0
    energy: float = 0.0
    progress: float = 0.0
    fall: float = 10.0
    invalid: float = 0.0


@dataclass(frozen=True)
class EnvOptions:
    """What an environment runs and how the agent acts on it.

    Attributes:
        scenario: A shipped scenario's name or a scenario TOML path.
        action: "residual": the action, in [−1, 1]⁵, times ``residual_scale_Nm`` is
            added to the law's Tθ (then the scenario's actuation: the feasibility
            layer or the paper's maps, and the motors' limits); "torque": the
            action, in [−1, 1]^actuators, times the robot's torque limits is the
            joint torques (docs/learning.md says what still applies).
        law: The law of a residual action (a controller name or ``module:Class``);
            None: the scenario's, with its parameters.
        residual_scale_Nm: The residual at action 1 [N·m]; None: 10 % of the
            robot's smallest non-zero torque limit.
        feasibility: Route the law's Tθ through the feasibility layer (True), the
            paper's maps (False), or as the scenario says (None).
        contact_forces: Add the foot force sensors' readings (left, right) × (x, z)
            [N] to the observation (a policy trained with them cannot run as a
            controller, which has no foot forces).
        randomization: A sweep (shipped name or TOML path) whose ``[[parameters]]``
            each reset draws (a grid parameter as a choice among its values);
            None: every episode is the scenario's run.
        steps: Steps to walk instead of the scenario's ``simulation.steps``.
        reward: The reward's weights.
    """

    scenario: str = "paper-walk-physical"
    action: Literal["residual", "torque"] = "residual"
    law: str | None = None
    residual_scale_Nm: float | None = None
    feasibility: bool | None = None
    contact_forces: bool = False
    randomization: str | None = None
    steps: int | None = None
    reward: RewardWeights = field(default_factory=RewardWeights)

    def __post_init__(self) -> None:
        """Refuse values no environment can use.

        Raises:
            ConfigurationError: An unknown action, a scale or a step count ≤ 0.
        """
        if self.action not in ("residual", "torque"):
            raise ConfigurationError(
                f"action = {self.action!r}", "use 'residual' (on a law) or 'torque' (joints)"
            )
        if self.residual_scale_Nm is not None and not self.residual_scale_Nm > 0.0:
            raise ConfigurationError(
                f"residual_scale_Nm = {self.residual_scale_Nm}", "give a scale > 0 [N·m]"
            )
        if self.steps is not None and self.steps < 1:
            raise ConfigurationError(f"steps = {self.steps}", "walk at least 1 step")

    def to_mapping(self) -> dict[str, Any]:
        """The options as plain values (what a policy file records; None entries left out)."""
        return to_mapping(self)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], source: str = "env options") -> EnvOptions:
        """The options of :meth:`to_mapping`'s table (unknown keys refused).

        Raises:
            ConfigurationError: An unknown key or a value of the wrong type.
        """
        return from_mapping(cls, data, "", ConfigurationError, source)
