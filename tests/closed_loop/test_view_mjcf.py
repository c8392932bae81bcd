"""``closed-loop view`` of MJCF files the loader reads but MuJoCo alone would not draw whole: geoms of unnamed
bodies, mesh geoms whose files are missing, and the values panel of a model with many coordinates."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl
from closed_loop.cli.main import main
from closed_loop.loaders.mjcf_compile import compile_mjcf
from closed_loop.mujoco.coordinates import joint_name
from closed_loop.viewer import frames as view_frames
from closed_loop.viewer import geometry

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"

#: a two-link arm whose bodies have no names (closed_loop calls them body_1 and body_2), closed on the world
UNNAMED = """<mujoco model="unnamed arm">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <site name="anchor" pos="0.3 0.1 0"/>
    <body pos="0 0 0">
      <joint type="hinge" axis="0 0 1"/>
      <inertial pos="0.1 0 0" mass="0.5" diaginertia="1e-4 2e-3 2e-3"/>
      <geom name="upper_box" type="box" size="0.1 0.01 0.01" pos="0.1 0 0"/>
      <body pos="0.2 0 0">
        <joint type="hinge" axis="0 0 1"/>
        <inertial pos="0.1 0 0" mass="0.3" diaginertia="1e-4 1e-3 1e-3"/>
        <geom name="fore_capsule" type="capsule" fromto="0 0 0 0.2 0 0" size="0.008"/>
        <geom name="fore_ball" type="sphere" size="0.015" pos="0.2 0 0"/>
        <site name="hand" pos="0.2 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def write(tmp_path: Path, text: str, name: str = "model.xml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def geom_poses(m: mujoco.MjModel, mech, q: np.ndarray) -> mujoco.MjData:
    """MuJoCo's kinematics of compiled model ``m`` at closed_loop's configuration ``q`` (hinges only)."""
    d = mujoco.MjData(m)
    for j in range(m.njnt):
        d.qpos[m.jnt_qposadr[j]] = q[mech.physics.model.joints[mech.physics.model.getJointId(joint_name(m, j))].idx_q]
    mujoco.mj_kinematics(m, d)
    return d


def assert_where_mujoco_puts_them(m, mech, pieces, q):
    data = mech.physics.model.createData()
    pin.forwardKinematics(mech.physics.model, data, q)
    d = geom_poses(m, mech, q)
    for p in pieces:
        if "/cap" in p.name or p.name.endswith("/inertia"):
            continue
        g = m.geom(p.name).id
        T = data.oMi[p.joint].homogeneous @ p.placement
        np.testing.assert_allclose(T[:3, 3], d.geom_xpos[g], atol=1e-12)
        np.testing.assert_allclose(T[:3, :3], d.geom_xmat[g].reshape(3, 3), atol=1e-12)


def test_geoms_of_unnamed_bodies_are_drawn_on_their_bodies(tmp_path):
    path = write(tmp_path, UNNAMED)
    mech = cl.load_path(path)
    assert {"body_1", "body_2"} <= {f.name for f in mech.physics.model.frames}
    pieces, notices = geometry.mjcf_pieces(mech, path)
    assert notices == []
    assert sorted(p.name for p in pieces) == ["fore_ball", "fore_capsule", "fore_capsule/cap-1", "fore_capsule/cap1",
                                              "upper_box"]
    assert len({p.joint for p in pieces}) == 2  # each on the joint of its own body
    q = mech.assemble_independent(np.array([0.4, -0.9]))
    assert_where_mujoco_puts_them(mujoco.MjModel.from_xml_path(str(path)), mech, pieces, q)


#: the same arm, named, whose upper link carries a mesh whose file is missing (besides its box)
MISSING_MESH = UNNAMED.replace('<compiler angle="radian" inertiafromgeom="false"/>',
                               '<compiler angle="radian" inertiafromgeom="false"/>\n'
                               '  <asset><mesh name="shell" file="meshes/no_such_shell.stl"/></asset>').replace(
    '<body pos="0 0 0">', '<body name="upper" pos="0 0 0" euler="0 0 0.3">').replace(
    '<geom name="upper_box"', '<geom name="upper_shell" type="mesh" mesh="shell" rgba="0 1 0 1"/>\n'
                              '      <geom name="upper_box"')


