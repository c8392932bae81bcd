"""``pps3 view``: the Pinocchio assembly drawn, the closed-form ghost, static pages, a real browser."""

from conftest import run
import json
import re
import urllib.request
from pathlib import Path

import meshcat
import numpy as np
import pytest
import umsgpack
from PIL import Image

from closed_loop.viewer import screenshot
from comparisons.viewer import view_states
from comparisons.viewer import scene as viewer
from closed_loop.viewer.page import OVERLAY_URL, OfflineWindow
from pps3_pin.closed_form import dynamics
from pps3_pin.mechanism import kinematics, passive
from pps3_pin.mechanism.params import leg_directions
from pps3_pin.engines.pinocchio import PinocchioModel, quaternion_matrix

HOME = np.zeros(3)
TILTED = np.array([0.0, 0.02, 0.0])  # leg 2 raised 20 mm: u = (0.18, 0.10), within the flexure range


@pytest.fixture(scope="module")
def model():
    return PinocchioModel()


def scene_of(model, states):
    window = OfflineWindow()
    vis = meshcat.Visualizer(window=window)
    return window, vis, viewer.populate(vis, model, states)


def static(model, qa):
    qa = np.atleast_2d(qa)
    return view_states.compute_states(model, [0.0], qa, np.zeros_like(qa), np.zeros_like(qa), static=True)


def decoded(window):
    return [umsgpack.unpackb(blob) for blob in window.commands()]


# ------------------------------------------------------------------ the scene's numbers
def test_states_are_the_pinocchio_assembly_and_the_ghost_the_closed_form(model, params):
    rng = np.random.default_rng(3)
    qa = rng.uniform(0.002, 0.02, (4, 3))
    dqa, ddqa = rng.uniform(-0.05, 0.05, (4, 3)), rng.uniform(-1, 1, (4, 3))
    st = view_states.compute_states(model, np.arange(4) * 0.1, qa, dqa, ddqa)
    np.testing.assert_array_equal(st.q, model.assemble(qa))
    R, P = kinematics.platform_pose(qa, params)
    np.testing.assert_array_equal(st.R_ghost, R)
    np.testing.assert_array_equal(st.P_ghost, P)
    np.testing.assert_allclose(st.P, P, atol=1e-12)  # the two models agree, so the ghost sits on the platform
    np.testing.assert_allclose(st.qp, passive.passive_joints(qa, params), atol=1e-12)
    assert st.ghost_offset.max() < 1e-12
    np.testing.assert_allclose(st.tau, model.inverse_dynamics(qa, dqa, ddqa), rtol=0, atol=1e-12)
    np.testing.assert_allclose(st.tau_closed_form, dynamics.inverse_dynamics(qa, dqa, ddqa, params), atol=1e-12)
    np.testing.assert_array_equal(st.flexure, -params.stiffness * st.qp)
    assert np.all(st.sphere_force > 0.1)


def test_drawn_loops_are_closed_and_ghost_is_placed(model, params):
    st = static(model, TILTED)
    _, _, scene = scene_of(model, st)
    T = scene.placements(st.q[0], st.R_ghost[0], st.P_ghost[0])
    platform = T["pps3/visuals/platform_0"]  # the disc sits at frame M
    np.testing.assert_allclose(platform[:3, 3], st.P[0], atol=1e-15)
    np.testing.assert_array_equal(T[viewer.PLATFORM_FRAME], platform)
    for i, e in enumerate(leg_directions(), start=1):  # red ball of leg i = platform sphere i
        ball = T[f"pps3/visuals/sphere_{i}_0"][:3, 3]
        np.testing.assert_allclose(ball, platform[:3, :3] @ (params.r * e) + platform[:3, 3], atol=1e-12)
    ghost = T[viewer.GHOST]
    np.testing.assert_array_equal(ghost[:3, :3], st.R_ghost[0])
    np.testing.assert_array_equal(ghost[:3, 3], st.P_ghost[0])
    assert not np.allclose(platform[:3, :3], np.eye(3), atol=0.05)  # really tilted


