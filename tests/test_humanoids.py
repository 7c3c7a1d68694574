"""Humanoids of example-robot-data planarized: model, import, feet, walking.

The planarized model is checked against the 3-D model Pinocchio builds from the same
URDF with a free-flyer base, the locked joints held at the spec's posture; the feet
and limits against the URDF's XML; `bipedctl robots import` against the shipped
specs; the shipped walks against the physical-validity rules.
"""

from __future__ import annotations

import dataclasses
import sys
import tomllib
from collections.abc import Callable
from dataclasses import replace
from functools import cache
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
import pytest

import bipedctl as bc
from bipedctl.cli.main import main
from bipedctl.config import mapping_toml
from bipedctl.gait.paper_gait import PaperGait
from bipedctl.gait.scaling import gait_parameters_for
from bipedctl.model.robot import build_robot, urdf_xml
from bipedctl.robot.collada import up_axis_rotation
from bipedctl.robot.frames import world_axis
from bipedctl.robot.importer import EXAMPLE_ROBOTS, import_robot
from bipedctl.robot.meshes import mesh_loader
from bipedctl.robot.rounding import snapped_urdf
from bipedctl.robot.spec import load_spec
from bipedctl.scenarios.scenario import ControllerConfig

#: The humanoids shipped as planarized robots, each with its `<name>-walk` scenario.
HUMANOIDS = ("talos", "g1", "icub", "simple_humanoid")


@pytest.fixture(scope="module")
def shipped() -> Callable[[str], bc.Robot]:
    """The shipped robots by name, each loaded once for the module (a Robot is immutable)."""
    return cache(bc.load_robot)


def _free_flyer_model(robot: bc.Robot) -> pin.Model:
    """The 3-D model of the URDF the spec reads (its rounded angles snapped, if it says so)."""
    return pin.buildModelFromXML(urdf_xml(robot.spec), pin.JointModelFreeFlyer())


def _lift(robot: bc.Robot, full: pin.Model, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 3-D configuration of planar ``q`` and the velocity map J (v_3d = J v_planar)."""
    x, z, pitch = q[:3]
    q_full = np.asarray(pin.neutral(full)).copy()
    # The torso link's orientation: the base pitch, after the spec's turn of the torso.
    rotation = pin.utils.rotate("y", pitch) @ pin.utils.rotate("z", robot.spec.base_yaw_rad)
    q_full[:3] = (x, 0.0, z)
    q_full[3:7] = pin.Quaternion(rotation).coeffs()
    for name, value in robot.spec.locked_positions_rad.items():
        q_full[full.joints[full.getJointId(name)].idx_q] = value
    J = np.zeros((full.nv, robot.model.nv))
    J[0:3, 0] = rotation.T @ [1.0, 0.0, 0.0]  # the free flyer's linear velocity is local
    J[0:3, 1] = rotation.T @ [0.0, 0.0, 1.0]
    J[3:6, 2] = rotation.T @ [0.0, 1.0, 0.0]  # the pitch rate, in the local frame
    for j in range(2, robot.model.njoints):
        name = robot.model.names[j]
        planar_joint = robot.model.joints[j]
        full_joint = full.joints[full.getJointId(name)]
        q_full[full_joint.idx_q] = q[planar_joint.idx_q]
        J[full_joint.idx_v, planar_joint.idx_v] = 1.0
    return q_full, J


@pytest.mark.parametrize("name", HUMANOIDS)
def test_the_planar_model_is_the_3d_model_with_the_locked_joints_held(shipped, name):
    """M = Jᵀ M₃ J and g = Jᵀ g₃ at random postures, to 1e-12 of their size."""
    robot = shipped(name)
    full = _free_flyer_model(robot)
    data, full_data = robot.model.createData(), full.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-0.6, 0.6, robot.model.nq)
        q_full, J = _lift(robot, full, q)
        M = pin.crba(robot.model, data, q)
        M3 = pin.crba(full, full_data, q_full)
        M3 = np.triu(M3) + np.triu(M3, 1).T
        M = np.triu(M) + np.triu(M, 1).T
        assert np.abs(M - J.T @ M3 @ J).max() <= 1e-12 * np.abs(M).max()
        g = pin.computeGeneralizedGravity(robot.model, data, q)
        g3 = pin.computeGeneralizedGravity(full, full_data, q_full)
        assert np.abs(g - J.T @ g3).max() <= 1e-12 * np.abs(g).max()


def test_snapping_makes_rounded_right_angles_exact_and_leaves_the_rest():
    text = '<origin xyz="0.1 0 1.5708" rpy="0 1.5708 -3.14159"/><axis xyz="0 -1 6.1e-17"/>'
    snapped, changed = snapped_urdf(text + '<origin rpy="0.3 1.5707 0"/>', 1e-5)
    assert changed == 3
    assert f'rpy="0 {np.pi / 2!r} {-np.pi!r}"' in snapped  # 1.5708, -3.14159
    assert 'xyz="0 -1 0.0"' in snapped and 'xyz="0.1 0 1.5708"' in snapped  # origins kept
    assert 'rpy="0.3 1.5707 0"' in snapped  # 9.6e-5 from π/2: not a rounding at 1e-5


def test_icub_as_written_tilts_its_hinges_and_snapped_is_exactly_planar(shipped):
    """The iCub URDF's 1.5708 and 3.14159 tilt its hinges by µrad; snapping removes it all."""
    icub = shipped("icub")
    as_written = build_robot(replace(icub.spec, snap_angles_rad=0.0))

    def largest_tilt_rad(robot: bc.Robot) -> float:
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, robot.neutral_configuration())
        axes = [world_axis(robot.model, data, j) for j in range(2, robot.model.njoints)]
        return max(float(np.hypot(axis[0], axis[2])) for axis in axes)

    assert 1e-6 < largest_tilt_rad(as_written) < 1e-5
    assert largest_tilt_rad(icub) < 1e-15


