"""Meshcat scene, animation and static HTML, all offline (no server, no port, no browser)."""

from __future__ import annotations

import base64
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import bipedctl as bc
from bipedctl.gait.zmp import support_interval_m
from bipedctl.hybrid.trajectory import PHASE_CODES, TrajectoryFileError
from bipedctl.model import SIDES
from bipedctl.outputs.metrics import zmp
from bipedctl.visualization import (
    COM_NODE,
    CONTACT_NODES,
    GHOST_NODE,
    ROOT_NODE,
    SUPPORT_NODE,
    ZMP_NODE,
    OfflineWindow,
    ViewerError,
    VisualizationDependencyError,
    animate,
    build_scene,
    compute_frames,
    frame_indices,
    load_run,
    offline_viewer,
    reference_configurations,
    show_frame,
    write_html,
)
from bipedctl.visualization.offline import _viewer_js_path

meshcat = pytest.importorskip("meshcat")
umsgpack = pytest.importorskip("umsgpack")

RATE_HZ = 30.0


@pytest.fixture(scope="module")
def traj(simulated: Callable[[bc.Scenario], bc.Trajectory]) -> bc.Trajectory:
    return simulated(bc.load_scenario("paper"))


@pytest.fixture(scope="module")
def scene(robot: bc.Robot) -> Any:
    return build_scene(robot, offline_viewer(), ghost=True)


@pytest.fixture(scope="module")
def animation(scene: Any, traj: bc.Trajectory) -> Any:
    return animate(scene, traj, RATE_HZ)


@pytest.fixture(scope="module")
def indices(traj: bc.Trajectory) -> np.ndarray:
    return frame_indices(traj.t_s, RATE_HZ)


def clip(animation: Any, path: str) -> Any:
    """The animation clip of the node at ``path`` (relative to the viewer root)."""
    key = meshcat.path.Path(("meshcat",)).append(path)
    assert key in animation.clips, f"no animation for {path}"
    return animation.clips[key]


def track(animation: Any, path: str, prop: str) -> tuple[list[int], np.ndarray]:
    """(frames, values) of one animated property of one node."""
    property_track = clip(animation, path).tracks[prop]
    return list(property_track.frames), np.array(property_track.values)


# -- frames -------------------------------------------------------------------------


def test_frames_are_evenly_spaced_at_the_stated_rate(traj: bc.Trajectory) -> None:
    idx = frame_indices(traj.t_s, RATE_HZ)
    duration = traj.t_s[-1] - traj.t_s[0]
    assert len(idx) == int(np.floor(duration * RATE_HZ)) + 1
    frame_times = traj.t_s[0] + np.arange(len(idx)) / RATE_HZ
    # The sample shown is the last one at or before the frame time (zero-order hold).
    assert np.all(traj.t_s[idx] <= frame_times + 1e-9)
    following = np.minimum(idx + 1, len(traj) - 1)
    assert np.all((traj.t_s[following] > frame_times) | (idx == len(traj) - 1))
    assert np.all(np.diff(idx) > 0)


def test_frame_rate_must_be_positive(traj: bc.Trajectory) -> None:
    for rate in (0.0, -30.0, float("nan")):
        with pytest.raises(bc.ConfigurationError, match="rate"):
            frame_indices(traj.t_s, rate)


def test_animation_plays_at_real_speed(animation: Any, indices: np.ndarray) -> None:
    assert animation.default_framerate == RATE_HZ
    frames, _ = track(animation, ROOT_NODE, "position")
    assert frames == list(range(len(indices)))


# -- the robot ----------------------------------------------------------------------


def test_every_visual_geometry_has_a_transform_for_every_frame(
    scene: Any, animation: Any, indices: np.ndarray
) -> None:
    every_frame = list(range(len(indices)))
    for visualizer in (scene.visualizer, scene.ghost):
        nodes = scene.geometry_nodes(visualizer)
        assert len(nodes) == len(visualizer.visual_model.geometryObjects) == 7
        for path in nodes.values():
            for prop in ("position", "quaternion"):
                frames, values = track(animation, path, prop)
                assert frames == every_frame, path
                assert np.isfinite(values).all(), path


