"""Metrics on hand-built trajectories whose answers are known in closed form."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.gait import GaitParameters
from bipedctl.hybrid.record import (
    ControllerRecord,
    GaitRecord,
    PlantRecord,
    RobotRecord,
    RunRecord,
    RunResult,
)
from bipedctl.hybrid.trajectory import Trajectory
from bipedctl.outputs import metrics
from bipedctl.robot.spec import SoleSpec

#: The record of a hand-built run: two point feet, six unlimited actuators, μ = 0.7.
RECORD = RunRecord(
    scenario="hand-built", seed=0, steps_requested=1,
    robot=RobotRecord(
        name="five_link", source="five_link", plant_robot="five_link", soles=False,
        total_mass_kg=40.0, contact_points=("left_foot", "right_foot"),
        actuator_names=tuple("abcdef"), torque_limits_Nm=(None,) * 6, joint_limits_rad={},
        paper_theta_limits_rad=None, sole=SoleSpec(),
    ),
    plant=PlantRecord(
        contact_model="ideal", holds_feet=True, friction_coefficient=0.7, settings={},
        torque_limits_applied=False, touchdown_force_N=20.0, control_rate_hz=100.0,
        plant_dt_s=0.01,
    ),
    gait=GaitRecord(rule="as_given", parameters=GaitParameters().resolved(),
                    initial_velocity="zero", reference_blend_s=0.0, double_support="timed"),
    controller=ControllerRecord(name="none", parameters={}, actuation="paper maps"),
    scenario_toml="",
)  # fmt: skip


def _with(traj: Trajectory, **robot_and_plant) -> Trajectory:
    """``traj`` with fields of its record's robot or plant replaced."""
    record = traj.record
    robot_fields = {k: v for k, v in robot_and_plant.items() if hasattr(record.robot, k)}
    plant_fields = {k: v for k, v in robot_and_plant.items() if k not in robot_fields}
    record = dataclasses.replace(
        record,
        robot=dataclasses.replace(record.robot, **robot_fields),
        plant=dataclasses.replace(record.plant, **plant_fields),
    )
    return dataclasses.replace(traj, record=record)


def _trajectory(n: int = 101, dt: float = 0.01, **overrides) -> Trajectory:
    zeros5, zeros6 = np.zeros((n, 5)), np.zeros((n, 6))
    fields = dict(
        t_s=np.arange(n) * dt, q=np.zeros((n, 7)), v=np.zeros((n, 7)),
        theta=zeros5.copy(), dtheta=zeros5.copy(), theta_d=zeros5.copy(),
        dtheta_d=zeros5.copy(), ddtheta_d=zeros5.copy(), T_theta=zeros5.copy(),
        u=zeros6.copy(), u_command=zeros6.copy(), actuator_velocity=zeros6.copy(),
        contact_forces_N=np.zeros((n, 2, 2)), contact_moments_Nm=np.zeros((n, 2)),
        contact_point_forces_N=np.zeros((n, 2, 2)),
        contact_point_status=np.zeros((n, 2), dtype=np.int8),
        in_contact=np.zeros((n, 2), dtype=bool),
        feet_position_m=np.zeros((n, 2, 2)), hip_position_m=np.zeros((n, 2)),
        hip_reference_m=np.zeros((n, 2)),
        swing_foot_reference_m=np.zeros((n, 2)), phase=np.zeros(n, dtype=np.int8),
        stance=np.zeros(n, dtype=np.int8), step=np.zeros(n, dtype=np.int32),
        actuation_status=np.zeros(n, dtype=np.int8),
        actuation_binding=np.full(n, -1, dtype=np.int16),
        record=RECORD,
        result=RunResult(outcome="walked", fall_reason=None, steps_completed=1,
                         sim_time_s=n * dt, wall_time_s=0.5, complete=True,
                         actuation_bindings=()),
    )  # fmt: skip
    fields.update(overrides)
    return Trajectory(**fields)


def test_ise_of_a_constant_error_is_c_squared_times_duration():
    traj = _trajectory()
    traj.theta[:, 2] = 0.1
    weights = metrics.sample_weights_s(traj)
    assert weights.sum() == pytest.approx(1.01, abs=1e-12)
    ise = metrics.ise(traj.error, weights)
    assert ise[2] == pytest.approx(0.01 * 1.01, rel=1e-12)
    assert ise[0] == 0.0


def test_ise_of_a_sampled_sine_matches_its_riemann_sum_closed_form():
    n, dt = 200, 0.005
    traj = _trajectory(n, dt)
    omega = 2 * np.pi  # one period over exactly n·dt = 1 s
    traj.theta[:, 0] = np.sin(omega * traj.t_s)
    # Σ sin²(ω n dt) dt over whole periods is exactly T/2.
    assert metrics.ise(traj.error, metrics.sample_weights_s(traj))[0] == pytest.approx(0.5)