def test_camera_frames_the_whole_stroke_whatever_is_shown(model, params):
    _, _, scene = scene_of(model, static(model, HOME))
    lo, hi = params.active_stroke
    px = scene.camera.project(scene.envelope(), 800, 600)
    margin = viewer.CAMERA_MARGIN * 300 * 0.9  # of the half-height, less the perspective's slack
    assert px[:, 0].min() >= 0 and px[:, 0].max() <= 800
    assert px[:, 1].min() >= margin and px[:, 1].max() <= 600 - margin  # top of the tool at full stroke included
    assert np.ptp(px[:, 1]) > 0.8 * 600  # fills the height
    for qa in (np.full(3, hi), np.array([hi, lo, hi]), np.array([0.0, 0.02, 0.01])):  # every pose stays inside
        q = scene.camera.project(scene.outline(model.assemble(qa)), 800, 600)
        assert q[:, 1].min() > 0 and q[:, 1].max() < 600 and q[:, 0].min() > 0 and q[:, 0].max() < 800, qa
    np.testing.assert_allclose(scene.camera.project(scene.camera.target, 800, 600), [400, 300], atol=1e-9)
    _, _, other = scene_of(model, static(model, np.full(3, hi)))
    np.testing.assert_array_equal(other.camera.position, scene.camera.position)  # not fitted to the pose


def test_ghost_is_the_platform_at_true_size_as_a_wireframe(model, params):
    window, _, scene = scene_of(model, static(model, TILTED))
    objects = {c["path"]: c["object"] for c in decoded(window) if c["type"] == "set_object"}
    assert not any(p.startswith(f"/meshcat/{viewer.GHOST}/") and p != f"/meshcat/{viewer.GHOST}/outline"
                   for p in objects)  # no solid ghost
    ghost = objects[f"/meshcat/{viewer.GHOST}/outline"]
    assert ghost["object"]["type"] == "LineSegments"
    position = ghost["geometries"][0]["data"]["attributes"]["position"]["array"]
    pts = np.frombuffer(position.data, np.float32).reshape(-1, 3)
    shapes = {g.name: g.geometry for g in scene.geometry.geometryObjects}
    disc, ball = shapes["platform_0"], shapes["sphere_1_0"]
    radius = np.hypot(pts[:, 0], pts[:, 1])
    np.testing.assert_allclose(radius.max(), disc.radius, rtol=1e-6)  # the rim is the green disc's, not larger
    assert np.sum(np.abs(radius - disc.radius) < 1e-7) >= 2 * 96  # both rims
    np.testing.assert_allclose(np.abs(pts[:, 2]).max(), max(disc.halfLength, ball.radius), rtol=1e-6)
    for e in leg_directions():  # spokes end at the sphere centres r e_i
        assert np.min(np.linalg.norm(pts - params.r * e, axis=1)) < 1e-7


