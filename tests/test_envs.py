"""The Gymnasium environments: the environment is the simulator, and it is a Gymnasium env.

* a zero residual reproduces ``bc.simulate(scenario)`` bit for bit (every array of
  the trajectory), and a policy run in the environment equals the same policy run
  as the ``policy`` controller;
* ``gymnasium.utils.env_checker.check_env`` passes on every registered id;
* a seeded random rollout (randomised scenario, random actions) repeats exactly;
* ``gymnasium.vector`` runs it (SyncVectorEnv, AsyncVectorEnv).
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import bipedctl as bc
from bipedctl.controllers.policy import Policy, feature_names
from bipedctl.envs import BipedEnv, environment_ids, make
from bipedctl.envs.verdict import plan_verdict


def _arrays(traj: bc.Trajectory) -> dict[str, np.ndarray]:
    return {f.name: getattr(traj, f.name) for f in dataclasses.fields(traj)
            if isinstance(getattr(traj, f.name), np.ndarray)}  # fmt: skip


def _episode(env: BipedEnv, act, seed: int | None = None) -> tuple[list, list, dict]:
    observation, _ = env.reset(seed=seed)
    observations, rewards = [observation], []
    while True:
        observation, reward, terminated, truncated, info = env.step(act(observation))
        observations.append(observation)
        rewards.append(reward)
        if terminated or truncated:
            return observations, rewards, info


def _assert_same_run(traj: bc.Trajectory, reference: bc.Trajectory, internals: list[str]) -> None:
    ours, theirs = _arrays(traj), _arrays(reference)
    assert set(ours) == set(theirs) and len(ours) > 20
    for name in ours:
        assert np.array_equal(ours[name], theirs[name]), name
    for name in internals:
        assert np.array_equal(traj.internals[name], reference.internals[name]), name
    assert traj.events == reference.events
    assert traj.result.outcome == reference.result.outcome


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper", "paper-physical"])
def test_a_zero_residual_is_the_scenarios_run_bit_for_bit(scenario):
    """The environment steps the simulator's stages: the same run, bit for bit.

    A simulator's own run hands its quiet samples to the compiled core whole
    (bc.hybrid.stretch); the agent needs every observation, so the environment steps
    each sample through the stages, the run ``stretches=False`` makes. The default run
    equals it to rounding (tests/test_stretch.py): here to 1e-9 of each array's largest
    entry, with the same outcome and events.
    """
    env = make(scenario)
    _, rewards, info = _episode(env, lambda o: np.zeros(5))
    reference = bc.Simulator(bc.load_scenario(scenario), stretches=False).run()
    traj = env.trajectory()
    _assert_same_run(traj, reference, list(reference.internals))
    default = bc.simulate(bc.load_scenario(scenario))
    assert default.result.outcome == reference.result.outcome
    assert [type(e) for e in default.events] == [type(e) for e in reference.events]
    got = _arrays(default)
    for name, expected in _arrays(reference).items():
        expected, value = expected.astype(float), got[name].astype(float)
        scale = max(1.0, float(np.max(np.abs(expected))))
        assert np.max(np.abs(value - expected)) <= 1e-9 * scale, name
    assert len(rewards) == len(reference)  # one step per control sample
    assert info["verdict"] == plan_verdict(bc.summarize(reference))
    assert np.array_equal(traj.internals["residual_Nm"], np.zeros((len(reference), 5)))


@pytest.mark.slow
def test_the_tracking_reward_sums_to_the_ise():
    """Σ r = w_alive · T − w_tracking · Σ‖e‖² T_c (module docstring of envs.options)."""
    env = make("paper", reward={"alive": 0.5, "tracking": 3.0, "fall": 0.0})
    _, rewards, _ = _episode(env, lambda o: np.zeros(5))
    traj = env.trajectory()
    period = env.simulator.setup.control_period_s
    error = traj.theta - traj.theta_d
    expected = period * (0.5 * len(traj) - 3.0 * (error**2).sum())
    assert sum(rewards) == pytest.approx(expected, rel=1e-12)


@pytest.mark.slow
def test_a_policy_does_in_a_run_what_it_did_in_the_environment(tmp_path):
    """The env's action and the ``policy`` controller's residual are one computation."""
    rng = np.random.default_rng(4)
    n = len(feature_names())
    scenario = bc.load_scenario("paper-physical")
    policy = Policy(rng.normal(0.0, 0.3, (5, n)), rng.normal(0.0, 0.1, n), rng.uniform(0.5, 2, n),
                    np.full(5, 4.0), law=scenario.controller.name,
                    law_params=dict(scenario.controller.params))  # fmt: skip
    path = policy.save(tmp_path / "p.json")
    env = make("paper-physical", residual_scale_Nm=4.0)
    _episode(env, policy.action)
    reference = bc.simulate(scenario, controller=bc.make_controller(f"policy:{path}"))
    traj = env.trajectory()
    assert np.abs(traj.internals["residual_Nm"]).max() > 0.5  # the policy acted
    _assert_same_run(traj, reference, list(reference.internals))


@pytest.mark.slow
def test_a_seeded_random_rollout_repeats_exactly():
    env = make("paper", randomization="paper-robustness-floor", steps=1)
    runs = []
    for _ in range(2):
        env.action_space.seed(11)
        observations, rewards, info = _episode(env, lambda o: env.action_space.sample(), seed=5)
        runs.append((np.array(observations), np.array(rewards), env.scenario))
    (o1, r1, s1), (o2, r2, s2) = runs
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and s1 == s2
    other, _ = env.reset(seed=6)
    assert env.scenario != s1  # another seed, another draw
    assert s1.plant.contact == "frictional"  # the floor sweep's draw
    assert 0.8 <= s1.plant.mass_scale <= 1.6


def test_the_draw_is_the_sweeps_table():
    env = make("paper", randomization="paper-robustness-floor")
    _, info = env.reset(seed=3)
    values = info["values"]
    assert set(values) == {"mass_inertia_scale", "payload_kg", "torso_torque_Nm", "physical_floor"}
    scenario = env.scenario
    assert scenario.plant.mass_scale == values["mass_inertia_scale"] == scenario.plant.inertia_scale
    assert scenario.events.payloads[0].mass_kg == values["payload_kg"]
    assert scenario.events.torques[0].torque_Nm == values["torso_torque_Nm"]


def test_the_spaces_say_what_the_observation_and_the_action_are():
    env = make("paper", contact_forces=True)
    observation, _ = env.reset()
    assert env.observation_space.shape == (len(feature_names()) + 4,) == observation.shape
    assert observation.dtype == np.float64 and env.action_space.dtype == np.float64
    sample = env.simulator.loop.sense()
    assert np.array_equal(observation[:5], sample.theta)
    assert np.array_equal(observation[13:18], sample.theta_d)
    assert observation[10:12].tolist() == [1.0, 0.0]  # SSP
    torque = make("paper", action="torque")
    assert torque.action_space.shape == (6,)


def test_a_torque_action_applies_the_torques_within_the_phases_rules():
    env = make("paper-physical", action="torque")
    env.reset()
    action = np.linspace(-0.9, 0.9, 6)
    for _ in range(5):
        env.step(action)
    traj = env.trajectory()
    servo = env.simulator.loop.actuation.foot_servo
    swing = servo.ankle_index("right")  # the first single support stands on the left foot
    others = [j for j in range(6) if j != swing]
    assert np.array_equal(traj.u[:, others], np.tile(150.0 * action[others], (5, 1)))
    assert not np.allclose(traj.u[:, swing], 150.0 * action[swing])  # the servo's
    assert np.array_equal(traj.T_theta, np.zeros((5, 5)))


def test_an_episode_that_falls_terminates():
    env = make("paper-physical", action="torque", reward={"fall": 7.0})
    env.reset()
    while True:
        _, reward, terminated, truncated, info = env.step(np.full(6, 0.8))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["outcome"] == "fell"
    assert reward < -6.0
    with pytest.raises(bc.BipedctlError, match="reset"):
        env.step(np.zeros(6))


@pytest.mark.slow
@pytest.mark.parametrize("env_id", sorted(environment_ids()))
def test_check_env_passes_on_every_registered_id(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_ids_are_registered_for_the_named_scenarios():
    ids = environment_ids()
    for env_id in ("bipedctl/PaperWalkPhysical-v0", "bipedctl/RabbitHzd-v0",
                   "bipedctl/TalosWalk-v0"):  # fmt: skip
        assert env_id in ids and env_id in gym.registry
    assert ids["bipedctl/PaperWalkPhysical-v0"] == "paper-walk-physical"


def test_render_returns_a_stick_figure():
    env = make("paper", render_mode="rgb_array")
    env.reset()
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.min() < 100 < frame.max()  # lines on a white background


@pytest.mark.slow
def test_sync_and_async_vector_envs_step_the_same_episodes():
    def factory():
        return make("paper", randomization="paper-robustness-floor")

    actions = np.zeros((2, 5))
    results = []
    for vector in (gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv):
        envs = vector([factory, factory])
        try:
            observations, _ = envs.reset(seed=[1, 2])
            trace = [observations]
            for _ in range(30):
                observations, rewards, *_ = envs.step(actions)
                trace.append(observations)
        finally:
            envs.close()
        results.append(np.array(trace))
    assert np.array_equal(results[0], results[1])
    assert not np.array_equal(results[0][:, 0], results[0][:, 1])  # two draws
