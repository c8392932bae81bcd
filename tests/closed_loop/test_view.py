"""``closed-loop view``: the model's visual geometry where Pinocchio / MuJoCo put it, the scene's nodes, the
offline page and the command line's contract (the browser checks are in test_view_browser.py)."""

from __future__ import annotations

import re
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import meshcat
import mujoco
import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl
from closed_loop.viewer import frames as view_frames
from closed_loop.viewer import geometry, scene
from closed_loop.viewer.page import OfflineWindow
from conftest import run_closed_loop as run

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"
MODELS = sorted(p.name for p in FIXTURES.iterdir() if p.suffix in (".urdf", ".xml"))
TETRAHEDRON = np.array([[0.0, 0.0, 0.0], [0.04, 0.0, 0.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.04]])  # m



def write_stl(path: Path) -> Path:
    """A binary STL tetrahedron (:data:`TETRAHEDRON`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(faces)))
        for f in faces:
            fh.write(struct.pack("<12fH", 0, 0, 0, *TETRAHEDRON[list(f)].ravel(), 0))
    return path


def dressed_urdf(tmp_path: Path, missing: bool = True) -> Path:
    """fivebar.urdf (in folder ``fivebar``, a package) with a visual of every URDF kind: box, cylinder, sphere
    (robot-level material), a mesh found relative to the file and (``missing``) a mesh that is missing."""
    tmp_path = tmp_path / "fivebar"
    write_stl(tmp_path / "meshes" / "tet.stl")
    root = ET.fromstring((FIXTURES / "fivebar.urdf").read_text())
    ET.SubElement(root, "material", name="steel").append(ET.Element("color", rgba="0.2 0.3 0.4 1"))
    shapes = {"crank_1": ("box", {"size": "0.02 0.12 0.01"}, "0 0.06 0", "0 0 0"),
              "crank_2": ("cylinder", {"radius": "0.01", "length": "0.12"}, "0 0.06 0", "1.5707963267948966 0 0"),
              "pin": ("sphere", {"radius": "0.015"}, "0 0 0", "0 0 0"),
              "distal_1": ("mesh", {"filename": "package://fivebar/meshes/tet.stl", "scale": "2 2 2"}, "0.01 0.02 0", "0 0 0.3"),
              "distal_2": ("mesh", {"filename": "meshes/missing.stl"}, "0 0 0", "0 0 0")}
    if not missing:
        del shapes["distal_2"]
    for link in root.findall("link"):
        if link.get("name") in shapes:
            kind, attrs, xyz, rpy = shapes[link.get("name")]
            visual = ET.SubElement(link, "visual")
            ET.SubElement(visual, "origin", xyz=xyz, rpy=rpy)
            ET.SubElement(ET.SubElement(visual, "geometry"), kind, **attrs)
            if kind == "sphere":
                ET.SubElement(visual, "material", name="steel")
    path = tmp_path / "fivebar.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    (tmp_path / "fivebar.loops.toml").write_text((FIXTURES / "fivebar.loops.toml").read_text())
    return path


def dressed_mjcf(tmp_path: Path) -> Path:
    """fivebar.xml with a geom of every drawable MJCF type (plane, height field, sphere, capsule, ellipsoid,
    cylinder, box, mesh) and one in group 3 (hidden)."""
    write_stl(tmp_path / "tet.stl")
    root = ET.fromstring((FIXTURES / "fivebar.xml").read_text())
    asset = ET.Element("asset")
    ET.SubElement(asset, "mesh", name="tet", file="tet.stl")
    ET.SubElement(asset, "hfield", name="ground", nrow="3", ncol="3", size="0.3 0.3 0.02 0.01",
                  elevation="0 1 0 1 0 1 0 1 0")
    root.insert(0, asset)
    world = root.find("worldbody")
    ET.SubElement(world, "geom", name="g_plane", type="plane", size="0.5 0.5 0.1", pos="0 0 -0.05")
    ET.SubElement(world, "geom", name="g_hfield", type="hfield", hfield="ground", pos="0 0 -0.1")
    bodies = {b.get("name"): b for b in root.iter("body")}
    for body, attrs in (("crank_1", {"type": "sphere", "size": "0.012"}),
                        ("crank_1", {"type": "capsule", "fromto": "0 0 0 0 0.12 0", "size": "0.006"}),
                        ("crank_2", {"type": "ellipsoid", "size": "0.01 0.02 0.005", "pos": "0 0.06 0"}),
                        ("crank_2", {"type": "cylinder", "size": "0.008 0.06", "pos": "0 0.06 0", "euler": "1.57 0 0"}),
                        ("distal_1", {"type": "box", "size": "0.05 0.01 0.005", "pos": "0.05 0.11 0", "rgba": "1 0 0 1"}),
                        ("distal_2", {"type": "mesh", "mesh": "tet"}),
                        ("pin", {"type": "sphere", "size": "0.5", "group": "3"})):
        ET.SubElement(bodies[body], "geom", name=f"g_{attrs['type']}_{body}", **attrs)
    path = tmp_path / "fivebar.xml"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


def world_points(mech, pieces, q):
    """{piece name: its outline points in the world} at configuration ``q``."""
    data = mech.physics.model.createData()
    pin.forwardKinematics(mech.physics.model, data, q)
    return {p.name: p.outline() @ data.oMi[p.joint].rotation.T + data.oMi[p.joint].translation for p in pieces}


def test_urdf_visuals_are_where_pinocchio_puts_them(tmp_path):
    path = dressed_urdf(tmp_path)
    mech = cl.load_path(path)
    pieces, notices = geometry.urdf_pieces(mech, path)
    kinds = {p.name.split("/")[0]: p.kind for p in pieces}
    assert kinds == {"crank_1": "box", "crank_2": "cylinder", "pin": "sphere", "distal_1": "mesh", "distal_2": "box"}
    assert len(notices) == 1 and "1 mesh file(s) not found" in notices[0] and "missing.stl" in notices[0]
    assert [p.rgba for p in pieces if p.kind == "sphere"] == [(0.2, 0.3, 0.4, 1.0)]
    # Pinocchio's own URDF geometry parser (which refuses a missing mesh) places the others alike
    other = dressed_urdf(tmp_path / "complete", missing=False)
    gm = pin.buildGeomFromUrdf(mech.physics.model, str(other), pin.GeometryType.VISUAL, package_dirs=[str(other.parent.parent)])
    q = mech.assemble_independent(np.array([0.3, -0.2]))
    gd = gm.createData()
    data = mech.physics.model.createData()
    pin.forwardKinematics(mech.physics.model, data, q)
    pin.updateGeometryPlacements(mech.physics.model, data, gm, gd)
    theirs = {g.name.rsplit("_", 1)[0]: gd.oMg[k].homogeneous for k, g in enumerate(gm.geometryObjects)}
    for p in pieces:
        link = p.name.split("/")[0]
        if link == "distal_2":  # missing mesh: the link's inertia box at its centre of mass
            c = data.oMi[p.joint].act(mech.physics.model.inertias[p.joint].lever)
            np.testing.assert_allclose((data.oMi[p.joint].homogeneous @ p.placement)[:3, 3], c, atol=1e-12)
            continue
        np.testing.assert_allclose(data.oMi[p.joint].homogeneous @ p.placement, theirs[link], atol=1e-12)
    mesh = next(p for p in pieces if p.kind == "mesh")
    assert np.abs(mesh.vertices).max() == pytest.approx(2 * 0.04)  # the scale attribute


def test_mjcf_geoms_are_where_mujoco_puts_them(tmp_path):
    path = dressed_mjcf(tmp_path)
    mech = cl.load_path(path)
    pieces, notices = geometry.mjcf_pieces(mech, path)
    assert notices == []
    by_kind = sorted(p.kind for p in pieces)
    # plane (thin box), box, hfield and mesh (triangles), sphere, capsule (cylinder + 2 spheres), ellipsoid, cylinder
    assert by_kind == sorted(["box", "box", "mesh", "mesh", "sphere", "cylinder", "sphere", "sphere", "ellipsoid",
                              "cylinder"])
    assert all(max(p.size, default=0.0) < 0.5 for p in pieces if p.kind == "sphere")  # group 3 left out
    q = mech.assemble_independent(np.array([0.3, -0.2]))
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    for j in range(1, mech.physics.model.njoints):
        d.qpos[m.joint(mech.physics.model.names[j]).qposadr[0]] = q[mech.physics.model.joints[j].idx_q]
    mujoco.mj_kinematics(m, d)
    data = mech.physics.model.createData()
    pin.forwardKinematics(mech.physics.model, data, q)
    for p in pieces:
        if "/cap" in p.name or p.name == "g_plane":
            continue
        g = m.geom(p.name).id
        T = data.oMi[p.joint].homogeneous @ p.placement
        np.testing.assert_allclose(T[:3, 3], d.geom_xpos[g], atol=1e-12)
        np.testing.assert_allclose(T[:3, :3], d.geom_xmat[g].reshape(3, 3), atol=1e-12)
    hfield = next(p for p in pieces if p.name == "g_hfield")
    assert hfield.vertices.shape == (9, 3) and hfield.faces.shape == (8, 3)
    assert np.ptp(hfield.vertices, axis=0) == pytest.approx([0.6, 0.6, 0.02])  # m: size x, y, elevation z
    box = next(p for p in pieces if p.kind == "box" and p.size[2] != 1e-3)
    assert box.size == pytest.approx((0.1, 0.02, 0.01)) and box.rgba == pytest.approx((1, 0, 0, 1))


def test_a_model_without_geometry_is_drawn_as_inertia_boxes():
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    pieces, notices = geometry.model_pieces(mech, FIXTURES / "fivebar.urdf")
    assert "no visual geometry" in notices[0]
    box = next(p for p in pieces if p.name == "motor_1")  # the body of joint motor_1: link crank_1
    I = mech.physics.model.inertias[box.joint]
    a, b, c = box.size  # the homogeneous box of the same mass and principal moments
    moments = I.mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    np.testing.assert_allclose(moments, np.linalg.eigvalsh(I.inertia), rtol=1e-9)
    np.testing.assert_allclose(box.placement[:3, 3], I.lever, atol=1e-15)


def scene_of(mech, pieces, frames):
    window = OfflineWindow("test")
    vis = meshcat.Visualizer(window=window)
    return window, vis, scene.populate(vis, mech, pieces, frames)


def test_scene_places_joints_closures_and_an_open_closure_shows(tmp_path):
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    pieces, _ = geometry.model_pieces(mech, FIXTURES / "fivebar.urdf")
    frames = view_frames.compute_frames(mech, np.zeros(1), np.array([[0.2, -0.1]]), ghost=True)
    window, vis, sc = scene_of(mech, pieces, frames)
    nodes = sc.placements(frames.q[0], frames.ghost[0])
    data = mech.physics.model.createData()
    pin.framesForwardKinematics(mech.physics.model, data, frames.q[0])
    fa, fb = (mech.physics.model.getFrameId(n) for n in ("tip_1", "pin_frame"))
    np.testing.assert_allclose(nodes[f"{scene.ROOT}/closures/0/a"], data.oMf[fa].homogeneous)
    assert np.abs(nodes[f"{scene.ROOT}/closures/0/gap"][:3, :3]).max() < 1e-12  # closed: a rod of length 0
    np.testing.assert_allclose(frames.ghost[0][1:, :3, 3], [data.oMi[j].translation for j in range(1, mech.physics.model.njoints)],
                               atol=1e-9)  # MuJoCo assembles the same configuration
    # an open closure (the tip turned off its assembly) shows as a rod from frame a to frame b
    q = frames.q[0].copy()
    q[mech.physics.model.joints[mech.physics.model.getJointId("elbow_2")].idx_q] += 0.1
    gap = sc.placements(q)[f"{scene.ROOT}/closures/0/gap"]
    pin.framesForwardKinematics(mech.physics.model, data, q)
    np.testing.assert_allclose(gap[:3, 1], data.oMf[fb].translation - data.oMf[fa].translation, atol=1e-12)
    np.testing.assert_allclose(gap[:3, 3], 0.5 * (data.oMf[fa].translation + data.oMf[fb].translation), atol=1e-12)
    # the camera sees every joint
    px = sc.camera.project(np.array([data.oMi[j].translation for j in range(mech.physics.model.njoints)]), 800, 600)
    assert (px > 0).all() and (px[:, 0] < 800).all() and (px[:, 1] < 600).all()


def test_rod_maps_the_unit_cylinder_onto_the_segment():
    a, b = np.array([0.1, -0.2, 0.3]), np.array([-0.4, 0.5, 0.25])
    T = scene.rod(a, b)
    for y, end in ((-0.5, a), (0.5, b)):
        np.testing.assert_allclose((T @ [0.0, y, 0.0, 1.0])[:3], end, atol=1e-15)
    radial = T[:3, [0, 2]]
    np.testing.assert_allclose(radial.T @ radial, np.eye(2), atol=1e-15)  # the radius is kept
    np.testing.assert_allclose(radial.T @ (b - a), 0.0, atol=1e-15)


@pytest.mark.parametrize("model", MODELS)
def test_every_fixture_gives_a_self_contained_page(capfd, tmp_path, model):
    code, out, err = run(capfd, "view", FIXTURES / model, "-o", tmp_path / "page.html", "--ghost", "mujoco")
    assert code == 0 and out.startswith(f"wrote {tmp_path / 'page.html'}: {model}, one configuration")
    rods = model == "ss_rods.urdf"  # and one more where the rods' balls are written as hinges (loaders.rod_balls)
    assert err.count("\n") == 1 + rods and "no visual geometry" in err  # the fixtures carry no geometry: one notice
    assert ("written as three hinges" in err) == rods
    text = (tmp_path / "page.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text)  # fetches nothing
    assert "MuJoCo's assembly, joints off by up to" in text and "closure residual" in text


def test_trajectory_of_simulate_is_animated_with_its_forces(capfd, tmp_path):
    forces = tmp_path / "forces.csv"
    forces.write_text("t,tau_motor_1,tau_motor_2\n0,0.01,0\n0.2,0,0.02\n")
    code, _, _ = run(capfd, "simulate", FIXTURES / "fivebar.xml", "--forces", forces, "-o", tmp_path / "states.csv")
    assert code == 0
    traj = tmp_path / "traj.csv"
    states = (tmp_path / "states.csv").read_text().splitlines()
    header = states[0] + ",tau_motor_1,tau_motor_2"
    traj.write_text("\n".join([header] + [r + ",0.5,-0.25" for r in states[1:]]) + "\n")
    code, out, err = run(capfd, "view", FIXTURES / "fivebar.xml", "--trajectory", traj, "--rate", 50,
                         "-o", tmp_path / "t.html")
    assert code == 0 and "11 frame(s)" in out  # 0.2 s at 50 Hz
    text = (tmp_path / "t.html").read_text()
    assert "frame 11/11" in text and "+0.5000" in text and "-0.2500" in text


@pytest.mark.parametrize("argv, expected", [
    (["--joints", "motor_9=1"], r"--joints: 'motor_9=1' is not J=VALUE with J one of motor_1, motor_2"),
    (["--joints", "motor_1=nan"], r"the value must be a finite number"),
    (["--rate", "0"], r"--rate must be above 0"),
    (["--trajectory", "{missing}"], r"does not exist|cannot"),
    (["--trajectory", "{back}"], r"line 3: t = 0\.0 s does not increase"),
    (["--trajectory", "{long}", "--rate", "1000"], r"more than 20000 frames"),
    (["--ghost", "bullet"], r"invalid choice: 'bullet'"),
])
def test_bad_input_is_one_line(capfd, tmp_path, argv, expected):
    (tmp_path / "back.csv").write_text("t,q_motor_1,q_motor_2\n0.1,0,0\n0.0,0,0\n")
    (tmp_path / "long.csv").write_text("t,q_motor_1,q_motor_2\n0,0,0\n100,0,0\n")
    files = {"missing": tmp_path / "nope.csv", "back": tmp_path / "back.csv", "long": tmp_path / "long.csv"}
    out_path = tmp_path / "page.html"
    code, out, err = run(capfd, "view", FIXTURES / "fivebar.urdf", *[a.format(**files) for a in argv], "-o", out_path)
    lines = [x for x in err.splitlines() if "notice" not in x]
    assert code == 2 and len(lines) == 1 and re.search(expected, lines[0]), err
    assert not out_path.exists()


def test_an_existing_page_is_kept_without_force(capfd, tmp_path):
    page = tmp_path / "page.html"
    page.write_text("precious")
    code, out, err = run(capfd, "view", FIXTURES / "fivebar.urdf", "-o", page)
    assert code == 2 and "exists; pass --force" in err and page.read_text() == "precious"


def test_live_viewer_serves_on_loopback_until_ctrl_c(capfd, monkeypatch):
    import urllib.request

    fetched = {}

    def interrupt(poll_s: float = 0.5):  # what the user sees, then Ctrl-C
        out = capfd.readouterr().out
        url = re.search(r"meshcat viewer: (http://127\.0\.0\.1:\d+/[^/]+/static/\S*)", out).group(1)
        opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # never a proxy
        with opener.open(url, timeout=10) as resp:
            fetched["page"] = resp.read().decode("utf-8", "replace")
        raise KeyboardInterrupt

    monkeypatch.setattr(scene, "wait_until_interrupted", interrupt)
    code, out, err = run(capfd, "view", FIXTURES / "leg.xml", "--joints", "knee_motor=0.1")
    assert code == 0 and "stopped the meshcat server" in out
    assert "MeshCat" in fetched["page"]


def test_centred_camera_puts_the_projected_extent_in_the_middle():
    from closed_loop.viewer.camera import fit_camera

    points = np.random.default_rng(3).uniform([-0.1, -0.1, 0.0], [0.6, 0.2, 0.6], (200, 3))  # m
    plain, centred = (fit_camera(points, 35.0, 25.0, margin=0.08, centred=c) for c in (False, True))
    for cam in (plain, centred):
        px = cam.project(points, 800, 600)
        assert (px.min(axis=0) >= [0.08 * 400 - 1e-6, 0.08 * 300 - 1e-6]).all()  # inside, with the margin
        assert (px.max(axis=0) <= [800 - 0.08 * 400 + 1e-6, 600 - 0.08 * 300 + 1e-6]).all()
    off = [np.abs(0.5 * (p.min(axis=0) + p.max(axis=0)) - [400, 300]).max()
           for p in (plain.project(points, 800, 600), centred.project(points, 800, 600))]
    assert off[1] < 0.5 * off[0]  # px: perspective no longer pushes the extent off centre
    assert np.linalg.norm(centred.position - centred.target) >= np.linalg.norm(plain.position - plain.target) - 1e-12
