"""Robot loading: the shipped seed robot, its parameters, copies and every error path."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import bipedctl as bc
from bipedctl.model.robot import shipped_robots_dir

SEED_URDF = shipped_robots_dir() / "five_link_biped.urdf"
SEED_SPEC = shipped_robots_dir() / "five_link_biped.toml"


def _copy_seed(tmp_path: Path, urdf_edit=None, spec_edit=None) -> Path:
    urdf = SEED_URDF.read_text()
    spec = SEED_SPEC.read_text()
    if urdf_edit:
        urdf = urdf_edit(urdf)
    if spec_edit:
        spec = spec_edit(spec)
    (tmp_path / "five_link_biped.urdf").write_text(urdf)
    (tmp_path / "five_link_biped.toml").write_text(spec)
    return tmp_path / "five_link_biped.toml"


def _knee_axis_along_x(urdf: str) -> str:
    start = urdf.index('<joint name="left_knee"')
    end = urdf.index("</joint>", start)
    return urdf[:start] + urdf[start:end].replace('xyz="0 1 0"', 'xyz="1 0 0"') + urdf[end:]


def _zero_thigh_mass(urdf: str) -> str:
    return urdf.replace('<mass value="5.28"/>', '<mass value="0.0"/>', 1)


def _no_shank_inertial(urdf: str) -> str:
    start = urdf.index('<link name="right_shank">')
    inertial_start = urdf.index("<inertial>", start)
    inertial_end = urdf.index("</inertial>", start) + len("</inertial>")
    return urdf[:inertial_start] + urdf[inertial_end:]


def test_shipped_robot_loads_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    robot = bc.load_robot("five_link")
    assert robot.model.nq == robot.model.nv == 7
    assert "five_link" in bc.shipped_robot_specs()


def test_seed_robot_is_table_1_under_the_errata_reading(robot):
    masses = {"torso": 14.79, "thigh": 5.28, "shank": 2.23}
    coms = {"torso": 0.282, "thigh": -0.066, "shank": -0.143}
    for side in ("left", "right"):
        leg = robot.leg(side)
        assert leg.thigh_length_m == pytest.approx(0.302, abs=1e-15)
        assert leg.shank_length_m == pytest.approx(0.332, abs=1e-15)
        for link, joint in (("thigh", leg.hip_joint_id), ("shank", leg.knee_joint_id)):
            inertia = robot.model.inertias[joint]
            assert inertia.mass == masses[link]
            np.testing.assert_allclose(inertia.lever, [0, 0, coms[link]], atol=1e-15)
            assert inertia.inertia[1, 1] == 0.033
    torso = robot.model.inertias[1]
    assert torso.mass == masses["torso"]
    np.testing.assert_allclose(torso.lever, [0, 0, coms["torso"]], atol=1e-15)
    assert robot.total_mass_kg == pytest.approx(14.79 + 2 * (5.28 + 2.23), abs=1e-12)


def test_urdf_path_with_spec_beside_it_loads(tmp_path):
    spec = _copy_seed(tmp_path)
    robot = bc.load_robot(spec.with_suffix(".urdf"))
    assert robot.total_mass_kg == pytest.approx(bc.load_robot("five_link").total_mass_kg)


def test_perturbed_scales_masses_and_inertias_but_keeps_coms(robot):
    plant = robot.perturbed(mass_scale=1.2, inertia_scale=1.5)
    for j in range(1, robot.model.njoints):
        old, new = robot.model.inertias[j], plant.model.inertias[j]
        assert new.mass == pytest.approx(1.2 * old.mass, rel=1e-15)
        np.testing.assert_allclose(new.lever, old.lever, atol=1e-15)
        np.testing.assert_allclose(new.inertia, 1.5 * old.inertia, atol=1e-15)
    assert robot.model.inertias[1].mass == 14.79, "the original robot must be untouched"


def test_payload_at_com_adds_mass_only_and_offset_moves_the_com(robot):
    loaded = robot.with_payload(link="torso", mass=5.0)
    torso, new = robot.model.inertias[1], loaded.model.inertias[1]
    assert new.mass == pytest.approx(torso.mass + 5.0, abs=1e-12)
    np.testing.assert_allclose(new.lever, torso.lever, atol=1e-14)
    np.testing.assert_allclose(new.inertia, torso.inertia, atol=1e-14)
    shifted = robot.with_payload(link="left_shank", mass=1.0, offset=(0.1, 0.0, 0.0))
    shank_joint = robot.leg("left").knee_joint_id
    expected_com = (2.23 * np.array([0, 0, -0.143]) + 1.0 * np.array([0.1, 0, -0.143])) / 3.23
    np.testing.assert_allclose(shifted.model.inertias[shank_joint].lever, expected_com, atol=1e-14)


def test_plant_and_controller_never_share_a_model(robot):
    plant = robot.perturbed(1.2, 1.2)
    assert plant.model is not robot.model
    data = pin.Data(plant.model)
    assert data is not None


@pytest.mark.parametrize(
    ("urdf_edit", "spec_edit", "error", "names"),
    [
        (None, lambda s: s.replace('foot_frame = "left_foot"', 'foot_frame = "left_toe"'),
         bc.URDFError, "left_toe"),
        (_knee_axis_along_x, None, bc.URDFError, "left_knee"),
        (_zero_thigh_mass, None, bc.URDFError, "left_thigh"),
        (_no_shank_inertial, None, bc.URDFError, "right_shank"),
        (lambda u: u.replace("</robot>", ""), None, bc.URDFError, "cannot parse"),
        (lambda u: u.replace('<parent link="torso"/>', "", 1), None, bc.URDFError, "<parent>"),
        (None, lambda s: "foot_size = 3\n" + s, bc.SpecError, "unknown key 'foot_size'"),
        (None, lambda s: s.replace("[legs.left]", "[legs.left]\nankle = 'x'"), bc.SpecError,
         "legs.left.ankle"),
        (None, lambda s: s.replace("heel_m = [-0.05, 0.0]", 'heel_m = "back"'), bc.SpecError,
         "sole.heel_m"),
        (None, lambda s: s.replace("left_hip = [-1.6, 1.1]", "left_elbow = [-1.5, 1.1]"),
         bc.SpecError, "left_elbow"),
        (None, lambda s: s.replace("heel_m = [-0.05, 0.0]", "heel_m = [0.2, 0.0]"), bc.SpecError,
         "not behind toe"),
        (None, lambda s: s.replace("heel_m = [-0.05, 0.0]", "heel_m = [-0.05, -0.01]"),
         bc.SpecError, "off one sole plane"),
        (None, lambda s: s.replace("heel_m = [-0.05, 0.0]", "heel_m = [0.02, 0.0]"),
         bc.SpecError, "under the ankle"),
        (None, lambda s: s + "\n[torque_limits_Nm]\nleft_knee = 0.0\n", bc.SpecError,
         "torque_limits_Nm.left_knee"),
        (None, lambda s: s + "\n[torque_limits_Nm]\nleft_elbow = 10.0\n", bc.SpecError,
         "left_elbow"),
        (None, lambda s: s.replace("ankle_torque_limit_Nm = 150.0", "ankle_torque_limit_Nm = -1"),
         bc.SpecError, "ankle_torque_limit_Nm"),
        (None, lambda s: s.replace("mass_kg = 0.5", "mass_kg = 0.0"), bc.SpecError,
         "foot.mass_kg"),
        (None, lambda s: s.replace("ankle_actuated = true", "ankle_actuated = false"),
         bc.SpecError, "needs an ankle motor"),
    ],
    ids=["unknown-foot-frame", "axis-not-y", "zero-mass", "no-inertial", "malformed-xml",
         "joint-without-parent", "unknown-spec-key",
         "unknown-nested-key", "wrong-type", "limits-of-no-leg-joint", "heel-ahead-of-toe",
         "sole-points-off-plane", "sole-not-under-ankle", "torque-limit-zero",
         "torque-limit-unknown-actuator", "ankle-limit-negative", "foot-massless",
         "foot-without-ankle-motor"],
)  # fmt: skip
def test_bad_robot_input_names_the_item(tmp_path, urdf_edit, spec_edit, error, names):
    spec = _copy_seed(tmp_path, urdf_edit, spec_edit)
    with pytest.raises(error) as info:
        bc.load_robot(spec)
    assert names in str(info.value)
    assert "fix:" in str(info.value)


def test_spec_joint_limits_override_the_urdfs(tmp_path):
    """joint_limits_rad replaces the URDF's <limit> in the model the gait check reads."""
    spec = _copy_seed(tmp_path, spec_edit=lambda s: s.replace(
        "left_hip = [-1.6, 1.1]", "left_hip = [-1.2, 0.9]"))  # fmt: skip
    robot = bc.load_robot(spec)
    index = robot.model.joints[robot.leg("left").hip_joint_id].idx_q
    assert (robot.model.lowerPositionLimit[index], robot.model.upperPositionLimit[index]) == (
        -1.2, 0.9)  # fmt: skip
    urdf = bc.load_robot("five_link").model
    assert (urdf.lowerPositionLimit[index], urdf.upperPositionLimit[index]) == (-1.6, 1.1)


