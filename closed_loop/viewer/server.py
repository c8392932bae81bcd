"""A private meshcat server for one command: loopback only, one secret URL, a control channel no one else
can open, gone with the command that started it.

meshcat's own server (``meshcat.servers.zmqserver``) listens for drawing commands on a ZeroMQ TCP port
(any local user can connect and drive the scene) and serves its page and websocket for any ``Host`` and
``Origin`` (a web page the user visits can reach it through DNS rebinding). :class:`LoopbackServer` runs
the same bridge (meshcat's :class:`~meshcat.servers.zmqserver.ZMQWebSocketBridge`, its scene tree and
commands) in a child process (``python -m closed_loop.viewer.server``) with four changes:

- **Control channel**: a ZeroMQ ``ipc://`` socket in a fresh directory of mode 0700
  (:func:`tempfile.mkdtemp`), so only the user who started it (and root) can connect; no TCP port but the
  web server's.
- **Web server**: bound to 127.0.0.1 on a port the kernel picks, every path under a secret token
  (:func:`secrets.token_urlsafe`, 256 bits): ``http://127.0.0.1:PORT/TOKEN/static/`` is the page,
  ``/TOKEN/ws`` its websocket, ``/TOKEN`` + :data:`~closed_loop.viewer.page.OVERLAY_URL` the values panel's
  frames. A request is refused (403, nothing served) unless its ``Host`` header is ``127.0.0.1:PORT`` or
  ``localhost:PORT`` (a DNS-rebound name is not), its path carries the token, and, for the websocket, its
  ``Origin`` (when sent) is the page's own, ``http://127.0.0.1:PORT`` or ``http://localhost:PORT``.
- **Lifetime**: the child stops within :data:`PARENT_POLL_S` once its parent process is gone, however the
  parent ended (SIGKILL included): it polls :func:`os.getppid` (a dead parent's children are re-parented).
  SIGTERM stops it too; it removes its socket directory on the way out, and :meth:`LoopbackServer.close`
  removes it in any case.
- **Panel**: :meth:`LoopbackWindow.set_overlay` sends the values panel's frames (a ZeroMQ command of this
  server only, :data:`OVERLAY_COMMAND`); the page polls them (:func:`closed_loop.viewer.page.page`).

The token reaches the parent through the child's standard output (a pipe), never the command line or the
environment (which other processes can read in ``/proc``).
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import tornado.httpserver
import tornado.ioloop
import tornado.netutil
import tornado.web
from meshcat.visualizer import ViewerWindow

with warnings.catch_warnings():  # meshcat's server module imports a deprecated pyzmq module
    warnings.simplefilter("ignore", DeprecationWarning)
    from meshcat.servers import zmqserver
    from meshcat.servers.tree import SceneTree

from closed_loop.viewer.page import OVERLAY_URL, page

HOST = "127.0.0.1"
#: how often the server checks that the process that started it is still alive, s
PARENT_POLL_S = 0.2
#: the ZeroMQ command that sets the panel's frames (JSON ``{"t": [...], "text": [...]}``); ours only
OVERLAY_COMMAND = b"closed_loop_overlay"
#: the control socket's file name inside the private directory
SOCKET_NAME = "control"


class LoopbackWindow(ViewerWindow):
    """meshcat's client window for :class:`LoopbackServer`, which also takes the values panel's frames."""

    def __init__(self, zmq_url: str) -> None:
        super().__init__(zmq_url, start_server=False, server_args=[])

    def set_overlay(self, times: Sequence[float], text: Sequence[str]) -> None:
        """Show ``text[i]`` in the page's panel from animation time ``times[i]`` (s) on."""
        if len(times) != len(text) or not text:
            raise ValueError("overlay needs one text per frame time, at least one")
        frames = {"t": [float(t) for t in times], "text": [str(x) for x in text]}
        self.zmq_socket.send_multipart([OVERLAY_COMMAND, b"", json.dumps(frames).encode("utf-8")])
        self.zmq_socket.recv()


