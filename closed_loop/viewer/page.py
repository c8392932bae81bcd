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
animation controls (play, pause, time scrubber). :func:`page` builds both the
offline page (scene and panel data inlined) and the live viewer's page
(:mod:`closed_loop.viewer.server`: the scene over the websocket, the panel
data fetched from the server, :data:`OVERLAY_URL`).

meshcat names every geometry, material and texture with a random UUID; the
recorder replaces them, in order of first appearance, by fixed ones
(:func:`stable_ids`), so the same scene always gives the same page, byte for byte.
"""

from __future__ import annotations

import html
import json
import os
import re
import uuid
from collections.abc import Sequence

import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk
from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

#: where the live viewer's page fetches the panel's frames, below the server's secret root ``/TOKEN``:
#: ``?since=V`` answers 204 (no content) while the frames are still those of version V, else JSON
#: ``{"version": V, "frames": {"t": [...], "text": [...]}}``
OVERLAY_URL = "/closed-loop/overlay.json"

_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title></head>
<body>
<div id="meshcat-pane"></div>
{overlay}
{viewer_script}
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
{overlay_js}
<style>
body {{margin: 0;}}
#meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden;}}
#values-overlay {{position: absolute; left: 8px; top: 8px; margin: 0; padding: 6px 8px; z-index: 10;
  font: 10px/1.25 monospace; color: #111; background: rgba(255, 255, 255, 0.7); pointer-events: none;}}
</style>
</body>
</html>
"""

_OVERLAY_JS = """<script>
(function () {
  var frames = %s;
  var source = %s;
  var panel = document.getElementById("values-overlay");
  var shown = -1;
  function update() {
    if (!frames.text.length) { return; }
    var t = (viewer.animator && viewer.animator.time) || 0.0;
    var i = 0;
    while (i + 1 < frames.t.length && frames.t[i + 1] <= t + 1e-9) { i++; }
    if (i !== shown) { panel.textContent = frames.text[i]; panel.style.display = ""; shown = i; }
  }
  var version = -1;
  function load() {  // the server answers 204 while its frames are those of `version`
    fetch(source + "?since=" + version, {cache: "no-store"})
      .then(function (r) { return r.status === 200 ? r.json() : null; })
      .then(function (d) {
        if (d && d.frames && d.frames.text) { version = d.version; frames = d.frames; shown = -1; update(); }
      })
      .catch(function () {});
  }
  if (source) { load(); setInterval(load, 1000); }
  update();
  setInterval(update, 50);
})();
</script>"""


def _js_data(x) -> str:
    """``x`` as a JavaScript literal safe inside a <script> element."""
    return json.dumps(x).replace("</", "<\\/")


def page(title: str, commands: str, texts: Sequence[str] = (), times: Sequence[float] = (),
         live: bool = False) -> str:
    """The viewer page: meshcat's viewer, ``commands`` (JavaScript run after it is created) and the panel.

    Offline (``live=False``) meshcat's JavaScript and the panel's frames (``times`` in s, one of
    ``texts`` each; none = no panel) are inlined. Live, the page loads ``main.min.js`` from the
    server beside it and fetches the frames from :data:`OVERLAY_URL` below the page's root (the panel stays hidden until
    there are some)."""
    if live:
        viewer_script = '<script src="main.min.js"></script>'
        frames: dict = {"t": [], "text": []}
    else:
        with open(os.path.join(VIEWER_ROOT, "main.min.js"), encoding="utf-8") as fh:
            viewer_script = f"<script>\n{fh.read()}\n</script>"
        frames = {"t": [float(t) for t in times], "text": [str(x) for x in texts]}
    overlay = overlay_js = ""
    if live or frames["text"]:
        first = frames["text"][0] if frames["text"] else ""
        hidden = "" if first else ' style="display: none"'
        overlay = f'<pre id="values-overlay"{hidden}>{html.escape(first)}</pre>'
        source = ".." + OVERLAY_URL if live else None  # relative: the live page is at /TOKEN/static/
        overlay_js = _OVERLAY_JS % (_js_data(frames), _js_data(source))
    return _PAGE.format(title=html.escape(title), overlay=overlay, viewer_script=viewer_script,
                        commands=commands, overlay_js=overlay_js)


_UUID = re.compile(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def stable_ids(data, ids: dict[str, str]):
    """``data`` (a meshcat command as nested dicts and lists) with every UUID string replaced by a fixed
    one, numbered in order of first appearance (``ids`` maps the originals and is updated)."""
    if isinstance(data, dict):
        return {k: stable_ids(v, ids) for k, v in data.items()}
    if isinstance(data, list):
        return [stable_ids(v, ids) for v in data]
    if isinstance(data, str) and len(data) == 36 and _UUID.fullmatch(data.encode()):
        if data not in ids:
            ids[data] = str(uuid.UUID(int=len(ids) + 1))
        return ids[data]
    return data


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
        self._ids: dict[str, str] = {}

    def set_overlay(self, times: Sequence[float], text: Sequence[str]) -> None:
        if len(times) != len(text) or not text:
            raise ValueError("overlay needs one text per frame time, at least one")
        self.overlay_times = [float(t) for t in times]
        self.overlay_text = [str(s) for s in text]

    def send(self, command) -> None:
        """Record one meshcat command (what the server's ``handle_zmq`` stores)."""
        data = stable_ids(command.lower(), self._ids)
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
        commands = "".join(create_command(blob) for blob in self.commands())
        return page(self.title, commands, self.overlay_text, self.overlay_times)

    def close(self) -> None:  # same interface as a live window
        pass