def test_static_page_is_byte_equal_from_run_to_run(model):
    st = view_states.compute_states(model, [0.0, 0.5], [[0.0, 0.0, 0.0], [0.01, 0.02, 0.0]], np.zeros((2, 3)),
                                    np.zeros((2, 3)))
    first, second = viewer.static_page(model, st), viewer.static_page(model, st)
    assert first == second
    ids = set(re.findall(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}", first))
    assert not ids  # meshcat's random ids are inside the base64 blobs, replaced by fixed ones
    blobs = [umsgpack.unpackb(b) for b in meshcat_page_commands(model, st)]
    uuids = {b["object"]["object"]["uuid"] for b in blobs if b["type"] == "set_object"}
    assert all(u.startswith("00000000-0000-0000-0000-") for u in uuids) and len(uuids) > 10


def meshcat_page_commands(model, states):
    window, _, _ = scene_of(model, states)
    return window.commands()


def test_panel_and_table_columns_stay_apart_at_large_forces(model):
    import dataclasses

    qa = np.array([[0.01, 0.01, 0.01], [0.012, 0.01, 0.008], [0.005, 0.015, 0.01]])
    st = view_states.compute_states(model, np.arange(3) * 0.1, qa, np.zeros((3, 3)), np.zeros((3, 3)))
    big = dataclasses.replace(st, tau=st.tau * np.array([[1.0], [-60.0], [700.0]]),
                              sphere_force=st.sphere_force * np.array([[1.0], [1e2], [1e4]]))
    assert np.abs(big.tau).max() > 1e4 and big.sphere_force.max() > 1e4
    assert view_states.frame_texts(big) == [view_states.frame_text(big, i) for i in range(3)]
    panel = [view_states.frame_text(big, i).splitlines()[1:5] for i in range(3)]  # header and the 3 legs
    table = view_states.summary(big).splitlines()[:4]  # header and the 3 frames
    for lines, columns in [(p, 6) for p in panel] + [(table, 10)]:
        rows = lines[1:]
        assert all(len(r.split()) == columns for r in rows), rows  # no two numbers run together
        ends = [[m.end() for m in re.finditer(r"\S+", r)] for r in rows]
        assert all(e == ends[0] for e in ends) and len({len(x) for x in lines}) == 1, lines  # fixed-width columns
        assert all(lines[0][e - 1] != " " for e in ends[0]), lines  # each header ends over its column
    assert panel[0] != panel[2] and [len(x) for x in panel[0]] == [len(x) for x in panel[2]]  # same width each frame


def test_trajectory_is_a_meshcat_animation_through_the_assembled_poses(model):
    qa = np.array([[0.0, 0.0, 0.0], [0.005, 0.01, 0.0], [0.01, 0.02, 0.015]])
    st = view_states.compute_states(model, [1.0, 1.5, 2.0], qa, np.zeros_like(qa), np.zeros_like(qa))
    window, _, _ = scene_of(model, st)
    anims = [c for c in decoded(window) if c["type"] == "set_animation"]
    assert len(anims) == 1 and anims[0]["options"]["play"]
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    tracks = {t["name"]: t for t in clips["/meshcat/pps3/visuals/platform_0"]["tracks"]}
    assert clips["/meshcat/pps3/visuals/platform_0"]["fps"] == 1  # key "frames" are times in s
    assert [k["time"] for k in tracks[".position"]["keys"]] == [0.0, 0.5, 1.0]
    np.testing.assert_allclose([k["value"] for k in tracks[".position"]["keys"]], st.P, atol=1e-15)
    ghost = {t["name"]: t for t in clips["/meshcat/pps3/ghost"]["tracks"]}
    np.testing.assert_allclose([k["value"] for k in ghost[".position"]["keys"]], st.P_ghost, atol=1e-15)


def test_static_page_is_self_contained_with_the_values_panel(model):
    st = static(model, TILTED)
    page = viewer.static_page(model, st)
    assert "MeshCat.Viewer" in page and 'id="values-overlay"' in page
    assert set(re.findall(r"https?://[^\s\"'<>)]+", page)) <= {"http://www.w3.org/1999/xhtml"}
    assert f"{st.tau[0, 1]:.3f}" in page and "static pose" in page


def test_frame_indices_resample_to_the_frame_rate():
    t = np.arange(4001) * 1e-3
    idx = view_states.frame_indices(t, 25.0)
    np.testing.assert_allclose(t[idx], np.arange(101) * 0.04, atol=1e-12)
    np.testing.assert_array_equal(view_states.frame_indices(np.array([0.0, 0.5, 1.0]), 25.0), [0, 1, 2])


# ------------------------------------------------------------------ command line
def test_view_html_of_a_pose_and_no_overwrite(tmp_path, capsys, model):
    page = tmp_path / "pose.html"
    code, out, err = run(capsys, "view", "--joints", "0,0.02,0", "--html", str(page))
    assert code == 0, err
    assert "MeshCat.Viewer" in page.read_text() and "wrote" in out
    assert view_states.frame_text(static(model, TILTED), 0) in out  # the printed table is the panel's
    code, _, err = run(capsys, "view", "--joints", "0,0.02,0", "--html", str(page))
    assert code == 2 and err.count("\n") == 1 and "pass --force" in err
    assert run(capsys, "view", "--pose", "0.05,0.02,0.19", "--html", str(page), "--force")[0] == 0
    again = tmp_path / "again.html"
    assert run(capsys, "view", "--pose", "0.05,0.02,0.19", "--html", str(again))[0] == 0
    assert again.read_bytes() == page.read_bytes()  # no random ids: two runs write the same page


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--joints", "0,0,0.03", "--joints 0,0,0.03: pose is outside the active stroke: qa3 = 0.03 m"),
        ("--pose", "0.9,0.9,0.19", "--pose 0.9,0.9,0.19: pose is out of reach: tilt |u|"),
        ("--joints", "0,1", "--joints takes 3 comma-separated numbers"),
    ],
)
def test_view_rejects_bad_poses_in_one_line(tmp_path, capsys, flag, value, message):
    page = tmp_path / "x.html"
    code, out, err = run(capsys, "view", flag, value, "--html", str(page))
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"pps3 view: error: {message}")
    assert not page.exists() and out == ""