def test_robot_geometry_follows_the_logged_configuration(
    robot: bc.Robot, scene: Any, animation: Any, traj: bc.Trajectory, indices: np.ndarray
) -> None:
    # The foot spheres sit on the foot frames: compare with the plant's own log.
    nodes = scene.geometry_nodes()
    for i, side in enumerate(SIDES):
        _, positions = track(animation, nodes[f"{side}_foot_0"], "position")
        np.testing.assert_allclose(
            positions[:, [0, 2]], traj.feet_position_m[indices, i], atol=1e-9
        )
    # Every geometry: the transform is the one Pinocchio gives for that sample's q.
    model, data = robot.model, robot.model.createData()
    visual_model = scene.visualizer.visual_model
    visual_data = pin.GeometryData(visual_model)
    k = len(indices) // 2
    pin.forwardKinematics(model, data, traj.q[indices[k]])
    pin.updateGeometryPlacements(model, data, visual_model, visual_data)
    for g, geometry in enumerate(visual_model.geometryObjects):
        _, positions = track(animation, nodes[geometry.name], "position")
        np.testing.assert_allclose(positions[k], visual_data.oMg[g].translation, atol=1e-12)


def test_ghost_is_the_reference_posture_rooted_at_the_stance_foot(
    robot: bc.Robot, scene: Any, animation: Any, traj: bc.Trajectory, indices: np.ndarray
) -> None:
    nodes = scene.geometry_nodes(scene.ghost)
    stance = traj.stance[indices]
    for i, side in enumerate(SIDES):
        _, positions = track(animation, nodes[f"{side}_foot_0"], "position")
        on_stance = stance == i
        np.testing.assert_allclose(
            positions[on_stance][:, [0, 2]], traj.feet_position_m[indices[on_stance], i], atol=1e-9
        )
    # Its configuration reproduces θ_d in the stance coordinates.
    q_ghost = reference_configurations(robot, traj, indices)
    for k in (0, len(indices) - 1):
        side = SIDES[int(stance[k])]
        theta, _ = bc.StanceCoordinates(robot, side).from_generalized(q_ghost[k], np.zeros(7))
        np.testing.assert_allclose(theta, traj.theta_d[indices[k]], atol=1e-9)
    # The ghost differs from the robot (the tracking error is not zero everywhere).
    assert np.abs(q_ghost - traj.q[indices]).max() > 1e-3
    _, visible = track(animation, GHOST_NODE, "visible")
    np.testing.assert_array_equal(visible, traj.phase[indices] != PHASE_CODES["fallen"])


# -- markers ------------------------------------------------------------------------


def test_contact_markers_follow_the_contact_log(
    animation: Any, traj: bc.Trajectory, indices: np.ndarray
) -> None:
    contact = traj.in_contact[indices]
    # The run has frames with one foot and with both feet down, so the check can fail.
    assert contact.all(axis=1).any() and (~contact.all(axis=1)).any()
    for i, side in enumerate(SIDES):
        frames, visible = track(animation, CONTACT_NODES[side], "visible")
        assert frames == list(range(len(indices)))
        assert visible.dtype == bool
        np.testing.assert_array_equal(visible, contact[:, i])
        _, positions = track(animation, CONTACT_NODES[side], "position")
        np.testing.assert_allclose(positions[:, 0], traj.feet_position_m[indices, i, 0])
        np.testing.assert_allclose(positions[:, 2], 0.0)


def test_zmp_marker_follows_the_metric(
    animation: Any, traj: bc.Trajectory, indices: np.ndarray
) -> None:
    expected = zmp(traj)[indices]
    _, visible = track(animation, ZMP_NODE, "visible")
    _, positions = track(animation, ZMP_NODE, "position")
    np.testing.assert_array_equal(visible, np.isfinite(expected))
    assert visible.any()
    np.testing.assert_allclose(positions[visible, 0], expected[visible], atol=1e-12)
    np.testing.assert_allclose(positions[:, 1], 0.0)
    assert np.isfinite(positions).all()  # held, not NaN, where hidden


