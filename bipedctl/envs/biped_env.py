r"""A Gymnasium environment over the closed loop: an episode is a run of the scenario.

The environment holds a :class:`~bipedctl.hybrid.simulator.Simulator` and steps its
:class:`~bipedctl.hybrid.closed_loop.ClosedLoop` in the loop's two halves: ``reset``
begins the run and :meth:`~bipedctl.hybrid.closed_loop.ClosedLoop.sense`\ s the first
observation; ``step(action)`` gives the action to the law (a residual on Tθ) or to
the actuation (joint torques), :meth:`~bipedctl.hybrid.closed_loop.ClosedLoop.act`\ s
one control period and senses the next observation. Nothing is copied: with a zero
residual an episode's trajectory is ``bc.simulate(scenario)``'s, bit for bit.

* Observation: float64, :func:`~bipedctl.controllers.policy.feature_names` (θ, θ̇,
  the phase one-hot, the time in the phase, θ_d, θ̇_d), then the foot force
  sensors' (left, right) × (x, z) [N] with ``contact_forces``.
* Action: float64 in [−1, 1], 5 (residual) or one per actuator (torque).
* Reward: :mod:`bipedctl.envs.options`. ``terminated``: the robot fell, or the law
  failed (it raised, or its Tθ with the residual needs a motor the robot lacks: an
  ankle torque without ankle motors); ``truncated``: the run reached its end (walked
  its steps, or its time limit).
* ``info``: time, phase, stance, step, the step's contact margins and reward terms;
  at the end the outcome and the run's verdict
  (:func:`~bipedctl.envs.verdict.plan_verdict`); at reset the drawn values.

Matplotlib (``render_mode = "rgb_array"``) and the Meshcat page (``"html"``) are
imported on first use, when the environment renders.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from bipedctl.controllers import Controller, Observation
from bipedctl.controllers.policy import PhaseClock, ResidualLaw, feature_names, policy_features
from bipedctl.envs.options import EnvOptions, RewardWeights
from bipedctl.envs.randomization import Randomization
from bipedctl.envs.torque_action import DirectTorques, ZeroLaw
from bipedctl.envs.verdict import contact_margins, is_valid, plan_verdict
from bipedctl.errors import BipedctlError, ConfigurationError
from bipedctl.hybrid import Outcome, Simulator, Trajectory
from bipedctl.hybrid.stages import CommandError
from bipedctl.outputs.metrics import summarize
from bipedctl.scenarios import Scenario, load_scenario
from bipedctl.scenarios.scenario import ActuationConfig

#: Names of the contact-force features (``contact_forces = True``).
CONTACT_FEATURES = ("force_left_x", "force_left_z", "force_right_x", "force_right_z")

#: Outcomes that terminate an episode (the others truncate it).
TERMINAL_OUTCOMES = (Outcome.FELL, Outcome.CONTROLLER_FAILED)


class BipedEnv(gym.Env[np.ndarray, np.ndarray]):
    """A scenario as a Gymnasium environment (module docstring; docs/learning.md).

    Args:
        scenario: A shipped scenario's name or a scenario TOML path.
        render_mode: None, "rgb_array" (a stick figure of the plant, H × W × 3 uint8)
            or "html" (writes the episode so far as a Meshcat page, ``render_path``).
        render_path: Where "html" writes (default ``episode.html``).
        **options: The fields of :class:`~bipedctl.envs.options.EnvOptions`
            (``reward`` as a RewardWeights or a dict of its fields).

    Attributes:
        options: The options.
        simulator: The simulator of the current episode's scenario.
        scenario: That scenario.
        residual_scale_Nm: The residual at action 1 [N·m] (residual action).

    Raises:
        ConfigurationError, ScenarioError, SweepError: Options, scenario or
            randomization that cannot run.
    """

    metadata = {"render_modes": ["rgb_array", "html"], "render_fps": 30}

    def __init__(
        self,
        scenario: str = "paper-walk-physical",
        *,
        render_mode: str | None = None,
        render_path: str | Path = "episode.html",
        **options: Any,
    ) -> None:
        """Load the scenario, build the simulator and the spaces."""
        reward = options.pop("reward", RewardWeights())
        if isinstance(reward, dict):
            reward = RewardWeights(**reward)
        self.options = EnvOptions(scenario=str(scenario), reward=reward, **options)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigurationError(
                f"render_mode = {render_mode!r}", "use None, 'rgb_array' or 'html'"
            )
        self.render_mode = render_mode
        self.render_path = Path(render_path)
        self.base = self._base_scenario()
        self.randomization = (
            None
            if self.options.randomization is None
            else Randomization(self.options.randomization, self.base)
        )
        self._build(self.base)
        setup = self.simulator.setup
        limits = setup.torque_limits_Nm
        positive = limits[limits > 0.0]
        if self.options.action == "torque":
            if not np.isfinite(limits).all():
                raise ConfigurationError(
                    f"scenario '{self.base.name}': the robot's torque limits"
                    f" {limits.tolist()} are not all finite: a torque action is scaled to them",
                    "give the robot's spec finite torque limits, or use action = 'residual'",
                )
            self.torque_scale_Nm = limits.copy()
            size = len(limits)
        else:
            scale = self.options.residual_scale_Nm
            self.residual_scale_Nm = np.full(
                5, 0.1 * float(positive.min()) if scale is None else scale
            )
            size = 5
        self.feature_names = feature_names() + (
            CONTACT_FEATURES if self.options.contact_forces else ()
        )
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, (len(self.feature_names),), np.float64
        )
        self.action_size = size
        self.action_space = gym.spaces.Box(-1.0, 1.0, (size,), np.float64)
        self._clock = PhaseClock()
        self._sensed: Observation | None = None
        self._wall_start_s = 0.0
        self._figure: Any = None

    # -- construction ---------------------------------------------------------------------

    def _base_scenario(self) -> Scenario:
        """The scenario with the options' steps and feasibility applied."""
        scenario = load_scenario(self.options.scenario)
        if self.options.steps is not None:
            simulation = replace(scenario.simulation, steps=self.options.steps)
            scenario = replace(scenario, simulation=simulation)
        if self.options.feasibility is not None:
            actuation: ActuationConfig = replace(
                scenario.actuation, feasibility=self.options.feasibility
            )
            scenario = replace(scenario, actuation=actuation)
        return scenario

    def law(self, scenario: Scenario) -> tuple[str, dict[str, Any]]:
        """The residual's law: (name, parameters), the options' or the scenario's."""
        if self.options.law is not None:
            return self.options.law, {}
        return scenario.controller.name, dict(scenario.controller.params)

    def _build(self, scenario: Scenario) -> None:
        """The simulator of ``scenario`` with the action's law or actuation stage."""
        controller: Controller
        if self.options.action == "residual":
            name, params = self.law(scenario)
            controller = ResidualLaw(law=name, law_params=params)
        else:
            controller = ZeroLaw()
        simulator = Simulator(scenario, controller=controller)
        if self.options.action == "torque":
            loop = simulator.loop
            loop.actuation = DirectTorques(loop.actuation, simulator.setup.nominal)
        self.simulator = simulator
        self.scenario = scenario

    # -- the episode ----------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Begin a run: the scenario's, or a new draw of the randomization; the first observation.

        Args:
            seed: Seeds the environment's generator (the draws), as Gymnasium's.
            options: Unused (Gymnasium's signature).
        """
        super().reset(seed=seed)
        values: dict[str, Any] = {}
        if self.randomization is not None:
            scenario, values = self.randomization.draw(self.np_random)
            self._build(scenario)
        loop = self.simulator.loop
        loop.begin()
        self._clock.reset()
        self._wall_start_s = time.perf_counter()
        observation = loop.sense()
        if observation is None:
            raise ConfigurationError(
                f"scenario '{self.scenario.name}' ends before its first sample",
                "give it a time limit and steps to walk",
            )
        self._sensed = observation
        return self._features(observation), {"values": values, "scenario": self.scenario.name}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control period under ``action`` (clipped to [−1, 1]).

        Raises:
            ConfigurationError: No episode running (reset first, or after its end), or an
                action of the wrong shape or not finite.
        """
        if self._sensed is None:
            raise ConfigurationError(
                "step() without a running episode", "call reset() (again, after an episode ends)"
            )
        a = np.asarray(action, dtype=np.float64)
        shape = (self.action_size,)
        if a.shape != shape or not np.isfinite(a).all():
            raise ConfigurationError(
                f"action of shape {a.shape} (or not finite), not {shape}",
                f"give {self.action_size} finite numbers in [-1, 1]",
            )
        a = np.clip(a, -1.0, 1.0)
        loop = self.simulator.loop
        if self.options.action == "residual":
            law = self.simulator.controller
            assert isinstance(law, ResidualLaw)
            law.residual_Nm = self.residual_scale_Nm * a
        else:
            assert isinstance(loop.actuation, DirectTorques)
            loop.actuation.u_Nm = self.torque_scale_Nm * a
        weights = self.options.reward
        sensed = self._sensed
        info: dict[str, Any] = {
            "t_s": sensed.t_s,
            "phase": sensed.phase.value,
            "stance": sensed.stance,
            "step": loop.machine.step_index,
        }
        try:
            sample = loop.act()
        except BipedctlError as exc:  # the law failed, or its Tθ asks a motor the robot lacks
            failed = exc if isinstance(exc, CommandError) else CommandError(
                f"refused: {exc.problem}", exc, exc.fix
            )  # fmt: skip
            failure = self.simulator.controller_failed(failed, self._wall_time_s())
            info["error"] = failure.problem
            reward = 0.0
        else:
            terms = self._reward_terms(sample)
            reward = loop.control_period_s * (
                weights.alive - weights.tracking * terms["tracking"]
                - weights.torque * terms["torque"] - weights.energy * terms["power"]
            ) + weights.progress * terms["progress"]  # fmt: skip
            info["reward_terms"] = terms
            info["contact"] = contact_margins(
                loop.plant.contact_report(), self.scenario.plant.friction_coefficient
            )
        observation = None if "error" in info else loop.sense()
        if observation is not None:
            self._sensed = observation
            return self._features(observation), float(reward), False, False, info
        self._sensed = None
        machine = loop.machine
        outcome = Outcome(machine.outcome)
        summary = summarize(self.trajectory())
        valid = is_valid(summary)
        reward -= weights.fall * (outcome is Outcome.FELL) + weights.invalid * (not valid)
        info.update(outcome=outcome.value, fall_reason=machine.fall_reason,
                    steps_completed=machine.step_index, verdict=plan_verdict(summary))  # fmt: skip
        final = self._features(loop.observe_now())
        terminated = outcome in TERMINAL_OUTCOMES
        return final, float(reward), terminated, not terminated, info

    def _reward_terms(self, sample: Any) -> dict[str, float]:
        """The per-period terms of the reward (module docstring of :mod:`bipedctl.envs.options`)."""
        loop = self.simulator.loop
        error = sample.observation.error
        limits = self.simulator.setup.torque_limits_Nm
        driven = limits > 0.0
        relative = sample.u[driven] / limits[driven]
        actuator_velocity = sample.v.dot(loop.selection)
        return {
            "tracking": float(error.dot(error)),
            "torque": float(relative.dot(relative)),
            "power": float(np.abs(sample.u * actuator_velocity).sum()),
            "progress": float(loop.state[0][0] - sample.q[0]),
        }

    def _features(self, observation: Observation) -> np.ndarray:
        """The observation vector of ``observation`` (module docstring)."""
        features = policy_features(observation, self._clock.time_in_phase_s(observation))
        if self.options.contact_forces:
            forces = self.simulator.loop.sensors.foot_forces_N.ravel()
            features = np.concatenate([features, forces])
        return features

    def _wall_time_s(self) -> float:
        return time.perf_counter() - self._wall_start_s

    def trajectory(self) -> Trajectory:
        """The episode so far as a :class:`~bipedctl.hybrid.trajectory.Trajectory`."""
        return self.simulator.trajectory(self._wall_time_s())

    # -- rendering ------------------------------------------------------------------------

    def render(self) -> Any:
        """A stick figure of the plant now ("rgb_array"), or the episode's Meshcat page ("html").

        Returns:
            An H × W × 3 uint8 array, the path written, or None without a render mode.
        """
        if self.render_mode == "rgb_array":
            return self._frame()
        if self.render_mode == "html":
            from bipedctl.hybrid.trajectory import run_robot
            from bipedctl.visualization import write_html

            traj = self.trajectory()
            return write_html(run_robot(traj), traj, self.render_path)
        return None

    def _frame(self) -> np.ndarray:
        """The plant's stick figure at the current state, as RGB pixels."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from bipedctl.outputs.plots import skeleton_points

        if self._figure is None:
            self._figure = Figure(figsize=(4.0, 3.0), dpi=80)
            FigureCanvasAgg(self._figure)
            self._figure.add_subplot(1, 1, 1)
        figure = self._figure
        ax = figure.axes[0]
        ax.clear()
        q = self.simulator.loop.state[0]
        points = skeleton_points(self.simulator.loop.plant.robot, q)
        for side, style in (("left", "-"), ("right", ":")):
            chain = np.array([points["hip"], points[f"{side}_knee"], points[f"{side}_foot"]])
            ax.plot(chain[:, 0], chain[:, 1], style, color="C0", lw=2.0)
        torso = np.array([points["hip"], points["torso"]])
        ax.plot(torso[:, 0], torso[:, 1], "-", color="C1", lw=3.0)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlim(q[0] - 1.0, q[0] + 1.0)
        ax.set_ylim(-0.1, 1.4)
        ax.set_aspect("equal")
        ax.set_title(f"t = {self.simulator.loop.t_s:.3f} s")
        canvas = figure.canvas
        assert isinstance(canvas, FigureCanvasAgg)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    def close(self) -> None:
        """Drop the figure."""
        self._figure = None
