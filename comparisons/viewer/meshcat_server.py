"""A meshcat server that listens on 127.0.0.1 only, run as a child process.

meshcat's own server (``meshcat.servers.zmqserver``) binds its ZeroMQ socket to
127.0.0.1 but its web server (viewer page and websocket) to every interface.
Here the same bridge is started with the web server bound to 127.0.0.1 too, so
nothing is reachable from outside the machine. :class:`LoopbackServer` starts it
(``python -m comparisons.viewer.meshcat_server``), reads the two URLs it prints, and
stops it (SIGKILL to the child it started, then ``wait``) on :meth:`close`.
"""

from __future__ import annotations

import subprocess
import sys

HOST = "127.0.0.1"
START_TIMEOUT_S = 30.0


class LoopbackServer:
    """The child meshcat server: ``zmq_url`` for ``meshcat.Visualizer(zmq_url=...)``, ``web_url`` for people."""

    def __init__(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-m", "comparisons.viewer.meshcat_server"],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            start_new_session=True,  # Ctrl-C in the terminal goes to the command, which then closes us
        )
        try:
            self.zmq_url = self._read("zmq_url=")
            self.web_url = self._read("web_url=")
        except Exception:
            self.close()
            raise

    def _read(self, prefix: str) -> str:
        line = self.process.stdout.readline().strip()
        if not line.startswith(prefix):
            raise RuntimeError(f"the meshcat server did not start (expected {prefix}..., got {line!r})")
        return line[len(prefix):]

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()


def main() -> None:
    """Run the bridge with its web server on 127.0.0.1 and print ``zmq_url=...``, ``web_url=...``."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from meshcat.servers import zmqserver

    class Bridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kw: listen(port, address=HOST, **kw)
            return app

    bridge = Bridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