def _urdf(robot: bc.Robot) -> ElementTree.Element:
    return ElementTree.parse(robot.urdf_path).getroot()


@pytest.mark.parametrize("name", HUMANOIDS)
def test_the_feet_and_limits_are_the_urdfs(shipped, name):
    """Foot mass = the links below the ankle; limits = the kept joints' <limit effort>."""
    robot = shipped(name)
    root = _urdf(robot)
    children: dict[str, list[str]] = {}
    child_of_joint = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
        children.setdefault(parent, []).append(child)
        child_of_joint[joint.get("name")] = child
    masses = {
        link.get("name"): float(link.find("inertial/mass").get("value"))
        for link in root.findall("link")
        if link.find("inertial/mass") is not None
    }
    for side in ("left", "right"):
        stack, foot_mass = [child_of_joint[robot.spec.legs[side].ankle_joint]], 0.0
        while stack:
            link = stack.pop()
            foot_mass += masses.get(link, 0.0)
            stack += children.get(link, [])
        foot = robot.foot(side)
        assert foot is not None and foot.mass_kg == pytest.approx(foot_mass, rel=1e-12)
    efforts = {j.get("name"): float(j.find("limit").get("effort")) for j in root.findall("joint")
               if j.find("limit") is not None}  # fmt: skip
    legs = robot.spec.legs
    names = [legs[s].hip_joint for s in ("left",)] + [legs["left"].knee_joint]
    names += [legs["right"].hip_joint, legs["right"].knee_joint]
    names += [legs["left"].ankle_joint, legs["right"].ankle_joint]
    expected = [robot.spec.torque_limits_Nm.get(a, efforts[n])
                for a, n in zip(robot.actuator_names, names, strict=True)]  # fmt: skip
    assert robot.torque_limits_Nm().tolist() == expected


@pytest.mark.parametrize("name", HUMANOIDS)
def test_the_sole_frame_is_level_at_the_ankle_and_the_foot_is_the_3d_models(shipped, name):
    """The sole frame: on the ankle axis, level at the zero posture; the foot in it is 3-D.

    The foot's mass, COM and y inertia in it are those of the 3-D model's foot links.
    """
    robot = shipped(name)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.neutral_configuration())
    full = _free_flyer_model(robot)
    full_data = full.createData()
    q_full, _ = _lift(robot, full, robot.neutral_configuration())
    pin.forwardKinematics(full, full_data, q_full)
    for side in ("left", "right"):
        leg = robot.leg(side)
        sole, ankle = data.oMf[leg.sole_frame_id], data.oMi[leg.ankle_joint_id]
        assert np.abs(sole.rotation - np.eye(3)).max() < 1e-12
        assert np.abs(sole.translation - ankle.translation).max() < 1e-12
        assert np.abs(data.oMf[leg.foot_frame_id].translation - ankle.translation).max() < 1e-12
        # The 3-D foot: every body below the URDF ankle joint, in the world, moved to the ankle.
        ankle_3d = full.getJointId(robot.spec.legs[side].ankle_joint)
        world = pin.Inertia.Zero()
        for body in full.subtrees[ankle_3d]:
            world = world + full_data.oMi[body].act(full.inertias[body])
        in_sole = pin.SE3(np.eye(3), full_data.oMi[ankle_3d].translation).actInv(world)
        foot = robot.foot(side)
        assert foot is not None
        assert foot.mass_kg == pytest.approx(in_sole.mass, rel=1e-12)
        np.testing.assert_allclose(foot.com_m, in_sole.lever[[0, 2]], atol=1e-12)
        assert foot.inertia_kgm2 == pytest.approx(in_sole.inertia[1, 1], rel=1e-10)


