"""The Meshcat scene of a run: robot, ground, markers, camera, and its frames.

Everything is drawn under :data:`ROOT_NODE` in the run's world coordinates; the
node itself is shifted each frame so the hip (in x) stays in front of the camera.
See :mod:`bipedctl.visualization` for what the markers mean.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from bipedctl.errors import ConfigurationError
from bipedctl.gait.zmp import support_interval_m, zmp_x
from bipedctl.hybrid.trajectory import PHASE_CODES, SIDE_CODES, Trajectory
from bipedctl.model import SIDES, Robot
from bipedctl.model.coordinates import StanceCoordinates
from bipedctl.visualization._deps import pinocchio_visualize, require
from bipedctl.visualization.offline import offline_viewer

#: Scene paths under the viewer root (``/meshcat``). Everything bipedctl draws is
#: under ROOT_NODE, in world coordinates of the run; ROOT_NODE itself is shifted so
#: the camera target (the hip in x) sits at the viewer's origin.
ROOT_NODE = "bipedctl"
ROBOT_NODE = f"{ROOT_NODE}/robot"
GHOST_NODE = f"{ROOT_NODE}/ghost"
GROUND_NODE = f"{ROOT_NODE}/ground"
RULER_NODE = f"{ROOT_NODE}/ruler"
ZMP_NODE = f"{ROOT_NODE}/zmp"
SUPPORT_NODE = f"{ROOT_NODE}/support"
COM_NODE = f"{ROOT_NODE}/com"
#: Contact sole of each foot, by side.
CONTACT_NODES = {side: f"{ROOT_NODE}/contact/{side}" for side in SIDES}
#: meshcat's default camera. Its orbit controls always aim at the viewer's origin
#: (this viewer has no command to move their target), so the view follows the hip
#: by moving ROOT_NODE, not the camera.
CAMERA_NODE = "/Cameras/default"
CAMERA_OBJECT_NODE = "/Cameras/default/rotated/<object>"

#: RGBA colours of the markers.
COLORS_RGBA = {
    "ground": (0.93, 0.93, 0.90, 1.0),
    "ruler": (0.62, 0.63, 0.60, 1.0),
    "contact": (0.05, 0.80, 0.90, 1.0),
    "support": (1.00, 0.72, 0.05, 1.0),
    "zmp": (0.90, 0.08, 0.08, 1.0),
    "com": (0.35, 0.15, 0.85, 1.0),
    "ghost": (0.45, 0.45, 0.60, 0.35),
}
#: Camera target height above the ground [m]; the camera is CAMERA_DISTANCE_M on the
#: −y side of the target and CAMERA_ELEVATION_M above it [m]. These and the marker sizes
#: are for the seed robot's 0.634 m legs and scale with a robot's leg length.
CAMERA_TARGET_HEIGHT_M = 0.5
CAMERA_DISTANCE_M = 1.4
CAMERA_ELEVATION_M = 0.25
#: Background gradient (top, bottom), RGB in [0, 1].
BACKGROUND_RGB = ((0.97, 0.98, 1.0), (0.80, 0.84, 0.90))
#: Ground extent: x from, x to, y half-width, thickness [m]; ruler line spacing [m].
_GROUND_X_M = (-10.0, 30.0)
_GROUND_HALF_WIDTH_M = 1.3
_GROUND_THICKNESS_M = 0.01
_RULER_SPACING_M = 0.25
_SOLE_THICKNESS_M = 0.008
_SOLE_WIDTH_M = 0.07
_SUPPORT_THICKNESS_M = 0.004
_SUPPORT_WIDTH_M = 0.02
_MARKER_HEIGHT_M = 0.012  # markers sit just above the ground so they do not flicker with it
_ZMP_RADIUS_M = 0.022
_COM_RADIUS_M = 0.018
_REFERENCE_LEG_M = 0.634
_REFERENCE_HEIGHT_M = 1.12


def size_scale(robot: Robot) -> float:
    """The robot's size relative to the seed robot's: scales the camera and the markers.

    The larger of two ratios: the leg length to the seed's 0.634 m, and the height
    of the highest frame above the feet at the zero posture to the seed's standing
    height, 1.12 m (legs and torso). The seed robot's, RABBIT's and Bolt's frames end
    at the hip or just above, so their legs set the scale; a humanoid's head does.
    """
    leg = robot.leg("left")
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.neutral_configuration())
    heights = [frame.translation[2] for frame in data.oMf]
    foot_z = min(data.oMf[robot.leg(side).foot_frame_id].translation[2] for side in SIDES)
    legs = (leg.thigh_length_m + leg.shank_length_m) / _REFERENCE_LEG_M
    return float(max(legs, (max(heights) - foot_z) / _REFERENCE_HEIGHT_M))


#: Scale of a node hidden by :func:`show_frame` (a live viewer).
_HIDDEN_SCALE = 1e-9
#: Frame-time tolerance when picking samples [s] (times are sums of floats).
_TIME_TOLERANCE_S = 1e-9


@dataclass
class Scene:
    """A robot and its markers loaded in a Meshcat viewer.

    Attributes:
        robot: The robot drawn (its URDF visuals and nominal model).
        viewer: The ``meshcat.Visualizer`` holding the scene.
        visualizer: Pinocchio's ``MeshcatVisualizer`` for the robot.
        ghost: ``MeshcatVisualizer`` for the reference posture, or None.
    """

    robot: Robot
    viewer: Any
    visualizer: Any
    ghost: Any | None = None

    def geometry_nodes(self, visualizer: Any | None = None) -> dict[str, str]:
        """``{geometry name: viewer path}`` of the robot's (or the ghost's) visuals."""
        viz = self.visualizer if visualizer is None else visualizer
        return {
            geometry.name: viz.getViewerNodeName(geometry, pin.GeometryType.VISUAL)
            for geometry in viz.visual_model.geometryObjects
        }


def build_scene(robot: Robot, viewer: Any, *, ghost: bool = True) -> Scene:
    """Load the robot, the ground, the markers and a side camera into ``viewer``.

    The camera looks along +y from CAMERA_DISTANCE_M on the −y side; meshcat's
    grid and axes are hidden (they would not follow the hip, see ROOT_NODE).

    Args:
        robot: The robot to draw (URDF visuals from :meth:`Robot.visual_model`).
        viewer: A ``meshcat.Visualizer``: live (``meshcat.Visualizer()``) or offline
            (:func:`offline_viewer`).
        ghost: Also load a translucent copy for the reference posture.

    Returns:
        The scene, robot at its neutral configuration; the markers are placed
        by the first frame (:func:`animate` or :func:`show_frame`).
    """
    require("meshcat")
    geometry = require("meshcat.geometry")
    transformations = require("meshcat.transformations")
    visualize = pinocchio_visualize()

    viewer[ROOT_NODE].delete()
    # meshcat's grid and axes would stay put while ROOT_NODE moves: the ruler replaces them.
    viewer["/Axes"].set_property("visible", False)
    viewer["/Grid"].set_property("visible", False)
    viewer["/Background"].set_property("top_color", list(BACKGROUND_RGB[0]))
    viewer["/Background"].set_property("bottom_color", list(BACKGROUND_RGB[1]))
    visual_model = robot.visual_model()
    visualizer = visualize.MeshcatVisualizer(robot.model, None, visual_model)
    visualizer.initViewer(viewer=viewer, loadModel=False)
    visualizer.loadViewerModel(rootNodeName=ROBOT_NODE)
    visualizer.display(robot.neutral_configuration())
    ghost_visualizer = None
    if ghost:
        ghost_visualizer = visualize.MeshcatVisualizer(robot.model, None, robot.visual_model())
        ghost_visualizer.initViewer(viewer=viewer, loadModel=False)
        ghost_visualizer.loadViewerModel(
            rootNodeName=GHOST_NODE, visual_color=list(COLORS_RGBA["ghost"])
        )
        ghost_visualizer.display(robot.neutral_configuration())

    def material(name: str) -> Any:
        rgba = COLORS_RGBA[name]
        color = int(rgba[0] * 255) << 16 | int(rgba[1] * 255) << 8 | int(rgba[2] * 255)
        return geometry.MeshBasicMaterial(color=color)

    x_from, x_to = _GROUND_X_M
    ground = geometry.Box([x_to - x_from, 2 * _GROUND_HALF_WIDTH_M, _GROUND_THICKNESS_M])
    viewer[GROUND_NODE].set_object(ground, material("ground"))
    # Top face 1 mm below z = 0, so markers and the ruler on z = 0 never z-fight with it.
    viewer[GROUND_NODE].set_transform(
        transformations.translation_matrix(
            [(x_from + x_to) / 2, 0.0, -_GROUND_THICKNESS_M / 2 - 1e-3]
        )
    )
    viewer[RULER_NODE].set_object(_ruler(geometry, material("ruler")))
    scale = size_scale(robot)
    sole = robot.spec.sole
    sole_center_x = sole.length_m / 2 - sole.heel_to_ankle_m
    for node in CONTACT_NODES.values():
        box = geometry.Box([sole.length_m, _SOLE_WIDTH_M * scale, _SOLE_THICKNESS_M])
        viewer[f"{node}/sole"].set_object(box, material("contact"))
        viewer[f"{node}/sole"].set_transform(
            transformations.translation_matrix([sole_center_x, 0.0, _SOLE_THICKNESS_M / 2])
        )
    # A unit-length bar: the animation scales it in x to the support interval.
    bar = geometry.Box([1.0, _SUPPORT_WIDTH_M, _SUPPORT_THICKNESS_M])
    viewer[f"{SUPPORT_NODE}/bar"].set_object(bar, material("support"))
    viewer[ZMP_NODE].set_object(geometry.Sphere(_ZMP_RADIUS_M * scale), material("zmp"))
    viewer[COM_NODE].set_object(geometry.Sphere(_COM_RADIUS_M * scale), material("com"))
    # Side view from −y: the camera object's position is (x, z, −y) about the origin.
    viewer[CAMERA_NODE].set_transform(np.eye(4))
    viewer[CAMERA_OBJECT_NODE].set_property(
        "position", [0.0, CAMERA_ELEVATION_M * scale, CAMERA_DISTANCE_M * scale]
    )
    viewer[ROOT_NODE].set_transform(_follow_transforms(np.zeros(1), scale)[0])
    return Scene(robot=robot, viewer=viewer, visualizer=visualizer, ghost=ghost_visualizer)


#: Most frames an animation or a live replay computes (each frame holds every node's pose).
MAX_FRAMES = 20_000


def frame_indices(t_s: np.ndarray, rate_hz: float, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Sample index shown at each frame k, at time ``t_s[0] + k / rate_hz``.

    Each frame shows the last sample at or before its time (the log is a
    zero-order hold), so frames are evenly spaced in time whatever the sample
    times are, and the animation plays at real speed.

    Raises:
        ConfigurationError: ``rate_hz`` is not a positive number, or the run at
            that rate needs more than ``max_frames`` frames (checked before any
            frame is computed).
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigurationError(
            f"animation rate {rate_hz} Hz is not a positive number", "use e.g. rate_hz=30"
        )
    if len(t_s) == 0:
        return np.zeros(0, dtype=int)
    duration_s = float(t_s[-1] - t_s[0])
    count = int(math.floor(duration_s * rate_hz + _TIME_TOLERANCE_S)) + 1
    if count > max_frames:
        raise ConfigurationError(
            f"{duration_s:.3g} s at {rate_hz:g} frames/s is {count:,} frames, more than the"
            f" {max_frames:,} an animation may hold",
            f"lower the rate to at most {max_frames / max(duration_s, 1e-9):.4g} Hz (30 Hz"
            " plays smoothly), or pass a larger max_frames to compute_frames",
        )
    times = t_s[0] + np.arange(count) / rate_hz
    indices = np.searchsorted(t_s, times + _TIME_TOLERANCE_S, side="right") - 1
    return np.clip(indices, 0, len(t_s) - 1)


@dataclass
class NodeTrack:
    """What one scene node does over the frames (None: not animated).

    Attributes:
        transform: Homogeneous transforms (F, 4, 4) in the node's parent frame.
        visible: Visibility (F,).
        scale: Scale (F, 3).
    """

    transform: np.ndarray | None = None
    visible: np.ndarray | None = None
    scale: np.ndarray | None = None


@dataclass
class Frames:
    """The animation, frame by frame, before it is written to a viewer.

    Attributes:
        rate_hz: Frames per second of playback (real speed).
        indices: Trajectory sample shown at each frame (F,).
        times_s: Trajectory time of each frame (F,) [s].
        nodes: Scene path → its track.
    """

    rate_hz: float
    indices: np.ndarray
    times_s: np.ndarray
    nodes: dict[str, NodeTrack] = field(default_factory=dict)

    def __len__(self) -> int:
        """Number of frames."""
        return int(self.indices.shape[0])


def compute_frames(
    scene: Scene, traj: Trajectory, rate_hz: float = 30.0, max_frames: int = MAX_FRAMES
) -> Frames:
    """Every node's transform and visibility at each frame of ``traj`` (see module doc).

    Raises:
        ConfigurationError: ``rate_hz`` is not positive or asks for more than
            ``max_frames`` frames, or ``traj.q`` does not fit the scene's robot.
    """
    robot = scene.robot
    if traj.q.ndim != 2 or traj.q.shape[1] != robot.model.nq:
        raise ConfigurationError(
            f"trajectory configurations have shape {traj.q.shape}, robot '{robot.name}'"
            f" has nq = {robot.model.nq}",
            "draw a trajectory with the robot that produced it (meta['robot_source'])",
        )
    indices = frame_indices(traj.t_s, rate_hz, max_frames)
    frames = Frames(rate_hz=rate_hz, indices=indices, times_s=traj.t_s[indices])
    count = len(indices)
    frames.nodes.update(_robot_tracks(scene.visualizer, traj.q[indices]))
    in_contact = traj.in_contact[indices].astype(bool)
    feet = traj.feet_position_m[indices]
    foot_y = _feet_lateral_m(robot)
    for i, side in enumerate(SIDES):
        frames.nodes[CONTACT_NODES[side]] = NodeTrack(
            transform=_translations(feet[:, i, 0], np.full(count, foot_y[side]), 0.0),
            visible=in_contact[:, i].copy(),
        )
    zmp_m = zmp_x(
        traj.feet_position_m, traj.contact_forces_N, traj.contact_moments_Nm, traj.in_contact
    )[indices]
    has_zmp = np.isfinite(zmp_m)
    frames.nodes[ZMP_NODE] = NodeTrack(
        transform=_translations(_hold_finite(zmp_m), np.zeros(count), _MARKER_HEIGHT_M),
        visible=has_zmp,
    )
    lower, upper = support_interval_m(feet[..., 0], in_contact, robot.spec.sole)
    supported = in_contact.any(axis=1)
    lower, upper = (
        _hold_finite(np.where(supported, lower, np.nan)),
        _hold_finite(np.where(supported, upper, np.nan)),
    )
    scale = np.ones((count, 3))
    scale[:, 0] = np.maximum(upper - lower, 1e-6)
    frames.nodes[SUPPORT_NODE] = NodeTrack(
        transform=_translations((lower + upper) / 2, np.zeros(count), _MARKER_HEIGHT_M / 2),
        visible=supported,
        scale=scale,
    )
    com = _com_positions_m(robot, traj.q[indices])
    frames.nodes[COM_NODE] = NodeTrack(
        transform=_translations(com[:, 0], np.zeros(count), _MARKER_HEIGHT_M)
    )
    frames.nodes[ROOT_NODE] = NodeTrack(
        transform=_follow_transforms(traj.hip_position_m[indices, 0], size_scale(robot))
    )
    if scene.ghost is not None:
        frames.nodes.update(
            _robot_tracks(scene.ghost, reference_configurations(robot, traj, indices))
        )
        frames.nodes[GHOST_NODE] = NodeTrack(visible=traj.phase[indices] != PHASE_CODES["fallen"])
    return frames


def reference_configurations(
    robot: Robot, traj: Trajectory, indices: np.ndarray | None = None
) -> np.ndarray:
    """Configurations q (len(indices), nq) of the reference posture θ_d at the given samples.

    θ_d is in the paper coordinates of the logged stance (in DSP the rear foot,
    pre-swap labels), so each posture is rooted at that stance foot's logged
    position.
    """
    rows = np.arange(len(traj)) if indices is None else np.asarray(indices)
    coords = {code: StanceCoordinates(robot, side) for side, code in SIDE_CODES.items()}
    zero = np.zeros(5)
    configurations = np.empty((len(rows), robot.model.nq))
    for k, n in enumerate(rows):
        stance = int(traj.stance[n])
        foot = traj.feet_position_m[n, stance]
        configurations[k], _ = coords[stance].to_generalized(traj.theta_d[n], zero, foot)
    return configurations


def _robot_tracks(visualizer: Any, configurations: np.ndarray) -> dict[str, NodeTrack]:
    """World transform of every visual geometry at each configuration."""
    visualize = pinocchio_visualize().meshcat_visualizer
    model, data = visualizer.model, visualizer.data
    visual_model, visual_data = visualizer.visual_model, visualizer.visual_data
    objects = list(visual_model.geometryObjects)
    transforms = np.empty((len(objects), len(configurations), 4, 4))
    for k, q in enumerate(configurations):
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, visual_model, visual_data)
        for g, geometry in enumerate(objects):
            placement = visual_data.oMg[g].homogeneous
            transforms[g, k] = visualize.applyScalingOnHomegeneousTransform(
                placement, geometry.meshScale
            )
    return {
        visualizer.getViewerNodeName(geometry, pin.GeometryType.VISUAL): NodeTrack(
            transform=transforms[g]
        )
        for g, geometry in enumerate(objects)
    }


def _follow_transforms(hip_x_m: np.ndarray, scale: float) -> np.ndarray:
    """ROOT_NODE placements (F, 4, 4) that bring (hip x, 0, target height) to the origin."""
    return _translations(-hip_x_m, np.zeros(len(hip_x_m)), -CAMERA_TARGET_HEIGHT_M * scale)


def _ruler(geometry: Any, material: Any) -> Any:
    """Lines across the ground every _RULER_SPACING_M, and its two edges, on z = 0."""
    x_from, x_to = _GROUND_X_M
    half = _GROUND_HALF_WIDTH_M
    xs = np.arange(x_from, x_to + 1e-9, _RULER_SPACING_M)
    ends = [((x, -half, 0.0), (x, half, 0.0)) for x in xs]
    ends += [((x_from, y, 0.0), (x_to, y, 0.0)) for y in (-half, half)]
    points = np.array([point for segment in ends for point in segment], dtype=np.float32)
    line_material = geometry.LineBasicMaterial(color=material.color)
    return geometry.LineSegments(geometry.PointsGeometry(points.T), line_material)


def _feet_lateral_m(robot: Robot) -> dict[str, float]:
    """World y of each point foot (constant for a planar model) [m]."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.neutral_configuration())
    return {side: float(data.oMf[robot.leg(side).foot_frame_id].translation[1]) for side in SIDES}


