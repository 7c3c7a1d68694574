"""Metrics on hand-built trajectories whose answers are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from hand_built import trajectory, with_record

from bipedctl.outputs import metrics
from bipedctl.robot.spec import SoleSpec


def test_ise_of_a_constant_error_is_c_squared_times_duration():
    traj = trajectory()
    traj.theta[:, 2] = 0.1
    weights = metrics.sample_weights_s(traj)
    assert weights.sum() == pytest.approx(1.01, abs=1e-12)
    ise = metrics.ise(traj.error, weights)
    assert ise[2] == pytest.approx(0.01 * 1.01, rel=1e-12)
    assert ise[0] == 0.0


def test_ise_of_a_sampled_sine_matches_its_riemann_sum_closed_form():
    n, dt = 200, 0.005
    traj = trajectory(n, dt)
    omega = 2 * np.pi  # one period over exactly n·dt = 1 s
    traj.theta[:, 0] = np.sin(omega * traj.t_s)
    # Σ sin²(ω n dt) dt over whole periods is exactly T/2.
    assert metrics.ise(traj.error, metrics.sample_weights_s(traj))[0] == pytest.approx(0.5)


def test_chattering_is_total_variation_per_second():
    traj = trajectory()
    traj.u[:, 1] = np.where(np.arange(len(traj)) % 2 == 0, 3.0, -3.0)
    result = metrics.chattering(traj.u, 1.01)
    assert result[1] == pytest.approx(6.0 * 100 / 1.01)
    assert result[0] == 0.0


def test_zmp_of_one_foot_with_ankle_torque_and_of_two_feet():
    traj = trajectory(n=2)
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
    summary = metrics.summarize(trajectory())
    for key in ("ise_error", "ise_torque", "ise_joint_torque", "max_abs_error", "fell",
                "steps_completed", "sim_time", "wall_time", "mean_speed", "min_normal_force",
                "max_friction_ratio", "chattering", "contact_model", "physically_valid",
                "peak_joint_torque", "saturation_fraction"):  # fmt: skip
        assert key in summary
    assert len(summary["ise_error"]) == 5 and len(summary["chattering"]) == 6


def test_limit_violations_measure_the_excursion_beyond_the_bounds():
    traj = trajectory(n=3)
    traj.q[:, 4] = [0.1, -0.05, 0.2]  # a knee with limits [0, 3]: 0.05 rad hyper-extension
    traj.theta[:, 2] = [0.0, 0.12, -0.3]  # θ3 within ±0.1 but for 0.02 and 0.2 beyond
    traj = with_record(
        traj,
        joint_limits_rad={"left_knee": (4, 0.0, 3.0), "left_hip": (3, -1.6, 1.1)},
        paper_theta_limits_rad=((-1, -1.4, -0.1, -1, -1.5), (1, 0.7, 0.1, 1.5, 1)),
    )
    joints = metrics.joint_limit_violation_rad(traj)
    assert joints["left_knee"] == pytest.approx(0.05) and joints["left_hip"] == 0.0
    paper = metrics.paper_limit_violation_rad(traj)
    assert paper[2] == pytest.approx(0.2) and paper[0] == 0.0