def test_the_talos_sole_lies_on_its_sole_link(shipped):
    """The measured sole plane is within 0.5 mm of Talos' left_sole_link.

    The URDF puts that link 0.107 m below the ankle (leg_left_sole_fix_joint).
    """
    assert shipped("talos").spec.sole.height_m == pytest.approx(-0.107, abs=5e-4)


def _overrides(text: str) -> set[str]:
    """Keys a shipped spec says it sets by hand: ``# Override: a, b, c. Why ...``."""
    keys: set[str] = set()
    for line in text.splitlines():
        if line.startswith("# Override:"):
            keys |= {key.strip() for key in line.split(":", 1)[1].split(".")[0].split(",")}
    return keys


@pytest.mark.slow
@pytest.mark.parametrize("name", HUMANOIDS)
def test_import_reproduces_the_shipped_spec(shipped, name, tmp_path):
    """The same file, or the same spec but for the keys whose override it documents."""
    source = Path(shipped(name).spec.source)
    shipped = load_spec(source)
    imported = import_robot(name)
    text = imported.toml(f"bipedctl robots import {name} --out {name}.toml")
    overrides = _overrides(source.read_text())
    if not overrides:
        assert source.read_text() == text
    # Read from a folder of its own: a file beside the shipped specs would be seen by any
    # test listing them meanwhile (the spec's relative paths are compared as written).
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    fresh = load_spec(path)
    differ = {f for f in shipped.__dataclass_fields__ if f != "source"
              and getattr(shipped, f) != getattr(fresh, f)}  # fmt: skip
    assert differ == overrides
    # Every kept hinge is reported with its role for the user to confirm.
    hinges = [n for leg in shipped.legs.values() for n in (leg.hip_joint, leg.knee_joint,
              leg.ankle_joint)]  # fmt: skip
    assert all(any(hinge in guess for guess in imported.guesses) for hinge in hinges)


def test_icub_is_turned_to_face_x_and_its_collada_feet_stand_up(shipped):
    """The iCub URDF faces −x and its meshes are Y_UP COLLADA: the import turns both.

    The sole it measures lies on the URDF's own ``l_sole`` frame (0.041 m below the
    ankle) and reaches further forward than back (a foot, not a foot lying on its side).
    """
    imported = import_robot("icub")
    assert imported.table["base_yaw_rad"] == pytest.approx(np.pi)
    assert imported.table["legs"]["left"]["hip_joint"] == "l_hip_pitch"
    robot = shipped("icub")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.neutral_configuration())
    left = robot.leg("left")
    ankle = data.oMi[left.ankle_joint_id].translation
    assert ankle[1] > 0  # the left leg is at +y once turned
    sole_link = data.oMf[robot.model.getFrameId("l_sole")].translation
    assert robot.spec.sole.height_m == pytest.approx(sole_link[2] - ankle[2], abs=1e-4)
    assert robot.spec.sole.toe_m[0] > 2 * abs(robot.spec.sole.heel_m[0])


@pytest.mark.slow
def test_the_import_command_writes_a_spec_that_loads(shipped, tmp_path, capsys):
    out = tmp_path / "g1.toml"
    assert main(["robots", "import", "g1", "--out", str(out)]) == 0
    assert out.read_text() == Path(shipped("g1").spec.source).read_text()
    printed = capsys.readouterr().out
    assert "9 DOF" in printed and "left_ankle_pitch_joint" in printed
    assert main(["robots", "import", "g1", "--out", str(out)]) == 2  # no --overwrite
    assert "--overwrite" in capsys.readouterr().err