def _com_positions_m(robot: Robot, configurations: np.ndarray) -> np.ndarray:
    """World COM (F, 3) of the nominal robot at each configuration [m]."""
    data = robot.model.createData()
    com = [np.asarray(pin.centerOfMass(robot.model, data, q)) for q in configurations]
    return np.array(com).reshape(len(configurations), 3)


def _translations(x_m: np.ndarray, y_m: np.ndarray, z_m: float) -> np.ndarray:
    """Pure translations (F, 4, 4) to (x, y, z)."""
    transforms = np.tile(np.eye(4), (len(x_m), 1, 1))
    transforms[:, 0, 3] = x_m
    transforms[:, 1, 3] = y_m
    transforms[:, 2, 3] = z_m
    return transforms


def _hold_finite(values: np.ndarray) -> np.ndarray:
    """Replace NaN/inf by the last finite value (the first finite one at the start, else 0).

    A hidden marker still has interpolated keyframes; a NaN there would spread to
    the neighbouring visible frames.
    """
    out = np.asarray(values, dtype=float).copy()
    finite = np.isfinite(out)
    if not finite.any():
        return np.zeros_like(out)
    last = out[np.argmax(finite)]
    for k in range(len(out)):
        if finite[k]:
            last = out[k]
        else:
            out[k] = last
    return out


