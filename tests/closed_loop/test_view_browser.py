"""``closed-loop view`` pages in a real browser (headless Chromium): every fixture, from URDF and from MJCF, and
models with visual geometry of every kind, render offline with the whole mechanism in the frame."""

from __future__ import annotations

from pathlib import Path

import meshcat
import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

import closed_loop as cl
from closed_loop.cli.main import main
from closed_loop.viewer import frames as view_frames
from closed_loop.viewer import geometry, scene, screenshot
from closed_loop.viewer.page import OfflineWindow

from test_view import FIXTURES, MODELS, dressed_mjcf, dressed_urdf

SIZE = (800, 600)
PANEL = (slice(0, 200), slice(0, 440))  #: the values panel's corner (top left), left out of the comparisons



def shoot(page, png: Path, chromium) -> np.ndarray:
    return np.asarray(Image.open(screenshot.render_png(page, png, size=SIZE, chromium=chromium)).convert("RGB"), float)


def scene_and_page(path: Path, ghost: bool = False, empty: bool = False):
    """(the scene, its offline page) of the mechanism of ``path`` at its reference; ``empty``: the mechanism deleted."""
    mech = cl.load_path(path)
    pieces, _ = geometry.model_pieces(mech, path)
    frames = view_frames.compute_frames(mech, np.zeros(1), mech.independent_positions(mech.q_reference)[None],
                                        ghost=ghost, label=path.name)
    vis = meshcat.Visualizer(window=OfflineWindow(f"closed-loop view: {path.name}"))
    sc = scene.populate(vis, mech, pieces, frames, repetitions=1000)
    if empty:
        vis[scene.ROOT].delete()
    return mech, sc, frames, vis.static_html()


@pytest.fixture(scope="module")
def background(tmp_path_factory, chromium):
    """The screenshot of a page with no mechanism (the background is the same whatever the camera)."""
    folder = tmp_path_factory.mktemp("background")
    page = folder / "empty.html"
    page.write_text(scene_and_page(FIXTURES / "fivebar.urdf", empty=True)[3])
    return shoot(page, folder / "empty.png", chromium)


def panel_of(own_empty: np.ndarray, empty: np.ndarray) -> tuple[slice, slice]:
    """The values panel's corner on a page whose panel may be taller or wider than :data:`PANEL` (many coordinates
    and closures): where the page with its mechanism deleted differs from the background page (both without a
    mechanism, so only their panels differ), at least :data:`PANEL`."""
    differs = np.abs(own_empty - empty).max(axis=-1) > 3.0
    rows, cols = np.flatnonzero(differs.any(axis=1)), np.flatnonzero(differs.any(axis=0))
    if not rows.size:
        return PANEL
    return slice(0, max(PANEL[0].stop, int(rows.max()) + 1)), slice(0, max(PANEL[1].stop, int(cols.max()) + 1))


def assert_mechanism_in_view(img, empty, mech, sc, q, ground: bool = False, panel: tuple[slice, slice] = PANEL):
    """Not blank, not cut at the edges (unless a ground plane fills the view), every joint drawn in the frame
    (but where the values panel covers it)."""
    drawn = np.abs(img - empty).max(axis=-1) > 30.0
    drawn[panel] = False
    assert drawn.mean() > 0.01  # not blank: over 1 % of the frame is the mechanism
    rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
    if not ground:
        assert rows.min() > 0 and cols.min() > 0 and rows.max() < SIZE[1] - 1 and cols.max() < SIZE[0] - 1  # not cut
        assert rows.max() - rows.min() > 0.3 * SIZE[1] or cols.max() - cols.min() > 0.3 * SIZE[0]  # fills the frame
    data = mech.physics.model.createData()
    pin.forwardKinematics(mech.physics.model, data, q)
    px = sc.camera.project(np.array([data.oMi[j].translation for j in range(1, mech.physics.model.njoints)]), *SIZE)
    assert ((px > 2) & (px < np.array(SIZE) - 3)).all()  # every joint in the frame ...
    for x, y in px.round().astype(int):
        if not (panel[0].start <= y < panel[0].stop and panel[1].start <= x < panel[1].stop):
            assert drawn[y - 2 : y + 3, x - 2 : x + 3].any()  # ... and something drawn there (its ball)


@pytest.mark.parametrize("model", MODELS)
def test_every_fixture_renders_offline(tmp_path, chromium, background, model, capfd):
    page = tmp_path / "page.html"
    assert main(["view", str(FIXTURES / model), "-o", str(page)]) == 0
    capfd.readouterr()
    mech, sc, frames, html = scene_and_page(FIXTURES / model)
    assert page.read_text() == html  # the command's page is this scene
    img = shoot(page, tmp_path / "page.png", chromium)
    bare = tmp_path / "bare.html"
    bare.write_text(scene_and_page(FIXTURES / model, empty=True)[3])
    panel = panel_of(shoot(bare, tmp_path / "bare.png", chromium), background)
    assert panel[0].stop < SIZE[1] // 2 and panel[1].stop < 0.6 * SIZE[0]  # the panel leaves most of the view free
    assert_mechanism_in_view(img, background, mech, sc, frames.q[0], panel=panel)
    assert (img[PANEL][12:100, 12:300].max(axis=-1) < 90).sum() > 300  # the values panel's text


@pytest.mark.parametrize("dress", [dressed_urdf, dressed_mjcf])
def test_models_with_geometry_render_with_the_mujoco_ghost(tmp_path, chromium, background, dress):
    path = dress(tmp_path)
    mech, sc, frames, html = scene_and_page(path, ghost=True)
    page = tmp_path / "page.html"
    page.write_text(html)
    img = shoot(page, tmp_path / "page.png", chromium)
    assert_mechanism_in_view(img, background, mech, sc, frames.q[0], ground=any(p.ground for p in sc.pieces))
    magenta = (img[..., 0] > 180) & (img[..., 2] > 180) & (img[..., 1] < 120)
    assert magenta.sum() > 200  # the ghost's wireframes


def test_live_viewer_serves_the_scene(tmp_path, chromium, background):
    path = FIXTURES / "delta.xml"
    mech, sc, frames, _ = scene_and_page(path)
    pieces, _ = geometry.model_pieces(mech, path)
    with scene.LiveViewer() as live:
        assert live.url.startswith("http://127.0.0.1:")
        scene.populate(live.vis, mech, pieces, frames)
        img = shoot(live.url, tmp_path / "live.png", chromium)
    assert_mechanism_in_view(img, background, mech, sc, frames.q[0])
