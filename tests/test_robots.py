"""Bring your own biped: Bolt from example-robot-data, the leg-length gait rule, walking."""

from __future__ import annotations

import importlib.metadata
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import bipedctl as bc
from bipedctl.gait.scaling import gait_parameters_for
from bipedctl.hybrid.events import Touchdown


@pytest.fixture(scope="module")
def bolt() -> bc.Robot:
    return bc.load_robot("bolt")


@pytest.mark.slow
def test_bolt_comes_from_the_installed_package_not_from_this_repository(bolt):
    package = Path(str(importlib.metadata.distribution("example-robot-data").locate_file("")))
    assert bolt.urdf_path.is_file()
    assert package.resolve() in bolt.urdf_path.resolve().parents
    repository = Path(__file__).resolve().parents[1]
    ours = [p for p in repository.rglob("*.urdf") if not _hidden(p.relative_to(repository))]
    assert ours and not [p for p in ours if p.name == "bolt.urdf"]
    assert bolt.model.nq == bolt.model.nv == 7
    assert [bolt.model.names[j] for j in range(2, 6)] == ["FL_HFE", "FL_KFE", "FR_HFE", "FR_KFE"]
    visuals = bolt.visual_model()
    assert visuals.ngeoms == 9
    assert all(Path(g.meshPath).is_file() for g in visuals.geometryObjects)


def _hidden(path: Path) -> bool:
    """Inside a dot-folder (.venv, .git): not part of the repository's own files."""
    return any(part.startswith(".") for part in path.parts)


def _planar_to_full(full: pin.Model, planar_q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Full Bolt configuration (free flyer, HAA = 0) and the map T: v_planar → v_full."""
    x, z, pitch = planar_q[:3]
    rotation = pin.utils.rpyToMatrix(0.0, pitch, 0.0)
    q = pin.neutral(full)
    q[:3] = [x, 0.0, z]
    q[3:7] = pin.Quaternion(rotation).coeffs()
    mapping = np.zeros((full.nv, 7))
    mapping[0:3, 0] = rotation.T @ [1.0, 0.0, 0.0]  # free-flyer linear velocity is local
    mapping[0:3, 1] = rotation.T @ [0.0, 0.0, 1.0]
    mapping[4, 2] = 1.0  # pitch rate: angular velocity about local (= world) y
    for planar_index, name in zip(range(3, 7), ["FL_HFE", "FL_KFE", "FR_HFE", "FR_KFE"],
                                  strict=True):  # fmt: skip
        joint = full.joints[full.getJointId(name)]
        q[joint.idx_q] = planar_q[planar_index]
        mapping[joint.idx_v, planar_index] = 1.0
    return q, mapping


def test_planarized_bolt_has_the_dynamics_of_the_3d_bolt_with_abduction_held(bolt, rng):
    full = pin.buildModelFromUrdf(str(bolt.urdf_path), pin.JointModelFreeFlyer())
    full_data, planar_data = full.createData(), bolt.model.createData()
    for _ in range(20):
        q = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-0.5, 0.5, 1),
                            rng.uniform(-1.5, 1.5, 4)])  # fmt: skip
        q_full, mapping = _planar_to_full(full, q)
        mass_full = pin.crba(full, full_data, q_full)
        mass_planar = pin.crba(bolt.model, planar_data, q)
        np.testing.assert_allclose(mapping.T @ mass_full @ mapping, mass_planar, atol=1e-12)
        gravity_full = pin.computeGeneralizedGravity(full, full_data, q_full)
        gravity_planar = pin.computeGeneralizedGravity(bolt.model, planar_data, q)
        np.testing.assert_allclose(mapping.T @ gravity_full, gravity_planar, atol=1e-12)


def test_leg_length_rule_scales_r1_and_passes_the_feasibility_check(bolt):
    parameters = gait_parameters_for(bolt)
    leg = bolt.leg("left").thigh_length_m + bolt.leg("left").shank_length_m
    assert parameters.hip_height_m == pytest.approx(0.92 * leg)
    assert parameters.ssp_duration_s == pytest.approx(0.6 * np.sqrt(leg / 0.634))
    assert parameters.step_length_m <= 0.90 * leg + 1e-12
    report = bc.PaperGait(bolt, **{k: v for k, v in vars(parameters).items()
                                   if v is not None}).check()  # fmt: skip
    assert report.feasible


def test_a_robot_without_ankle_motors_refuses_ankle_torque_unless_opted_in():
    scenario = replace(bc.load_scenario("bolt-walk"), plant=bc.load_scenario("paper").plant)
    scenario = replace(scenario, plant=replace(scenario.plant, virtual_ankle_torque=False,
                                               mass_scale=1.0, inertia_scale=1.0))  # fmt: skip
    with pytest.raises(bc.BipedctlError, match="virtual_ankle_torque = true"):
        bc.simulate(scenario)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "rabbit-walk", "bolt-walk"])
def test_each_shipped_robot_walks_a_step(simulated, name):
    scenario = bc.load_scenario(name)
    one_step = replace(scenario, simulation=replace(scenario.simulation, steps=1))
    traj = simulated(one_step)
    assert not traj.fell, traj.result.fall_reason
    assert traj.result.steps_completed == 1
    assert len(traj.events_of(Touchdown)) == 1
    # The logged hip is the hip joint's point, which is not the torso origin on Bolt.
    robot = bc.load_robot(scenario.robot)
    data = robot.model.createData()
    for index in range(0, len(traj), 97):
        pin.forwardKinematics(robot.model, data, traj.q[index])
        hip = data.oMi[robot.leg("right").hip_joint_id].translation[[0, 2]]
        np.testing.assert_allclose(traj.hip_position_m[index], hip, atol=1e-12)


def test_torso_names_the_torso_link_of_any_robot(bolt):
    assert bolt.resolve_link("torso") == "base_link"
    with pytest.raises(bc.URDFError, match="base_link"):
        bolt.resolve_link("pelvis")