# -- writing frames to a viewer -----------------------------------------------------


def animate(scene: Scene, traj: Trajectory, rate_hz: float = 30.0) -> Any:
    """A ``meshcat.animation.Animation`` of ``traj`` at ``rate_hz`` frames per second.

    Frame k shows the sample at or just before ``t_s[0] + k / rate_hz``
    (:func:`frame_indices`); the clip's frame rate is ``rate_hz``, so it plays at
    real speed. Send it with ``scene.viewer.set_animation(anim)``.
    """
    animation_module = require("meshcat.animation")
    frames = compute_frames(scene, traj, rate_hz)
    animation = animation_module.Animation(default_framerate=rate_hz)
    for k in range(len(frames)):
        with animation.at_frame(scene.viewer, k) as frame:
            for path, track in frames.nodes.items():
                node = frame[path]
                if track.transform is not None:
                    node.set_transform(track.transform[k])
                if track.visible is not None:
                    node.set_property("visible", "boolean", bool(track.visible[k]))
                if track.scale is not None:
                    node.set_property("scale", "vector3", track.scale[k].tolist())
    return animation


def show_frame(viewer: Any, frames: Frames, k: int) -> None:
    """Set every animated node of ``viewer`` to its state at frame ``k``, by transforms only.

    A hidden node is scaled to nothing rather than sent ``visible = false``:
    meshcat's server keeps the last transform of a node but every property ever
    set, and replays them all to each browser that connects, so per-frame
    properties would pile up while a live viewer plays (or loops).
    """
    for path, track in frames.nodes.items():
        if track.transform is None and track.scale is None and track.visible is None:
            continue
        matrix = np.eye(4) if track.transform is None else track.transform[k].copy()
        scale = np.ones(3) if track.scale is None else track.scale[k].copy()
        if track.visible is not None and not track.visible[k]:
            scale *= _HIDDEN_SCALE
        matrix[:3, :3] = matrix[:3, :3] * scale  # R·diag(scale)
        viewer[path].set_transform(matrix)