def test_a_torque_limit_for_an_ankle_without_a_motor_is_refused(tmp_path):
    """RABBIT has no ankle motors: a limit for one names a motor that does not exist."""
    shipped = Path(bc.load_robot("rabbit").spec.source).parent
    for name in ("rabbit.toml", "rabbit.urdf"):
        shutil.copy(shipped / name, tmp_path / name)
    spec = tmp_path / "rabbit.toml"
    spec.write_text(spec.read_text() + "\n[torque_limits_Nm]\nleft_ankle = 10.0\n")
    with pytest.raises(bc.SpecError, match="torque_limits_Nm.left_ankle for an ankle without"):
        bc.load_robot(spec)


def test_missing_files_and_unknown_names_say_what_exists(tmp_path):
    with pytest.raises(bc.RobotNotFoundError, match="five_link"):
        bc.load_robot("six_link")
    with pytest.raises(bc.RobotNotFoundError, match="nowhere.urdf"):
        bc.load_robot(tmp_path / "nowhere.urdf")
    spec = _copy_seed(tmp_path, spec_edit=lambda s: s.replace('"five_link_biped.urdf"', '"x.urdf"'))
    with pytest.raises(bc.RobotNotFoundError, match="x.urdf"):
        bc.load_robot(spec)
    lone = tmp_path / "lone.urdf"
    shutil.copy(SEED_URDF, lone)
    with pytest.raises(bc.RobotNotFoundError, match="lone.toml"):
        bc.load_robot(lone)


