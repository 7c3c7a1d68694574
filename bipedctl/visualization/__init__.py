"""Meshcat views of a run: a live viewer and a self-contained, offline ``animation.html``.

The scene holds the robot with its URDF visuals (through Pinocchio's
``MeshcatVisualizer``), the ground, and markers computed from the
:class:`~bipedctl.hybrid.trajectory.Trajectory`:

* **contact soles**: one flat box per foot, the spec's sole (``[sole]``, heel
  ``heel_to_ankle_m`` behind the point foot), shown only on samples where
  ``traj.in_contact`` holds that foot on the ground;
* **support interval**: the hull of the soles on the ground, where the ZMP must lie;
* **ZMP**: :func:`bipedctl.gait.zmp.zmp_x` of the logged foot forces, hidden where no
  normal force acts;
* **COM**: the ground projection of the nominal robot's centre of mass;
* **ghost** (optional): a translucent robot in the reference posture, θ_d of the
  current stance rooted at the stance foot (hidden once the robot has fallen).

A side camera looks along +y and follows the hip in x. Frames are taken at a
fixed ``rate_hz`` (the sample at or just before each frame time), so the
animation plays at real speed.

Meshcat keeps the scene in a server process and exports static HTML by asking
it. :class:`OfflineWindow` stands in for that server inside this process: it
keeps the same scene tree and renders the HTML with meshcat's bundled
``main.min.js`` inlined, so :func:`write_html` needs no subprocess, no port and
no network. The page accepts ``#t=SECONDS`` in its URL to open
paused at that instant.

meshcat is imported inside the functions that need it; if it (or one of its own
dependencies) is missing, :class:`VisualizationDependencyError` says what to
install.

Usage::

    from bipedctl.visualization import write_html, view_command
    write_html(robot, traj, "runs/paper/animation.html")   # offline, self-contained
    view_command("paper", loop=True)                        # live viewer until Ctrl-C
"""

from bipedctl.visualization._deps import ViewerError, VisualizationDependencyError
from bipedctl.visualization.live import (
    load_run,
    play,
    start_viewer,
    stop_viewer,
    view_command,
    wait_for_browser,
)
from bipedctl.visualization.offline import OfflineWindow, offline_viewer
from bipedctl.visualization.scene import (
    COM_NODE,
    CONTACT_NODES,
    GHOST_NODE,
    ROBOT_NODE,
    ROOT_NODE,
    SUPPORT_NODE,
    ZMP_NODE,
    Frames,
    NodeTrack,
    Scene,
    animate,
    build_scene,
    compute_frames,
    frame_indices,
    reference_configurations,
    show_frame,
    write_html,
)

__all__ = [
    "COM_NODE",
    "CONTACT_NODES",
    "GHOST_NODE",
    "ROBOT_NODE",
    "ROOT_NODE",
    "SUPPORT_NODE",
    "ZMP_NODE",
    "Frames",
    "NodeTrack",
    "OfflineWindow",
    "Scene",
    "ViewerError",
    "VisualizationDependencyError",
    "animate",
    "build_scene",
    "compute_frames",
    "frame_indices",
    "load_run",
    "offline_viewer",
    "play",
    "reference_configurations",
    "show_frame",
    "start_viewer",
    "stop_viewer",
    "view_command",
    "wait_for_browser",
    "write_html",
]
