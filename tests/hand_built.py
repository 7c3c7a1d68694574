"""Hand-built trajectories whose metrics are known in closed form (shared by the tests)."""

from __future__ import annotations

import dataclasses

import numpy as np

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
from bipedctl.robot.spec import SoleSpec

#: The record of a hand-built run: two point feet, six unlimited actuators, μ = 0.7.
RECORD = RunRecord(
    scenario="hand-built", seed=0, steps_requested=1,
    robot=RobotRecord(
        name="five_link", source="five_link", plant_robot="five_link", soles=False,
        total_mass_kg=40.0, contact_points=("left_foot", "right_foot"),
        actuator_names=("left_hip", "left_knee", "right_hip", "right_knee", "left_ankle",
                        "right_ankle"), torque_limits_Nm=(None,) * 6, joint_limits_rad={},
        paper_theta_limits_rad=None, sole=SoleSpec(),
    ),
    plant=PlantRecord(
        contact_model="ideal", holds_feet=True, friction_coefficient=0.7, settings={},
        torque_limits_applied=False, touchdown_force_N=20.0, sensing_time_s=0.03,
        control_rate_hz=100.0,
        plant_dt_s=0.01,
    ),
    gait=GaitRecord(rule="as_given", parameters=GaitParameters().resolved(),
                    initial_velocity="zero", reference_blend_s=0.0, double_support="timed"),
    controller=ControllerRecord(name="none", parameters={}, actuation="paper maps"),
    scenario_toml="",
)  # fmt: skip


def with_record(traj: Trajectory, **robot_and_plant) -> Trajectory:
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


def trajectory(n: int = 101, dt: float = 0.01, **overrides) -> Trajectory:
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