def test_view_trajectory_csv_with_per_frame_table(tmp_path, capsys, model):
    traj, page, table = tmp_path / "traj.csv", tmp_path / "traj.html", tmp_path / "frames.csv"
    assert run(capsys, "trajectory", "-o", str(traj), "--duration", "0.2", "--step", "0.01")[0] == 0
    code, out, err = run(capsys, "view", "--trajectory", str(traj), "--html", str(page), "--table", str(table))
    assert code == 0, err
    data = np.genfromtxt(table, delimiter=",", names=True)
    np.testing.assert_allclose(data["t"], np.arange(6) * 0.04, atol=1e-12)
    raw = np.genfromtxt(traj, delimiter=",", names=True)
    rows = [int(round(t / 0.01)) for t in data["t"]]
    qa = np.stack([raw[f"qa{i}"][rows] for i in (1, 2, 3)], -1)
    dqa = np.stack([raw[f"dqa{i}"][rows] for i in (1, 2, 3)], -1)
    ddqa = np.stack([raw[f"ddqa{i}"][rows] for i in (1, 2, 3)], -1)
    tau = model.inverse_dynamics(qa, dqa, ddqa)
    np.testing.assert_allclose(np.stack([data[f"tau{i}"] for i in (1, 2, 3)], -1), tau, atol=1e-12)
    assert "6 frames" in out

    short = tmp_path / "positions.csv"  # no dqa/ddqa: shown, but without forces
    short.write_text("t,qa1,qa2,qa3\n0,0,0,0\n0.5,0.01,0.01,0.01\n")
    code, out, _ = run(capsys, "view", "--trajectory", str(short), "--html", str(tmp_path / "p.html"))
    assert code == 0 and "forces need the dqa1..3 and ddqa1..3 columns" in out


def test_view_trajectory_errors_name_the_line(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,qa1,qa2,qa3\n0,0,0,0\n0.1,0,0,0.01\n0.1,0,0,0.02\n")
    code, _, err = run(capsys, "view", "--trajectory", str(bad), "--html", str(tmp_path / "b.html"))
    assert code == 2 and "line 4: t must increase" in err and err.count("\n") == 1
    bad.write_text("t,qa1,qa2,qa3\n0,0,0,0\n0.1,0,0,0.04\n")
    code, _, err = run(capsys, "view", "--trajectory", str(bad), "--html", str(tmp_path / "b.html"))
    assert code == 2 and "line 3: sample 1 is outside the active stroke" in err


def test_view_serves_on_loopback_until_ctrl_c(monkeypatch, capsys):
    started, fetched = [], {}

    class Recorded(viewer.LiveViewer):
        def __init__(self):
            super().__init__()
            started.append(self)

    def interrupt():  # what the user sees, then Ctrl-C
        opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # never a proxy
        with opener.open(started[0].url, timeout=10) as resp:
            fetched["page"] = resp.read().decode("utf-8", "replace")
        root = started[0].url.split("/static/")[0]
        with opener.open(root + OVERLAY_URL, timeout=10) as resp:
            fetched["overlay"] = json.loads(resp.read())
        with opener.open(f"{root}{OVERLAY_URL}?since={fetched['overlay']['version']}", timeout=10) as resp:
            fetched["unchanged"] = resp.status, resp.read()
        fetched["listening"] = listening_addresses(int(started[0].url.split(":")[2].split("/")[0]))
        raise KeyboardInterrupt

    monkeypatch.setattr(viewer, "LiveViewer", Recorded)
    monkeypatch.setattr(viewer, "wait_until_interrupted", interrupt)
    try:
        code, out, err = run(capsys, "view", "--joints", "0.01,0.01,0.01")
    finally:
        for live in started:
            live.close()
    assert code == 0, err
    assert started[0].url.startswith("http://127.0.0.1:") and started[0].url in out
    assert "<html" in fetched["page"].lower() and "tau (N)" in out
    assert 'id="values-overlay"' in fetched["page"] and "viewer.connect(" in fetched["page"]  # the values panel
    frames = fetched["overlay"]["frames"]
    assert frames["t"] == [0.0] and frames["text"][0] in out  # the printed frame's values
    assert fetched["unchanged"] == (204, b"")  # polled again: nothing to send
    assert started[0].process.poll() is not None  # the server is gone
    assert fetched["listening"] and all(a.startswith("127.") for a in fetched["listening"])  # loopback only
    assert started[0].server.zmq_url.startswith("ipc://")  # the control channel: no TCP port


def listening_addresses(port):
    """Local IPv4/IPv6 addresses with a listening TCP socket on ``port`` (Linux /proc/net)."""
    found = []
    for name in ("tcp", "tcp6"):
        try:
            lines = Path(f"/proc/net/{name}").read_text().splitlines()[1:]
        except OSError:
            if name == "tcp":
                pytest.skip("no /proc/net/tcp: cannot list listening sockets")
            continue  # no IPv6
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:
                raw = bytes.fromhex(addr)  # IPv4: one little-endian word; any IPv6 listener counts as not loopback
                found.append(".".join(str(b) for b in raw[::-1]) if len(raw) == 4 else f"ipv6 {addr}")
    return found


# ------------------------------------------------------------------ a real browser

def shoot(page, png, chromium):
    png = screenshot.render_png(page, png, size=(800, 600), chromium=chromium)
    return np.asarray(Image.open(png).convert("RGB"), dtype=float)


def render(tmp_path, model, qa, name, chromium, mechanism=True):
    """Screenshot (RGB floats) of the static page at ``qa``; without ``mechanism`` only background and camera."""
    st = static(model, qa)
    window, vis, scene = scene_of(model, st)
    if not mechanism:
        vis[viewer.ROOT].delete()
    page = tmp_path / f"{name}.html"
    page.write_text(vis.static_html(), encoding="utf-8")
    return shoot(page, tmp_path / f"{name}.png", chromium), scene.camera, st


@pytest.fixture(scope="module")
def background(tmp_path_factory, model, chromium):
    return render(tmp_path_factory.mktemp("browser"), model, HOME, "background", chromium, mechanism=False)[:2]


def platform_patches(camera, st, params):
    """Pixel boxes (5x5) around points of the platform disc at 0.7 r, six directions."""
    ang = np.radians(np.arange(0, 360, 60) + 30)
    local = 0.7 * params.r * np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], -1)
    R = quaternion_matrix(st.q[0, 9:13])
    px = camera.project(local @ R.T + st.P[0], 800, 600).round().astype(int)
    return [(slice(y - 2, y + 3), slice(x - 2, x + 3)) for x, y in px]


