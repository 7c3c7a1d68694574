"""The hybrid simulator: determinism, event order, localisation, swap, falls."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.controllers import Controller
from bipedctl.hybrid import locate_crossing
from bipedctl.hybrid.events import Fallen, Swap, Touchdown, Truncated
from bipedctl.hybrid.trajectory import PHASE_CODES
from bipedctl.model.coordinates import T_SWITCH
from bipedctl.plant import IdealPlant
from bipedctl.scenarios.scenario import ControllerConfig, EventsConfig, PlantConfig, SensorNoise


@pytest.fixture(scope="module")
def paper() -> bc.Scenario:
    return bc.load_scenario("paper")


@pytest.fixture(scope="module")
def two_steps(paper) -> bc.Trajectory:
    scenario = replace(paper, simulation=replace(paper.simulation, steps=2))
    return bc.simulate(scenario)


class ZeroTorque(Controller):
    """Applies nothing: the robot must fall."""

    name = "zero"

    def reset(self) -> None:
        """Nothing to reset."""

    def compute(self, observation):
        """Zero generalized torque."""
        return np.zeros(5)


@pytest.mark.slow
def test_two_runs_with_the_same_seed_are_identical(paper):
    noisy = replace(paper, events=replace(paper.events,
                                          sensor_noise=SensorNoise(1e-3, 1e-2)))  # fmt: skip
    first, second = bc.simulate(noisy), bc.simulate(noisy)
    simulator = bc.Simulator(noisy)
    third, fourth = simulator.run(), simulator.run()  # one simulator, run twice
    for name in ("t_s", "q", "v", "theta", "T_theta", "u", "contact_forces_N"):
        for other in (second, third, fourth):
            np.testing.assert_array_equal(getattr(first, name), getattr(other, name))
    other_seed = bc.simulate(replace(noisy, seed=noisy.seed + 1))
    assert not np.array_equal(first.u, other_seed.u), "the seed must drive the noise"


def test_event_order_is_ssp_impact_dsp_swap_each_step(two_steps):
    kinds = [e.kind for e in two_steps.events if e.kind in ("touchdown", "swap")]
    assert kinds == ["touchdown", "swap", "touchdown", "swap"]
    for step in (0, 1):
        phases = two_steps.phase[two_steps.step == step]
        ssp, dsp = PHASE_CODES["ssp"], PHASE_CODES["dsp"]
        first_dsp = int(np.argmax(phases == dsp))
        assert first_dsp > 0 and np.all(phases[:first_dsp] == ssp)
        assert np.all(phases[first_dsp:] == dsp)
    assert two_steps.result.steps_completed == 2 and not two_steps.fell
    # The stance foot changes at the swap, the stance code follows.
    stance_per_step = [set(two_steps.stance[two_steps.step == k].tolist()) for k in (0, 1)]
    assert stance_per_step == [{0}, {1}]


def test_touchdowns_are_localised_on_the_ground_and_impulses_logged(two_steps):
    for event in two_steps.events_of(Touchdown):
        assert abs(event.foot_height_m) < 1e-6
        assert event.timing in ("early", "on_time", "late", "fallback")
        assert set(event.impulses_Ns) == {"left", "right"}
        assert event.kinetic_energy_after_J <= event.kinetic_energy_before_J + 1e-12


def test_crossing_time_matches_free_fall_closed_form(robot):
    """With no contact, no torque and v = 0, every point falls as z0 − g t²/2 (RK4-exact)."""
    plant = IdealPlant(robot)
    coords = bc.StanceCoordinates(robot, "left")
    q0, _ = coords.to_generalized(np.array([0.1, -0.3, 0.0, -0.1, -0.4]), np.zeros(5))
    q0[1] += 0.05
    v0 = np.zeros(robot.model.nv)
    tau = np.zeros(robot.model.nv)
    z0 = plant.foot_height_m(q0, "right")
    t_exact = math.sqrt(2.0 * z0 / 9.81)
    dt = 1.5 * t_exact

    def advance(h):
        return plant.step(q0, v0, tau, h)

    h, q_hit, _ = locate_crossing(advance, lambda q, v: plant.foot_height_m(q, "right"), dt, 1e-9)
    assert abs(h - t_exact) <= 1e-6
    assert abs(h - t_exact) <= 2e-9  # the bracket tolerance, since RK4 is exact here
    assert plant.foot_height_m(q_hit, "right") <= 0.0


def test_legs_swap_with_t_switch_and_theta_is_continuous(two_steps):
    swaps = two_steps.events_of(Swap)
    assert len(swaps) == 2
    for swap in swaps:
        np.testing.assert_allclose(swap.theta_after, T_SWITCH @ swap.theta_before, atol=1e-12)
        np.testing.assert_allclose(swap.dtheta_after, T_SWITCH @ swap.dtheta_before,
                                   atol=1e-12)  # fmt: skip
    # Across the swap the logged θ moves by no more than one sample of motion.
    k = int(np.argmax(two_steps.step == 1))
    dt = two_steps.t_s[k] - two_steps.t_s[k - 1]
    jump = np.abs(two_steps.theta[k] - T_SWITCH @ two_steps.theta[k - 1])
    bound = dt * np.abs(two_steps.dtheta[k - 1 : k + 1]).max(axis=0) * 1.5 + 1e-9
    assert np.all(jump <= bound)


def test_zero_torque_falls_with_a_reason(paper):
    traj = bc.simulate(paper, controller=ZeroTorque())
    assert traj.fell
    assert traj.result.fall_reason
    assert isinstance(traj.events[-1], Fallen)
    assert traj.result.steps_completed == 0
    # The run's duration is the fall's time, inside the last logged control period.
    assert traj.result.sim_time_s == traj.events[-1].t_s
    assert 0 <= traj.result.sim_time_s - traj.t_s[-1] <= 1e-3 + 1e-12


def test_infeasible_gait_is_refused_before_simulating(paper):
    scenario = replace(paper, gait=replace(paper.gait, step_length_m=0.7))
    with pytest.raises(bc.GaitInfeasible, match="short"):
        bc.Simulator(scenario)


def test_payload_and_torque_events_happen_at_their_times(paper):
    traj = bc.simulate(replace(paper, controller=ControllerConfig(name="ctc")))
    by_kind = {e.kind: e for e in traj.events}
    assert by_kind["payload"].t_s == pytest.approx(0.5)
    assert by_kind["torque_start"].t_s == pytest.approx(0.4)
    assert by_kind["torque_end"].t_s == pytest.approx(0.5)
    assert "[+5 kg on torso]" in traj.record.robot.plant_robot


def test_trajectory_round_trips_through_npz(two_steps, tmp_path):
    path = two_steps.save(tmp_path / "traj.npz")
    loaded = bc.Trajectory.load(path)
    np.testing.assert_array_equal(loaded.q, two_steps.q)
    np.testing.assert_array_equal(loaded.internals["S"], two_steps.internals["S"])
    assert loaded.events == two_steps.events
    assert loaded.record.scenario == "paper"
    with pytest.raises(bc.BipedctlError, match="does not exist"):
        bc.Trajectory.load(tmp_path / "missing.npz")


class FootUp(Controller):
    """Computed torque toward the reference with the swing knee bent 0.2 rad more."""

    name = "foot_up"

    def __init__(self) -> None:
        """Wrap the shipped CTC."""
        self.inner = bc.make_controller("ctc")

    def reset(self) -> None:
        """Reset the wrapped law."""
        self.inner.reset()

    def compute(self, observation):
        """CTC on a reference whose swing shank is rotated back (the foot stays up)."""
        offset = np.array([0.0, 0.0, 0.0, 0.0, -0.2]) if observation.phase == "ssp" else 0.0
        shifted = replace(observation, theta_d=observation.theta_d + offset)
        return self.inner.compute(shifted)


def _nominal_one_step(paper, **simulation):
    """The paper's step on the nominal plant (no torque limits) without events, on the reference."""
    return replace(paper, plant=PlantConfig(torque_limits=False), events=EventsConfig(),
                   simulation=replace(paper.simulation, initial_velocity="reference",
                                      **simulation))  # fmt: skip