class LoopbackServer:
    """The child meshcat server: ``zmq_url`` (``ipc://``, private) for ``meshcat.Visualizer(zmq_url=...)``,
    ``web_url`` (with its secret token) for the user's browser; :meth:`close` stops it."""

    def __init__(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-m", "closed_loop.viewer.server", str(os.getpid())],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            start_new_session=True,  # Ctrl-C in the terminal goes to the command, which then closes us
        )
        self.zmq_url = self.web_url = ""
        try:
            self.zmq_url = self._read("zmq_url=")
            self.web_url = self._read("web_url=")
        except Exception:
            self.close()
            raise

    @property
    def socket_dir(self) -> Path | None:
        """The private directory of the control socket (None before the server said where)."""
        return Path(self.zmq_url.removeprefix("ipc://")).parent if self.zmq_url else None

    def _read(self, prefix: str) -> str:
        line = self.process.stdout.readline().strip()
        if not line.startswith(prefix):
            raise RuntimeError(f"the meshcat server did not start (expected {prefix}..., got {line!r})")
        return line[len(prefix):]

    def close(self) -> None:
        """Stop the server (SIGTERM, then SIGKILL after 5 s) and remove its socket directory."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
        self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()
        if self.socket_dir is not None:
            shutil.rmtree(self.socket_dir, ignore_errors=True)


@dataclass(frozen=True)
class Access:
    """Who may use the web server: the secret path prefix, the ``Host`` values and websocket origins."""

    token: str
    hosts: frozenset[str]  #: ``127.0.0.1:PORT``, ``localhost:PORT``
    origins: frozenset[str]  #: ``http://`` + each host

    @classmethod
    def for_port(cls, port: int) -> Access:
        hosts = frozenset({f"{HOST}:{port}", f"localhost:{port}"})
        return cls(secrets.token_urlsafe(32), hosts, frozenset(f"http://{h}" for h in hosts))

    def allows(self, host: str, token: str) -> bool:
        return host in self.hosts and secrets.compare_digest(token.encode(), self.token.encode())


class _Guarded(tornado.web.RequestHandler):
    """Refuse (403) a request for another host name (DNS rebinding) or without the token."""

    def initialize(self, access: Access, **kwargs) -> None:
        self.access = access
        super().initialize(**kwargs)

    def prepare(self):
        if not self.access.allows(self.request.host, self.path_kwargs.get("token", "")):
            raise tornado.web.HTTPError(403)
        self.set_header("Cache-Control", "no-store")
        self.set_header("Referrer-Policy", "no-referrer")
        self.set_header("X-Content-Type-Options", "nosniff")


class _LivePage(_Guarded):
    def get(self, token):
        self.set_header("Content-Type", "text/html; charset=utf-8")
        connect = 'viewer.connect(new URL("../ws", location.href).href.replace(/^http/, "ws"));'
        self.write(page("closed-loop view", connect, live=True))


class _Overlay(_Guarded):
    def initialize(self, access: Access, bridge) -> None:
        super().initialize(access)
        self.bridge = bridge

    def get(self, token):
        version, frames = self.bridge.overlay
        if self.get_argument("since", None) == str(version):
            self.set_status(204)  # unchanged: the page keeps what it has (the frames can be megabytes)
            return
        self.set_header("Content-Type", "application/json")
        self.write(b'{"version": %d, "frames": %s}' % (version, frames))


class _Static(_Guarded, zmqserver.StaticFileHandlerNoCache):
    def get(self, token, path, include_body=True):
        return super().get(path, include_body)


class _Socket(_Guarded, zmqserver.WebSocketHandler):
    def prepare(self):
        super().prepare()
        origin = self.request.headers.get("Origin")
        if origin is not None and origin not in self.access.origins:
            raise tornado.web.HTTPError(403)

    def check_origin(self, origin):
        return origin in self.access.origins

    def open(self, token):
        super().open()


class _Refused(tornado.web.RequestHandler):
    def prepare(self):
        raise tornado.web.HTTPError(403)


class Bridge(zmqserver.ZMQWebSocketBridge):
    """meshcat's bridge (its scene tree and commands) on a given control socket and listening sockets,
    with the guarded routes above and the panel's frames (:data:`OVERLAY_COMMAND`)."""

    overlay = (0, b'{"t": [], "text": []}')  #: (version, frames as JSON)

    def __init__(self, zmq_url: str, sockets: list[socket.socket], access: Access) -> None:
        # meshcat's __init__ without its TCP ports
        self.host = HOST
        self.websocket_pool = set()
        self.tree = SceneTree()
        self.ioloop = tornado.ioloop.IOLoop.current()
        self.zmq_socket, self.zmq_stream, self.zmq_url = self.setup_zmq(zmq_url)
        guard = {"access": access}
        self.app = tornado.web.Application([
            (r"/(?P<token>[^/]+)/static/(?:index\.html)?", _LivePage, guard),
            (r"/(?P<token>[^/]+)" + re.escape(OVERLAY_URL), _Overlay, {**guard, "bridge": self}),
            (r"/(?P<token>[^/]+)/static/(?P<path>.*)", _Static,
             {**guard, "path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}),
            (r"/(?P<token>[^/]+)/ws", _Socket, {**guard, "bridge": self}),
            (r".*", _Refused),
        ])
        self.server = tornado.httpserver.HTTPServer(self.app)
        self.server.add_sockets(sockets)
        self.fileserver_port = sockets[0].getsockname()[1]
        self.web_url = f"http://{HOST}:{self.fileserver_port}/{access.token}/static/"

    def handle_zmq(self, frames):
        if frames[0] == OVERLAY_COMMAND:
            self.overlay = (self.overlay[0] + 1, frames[2])
            self.zmq_socket.send(b"ok")
        else:
            super().handle_zmq(frames)


def _private_directory() -> str:
    """A fresh directory of mode 0700 (:func:`tempfile.mkdtemp`) short enough for a socket path (107 bytes)."""
    directory = tempfile.mkdtemp(prefix="closed-loop-viewer-")
    if len(directory) > 90:
        os.rmdir(directory)
        directory = tempfile.mkdtemp(prefix="closed-loop-viewer-", dir="/tmp")
    return directory


def main(argv: Sequence[str] | None = None) -> None:
    """Run the bridge for the parent process ``argv[0]`` (pid); print ``zmq_url=...`` and ``web_url=...``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parent = int(argv[0]) if argv else os.getppid()
    if os.getppid() != parent:  # the parent died before we started
        return
    sockets = tornado.netutil.bind_sockets(0, HOST, family=socket.AF_INET)
    access = Access.for_port(sockets[0].getsockname()[1])
    directory = _private_directory()
    try:
        bridge = Bridge(f"ipc://{directory}/{SOCKET_NAME}", sockets, access)
        loop = bridge.ioloop

        def check_parent():
            if os.getppid() != parent:
                loop.stop()

        loop.asyncio_loop.add_signal_handler(signal.SIGTERM, loop.stop)
        tornado.ioloop.PeriodicCallback(check_parent, PARENT_POLL_S * 1e3).start()
        print(f"zmq_url={bridge.zmq_url}")
        print(f"web_url={bridge.web_url}", flush=True)
        try:
            bridge.run()
        except KeyboardInterrupt:
            pass
    finally:
        shutil.rmtree(directory, ignore_errors=True)


if __name__ == "__main__":
    main()