def test_support_interval_is_the_hull_of_the_soles_on_the_ground(
    robot: bc.Robot, animation: Any, traj: bc.Trajectory, indices: np.ndarray
) -> None:
    contact = traj.in_contact[indices]
    lower, upper = support_interval_m(traj.feet_position_m[indices, :, 0], contact, robot.spec.sole)
    _, visible = track(animation, SUPPORT_NODE, "visible")
    _, positions = track(animation, SUPPORT_NODE, "position")
    _, scale = track(animation, SUPPORT_NODE, "scale")
    np.testing.assert_array_equal(visible, contact.any(axis=1))
    np.testing.assert_allclose(positions[visible, 0], ((lower + upper) / 2)[visible])
    np.testing.assert_allclose(scale[visible, 0], (upper - lower)[visible])
    # One foot down: the interval is that sole, length_m long, heel_to_ankle_m behind it.
    one = contact.sum(axis=1) == 1
    np.testing.assert_allclose(scale[one, 0], robot.spec.sole.length_m)


def test_com_marker_is_the_ground_projection(
    robot: bc.Robot, animation: Any, traj: bc.Trajectory, indices: np.ndarray
) -> None:
    _, positions = track(animation, COM_NODE, "position")
    data = robot.model.createData()
    for k in (0, len(indices) - 1):
        com = pin.centerOfMass(robot.model, data, traj.q[indices[k]])
        assert positions[k][0] == pytest.approx(com[0], abs=1e-12)
        assert positions[k][2] < 0.05  # on the ground, not at the COM height


def test_camera_follows_the_hip(animation: Any, traj: bc.Trajectory, indices: np.ndarray) -> None:
    _, positions = track(animation, ROOT_NODE, "position")
    np.testing.assert_allclose(positions[:, 0], -traj.hip_position_m[indices, 0])
    assert np.ptp(positions[:, 0]) > 0.1  # the hip moves, so does the view


def test_scene_without_ghost(robot: bc.Robot, traj: bc.Trajectory) -> None:
    scene = build_scene(robot, offline_viewer(), ghost=False)
    assert scene.ghost is None
    anim = animate(scene, traj, RATE_HZ)
    paths = {clip_path.lower() for clip_path in anim.clips}
    assert not any(path.startswith(f"/meshcat/{GHOST_NODE}") for path in paths)


def test_live_frames_hide_by_scaling_and_send_no_properties(
    robot: bc.Robot, traj: bc.Trajectory
) -> None:
    viewer = offline_viewer()
    scene = build_scene(robot, viewer)
    frames = compute_frames(scene, traj, RATE_HZ)

    def property_count() -> int:
        return sum(
            umsgpack.unpackb(blob)["type"] == "set_property" for blob in viewer.window.commands()
        )

    before = property_count()
    right = viewer.window.tree["meshcat"]["bipedctl"]["contact"]["right"]
    for k in (0, len(frames) - 1):
        show_frame(viewer, frames, k)
        matrix = np.array(umsgpack.unpackb(right.transform)["matrix"]).reshape(4, 4).T
        expected_scale = 1.0 if traj.in_contact[frames.indices[k], 1] else 1e-9
        assert np.linalg.norm(matrix[:3, 0]) == pytest.approx(expected_scale)
        assert matrix[0, 3] == pytest.approx(traj.feet_position_m[frames.indices[k], 1, 0])
    assert not traj.in_contact[frames.indices[0], 1]  # both cases were met
    assert property_count() == before  # a live viewer would replay every property


# -- static HTML --------------------------------------------------------------------


def embedded_commands(page: str) -> list[dict[str, Any]]:
    """The msgpack commands a page applies, decoded."""
    match = re.search(r"var commands = (\[.*?\]);", page, re.DOTALL)
    assert match
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in json.loads(match.group(1))]