def test_late_touchdown_falls_back_to_the_timed_guard_within_tolerance(paper):
    traj = bc.simulate(_nominal_one_step(paper, touchdown_tolerance_m=0.2), controller=FootUp())
    touchdown = traj.events_of(Touchdown)[0]
    assert touchdown.timing == "fallback"
    # The DSP reference starts at the touchdown sample itself: θ_d moves by one sample there.
    k = int(np.argmax(traj.phase == PHASE_CODES["dsp"]))
    assert traj.t_s[k] == pytest.approx(touchdown.t_s)
    step = np.abs(traj.theta_d[k + 1] - traj.theta_d[k])
    assert np.all(step <= 2e-3 * np.abs(traj.dtheta_d[k : k + 2]).max(axis=0) + 1e-9)
    assert touchdown.time_in_ssp_s == pytest.approx(paper.gait.ssp_duration_s, abs=1.5e-3)
    assert 0.0 < touchdown.foot_height_m <= 0.2


def test_no_touchdown_within_the_late_limit_is_a_fall_with_its_reason(paper):
    scenario = _nominal_one_step(paper, touchdown_tolerance_m=0.0, late_touchdown_limit_s=0.05)
    traj = bc.simulate(scenario, controller=FootUp())
    assert traj.fell and "no touchdown" in traj.result.fall_reason