def assert_platform_drawn(img, empty, camera, st, params):
    for box in platform_patches(camera, st, params):
        assert np.abs(img[box] - empty[box]).mean() > 40.0  # the platform is drawn where it should be


def test_browser_draws_the_mechanism_and_a_tilt_shows(tmp_path, model, params, chromium, background):
    empty, camera = background
    home, _, st_home = render(tmp_path, model, HOME, "home", chromium)
    tilt, _, st_tilt = render(tmp_path, model, TILTED, "tilted", chromium)
    assert_platform_drawn(home, empty, camera, st_home, params)
    assert_platform_drawn(tilt, empty, camera, st_tilt, params)
    drawn = np.abs(home - empty).max(axis=-1) > 30.0
    rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
    assert rows.max() - rows.min() > 0.8 * 600 and cols.max() - cols.min() > 0.3 * 800  # fills the frame
    changed = np.abs(tilt - home).max(axis=-1) > 30.0
    assert changed.mean() > 0.01  # the tilt moves more than 1 % of the pixels (3 % here)
    assert not changed[int(camera.project([0.0, 0.0, 0.0], 800, 600)[1]) + 20 :].any()  # the base does not move


def test_browser_shows_the_live_viewer(tmp_path, model, params, chromium, background):
    empty, camera = background
    st = static(model, TILTED)
    with viewer.LiveViewer() as live:
        viewer.populate(live.vis, model, st)
        img = shoot(live.url, tmp_path / "live.png", chromium)
    assert_platform_drawn(img, empty, camera, st, params)
    assert (img[12:110, 12:300].max(axis=-1) < 90).sum() > 500  # the values panel's text, top left


# ------------------------------------------------------------------ the report section
def test_report_section_is_registered():
    from comparisons.report import reproduce

    entry = next(s for s in reproduce.SECTIONS if s.name == "comparisons.viewer.report_section:report_section")
    assert entry.resolve()[0] is not None


def test_report_section_without_chromium_is_a_note(tmp_path, params, monkeypatch):
    from comparisons.viewer import report_section as viewer_report

    monkeypatch.setattr(screenshot, "find_chromium", lambda: None)
    sec = viewer_report.report_section(tmp_path, params)
    assert sec.markdown.startswith("## Viewer") and "No screenshot: no Chromium found" in sec.markdown
    assert [f.name for f in sec.files] == [viewer_report.HTML_NAME] and not (tmp_path / viewer_report.PNG_NAME).exists()
    assert sec.summary["viewer"]["screenshot"] is None and sec.summary["viewer"]["t_s"] == 2.0


def test_report_section_screenshot_of_the_mid_trajectory_pose(tmp_path, params, chromium, model, background):
    from comparisons.viewer import report_section as viewer_report

    sec = viewer_report.report_section(tmp_path, params)
    png = tmp_path / viewer_report.PNG_NAME
    assert f"]({viewer_report.PNG_NAME})" in sec.markdown and png in sec.files
    _, st = viewer_report.mid_trajectory_states(params, model)
    assert st.t[0] == 2.0 and st.tau is not None
    img = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    empty, camera = background
    assert_platform_drawn(img, empty, camera, st, params)