def test_a_third_leg_segment_is_rejected(tmp_path):
    def add_ankle(urdf: str) -> str:
        return urdf.replace(
            '<joint name="left_foot_joint" type="fixed">',
            '<joint name="left_foot_joint" type="revolute">\n    <axis xyz="0 1 0"/>\n'
            '    <limit lower="-1" upper="1" effort="10" velocity="10"/>',
        ).replace(
            '<link name="left_foot">',
            '<link name="left_foot">\n    <inertial><mass value="0.1"/>'
            '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>',
        )

    spec = _copy_seed(tmp_path, urdf_edit=add_ankle)
    with pytest.raises(bc.URDFError, match="left_foot_joint"):
        bc.load_robot(spec)


def test_bad_perturbation_and_payload_arguments(robot):
    with pytest.raises(bc.ConfigurationError, match="mass_scale"):
        robot.perturbed(mass_scale=-1.0)
    with pytest.raises(bc.URDFError, match="head"):
        robot.with_payload(link="head", mass=1.0)
    with pytest.raises(bc.ConfigurationError, match="mass"):
        robot.with_payload(link="torso", mass=0.0)


def test_feet_keep_every_joints_dynamics_data_and_named_configurations():
    """with_feet() rebuilds the model; each joint's dynamics data goes with it.

    Armature, damping, friction and the named configurations move to the new indices.
    """
    robot = bc.load_robot("five_link")  # a fresh instance: its model is edited below
    model = robot.model
    model.armature = np.arange(model.nv) * 0.01 + 0.001
    model.damping = np.arange(model.nv) * 0.1
    model.friction = np.arange(model.nv) * 0.2
    model.referenceConfigurations["stand"] = np.arange(model.nq) * 0.1
    new = robot.with_feet().model
    configurations = {pair.key(): pair.data() for pair in new.referenceConfigurations}
    for j in range(1, model.njoints):
        moved = new.joints[new.getJointId(model.names[j])]
        old = model.joints[j]
        for name in ("armature", "damping", "friction"):
            np.testing.assert_array_equal(
                getattr(new, name)[moved.idx_v : moved.idx_v + old.nv],
                getattr(model, name)[old.idx_v : old.idx_v + old.nv],
            )
        np.testing.assert_array_equal(
            configurations["stand"][moved.idx_q : moved.idx_q + old.nq],
            np.arange(model.nq)[old.idx_q : old.idx_q + old.nq] * 0.1,
        )
    for side in ("left", "right"):  # the new ankles: no armature, level
        ankle = new.joints[new.getJointId(f"{side}_ankle")]
        assert new.armature[ankle.idx_v] == 0.0 and configurations["stand"][ankle.idx_q] == 0.0