@pytest.mark.slow
def test_a_urdf_path_imports_with_its_mesh_packages(shipped, tmp_path):
    """Talos by path: the same legs, soles and locks as by name, meshes found above it."""
    by_name = shipped("talos")
    known = EXAMPLE_ROBOTS["talos"]
    robots = by_name.urdf_path.parents[2]  # .../robots/talos_data/robots/x.urdf
    out = tmp_path / "talos.toml"
    code = main(["robots", "import", str(by_name.urdf_path), "--srdf", str(robots / known.srdf),
                 "--posture", "half_sitting", "--name", "talos", "--out", str(out)])  # fmt: skip
    assert code == 0
    by_path = bc.load_robot(out)
    for key in ("legs", "sole", "locked_joints", "locked_positions_rad", "torso_link"):
        assert getattr(by_path.spec, key) == getattr(by_name.spec, key), key
    assert by_path.visual_model().ngeoms == by_name.visual_model().ngeoms > 40
    # Portable: the package's file is named by the package, no path of this machine is written
    text = out.read_text()
    assert by_path.spec.urdf_package == "example-robot-data"
    assert by_path.spec.urdf == "talos_data/robots/talos_reduced.urdf"
    assert sys.prefix not in text and str(robots) not in text and str(tmp_path) not in text
    assert '"$EXAMPLE_ROBOT_DATA_MODEL_DIR/talos_data/robots/talos_reduced.urdf"' in text
    moved = tmp_path / "elsewhere" / "talos.toml"
    moved.parent.mkdir()
    out.rename(moved)
    assert bc.load_robot(moved).model.nv == by_path.model.nv  # still loads, moved


@pytest.mark.slow
def test_a_urdf_outside_packages_is_named_from_the_spec_and_moves_with_it(shipped, tmp_path):
    """A URDF beside its meshes' package tree: relative paths, valid wherever both go."""
    robots = shipped("talos").urdf_path.parents[2]
    tree = tmp_path / "mine" / "example-robot-data" / "robots" / "talos_data"
    (tree / "robots").mkdir(parents=True)
    (tree / "meshes").symlink_to(robots / "talos_data" / "meshes")
    urdf = tree / "robots" / "talos.urdf"
    urdf.write_text((robots / "talos_data" / "robots" / "talos_reduced.urdf").read_text())
    out = tmp_path / "mine" / "talos.toml"
    assert main(["robots", "import", str(urdf), "--out", str(out)]) == 0
    text = out.read_text()
    assert str(tmp_path) not in text and sys.prefix not in text
    assert 'urdf = "example-robot-data/robots/talos_data/robots/talos.urdf"' in text
    (tmp_path / "mine").rename(tmp_path / "moved")
    assert bc.load_robot(tmp_path / "moved" / "talos.toml").visual_model().ngeoms > 40


def test_cassie_fails_naming_its_closed_chain():
    with pytest.raises(bc.URDFError, match="closed kinematic chain: link 'left-hip-pitch'") as e:
        import_robot("cassie")
    assert "left-pitch-rod-joint" in str(e.value) and "fix:" in str(e.value)


def _talos_spec(talos: bc.Robot, tmp_path: Path, edit) -> Path:
    spec = tomllib.loads(Path(talos.spec.source).read_text())
    edit(spec)
    path = tmp_path / "talos.toml"
    path.write_text(mapping_toml(spec))
    return path


def _tilt_hip_roll(spec):
    spec["locked_positions_rad"]["leg_left_2_joint"] = 0.1


def _both_feet(spec):
    spec["legs"]["left"]["foot_frame"] = "left_sole_link"


def _unlisted_position(spec):
    spec["locked_positions_rad"]["leg_left_3_joint"] = 0.2


def _foot_table(spec):
    spec["foot"] = {"mass_kg": 1.0, "inertia_kgm2": 0.01}


def _ankle_limit(spec):
    spec["ankle_torque_limit_Nm"] = 100.0


def _lock_a_knee(spec):
    spec["locked_joints"].append("leg_left_4_joint")


@pytest.mark.parametrize(
    ("edit", "error", "needles"),
    [
        (_tilt_hip_roll, bc.URDFError, ("leg_left_3_joint", "leg_left_2_joint = 0.1")),
        (_both_feet, bc.SpecError, ("legs.left", "both foot_frame and ankle_joint")),
        (_unlisted_position, bc.SpecError, ("leg_left_3_joint", "not in locked_joints")),
        (_foot_table, bc.SpecError, ("[foot]", "URDF ankles")),
        (_ankle_limit, bc.SpecError, ("ankle_torque_limit_Nm", "torque_limits_Nm.left_ankle")),
        (_lock_a_knee, bc.SpecError, ("'leg_left_4_joint' is a leg's hinge", "locked_joints")),
    ],
    ids=["lock-tilts-the-leg", "two-kinds-of-foot", "position-of-a-kept-joint",
         "foot-table-with-urdf-feet", "ankle-limit-with-urdf-feet", "locked-knee"],
)  # fmt: skip
def test_a_bad_planarization_spec_names_the_item(shipped, tmp_path, edit, error, needles):
    with pytest.raises(error) as info:
        bc.load_robot(_talos_spec(shipped("talos"), tmp_path, edit))
    for needle in needles:
        assert needle in str(info.value)
    assert "fix:" in str(info.value)


