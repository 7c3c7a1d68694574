"""An in-process stand-in for meshcat's server, so static HTML needs no subprocess or port.

meshcat's server keeps every command it receives in a scene tree and builds
static HTML from it (``Visualizer.static_html()`` asks the server). An
:class:`OfflineWindow` keeps the same tree in this process and renders the page
itself, with meshcat's bundled ``main.min.js`` inlined: the page opens offline.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from bipedctl.visualization._deps import ViewerError, VisualizationDependencyError, require

_HTML_TEMPLATE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#bipedctl-legend {{
  position: fixed; left: 8px; bottom: 8px; padding: 4px 8px;
  font: 12px sans-serif; background: rgba(255, 255, 255, 0.75); border-radius: 4px;
}}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
{overlay}
<script>
{main_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var commands = {commands};
  for (var i = 0; i < commands.length; i++) {{
    var text = atob(commands[i]);
    var bytes = new Uint8Array(text.length);
    for (var j = 0; j < text.length; j++) bytes[j] = text.charCodeAt(j);
    viewer.handle_command_bytearray(bytes);
  }}
  // "#t=0.35" in the URL: open paused at t = 0.35 s of the animation.
  var match = /[#&]t=([0-9.]+)/.exec(window.location.hash);
  if (match) {{
    viewer.animator.pause();
    viewer.animator.seek(parseFloat(match[1]));
  }}
}})();
</script>
</body>
</html>
"""


class OfflineWindow:
    """Stand-in for meshcat's ``ViewerWindow`` that keeps the scene in this process.

    meshcat's server keeps every command it receives in a scene tree and builds
    static HTML from it; this class keeps the same tree (same replacement rules:
    ``set_object`` resets the node's properties, ``delete`` drops a subtree) so
    ``meshcat.Visualizer(window=OfflineWindow()).static_html()`` works with no
    server. The page inlines meshcat's bundled viewer and applies the commands in
    order, synchronously.

    Attributes:
        title: HTML page title.
        overlay_html: HTML inserted over the viewer (a legend), or "".
        tree: The scene tree (``meshcat.servers.tree.SceneTree``).
        server_proc: Always None (no server process).
        web_url: Always None (nothing is served).
    """

    server_proc = None
    web_url = None

    def __init__(self, title: str = "MeshCat", overlay_html: str = "") -> None:
        """Start with an empty scene tree."""
        self._tree_module = require("meshcat.servers.tree")
        self._msgpack = require("umsgpack")
        self.title = title
        self.overlay_html = overlay_html
        self.tree: Any = self._tree_module.SceneTree()

    def send(self, command: Any) -> None:
        """Record a meshcat command (anything with ``lower()``) as the server would."""
        data = command.lower()
        packed = self._msgpack.packb(data)
        path = [part for part in data["path"].split("/") if part]
        node = self._tree_module.find_node(self.tree, path)
        kind = data["type"]
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        elif kind == "delete":
            if path:
                parent = self._tree_module.find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = self._tree_module.SceneTree()
        else:
            raise ViewerError(
                f"an offline Meshcat window cannot handle the command '{kind}'",
                "use a live viewer (meshcat.Visualizer()) for images and controls",
            )

    def commands(self) -> list[bytes]:
        """The scene as msgpack commands, in the order a browser should apply them.

        Animations come last. meshcat's server replays a node's animation with the
        node, and the root (where ``set_animation`` lands) comes first; the
        animation mixer then records the default state of every target as its
        "original" value and, for a boolean track such as ``visible``, skips
        writing a value equal to it, so a later ``visible = false`` would stick.
        """
        packed, animations = [], []
        for node in self._tree_module.walk(self.tree):
            if node.object is not None:
                packed.append(node.object)
            packed.extend(node.properties)
            if node.transform is not None:
                packed.append(node.transform)
            if node.animation is not None:
                animations.append(node.animation)
        return packed + animations

    def get_scene(self) -> str:
        """Self-contained HTML of the scene (what ``Visualizer.static_html()`` returns)."""
        viewer_js = _viewer_js_path().read_text(encoding="utf-8")
        encoded = [base64.b64encode(blob).decode("ascii") for blob in self.commands()]
        return _HTML_TEMPLATE.format(
            title=html.escape(self.title),
            overlay=self.overlay_html,
            main_js=viewer_js,
            commands=json.dumps(encoded),
        )

    def open(self) -> OfflineWindow:
        """Refuse: there is no server to open in a browser."""
        raise ViewerError(
            "an offline Meshcat window has no URL to open",
            "write the scene with write_html() and open that file, or use play()",
        )

    def get_image(self) -> Any:
        """Refuse: rendering needs a browser connected to a live server."""
        raise ViewerError(
            "an offline Meshcat window cannot capture images",
            "open the HTML from write_html() in a browser",
        )

    def connect_zmq(self) -> None:
        """Nothing to connect to."""


def _viewer_js_path() -> Path:
    """The viewer script bundled with meshcat (``meshcat/viewer/dist/main.min.js``)."""
    meshcat = require("meshcat")
    path = Path(str(meshcat.__file__)).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise VisualizationDependencyError(
            f"meshcat's bundled viewer '{path}' is missing",
            "reinstall meshcat: pip install --force-reinstall 'meshcat>=0.3.2'",
        )
    return path


def offline_viewer(title: str = "MeshCat", overlay_html: str = "") -> Any:
    """A ``meshcat.Visualizer`` backed by an :class:`OfflineWindow` (no server, no port)."""
    meshcat = require("meshcat")
    return meshcat.Visualizer(window=OfflineWindow(title, overlay_html))