@pytest.fixture(scope="module")
def html_path(
    robot: bc.Robot, traj: bc.Trajectory, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    return write_html(robot, traj, tmp_path_factory.mktemp("html") / "animation.html", RATE_HZ)


def test_html_is_self_contained(html_path: Path) -> None:
    page = html_path.read_text(encoding="utf-8")
    # Nothing is fetched: no external script, stylesheet or image, no URL but the
    # XHTML namespace string inside meshcat's bundle.
    assert not re.search(r"<script[^>]+src=", page)
    assert not re.search(r"<link[^>]+href=", page)
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", page))
    assert urls <= {"http://www.w3.org/1999/xhtml"}, urls
    assert _viewer_js_path().read_text(encoding="utf-8") in page
    assert "new MeshCat.Viewer" in page
    assert 0.5e6 < html_path.stat().st_size < 3e6


def test_html_holds_the_scene_and_then_the_animation(
    scene: Any, html_path: Path, indices: np.ndarray
) -> None:
    commands = embedded_commands(html_path.read_text(encoding="utf-8"))
    kinds = [command["type"] for command in commands]
    # The animation comes last, after every object it animates exists.
    assert kinds[-1] == "set_animation" and kinds.count("set_animation") == 1
    objects = {command["path"] for command in commands if command["type"] == "set_object"}
    for path in scene.geometry_nodes().values():
        assert f"/meshcat/{path}" in objects
    animations = commands[-1]["animations"]
    animated = {entry["path"] for entry in animations}
    assert f"/meshcat/{ROOT_NODE}" in animated
    for entry in animations:
        for key_track in entry["clip"]["tracks"]:
            assert len(key_track["keys"]) == len(indices)
    assert commands[-1]["options"]["repetitions"] == float("inf")


def test_offline_window_keeps_the_scene_tree_like_the_server() -> None:
    geometry = pytest.importorskip("meshcat.geometry")
    viewer = offline_viewer()
    viewer["a/b"].set_object(geometry.Box([1, 1, 1]))
    viewer["a/b"].set_property("visible", False)
    viewer["a/b"].set_object(geometry.Sphere(1.0))  # replaces the object, drops properties
    viewer["a/c"].set_object(geometry.Box([1, 1, 1]))
    viewer["a/c"].delete()
    commands = [umsgpack.unpackb(blob) for blob in viewer.window.commands()]
    assert [(c["type"], c["path"]) for c in commands] == [("set_object", "/meshcat/a/b")]
    assert commands[0]["object"]["geometries"][0]["type"] == "SphereGeometry"
    assert viewer.static_html() == viewer.window.get_scene()
    with pytest.raises(ViewerError, match="write_html"):
        viewer.open()
    assert isinstance(viewer.window, OfflineWindow) and viewer.window.server_proc is None


def test_missing_meshcat_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "meshcat", None)  # import meshcat now fails
    with pytest.raises(VisualizationDependencyError, match="pip install") as info:
        offline_viewer()
    assert isinstance(info.value, bc.BipedctlError)
    assert "meshcat" in str(info.value)


def test_wrong_robot_is_refused(robot: bc.Robot, traj: bc.Trajectory) -> None:
    scene = build_scene(robot, offline_viewer(), ghost=False)
    short = bc.Trajectory(**{**traj.__dict__, "q": traj.q[:, :5]})
    with pytest.raises(bc.ConfigurationError, match="nq"):
        animate(scene, short, RATE_HZ)


# -- runs on disk -------------------------------------------------------------------


def test_load_run_reads_a_run_folder(traj: bc.Trajectory, tmp_path: Path) -> None:
    traj.save(tmp_path / "trajectory.npz")
    robot, loaded = load_run(tmp_path)
    assert robot.name == traj.record.robot.source == "five_link"
    np.testing.assert_array_equal(loaded.q, traj.q)
    robot, loaded = load_run(tmp_path / "trajectory.npz")
    np.testing.assert_array_equal(loaded.in_contact, traj.in_contact)


def test_load_run_without_a_trajectory(tmp_path: Path) -> None:
    with pytest.raises(TrajectoryFileError, match="trajectory.npz"):
        load_run(tmp_path)