def test_a_run_that_reaches_its_time_limit_is_truncated_not_fallen(paper):
    scenario = replace(paper, simulation=replace(paper.simulation, steps=3, max_time_s=0.9))
    traj = bc.simulate(scenario)
    assert traj.outcome == "truncated" and not traj.fell and traj.result.fall_reason is None
    assert traj.result.steps_completed == 1  # one step takes 0.7 s
    assert isinstance(traj.events[-1], Truncated) and "0.900 s" in traj.events[-1].reason
    assert bc.summarize(traj)["outcome"] == "truncated"


def test_the_simulator_runs_the_phase_table(paper, monkeypatch):
    """Without its DSP→SSP edge in TRANSITIONS the legs never swap: the table is what runs."""
    from bipedctl.hybrid import phase_table as phase

    kept = tuple(t for t in phase.TRANSITIONS if t.guard != "dsp_time_remaining_s")
    monkeypatch.setattr(phase, "TRANSITIONS", kept)
    scenario = replace(paper, simulation=replace(paper.simulation, max_time_s=1.0))
    traj = bc.simulate(scenario)
    assert traj.events_of(Swap) == []
    assert traj.events_of(Touchdown) and traj.outcome == "truncated"
    assert traj.phase[-1] == PHASE_CODES["dsp"]


def test_every_frictional_contact_force_is_in_its_cone(paper):
    """The paper's step on a real floor: whatever happens, λ_n ≥ 0 and |λ_t| ≤ μ λ_n."""
    traj = bc.simulate(paper.on_plant("frictional"))
    forces = traj.contact_point_forces_N.reshape(-1, 2)
    mu = traj.record.plant.friction_coefficient
    assert forces[:, 1].min() >= -1e-6
    assert np.all(np.abs(forces[:, 0]) <= mu * forces[:, 1] + 1e-6)
    assert traj.record.plant.contact_model == "frictional" and traj.record.robot.soles
    loaded = traj.contact_point_status > 0
    np.testing.assert_array_equal(loaded, forces[:, 1].reshape(loaded.shape) > 1e-8)
