"""Render an HTML page (a static meshcat scene, or a live viewer on 127.0.0.1) to PNG in headless Chromium.

Chromium runs headless with WebGL in software (SwiftShader), a fresh throw-away
profile, and everything that could talk to the network switched off: no
background networking, component updates, sync, QUIC, pings or metrics, and a
host resolver that resolves no name but 127.0.0.1, so nothing leaves the
machine; the page is a ``file://`` URL (or a live viewer's ``http://127.0.0.1:...``).
``--virtual-time-budget`` lets the page run its scripts (meshcat replays the
scene) before the shot is taken; with an animation, virtual time also advances
its clock, so pages meant for a fixed pose should be static scenes.
"""

from __future__ import annotations

import logging
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

logger = logging.getLogger(__name__)

#: Executable names tried, in order (Debian's package installs ``chromium``).
LOOPBACK = "http://127.0.0.1:"
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--disable-default-apps",
    "--disable-extensions",
    "--disable-domain-reliability",
    "--disable-client-side-phishing-detection",
    "--disable-breakpad",
    "--disable-crash-reporter",
    "--metrics-recording-only",
    "--no-pings",
    "--hide-scrollbars",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)


class ScreenshotError(RuntimeError):
    """Chromium is missing, failed, or wrote no image."""


class _Timeout(ScreenshotError):
    pass


def find_chromium() -> str | None:
    """Path of a Chromium executable on PATH (``$CLOSED_LOOP_CHROMIUM`` first if set), or None."""
    candidates = [os.environ["CLOSED_LOOP_CHROMIUM"]] if os.environ.get("CLOSED_LOOP_CHROMIUM") else []
    for name in (*candidates, *CHROMIUM_NAMES):
        path = shutil.which(name)
        if path:
            return path
    return None


def render_png(
    page: str | Path,
    png_path: str | Path,
    *,
    size: tuple[int, int] = (800, 600),
    budget_ms: int = 5000,
    timeout_s: float = 60.0,
    chromium: str | None = None,
) -> Path:
    """Screenshot ``page`` (an HTML file, or a URL starting with ``http://127.0.0.1:``)
    into ``png_path`` (``size`` = width, height in pixels).

    ``budget_ms`` is the page's virtual time before the shot (below about 1 s Chromium
    may hang while the page loads; a timed-out run is retried once with twice the
    budget). Raises :class:`ScreenshotError` when no Chromium is found, when it
    fails or times out (``timeout_s`` per run), or when it writes no PNG.
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise ScreenshotError(
            "no Chromium found (tried " + ", ".join(CHROMIUM_NAMES) + "); on Debian: apt-get install chromium"
        )
    if isinstance(page, str) and page.startswith(("http://", "https://")):
        if not page.startswith(LOOPBACK):
            raise ScreenshotError(f"only pages on {LOOPBACK}... can be rendered, not '{page}'")
        url = page
    else:
        page = Path(page).resolve()
        if not page.is_file():
            raise ScreenshotError(f"no HTML page at '{page}'")
        url = page.as_uri()
    png_path = Path(png_path).resolve()
    png_path.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="closed-loop-chromium-") as profile:
        cmd = [
            exe,
            *_FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={budget_ms}",
            f"--screenshot={png_path}",
            url,
        ]
        logger.info("rendering %s -> %s", url, png_path)
        try:
            returncode, stderr = _run(cmd, timeout_s, exe)
        except _Timeout:
            # Chromium can hang when the virtual-time budget runs out while the page still
            # loads; one retry with twice the budget and a fresh profile.
            logger.warning("Chromium timed out on %s; retrying once with a %d ms budget", url, 2 * budget_ms)
            shutil.rmtree(profile, ignore_errors=True)
            os.makedirs(profile, exist_ok=True)
            cmd[cmd.index(f"--virtual-time-budget={budget_ms}")] = f"--virtual-time-budget={2 * budget_ms}"
            returncode, stderr = _run(cmd, timeout_s, exe)
    if returncode != 0 or not png_path.is_file():
        tail = stderr.strip().splitlines()[-3:]
        raise ScreenshotError(
            f"Chromium exited with status {returncode} and "
            + ("wrote the image anyway" if png_path.is_file() else "wrote no image")
            + (": " + " | ".join(tail) if tail else "")
        )
    return png_path


def _run(cmd: list[str], timeout_s: float, exe: str) -> tuple[int, str]:
    """Run Chromium in its own process group; on timeout kill the whole group (no orphan helpers)."""
    try:
        proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=True,
        )
    except OSError as exc:
        raise ScreenshotError(f"cannot run Chromium '{exe}': {exc}") from None
    try:
        _, stderr = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        _kill_group(proc.pid)
        proc.communicate()
        raise _Timeout(f"Chromium timed out after {timeout_s} s rendering {cmd[-1]}") from None
    finally:
        _kill_group(proc.pid)  # helpers still alive after the browser exited
    return proc.returncode, stderr or ""


def _kill_group(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