def test_chattering_is_total_variation_per_second():
    traj = _trajectory()
    traj.u[:, 1] = np.where(np.arange(len(traj)) % 2 == 0, 3.0, -3.0)
    result = metrics.chattering(traj.u, 1.01)
    assert result[1] == pytest.approx(6.0 * 100 / 1.01)
    assert result[0] == 0.0


def test_contact_metrics_use_only_feet_on_the_ground():
    traj = _trajectory(n=3)
    traj.in_contact[:] = [[True, False], [True, True], [False, True]]
    traj.contact_forces_N[:, 0] = [[10.0, 100.0], [30.0, 60.0], [99.0, -500.0]]
    traj.contact_forces_N[:, 1] = [[-999.0, -999.0], [5.0, 50.0], [0.0, -80.0]]
    assert metrics.normal_forces_in_contact(traj).min() == -80.0
    np.testing.assert_allclose(np.sort(metrics.friction_ratios(traj)), [0.1, 0.1, 0.5])
    assert metrics.tensile_contact_fraction(traj) == pytest.approx(1 / 4)


def test_zmp_of_one_foot_with_ankle_torque_and_of_two_feet():
    traj = _trajectory(n=2)
    traj.in_contact[:] = [[True, False], [True, True]]
    traj.feet_position_m[:, 0, 0] = 0.1
    traj.feet_position_m[:, 1, 0] = 0.4
    traj.contact_forces_N[:, 0, 1] = [100.0, 100.0]
    traj.contact_forces_N[:, 1, 1] = [0.0, 300.0]
    traj.contact_moments_Nm[:, 0] = 5.0  # left ankle torque: ZMP 5/100 m behind the foot
    zmp = metrics.zmp(traj)
    assert zmp[0] == pytest.approx(0.05)
    assert zmp[1] == pytest.approx((0.1 * 100 + 0.4 * 300 - 5.0) / 400)
    sole = SoleSpec(heel_m=(-0.05, 0.0), toe_m=(0.15, 0.0))
    margins = metrics.zmp_margins_m(traj, sole)
    assert margins[0] == pytest.approx(0.0, abs=1e-15)  # heel at 0.05 = the ZMP, toe at 0.25
    assert margins[1] == pytest.approx(min(zmp[1] - 0.05, 0.55 - zmp[1]))


def test_summary_has_the_contract_keys():
    summary = metrics.summarize(_trajectory())
    for key in ("ise_error", "ise_torque", "ise_joint_torque", "max_abs_error", "fell",
                "steps_completed", "sim_time", "wall_time", "mean_speed", "min_normal_force",
                "max_friction_ratio", "chattering", "contact_model", "physically_valid",
                "peak_joint_torque", "saturation_fraction"):  # fmt: skip
        assert key in summary
    assert len(summary["ise_error"]) == 5 and len(summary["chattering"]) == 6


def _standing(n: int = 10, **record) -> Trajectory:
    """Both feet down, 100 N each, no friction demand: a physically valid run."""
    traj = _trajectory(n=n)
    traj.in_contact[:] = True
    traj.contact_forces_N[..., 1] = 100.0
    traj.feet_position_m[:, 1, 0] = 0.3
    traj.contact_point_status[:] = 1  # stick
    return _with(traj, **{"friction_coefficient": 0.5, "torque_limits_Nm": (10.0,) * 6,
                          "sole": SoleSpec((-0.05, 0.0), (0.15, 0.0)), **record})  # fmt: skip


def test_a_run_within_every_bound_is_physically_valid():
    summary = metrics.summarize(_standing())
    assert summary["physically_valid"] and summary["validity_reasons"] == []


def test_each_physical_bound_gives_its_reason_with_the_number():
    traj = _standing()
    traj.contact_forces_N[3, 0, 1] = -20.0  # the ground pulls the left foot
    traj.contact_forces_N[5, 1, 0] = 60.0  # 60/100 > μ = 0.5
    traj.u[7, 2] = 12.0  # over its 10 N·m limit
    traj.u_command[7, 2] = 12.0
    reasons = metrics.validity_reasons(traj)
    assert len(reasons) == 3
    assert "tension" in reasons[0] and "-20.0 N" in reasons[0] and "t = 0.030 s" in reasons[0]
    assert "friction" in reasons[1] and "0.6 > μ = 0.5" in reasons[1]
    assert "torque over limit" in reasons[2] and "c 12 > 10" in reasons[2]
    assert metrics.saturation_fraction(traj)[2] == pytest.approx(0.1)
    assert not metrics.summarize(traj)["physically_valid"]