def _seed_urdf_variant(tmp_path: Path, edit) -> str:
    seed = Path(bc.load_robot("five_link").spec.source).parent / "five_link_biped.urdf"
    path = tmp_path / "variant.urdf"
    path.write_text(edit(seed.read_text()))
    return str(path)


def _knee_along_x(urdf: str) -> str:
    start = urdf.index('<joint name="left_knee"')
    return urdf[:start] + urdf[start:].replace('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>', 1)


def _continuous_knee(urdf: str) -> str:
    return urdf.replace('<joint name="left_knee" type="revolute">',
                        '<joint name="left_knee" type="continuous">')  # fmt: skip


@pytest.mark.parametrize(
    ("call", "error", "needle"),
    [
        (lambda p: import_robot("asimo"), bc.RobotNotFoundError, "talos"),
        (lambda p: import_robot(str(p / "nowhere.urdf")), bc.RobotNotFoundError, "nowhere.urdf"),
        (lambda p: import_robot("talos", posture="lotus"), bc.RobotNotFoundError, "half_sitting"),
        (lambda p: import_robot(_seed_urdf_variant(p, str), posture="half_sitting"),
         bc.RobotNotFoundError, "without an SRDF"),
        (lambda p: import_robot(_seed_urdf_variant(p, _knee_along_x)), bc.URDFError,
         "has 1 hinge(s) about ±y"),
        (lambda p: import_robot(_seed_urdf_variant(p, _continuous_knee)), bc.URDFError,
         "'left_knee' of the left leg is not a bounded hinge"),
    ],
    ids=["unknown-name", "missing-urdf", "unknown-posture", "posture-without-srdf",
         "one-pitch-hinge", "continuous-knee"],
)  # fmt: skip
def test_import_refuses_what_it_cannot_planarize(tmp_path, call, error, needle):
    with pytest.raises(error) as info:
        call(tmp_path)
    assert needle in str(info.value) and "fix:" in str(info.value)


def test_import_of_a_planar_urdf_gives_point_feet():
    """The seed robot's URDF by path: hips and knees found by axis, feet at the shank tips."""
    seed = Path(bc.load_robot("five_link").spec.source).parent / "five_link_biped.urdf"
    imported = import_robot(str(seed), spec_folder=seed.parent)
    for side in ("left", "right"):
        assert imported.table["legs"][side] == {"hip_joint": f"{side}_hip",
                                                "knee_joint": f"{side}_knee",
                                                "foot_frame": f"{side}_foot"}  # fmt: skip
    assert imported.table["locked_joints"] == []


def test_the_gait_check_holds_urdf_ankles_to_their_range(shipped, tmp_path):
    """A Talos whose ankles may turn only ±0.05 rad cannot keep its feet level on the gait."""

    def narrow(spec):
        spec["joint_limits_rad"] = {"leg_left_5_joint": [-0.05, 0.05]}

    robot = bc.load_robot(_talos_spec(shipped("talos"), tmp_path, narrow))
    assert "leg_left_5_joint" in robot.limited_joints()
    parameters = gait_parameters_for(shipped("talos"))
    given = {k: v for k, v in dataclasses.asdict(parameters).items() if v is not None}
    with pytest.raises(bc.GaitInfeasible, match="leg_left_5_joint"):
        PaperGait(robot, **given).check()