def test_mesh_geoms_whose_files_are_missing_are_drawn_as_their_bodies_inertia_boxes(tmp_path):
    path = write(tmp_path, MISSING_MESH)
    with pytest.raises(ValueError, match="no_such_shell"):
        mujoco.MjModel.from_xml_path(str(path))  # MuJoCo alone cannot compile it
    mech = cl.load_path(path)
    pieces, notices = geometry.model_pieces(mech, path)
    assert len(notices) == 1 and "no_such_shell.stl" in notices[0] and "1 mesh geom(s)" in notices[0]
    assert "no visual geometry" not in notices[0]
    names = sorted(p.name for p in pieces)
    assert names == ["fore_ball", "fore_capsule", "fore_capsule/cap-1", "fore_capsule/cap1", "upper/inertia",
                     "upper_box"]
    q = mech.assemble_independent(np.array([0.4, -0.9]))
    assert_where_mujoco_puts_them(compile_mjcf(path), mech, pieces, q)
    box = next(p for p in pieces if p.name == "upper/inertia")
    a, b, c = box.size  # the homogeneous box of the body's mass and principal moments (kg m^2)
    np.testing.assert_allclose(0.5 / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b]),
                               sorted([1e-4, 2e-3, 2e-3]), rtol=1e-9)
    data = mech.physics.model.createData()
    pin.forwardKinematics(mech.physics.model, data, q)
    centre = data.oMi[box.joint].act(box.placement[:3, 3])
    d = geom_poses(compile_mjcf(path), mech, q)
    np.testing.assert_allclose(centre, d.xipos[1], atol=1e-12)  # at the body's centre of mass, m


def test_view_of_a_model_with_missing_mesh_files_draws_its_other_geoms(capfd, tmp_path):
    path = write(tmp_path, MISSING_MESH)
    code = main(["view", str(path), "-o", str(tmp_path / "page.html")])
    out, err = capfd.readouterr()
    assert code == 0 and "wrote" in out
    assert err.count("notice:") == 1 and "no_such_shell.stl" in err and "no visual geometry" not in err
    assert (tmp_path / "page.html").stat().st_size > 0


def many_coordinates(n_free: int) -> str:
    """An actuated pendulum and ``n_free`` free boxes, each hung by its corner from a world site (a connect)."""
    box = '<geom type="box" size="0.02 0.02 0.02" mass="0.1"/>'
    bodies = "\n".join(f'    <body pos="{0.3 * (k + 1)} 0 0"><freejoint/>{box}<site name="corner_{k}" pos="0 0 0.02"/></body>'
                       for k in range(n_free))
    sites = "\n".join(f'    <site name="hook_{k}" pos="{0.3 * (k + 1)} 0 0.02"/>' for k in range(n_free))
    connects = "\n".join(f'    <connect site1="hook_{k}" site2="corner_{k}"/>' for k in range(n_free))
    return f"""<mujoco model="crowd">
  <worldbody>
{sites}
    <body name="pendulum"><joint name="swing" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.01" mass="0.2"/></body>
{bodies}
  </worldbody>
  <equality>
{connects}
  </equality>
  <actuator><motor joint="swing"/></actuator>
</mujoco>
"""


def panel(mech) -> list[str]:
    qi = mech.independent_positions(mech.q_reference)[None]
    residuals = np.arange(1, len(mech.closures) + 1, dtype=float)[None] * 1e-9  # m, a different one per closure
    return view_frames.panel_texts(mech, np.zeros(1), qi, None, residuals, None, "crowd")[0].splitlines()


def test_the_panel_of_a_large_model_lists_the_actuated_coordinates_and_the_count_of_the_others(tmp_path):
    mech = cl.load_path(write(tmp_path, many_coordinates(14)))
    names = list(mech.independent_q_names)
    assert len(names) > view_frames.MAX_ROWS and len(mech.closures) == 14
    lines = panel(mech)
    more = [line for line in lines if line.startswith("    ") or "more, of" in line]  # "+N more", wrapped
    assert 1 <= len(more) <= 3
    assert len(lines) == 2 + 1 + len(more) + 1 + view_frames.MAX_ROWS + 1  # headers, swing, 12 closures, "+2 more"
    assert any(line.split() == ["swing", "+0.000000", "rad"] for line in lines)
    more = next(k for k, line in enumerate(lines) if "more, of" in line)
    assert lines[more].split()[0] == f"+{len(names) - 1}" and "body_2" in lines[more]  # the first free box's joint
    assert lines[-1].split() == ["+2", "more,", "up", "to", "1.4e-08"]  # the largest of closures 13 and 14
    assert sum("1.2e-08" in line for line in lines) == 1 and not any("1.3e-08" in line for line in lines)


@pytest.mark.parametrize("model", ["fivebar.xml", "delta.urdf", "floating.urdf"])
def test_the_panel_of_a_small_model_lists_every_coordinate_and_closure(model):
    mech = cl.load_path(FIXTURES / model)
    lines = panel(mech)
    listed = [line.split()[0] for line in lines if line.startswith("  ")]
    closures = [c.frame_a for c in mech.closures]
    assert listed == list(mech.independent_q_names) + closures and not any("more" in line for line in lines)