def legend_html(traj: Trajectory, ghost: bool = True) -> str:
    """A one-line legend of the markers, naming the run."""
    swatches = []
    labels = [
        ("contact", "sole on the ground"),
        ("support", "support interval"),
        ("zmp", "ZMP"),
        ("com", "COM (ground)"),
    ]
    for name, label in labels + ([("ghost", "reference posture")] if ghost else []):
        r, g, b, _ = COLORS_RGBA[name]
        color = f"rgb({int(r * 255)}, {int(g * 255)}, {int(b * 255)})"
        swatches.append(f'<span style="color: {color}">&#9632;</span> {label}')
    run = " · ".join(html.escape(text) for text in (traj.record.scenario,
                                                      traj.record.controller.name))  # fmt: skip
    return f'<div id="bipedctl-legend">bipedctl {run} &nbsp; {" &nbsp; ".join(swatches)}</div>'


def write_html(
    robot: Robot,
    traj: Trajectory,
    path: str | Path,
    rate_hz: float = 30.0,
    ghost: bool = True,
) -> Path:
    """Write a self-contained ``animation.html`` of ``traj`` that plays offline.

    The page inlines meshcat's viewer script and the whole scene; it opens with no
    server and no network, plays at real speed and loops. Append ``#t=SECONDS``
    to its URL to open it paused at that time.

    Args:
        robot: The robot to draw (the nominal robot of the run).
        traj: The run.
        path: File to write (parent folders must exist).
        rate_hz: Animation frames per second.
        ghost: Also draw the reference posture.

    Returns:
        The path written.
    """
    path = Path(path)
    title = f"bipedctl: {traj.record.scenario}"
    viewer = offline_viewer(title=title, overlay_html=legend_html(traj, ghost))
    scene = build_scene(robot, viewer, ghost=ghost)
    viewer.set_animation(animate(scene, traj, rate_hz), play=True, repetitions=math.inf)
    path.write_text(viewer.static_html(), encoding="utf-8")
    return path