@pytest.mark.slow
@pytest.mark.parametrize("law", ["ctc", "anftsm"])
@pytest.mark.parametrize("name", HUMANOIDS)
def test_the_humanoid_walks_ten_steps_and_its_verdict_is_the_trajectorys(shipped, name, law):
    """`<name>-walk`: 10 steps on the frictional plant, torques within the URDF's.

    The plan verdict is recomputed here from the trajectory: the share of samples the
    busiest motor spends at its limit against the 5 % the plan allows (the leg-length
    gait keeps G1's and iCub's ankles at their limits on 8-12 % of the samples), and
    whether a relied-on sole ever rolls onto an edge.
    """
    scenario = bc.load_scenario(f"{name}-walk")
    scenario = scenario.with_changes(controller=ControllerConfig(name=law))
    traj = bc.simulate(scenario)
    summary = bc.summarize(traj)
    assert summary.outcome == "walked" and summary.steps_completed == 10
    assert summary.physics_respected  # a floor: by construction
    limits = shipped(name).torque_limits_Nm()
    assert np.all(np.abs(traj.u).max(axis=0) <= limits + 1e-9)
    assert summary.max_friction_ratio <= scenario.plant.friction_coefficient * (1 + 1e-9)
    at_limit = (np.abs(traj.u) >= limits - 1e-6) & (limits > 0)
    share = float(at_limit.mean(axis=0).max())
    checks = {c.name: c for c in summary.checks}
    assert checks["saturation"].value == pytest.approx(share)
    assert checks["saturation"].passed == (share <= 0.05)
    failed = {c.name for c in summary.checks if not c.passed}
    assert failed <= {"saturation", "CoP margin"}, summary.validity_reasons
    assert summary.plan_held == (not failed)


@pytest.mark.slow
@pytest.mark.parametrize("name", HUMANOIDS)
def test_the_replay_draws_every_urdf_visual_where_the_3d_model_puts_it(shipped, name):
    """The animation's meshes: all of the URDF's visuals, the locked ones at the posture.

    Each visual's world placement on the planar model equals the 3-D free-flyer
    model's at the lifted configuration (a COLLADA mesh that is not Z-up carries its
    up-axis turn on the right, bipedctl.robot.collada). The 3-D model reads its meshes
    through the cache the planar one filled (bipedctl.robot.meshes): the same files.
    """
    robot = shipped(name)
    full = _free_flyer_model(robot)
    planar_geometry = robot.visual_model()
    full_geometry = pin.buildGeomFromUrdfString(full, urdf_xml(robot.spec),
                                                pin.GeometryType.VISUAL,
                                                package_dirs=list(robot.package_dirs),
                                                mesh_loader=mesh_loader())  # fmt: skip
    urdf_visuals = len(_urdf(robot).findall("link/visual"))
    q = np.random.default_rng(1).uniform(-0.5, 0.5, robot.model.nq)
    if urdf_visuals == 0:
        _check_stick_figure(robot, planar_geometry, q)
        return
    assert planar_geometry.ngeoms == full_geometry.ngeoms == urdf_visuals
    q_full, _ = _lift(robot, full, q)
    planar_data = pin.GeometryData(planar_geometry)
    full_data = pin.GeometryData(full_geometry)
    pin.updateGeometryPlacements(robot.model, robot.model.createData(), planar_geometry,
                                 planar_data, q)  # fmt: skip
    pin.updateGeometryPlacements(full, full.createData(), full_geometry, full_data, q_full)
    for k, visual in enumerate(full_geometry.geometryObjects):
        turn = up_axis_rotation(visual.meshPath)
        expected = full_data.oMg[k] * pin.SE3(turn, np.zeros(3))
        placed = planar_data.oMg[planar_geometry.getGeometryId(visual.name)]
        assert np.abs(placed.homogeneous - expected.homogeneous).max() < 1e-9, visual.name


def _check_stick_figure(robot: bc.Robot, geometry: pin.GeometryModel, q: np.ndarray) -> None:
    """A URDF without visuals is drawn as sticks whose ends are its joints and feet."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    geometry_data = pin.GeometryData(geometry)
    pin.updateGeometryPlacements(robot.model, data, geometry, geometry_data, q)
    for side in ("left", "right"):
        leg = robot.leg(side)
        points = {"thigh": (data.oMi[leg.hip_joint_id], data.oMi[leg.knee_joint_id]),
                  "shank": (data.oMi[leg.knee_joint_id], data.oMf[leg.foot_frame_id])}  # fmt: skip
        for link, (top, bottom) in points.items():
            k = geometry.getGeometryId(f"stick_{side}_{link}")
            stick = geometry_data.oMg[k]
            half = geometry.geometryObjects[k].geometry.halfLength
            a, b = (stick.act(np.array([0.0, 0.0, z])) for z in (-half, half))
            t, u = top.translation, bottom.translation
            gap = min(max(np.linalg.norm(a - t), np.linalg.norm(b - u)),
                      max(np.linalg.norm(a - u), np.linalg.norm(b - t)))  # fmt: skip
            assert gap < 1e-12, (side, link, gap)
