"""Self-contained meshcat pages without a server: record a scene, write it as static HTML.

``meshcat.Visualizer(window=OfflineWindow())`` accepts every drawing command a
live viewer does (``set_object``, ``set_transform``, ``set_property``,
``set_animation``, ``delete``) and keeps the scene tree the way meshcat's own
server does (:mod:`meshcat.servers.tree`, later commands replace earlier ones on
the same node). :meth:`OfflineWindow.get_scene` - hence
``Visualizer.static_html()`` - returns one HTML page with meshcat's viewer
JavaScript inlined and the commands embedded as ``data:`` URLs, exactly as the
meshcat server's ``get_scene`` builds it, so the page opens from ``file://``
with no server and fetches nothing from the network.

On top of meshcat's page, an optional text panel (top left) shows per-frame
lines: the panel reads the animation clock (``viewer.animator.time``, s) and
shows the last frame whose time is not later, so the numbers follow the
animation controls (play, pause, time scrubber).
"""

from __future__ import annotations

import html
import json
import os
from collections.abc import Sequence

import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk
from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title></head>
<body>
<div id="meshcat-pane"></div>
{overlay}
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
{overlay_js}
<style>
body {{margin: 0;}}
#meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden;}}
#pps3-overlay {{position: absolute; left: 8px; top: 8px; margin: 0; padding: 6px 8px; z-index: 10;
  font: 11px/1.25 monospace; color: #111; background: rgba(255, 255, 255, 0.7); pointer-events: none;}}
</style>
</body>
</html>
"""

_OVERLAY_JS = """<script>
(function () {
  var frames = %s;
  var panel = document.getElementById("pps3-overlay");
  var shown = -1;
  function update() {
    var t = (viewer.animator && viewer.animator.time) || 0.0;
    var i = 0;
    while (i + 1 < frames.t.length && frames.t[i + 1] <= t + 1e-9) { i++; }
    if (i !== shown) { panel.textContent = frames.text[i]; shown = i; }
  }
  update();
  setInterval(update, 50);
})();
</script>"""


class OfflineWindow:
    """A meshcat "window" that records the scene instead of talking to a server.

    ``overlay_times`` (s, increasing, relative to the animation start) and
    ``overlay_text`` (one string per frame) set the text panel; empty = no panel.
    """

    def __init__(self, title: str = "MeshCat") -> None:
        self.tree = SceneTree()
        self.title = title
        self.overlay_times: list[float] = []
        self.overlay_text: list[str] = []
        self.web_url = None  # no server

    def set_overlay(self, times: Sequence[float], text: Sequence[str]) -> None:
        if len(times) != len(text) or not text:
            raise ValueError("overlay needs one text per frame time, at least one")
        self.overlay_times = [float(t) for t in times]
        self.overlay_text = [str(s) for s in text]

    def send(self, command) -> None:
        """Record one meshcat command (what the server's ``handle_zmq`` stores)."""
        data = command.lower()
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        blob = umsgpack.packb(data)
        if kind == "delete":
            if not path:
                self.tree = SceneTree()
            else:
                parent = find_node(self.tree, path[:-1])
                if path[-1] in parent:
                    del parent[path[-1]]
            return
        node = find_node(self.tree, path)
        if kind == "set_transform":
            node.transform = blob
        elif kind == "set_object":
            node.object = blob
            node.properties = []
        elif kind == "set_property":
            node.properties.append(blob)
        elif kind == "set_animation":
            node.animation = blob
        else:
            raise ValueError(f"unsupported meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The recorded msgpack blobs, in the order the page replays them."""
        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            for blob in (node.transform, node.animation):
                if blob is not None:
                    out.append(blob)
        return out

    def get_scene(self) -> str:
        """The static HTML page of the recorded scene (what ``Visualizer.static_html()`` returns)."""
        with open(os.path.join(VIEWER_ROOT, "main.min.js"), encoding="utf-8") as fh:
            viewer_js = fh.read()
        overlay = overlay_js = ""
        if self.overlay_text:
            overlay = f'<pre id="pps3-overlay">{html.escape(self.overlay_text[0])}</pre>'
            frames = json.dumps({"t": self.overlay_times, "text": self.overlay_text})
            overlay_js = _OVERLAY_JS % frames.replace("</", "<\\/")
        return _PAGE.format(
            title=html.escape(self.title),
            overlay=overlay,
            viewer_js=viewer_js,
            commands="".join(create_command(blob) for blob in self.commands()),
            overlay_js=overlay_js,
        )

    def close(self) -> None:  # same interface as a live window
        pass
