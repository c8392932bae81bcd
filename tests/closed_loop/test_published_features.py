"""What published models need (our own fixtures, tests/fixtures/mjcf): equalities that constrain nothing
skipped as MuJoCo skips them, missing mesh files, a plugin the installed MuJoCo lacks, Gepetto's joint type
rewrites (sidecar ``joint_types``), the verdict line naming every engine left out. Each MJCF fixture is checked
against MuJoCo loading the same file."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import one_line_error, run_closed_loop as run

import closed_loop as cl
from closed_loop.compare import build_engines, cross_check
from closed_loop.errors import MechanismError
from closed_loop.loaders.joint_rewrites import rewrite
from closed_loop.loaders.urdf import build_tree
from closed_loop.loaders.mjcf import MjcfReader

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "mjcf"


# ---------------------------------------------------------------- equalities that constrain nothing
def test_equalities_that_constrain_nothing_are_skipped_as_mujoco_skips_them(capfd):
    path = FIXTURES / "static_weld.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rows = np.flatnonzero(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    assert m.neq == 3 and set(d.efc_id[rows].tolist()) == {0}  # MuJoCo: rows of the first connect only
    reader = MjcfReader(path)
    assert len(reader.closures) == 1 and isinstance(reader.closures[0], cl.PointClosure)
    assert len(reader.notices) == 2
    assert "'posts' between bodies 'post_a' and 'post_b' (both welded to the world)" in reader.notices[0]
    assert "'off' is inactive" in reader.notices[1]
    code, out, err = run(capfd, "info", path)
    assert code == 0 and "closures: 1, 3 rows" in out
    assert err.count("closed-loop info: notice:") == 2 and "constrains nothing: skipped, as MuJoCo does" in err


def test_a_static_weld_model_compares_with_mujoco_loading_the_file(capfd):
    mech = cl.load_path(FIXTURES / "static_weld.xml")
    engines, skipped = build_engines(mech, str(FIXTURES / "static_weld.xml"))
    assert [e.name for e in engines] == ["pinocchio", "pinocchio-constraint", "mujoco", "mujoco-file", "lagrange"] and not skipped
    result = cross_check(mech, engines, 8, seed=1)
    assert result["passes"] and result["rejected"] == 0, result["pairs"]


# ---------------------------------------------------------------- missing meshes
def test_missing_meshes_matter_to_nothing_read_and_mujoco_file_still_runs(tmp_path, capfd):
    path = FIXTURES / "missing_mesh.xml"
    assert not (FIXTURES / "absent_meshes").exists()
    with pytest.raises(ValueError, match="crank.stl"):
        mujoco.MjModel.from_xml_path(str(path))  # MuJoCo itself cannot load it as it is
    # MuJoCo's compile of the same file with the mesh geoms taken out by hand: the tree is the same
    spec = mujoco.MjSpec.from_file(str(path))
    for geom in [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH]:
        spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    m = spec.compile()
    reader = MjcfReader(path)
    for name in ("crank_1", "distal_1", "crank_2", "distal_2", "mount"):
        b = m.body(name).id
        assert reader.mj.body_mass[b] == m.body_mass[b]
        np.testing.assert_array_equal(reader.mj.body_inertia[b], m.body_inertia[b])
    assert m.body("mount").mass[0] == 0.0  # the static mount's inertia would have come from its absent mesh
    out = tmp_path / "r.json"
    code, text, err = run(capfd, "compare", path, "--samples", "6", "-o", out)
    result = json.loads(out.read_text())
    assert code == 0 and result["passes"] and "mujoco-file" in result["engines"], text
    assert any("mujoco-file: MuJoCo cannot load the file as it is" in n for n in result["notes"])
    assert "note: mujoco-file: MuJoCo cannot load the file as it is" in text


def test_a_moving_body_whose_inertia_comes_from_a_missing_mesh_is_refused_naming_it(tmp_path, capfd):
    text = (FIXTURES / "missing_mesh.xml").read_text()
    text = text.replace('<inertial pos="0 0.06 0" mass="0.4" diaginertia="4.8e-4 4e-5 4.8e-4"/>', "", 1)
    text = text.replace('meshdir="absent_meshes"', f'meshdir="{tmp_path / "absent_meshes"}"')
    path = tmp_path / "crank_mass_from_mesh.xml"
    path.write_text(text)
    line = one_line_error(*run(capfd, "info", path)[::2])
    assert ("moving body 'crank_1' takes its inertia from mesh file 'crank.stl' (no <inertial>), which is missing, "
            "and the mass the file means cannot be known without that file") in line


def test_the_verdict_line_names_every_engine_left_out(tmp_path, capfd):
    path = FIXTURES / "static_weld.xml"
    code, text, err = run(capfd, "compare", path, "--samples", "4", "--engines", "pinocchio,mujoco")
    assert code == 0 and text.splitlines()[-1] == "passes"
    code, text, err = run(capfd, "compare", FIXTURES / "rewrites.urdf", "--samples", "4")
    assert code == 0 and text.splitlines()[-1] == "passes (without mujoco-file: left out, see above)"


# ---------------------------------------------------------------- plugins
def test_a_plugin_the_installed_mujoco_lacks_is_named(tmp_path, capfd):
    path = tmp_path / "plugin.xml"
    path.write_text('<mujoco><extension><plugin plugin="mujoco.sdf.sdflib"><instance name="sdf"/></plugin>'
                    '</extension><worldbody><body><joint/><geom size="0.1"/></body></worldbody></mujoco>')
    line = one_line_error(*run(capfd, "info", path)[::2])
    assert f"needs the MuJoCo plugin 'mujoco.sdf.sdflib', which the installed MuJoCo ({mujoco.__version__}) lacks" in line


# ---------------------------------------------------------------- Gepetto's joint type rewrites
def test_joint_types_rewrite_the_tree_as_gepetto_does():
    tree = build_tree(FIXTURES / "rewrites.urdf")
    new = rewrite(tree, {"ball_a": "SPHERICAL", "u_b": "ujoint_xy", "tab_pin": "FIXED"})
    assert [new.names[j] for j in range(1, new.njoints)] == ["crank", "ball_a", "rocker", "u_b_X", "u_b_Y"]
    assert [new.joints[j].shortname() for j in range(1, new.njoints)] == [
        "JointModelRZ", "JointModelSpherical", "JointModelRY", "JointModelRX", "JointModelRY"]
    assert new.damping[0] == 0.01  # a kept joint keeps its numbers
    # the same bodies, inertias and frames at the neutral configuration (the revolutes at zero)
    d0, d1 = tree.createData(), new.createData()
    pin.framesForwardKinematics(tree, d0, pin.neutral(tree))
    pin.framesForwardKinematics(new, d1, pin.neutral(new))
    for f in tree.frames[1:]:
        if f.type == pin.FrameType.JOINT and f.name == "u_b":
            continue  # now u_b_X and u_b_Y, at the same place
        g = new.getFrameId(f.name, pin.FrameType.FIXED_JOINT if f.name == "tab_pin" else f.type)
        assert (d0.oMf[tree.getFrameId(f.name, f.type)].inverse() * d1.oMf[g]).isIdentity(1e-15), f.name
    for name in ("u_b_X", "u_b_Y"):
        assert d1.oMf[new.getFrameId(name, pin.FrameType.JOINT)].isApprox(d0.oMf[tree.getFrameId("u_b", pin.FrameType.JOINT)])
    com0, com1 = pin.centerOfMass(tree, d0, pin.neutral(tree)), pin.centerOfMass(new, d1, pin.neutral(new))
    assert d1.mass[0] == pytest.approx(d0.mass[0], rel=1e-15) and np.allclose(com0, com1, rtol=0, atol=1e-16)
    # the welded tab: its inertia is now the crank's joint's, about the crank axis as in the URDF tree at zero
    M0, M1 = pin.crba(tree, d0, pin.neutral(tree)), pin.crba(new, d1, pin.neutral(new))
    assert M1[0, 0] == pytest.approx(M0[0, 0], rel=1e-14)


def test_a_rewritten_model_passes_compare_with_the_mujoco_rebuild():
    mech = cl.load_path(FIXTURES / "rewrites.urdf")
    assert mech.independent_coordinates == ("crank",) and mech.split.rank == 6
    engines, skipped = build_engines(mech, str(FIXTURES / "rewrites.urdf"))
    assert [e.name for e in engines] == ["pinocchio", "pinocchio-constraint", "mujoco", "lagrange"]
    result = cross_check(mech, engines, 10, seed=3)
    assert result["passes"], result["pairs"]


@pytest.mark.parametrize(("table", "expected"), [
    ({"ball_a": "BALL"}, "joint 'ball_a': type must be one of SPHERICAL, FIXED, UJOINT_XY"),
    ({"ball_a": "UJOINT_XX"}, "type must be one of"),
    ("ball_a", "must be a table of joint name = type"),
])
def test_bad_joint_types_are_one_line(table, expected):
    spec = {"actuated_joints": ["crank"], "joint_types": table,
            "closures": [{"type": "frame", "frame_a": "coupler_end", "frame_b": "link_b_end"}]}
    with pytest.raises(MechanismError, match=expected):
        cl.load(FIXTURES / "rewrites.urdf", spec)


def test_a_joint_types_name_not_in_the_tree_is_refused_with_the_nearest_names():
    """Leaving the rewrite out (as Gepetto's loader does) would keep a revolute where the file asks for a ball: a
    model other than the one declared. The nearest names are said, none is taken."""
    spec = {"actuated_joints": ["crank"], "closures": [{"type": "frame", "frame_a": "coupler_end", "frame_b": "link_b_end"}],
            "joint_types": {"ball_a": "SPHERICAL", "u_b": "UJOINT_XY", "tab_pin": "FIXED", "bal_b": "SPHERICAL"}}
    with pytest.raises(MechanismError) as exc:
        cl.load(FIXTURES / "rewrites.urdf", spec)
    assert str(exc.value) == "sidecar 'joint_types': unknown joint 'bal_b'; nearest joints: 'ball_a'"


def test_nearest_names_fold_unicode_and_say_the_characters_outside_ascii():
    from closed_loop.errors import nearest_names

    # Gepetto's disney_robot: robot.yaml names left_spherical_free_foot, its URDF spells left_sĥerical_free_foot
    assert nearest_names("left_spherical_free_foot", ["left_sĥerical_free_foot", "crank"], "joints") == (
        "; nearest joints: 'left_sĥerical_free_foot' (with 'ĥ' U+0125)")
    # NFKD folding: 'été' is 'ete' with accents (difflib alone finds them 1/3 alike), 'ＡＢ' full-width 'ab'
    assert nearest_names("ete", ["été", "zzz"], "joints") == "; nearest joints: 'été' (with 'é' U+00E9)"
    assert nearest_names("ab_joint", ["ＡＢ_joint", "zzz"], "joints").startswith("; nearest joints: 'ＡＢ_joint'")


# ---------------------------------------------------------------- rods with a ball at each end
def test_s_s_rods_get_their_spins_as_coordinates():
    path = FIXTURES / "ss_hexapod.xml"
    plain = MjcfReader(path)
    with pytest.raises(cl.FreeJointError, match="within a multi-dof joint"):
        plain.mechanism()  # the whole balls cannot be held: each rod's spin is free inside its ball
    mech = cl.load_path(path)
    spins = tuple(f"ball_{i}_spin" for i in range(6))
    assert mech.spin_rods == spins
    assert mech.independent_coordinates == tuple(f"motor_{i}" for i in range(6)) + spins
    # the spin carries kinetic energy through the rod's axial inertia and the ball's armature only:
    # M~[spin, spin] = 5e-8 + 1e-4 kg m^2 at the reference (the spin axis is the rod's principal x axis)
    M = mech.mass_matrix_independent(mech.independent_positions(mech.q_reference))  # independent coordinates
    np.testing.assert_allclose(np.diag(M)[6:], 5e-8 + 1e-4, rtol=1e-12)


def test_s_s_rods_have_mujocos_energy_of_the_file_as_published():
    """The spin followers share the rods' inertia and are welded to them: the energy of any state is MuJoCo's
    on the file as published (no follower), armature of the balls included."""
    from closed_loop import simulate as sim
    from closed_loop.loaders.followers import file_with_followers
    from closed_loop.mujoco import CoordinateMap

    path = FIXTURES / "ss_hexapod.xml"
    mech = cl.load_path(path)
    with_followers = file_with_followers(path)
    original = mujoco.MjModel.from_xml_path(str(path))
    original.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(original)
    cmap = CoordinateMap(mech.physics.model, with_followers)
    m = with_followers
    kept = [j for j in range(m.njnt) if not m.joint(j).name.endswith(("_spin", "_swing_1", "_swing_2"))]
    width = {0: (7, 6), 1: (4, 3)}  # free, ball: (positions, velocities); hinges and slides: 1, 1
    keep_q = [a for j in kept for a in range(m.jnt_qposadr[j], m.jnt_qposadr[j] + width.get(int(m.jnt_type[j]), (1, 1))[0])]
    keep_v = [a for j in kept for a in range(m.jnt_dofadr[j], m.jnt_dofadr[j] + width.get(int(m.jnt_type[j]), (1, 1))[1])]
    rng = np.random.default_rng(5)
    qr = mech.independent_positions(mech.q_reference)
    qi, dqi = qr + rng.uniform(-0.2, 0.2, (3, mech.split.ni)), rng.uniform(-1, 1, (3, mech.split.ni))
    q, v, _ = mech.complete_independent(qi, dqi, None)
    for k in range(3):
        d.qpos[:] = cmap.q_to_mujoco(q[k])[keep_q]
        d.qvel[:] = cmap.v_to_mujoco(q[k], v[k])[keep_v]
        mujoco.mj_forward(original, d)
        assert sim.kinetic_energy(mech, q[k], v[k]) == pytest.approx(d.energy[1], rel=1e-12)
        assert sim.energy(mech, q[k], v[k]) - d.energy[0] - d.energy[1] == pytest.approx(0.0, abs=1e-14)


def test_an_s_s_hexapod_passes_compare_with_mujoco_loading_the_file():
    path = FIXTURES / "ss_hexapod.xml"
    mech = cl.load_path(path)
    engines, skipped = build_engines(mech, str(path))
    assert [e.name for e in engines] == ["pinocchio", "mujoco", "mujoco-file", "lagrange"]
    assert "proximal iterations do not converge" in skipped["pinocchio-constraint"]
    result = cross_check(mech, engines, 6, seed=2)
    assert result["passes"] and result["rejected"] == 0, result["pairs"]
    assert any("spin follower" in n for n in result["notes"])


def test_a_keyframe_sets_the_rods_followers_where_it_puts_the_rods(tmp_path):
    """A keyframe written for the file (no follower) at a state with the rods spun: the followers' hinges are set
    where the key puts the rods, so the reference's independent coordinates are the state's, spins included."""
    from closed_loop.loaders.followers import file_with_followers
    from closed_loop.mujoco import CoordinateMap

    path = FIXTURES / "ss_hexapod.xml"
    mech = cl.load_path(path)
    m = file_with_followers(path)
    rng = np.random.default_rng(1)
    qi = mech.independent_positions(mech.q_reference) + rng.uniform(-0.2, 0.2, mech.split.ni)
    q, _, _ = mech.complete_independent(qi, np.zeros(mech.split.ni), None)
    qpos = CoordinateMap(mech.physics.model, m).q_to_mujoco(q)
    kept = [j for j in range(m.njnt) if not m.joint(j).name.endswith(("_spin", "_swing_1", "_swing_2"))]
    width = {0: 7, 1: 4}  # free, ball; hinges and slides: 1
    key = qpos[[a for j in kept for a in range(m.jnt_qposadr[j], m.jnt_qposadr[j] + width.get(int(m.jnt_type[j]), 1))]]
    keyed = tmp_path / "ss_hexapod.xml"
    keyed.write_text(path.read_text().replace(
        "</mujoco>", f'  <keyframe><key qpos="{" ".join(f"{x:.17g}" for x in key)}"/></keyframe>\n</mujoco>'))
    again = cl.load_path(keyed)
    assert np.ptp(qi[6:]) > 0.1  # the spins differ from the followers' zero
    np.testing.assert_allclose(again.independent_positions(again.q_reference), qi, atol=1e-12)