def test_a_torque_at_its_limit_counts_whether_the_motor_or_the_layer_held_it_there():
    """The layer never asks beyond a limit, so "asked > limit" alone would read 0 %."""
    traj = _standing(torque_limits_applied=True)
    traj.u_command[2:4, 0] = traj.u[2:4, 0] = -10.0  # the layer's answer at the limit
    traj.u_command[6, 1], traj.u[6, 1] = 15.0, 10.0  # asked beyond it, clipped by the motor
    traj.u[8, 3] = traj.u_command[8, 3] = 9.9  # inside
    np.testing.assert_allclose(metrics.saturation_fraction(traj), [0.2, 0.1, 0, 0, 0, 0])
    timeline = dict(
        (what.split(" saturates")[0], what) for _, what in metrics.contact_timeline(traj)
    )
    assert "held at its 10 N·m limit by the feasibility layer" in timeline["a"]
    assert "15 N·m asked, 10 N·m given" in timeline["b"]
    assert set(timeline) == {"a", "b"}
    assert metrics.summarize(traj)["physically_valid"]  # at a limit is within it


def test_slip_is_the_foot_travel_while_a_point_slides_during_one_contact_interval():
    traj = _standing(n=10)
    traj.feet_position_m[:, 0, 0] = 0.001 * np.arange(10)  # the left foot moves 1 mm per sample
    traj.contact_point_status[2:6, 0] = 2  # slipping over four samples: 4 mm
    assert metrics.slip_distances_m(traj) == pytest.approx([0.004, 0.0])
    assert metrics.validity_reasons(traj) == []  # below the 5 mm tolerance
    traj.contact_point_status[2:8, 0] = 2  # 6 mm
    assert "slip: the left foot slid 0.6 cm" in metrics.validity_reasons(traj)[0]
    traj.in_contact[5, 0] = False  # lifted in between: two intervals of 3 and 2 mm
    assert metrics.slip_distances_m(traj) == pytest.approx([0.003, 0.0])


def test_limit_violations_measure_the_excursion_beyond_the_bounds():
    traj = _trajectory(n=3)
    traj.q[:, 4] = [0.1, -0.05, 0.2]  # a knee with limits [0, 3]: 0.05 rad hyper-extension
    traj.theta[:, 2] = [0.0, 0.12, -0.3]  # θ3 within ±0.1 but for 0.02 and 0.2 beyond
    traj = _with(
        traj,
        joint_limits_rad={"left_knee": (4, 0.0, 3.0), "left_hip": (3, -1.6, 1.1)},
        paper_theta_limits_rad=((-1, -1.4, -0.1, -1, -1.5), (1, 0.7, 0.1, 1.5, 1)),
    )
    joints = metrics.joint_limit_violation_rad(traj)
    assert joints["left_knee"] == pytest.approx(0.05) and joints["left_hip"] == 0.0
    paper = metrics.paper_limit_violation_rad(traj)
    assert paper[2] == pytest.approx(0.2) and paper[0] == 0.0


def test_an_unsensed_handover_is_not_tension_but_a_pulling_floor_is():
    """A lifting rear foot while the unsensed landing foot carries the robot: not tension.

    A negative force (a bilateral foot pulling) and a lift-off with nothing loaded stay
    tension.
    """
    from bipedctl.outputs.metrics import unsensed_handover

    traj = bc.simulate(bc.load_scenario("paper"))
    n = len(traj)
    forces = np.zeros((n, 2, 2))
    forces[:, 0, 1] = 300.0  # the left foot carries the robot ...
    forces[-1] = [[0.0, 0.0], [0.0, 290.0]]  # ... until the right one lands, unsensed
    in_contact = np.zeros((n, 2), dtype=bool)
    in_contact[:, 0] = True  # the phase: left foot down all along
    handover = dataclasses.replace(traj, contact_forces_N=forces, in_contact=in_contact)
    assert unsensed_handover(handover).sum() == 1 and unsensed_handover(handover)[-1, 0]
    assert not any("tension" in r for r in metrics.validity_reasons(handover))
    pulling = forces.copy()
    pulling[-1] = [[0.0, -5.0], [0.0, 290.0]]
    pulled = dataclasses.replace(traj, contact_forces_N=pulling, in_contact=in_contact)
    assert not unsensed_handover(pulled).any()
    assert any("tension" in r for r in metrics.validity_reasons(pulled))
    both_lifted = forces.copy()
    both_lifted[-1] = 0.0  # nothing carries the robot: a real lift-off, still flagged
    lifted = dataclasses.replace(traj, contact_forces_N=both_lifted, in_contact=in_contact)
    assert any("tension" in r for r in metrics.validity_reasons(lifted))
