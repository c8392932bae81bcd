"""MJCF read as MuJoCo compiles it: our own fixtures (tests/fixtures/mjcf) against MuJoCo loading the same file.

Each fixture exercises one feature (inertia from geoms, armature, joint ref, defaults / include / frame,
a name shared by a body, a joint and a site, a ball-ended rod whose spin is free, free bodies pinned
by connects); closed_loop's tree must be MuJoCo's (mass matrix,
bias, body and site frames at random configurations, q_J = qpos) and its reduced inverse and
forward dynamics must agree with the MuJoCo oracle (tests/trajectory_oracle.py: MuJoCo's kinematics and
``mj_inverse`` only, differentiated along assembled paths) to 1e-9 relative, forward dynamics in force.
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import independent_samples
from trajectory_oracle import TrajectoryOracle

import closed_loop as cl
from closed_loop.cli.main import main
from closed_loop.loaders.mjcf import MjcfReader

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "mjcf"
NAMES = ("fourbar_geoms", "armature", "ref", "defaults", "name_clash", "ball_rod", "pinned_free")


def random_qpos(m: mujoco.MjModel, rng) -> np.ndarray:
    qpos = m.qpos0.copy()
    for j in range(m.njnt):
        a, kind = m.jnt_qposadr[j], m.jnt_type[j]
        if kind in (mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_BALL):
            at = a + (3 if kind == mujoco.mjtJoint.mjJNT_FREE else 0)
            qpos[a:at] += rng.normal(size=at - a)
            x = rng.normal(size=4)
            qpos[at : at + 4] = x / np.linalg.norm(x)
        else:
            qpos[a] += rng.normal()
    return qpos


def tree_errors(path: Path, seed: int = 0) -> tuple[float, float, float]:
    """Largest (relative M error, relative gravity-force error, frame error in m) between the Pinocchio tree
    and MuJoCo at random configurations, the closures left out."""
    reader = MjcfReader(path)
    m, model = reader.mj, pin.Model(reader.model)
    model.gravity = pin.Motion(reader.gravity, np.zeros(3))
    d, data = mujoco.MjData(m), model.createData()
    rng, worst = np.random.default_rng(seed), np.zeros(3)
    for _ in range(4):
        qpos = random_qpos(m, rng)
        q = reader.configuration(qpos)
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        T = np.eye(m.nv)  # MuJoCo's free-joint linear velocity is in world axes, Pinocchio's in the body's
        for j in np.flatnonzero(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE):
            a, x = m.jnt_dofadr[j], d.xquat[m.jnt_bodyid[j]]
            T[a : a + 3, a : a + 3] = pin.Quaternion(*x).toRotationMatrix()
        M_mj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_mj)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        g = pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv))
        pin.framesForwardKinematics(model, data, q)
        frames = [(model.getFrameId(m.body(b).name, pin.FrameType.BODY), d.xpos[b], d.xmat[b]) for b in range(1, m.nbody)]
        frames += [(model.getFrameId(m.site(s).name, pin.FrameType.OP_FRAME), d.site_xpos[s], d.site_xmat[s])
                   for s in range(m.nsite)]
        e_frames = max(max(np.abs(data.oMf[f].translation - p).max(), np.abs(data.oMf[f].rotation - R.reshape(3, 3)).max())
                       for f, p, R in frames)
        worst = np.maximum(worst, [np.abs(T.T @ M_mj @ T - M).max() / np.abs(M).max(),
                                   np.abs(T.T @ d.qfrc_bias - g).max() / np.abs(g).max(), e_frames])
    return tuple(worst)


@pytest.mark.parametrize("name", NAMES)
def test_the_tree_is_mujocos(name):
    e_mass, e_gravity, e_frames = tree_errors(FIXTURES / f"{name}.xml")
    assert e_mass < 1e-13 and e_gravity < 1e-13 and e_frames < 1e-14, (e_mass, e_gravity, e_frames)


@pytest.mark.parametrize("name", NAMES)
def test_dynamics_agree_with_mujoco(name):
    path = FIXTURES / f"{name}.xml"
    mech = cl.load_mjcf(path)
    oracle = TrajectoryOracle(path, mech)
    qi, dqi, ddqi = independent_samples(mech, 4, seed=len(name))
    tau, _ = mech.inverse_dynamics_independent(qi, dqi, ddqi)
    q, v, _ = mech.complete_independent(qi, dqi, ddqi)
    tau_a = np.random.default_rng(2).normal(0.0, 1.0, (len(qi), mech.split.na))
    a, _ = mech.forward_dynamics_independent(qi, dqi, tau_a)
    for k in range(len(qi)):
        ref_tau = oracle.inverse_dynamics(q[k], dqi[k], ddqi[k])
        force, ref_f = oracle.inverse_dynamics(q[k], dqi[k], a[k][mech.split.ind_v]), oracle.actuator_forces(tau_a[k])
        assert np.linalg.norm(tau[k] - ref_tau) <= 1e-9 * np.linalg.norm(ref_tau), (k, tau[k], ref_tau)
        scale = max(np.linalg.norm(ref_f), np.linalg.norm(ref_tau))  # the forces of the samples (none may act)
        assert np.linalg.norm(force - ref_f) <= 1e-9 * scale, (k, force, ref_f)


def test_inertia_from_geoms_is_mujocos_and_not_zero():
    reader = MjcfReader(FIXTURES / "fourbar_geoms.xml")
    crank = reader.model.inertias[reader.model.getJointId("crank")]
    r, length = 0.01, 0.1  # a capsule of water density: cylinder plus two half spheres
    assert crank.mass == pytest.approx(1000.0 * np.pi * r**2 * (length + 4.0 * r / 3.0), rel=1e-12)
    coupler = reader.model.inertias[reader.model.getJointId("coupler")]
    assert coupler.mass == pytest.approx(reader.mj.body_mass[reader.mj.body("coupler").id], rel=1e-15)
    assert coupler.mass > crank.mass and np.all(np.linalg.eigvalsh(coupler.inertia) > 0)


def test_armature_is_in_the_mass_matrix():
    reader = MjcfReader(FIXTURES / "armature.xml")
    np.testing.assert_array_equal(reader.model.armature, [0.02, 0.0, 0.005])  # the default class, overridden twice
    mech = reader.mechanism()
    no_armature = pin.Model(mech.physics.model)
    no_armature.armature = np.zeros(3)
    q = mech.q_reference
    M = pin.crba(mech.physics.model, mech.physics.data, q)
    M0 = pin.crba(no_armature, no_armature.createData(), q)
    np.testing.assert_allclose(np.diag(M) - np.diag(M0), [0.02, 0.0, 0.005], rtol=0, atol=1e-15)


def test_ref_shifts_the_joint_zero_and_q_is_qpos():
    reader = MjcfReader(FIXTURES / "ref.xml")
    m = reader.mj
    # q_J is MuJoCo's qpos: the keyframe (raw qpos) is the reference as it is, qpos0 = ref
    np.testing.assert_allclose(reader.q_reference, [0.6, -0.4, 0.07], rtol=0, atol=1e-15)
    np.testing.assert_allclose(reader.q0, [np.deg2rad(30), np.deg2rad(-20), 0.05], rtol=0, atol=1e-15)
    # at q = ref the bodies sit where the file draws them (rod_end at (0.1 + 0.3, 0, 0))
    data = reader.model.createData()
    pin.framesForwardKinematics(reader.model, data, reader.q0)
    tip = reader.model.getFrameId("rod_end", pin.FrameType.OP_FRAME)
    np.testing.assert_allclose(data.oMf[tip].translation, [0.4, 0.0, 0.0], atol=1e-15)
    # springref is raw qpos too
    springs = {s.joint: (s.stiffness, s.rest) for s in reader.springs}
    assert springs == {"rod": (2.0, pytest.approx(np.deg2rad(-10))), "slider": (30.0, 0.02)}
    assert m.nkey == 1


def test_defaults_include_frame_and_gravity():
    reader = MjcfReader(FIXTURES / "defaults.xml")
    np.testing.assert_array_equal(reader.gravity, [0.5, 0.0, -9.7])
    assert reader.actuated == ["crank"] and reader.gears == {"drive": 3.0}  # from the included file and class
    np.testing.assert_array_equal(reader.model.armature, [0.003, 0.003, 0.0, 0.0])
    assert {d.joint: d.coefficient for d in reader.dampers} == {"crank": 0.02, "coupler": 0.02, "rocker": 0.01, "tip": 0.01}
    assert [(s.joint, s.stiffness, s.rest) for s in reader.springs] == [("coupler", 1.5, 0.1)]
    assert isinstance(reader.closures[0], cl.FrameClosure)


def test_a_body_a_joint_and_a_site_may_share_a_name(capfd):
    path = FIXTURES / "name_clash.xml"
    model = MjcfReader(path).model
    types = sorted(str(f.type) for f in model.frames if f.name == "coupler")
    assert types == sorted(str(t) for t in (pin.FrameType.BODY, pin.FrameType.JOINT, pin.FrameType.OP_FRAME))
    assert main(["info", str(path)]) == 0
    out, err = capfd.readouterr()
    assert "coupler" in out and err == ""


MJCF = """<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <body name="arm" pos="0 0 1">
      <joint name="shoulder" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 -0.25" mass="1" diaginertia="0.02 0.02 0.001"/>
      <site name="tip" pos="0 0 -0.5"/>
    </body>
    <body name="slider" pos="0 0 0.5" euler="0.3 0 0">
      <joint name="rail" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
      <site name="hook"/>
    </body>
  </worldbody>
  <equality><connect site1="tip" site2="hook"/></equality>
  <actuator><motor joint="rail"/></actuator>
</mujoco>
"""

REFUSALS = [
    ('mass="1"', 'mass="-1"', "body 'arm': <inertial mass> must be a finite number >= 0, got -1"),
    ('mass="1"', 'mass="0"', "mass and inertia of moving bodies must be larger than mjMINVAL"),
    ('<site name="hook"/>', '<site name="hook"/><body><inertial pos="0 0 0" mass="-1" diaginertia="1 1 1"/></body>',
     "<inertial mass> must be a finite number >= 0"),
    ('diaginertia="0.02 0.02 0.001"', 'fullinertia="0.02 0.02 0.001 0.05 0 0"', "inertia must have positive eigenvalues"),
    ('diaginertia="0.02 0.02 0.001"', 'diaginertia="0.02 0.02 0.05"', "inertia must satisfy A + B >= C"),
    ('mass="1"', 'mass="abc"', "bad format in attribute 'mass'"),
    ('<body name="arm" pos="0 0 1">', '<body name="arm" pos="0 0 1" quat="0 0 0 0">', "zero quaternion is not allowed"),
    ('axis="0 1 0"', 'axis="0 0 0"', "axis too small"),
    ('<body name="arm" pos="0 0 1">', '<body name="arm" pos="0 0 1" xyaxes="1 0 0 2 0 0">', "yaxis too small"),
    ('<body name="arm" pos="0 0 1">', '<body name="arm" pos="0 0 1" zaxis="0 0 0">', "zaxis too small"),
    ('<compiler angle="radian"/>', '<compiler angle="radian" eulerseq="xqz"/>',
     "euler sequence can only contain x, y, z"),
    ('<body name="arm" pos="0 0 1">', '<body name="arm" pos="0 0 inf">', "body 'arm': pos is not finite"),
    ('type="slide"', 'type="slide" damping="nan"', "joint 'rail': damping is not finite"),
    ('<site name="hook"/>', '<site name="hook"/><geom type="sphere" size="nan"/>', "nan size in geom"),
    ("<mujoco>", '<mujoco><option gravity="0 0 nan"/>', "<option gravity> is not finite"),
    ("</worldbody>", '</worldbody><tendon><spatial name="t"><site site="tip"/><site site="hook"/></spatial></tendon>',
     "tendon 't': a spatial tendon"),
    ('<motor joint="rail"/>', '<motor site="tip" gear="1 0 0 0 0 0"/>',
     "only a joint or a fixed tendon transmission is supported"),
    # a coupling (read since couplings are closures) that ties the actuated rail to the shoulder: over-actuated
    ('<equality>', '<equality><joint joint1="rail" joint2="shoulder"/>',
     "the closures constrain the actuated joints themselves"),
    ('<site name="hook"/>', '<site name="hook"/><body name="ball"><joint type="ball" stiffness="2"/>'
     '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body>', "stiffness on a ball or free"),
    ("<mujoco>", '<mujoco><option viscosity="0.1"/>', "fluid forces"),
    ('<site name="hook"/>', '<site name="hook"/><geom type="mesh" mesh="nowhere"/>', "Error opening file"),
    ("<mujoco>", "<mujoco><unclosed", "is not valid XML"),
]


@pytest.mark.parametrize("old, new, message", REFUSALS, ids=[r[2][:40] for r in REFUSALS])
def test_invalid_models_are_refused_in_one_line(tmp_path, capfd, monkeypatch, old, new, message):
    monkeypatch.chdir(tmp_path)
    assert old in MJCF
    text = MJCF.replace(old, new, 1)
    if "mesh=" in new:  # a mesh geom of a body without <inertial>: its inertia needs the missing file
        text = text.replace("<worldbody>", '<asset><mesh name="nowhere" file="nowhere.obj"/></asset><worldbody>')
        text = text.replace('<inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>', "")
    path = tmp_path / "m.xml"
    path.write_text(text)
    with pytest.raises(cl.MechanismError, match=message.replace("(", r"\(").replace("+", r"\+")) as info:
        cl.load_mjcf(path)
    assert "\n" not in str(info.value)
    capfd.readouterr()
    assert main(["info", str(path)]) == 2
    out, err = capfd.readouterr()
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and message in lines[0] and "WARNING" not in out, (out, err)
    assert not (Path.cwd() / "MUJOCO_LOG.TXT").exists()  # MuJoCo's warnings write no log into the user's folder


def test_the_unrefused_template_loads_and_visual_meshes_may_be_missing(tmp_path):
    path = tmp_path / "m.xml"
    path.write_text(MJCF)
    assert cl.load_mjcf(path).split.nv == 2
    # a mesh geom of a body with an explicit inertia only draws: its missing file does not stop the model
    path.write_text(MJCF.replace('<site name="tip"', '<geom type="mesh" mesh="nowhere"/><site name="tip"').replace(
        "<worldbody>", '<asset><mesh name="nowhere" file="nowhere.obj"/></asset><worldbody>'))
    assert cl.load_mjcf(path).split.nv == 2


def test_a_deep_tree_loads_without_recursion(tmp_path):
    def chain(n: int, every: int) -> str:
        body = "".join(f'<body name="b{i}" pos="0 0 0.01">' + ('<joint type="hinge" axis="0 1 0"/>' if i % every == 0 else "")
                       + '<inertial pos="0 0 0.005" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>' for i in range(n))
        return f"<mujoco><worldbody>{body}{'</body>' * n}</worldbody></mujoco>"

    path = tmp_path / "chain.xml"
    path.write_text(chain(450, 50))  # about as deep as MuJoCo's XML parser nests
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(200, len(__import__("inspect").stack()) + 120))
    try:
        mech = cl.load_mjcf(path)
    finally:
        sys.setrecursionlimit(limit)
    assert (mech.split.nv, len(mech.physics.model.frames)) == (9, 1 + 9 + 450)
    assert mech.physics.model.inertias[1].mass == pytest.approx(0.5, rel=1e-12)  # 50 bodies of 10 g on the first joint
    path.write_text(chain(2000, 100))
    with pytest.raises(cl.MechanismError, match="is not valid XML .*nesting is too deep"):
        cl.load_mjcf(path)


def test_free_motion_inside_multi_dof_joints_gets_coordinates(tmp_path, capfd):
    rod = cl.load_mjcf(FIXTURES / "ball_rod.xml")
    assert rod.independent_coordinates == ("drive", "rod_0", "rod_1", "rod_2")  # the ball's angular velocity
    assert rod.independent_q_names == ("drive", "rod_0", "rod_1", "rod_2", "rod_3")  # its quaternion x y z w
    assert "rod" in rod.free_joints
    pinned = cl.load_mjcf(FIXTURES / "pinned_free.xml")
    assert pinned.independent_coordinates == tuple(f"{b}_{k}" for b in ("first", "second", "third") for k in (3, 4, 5))
    assert pinned.independent_q_names == tuple(f"{b}_{k}" for b in ("first", "second", "third") for k in (3, 4, 5, 6))
    # the command line reads and writes those columns: inverse dynamics at the reference, as MuJoCo says
    path = FIXTURES / "pinned_free.xml"
    qi = pinned.independent_positions(pinned.q_reference)
    rng = np.random.default_rng(4)
    dqi, ddqi = rng.normal(0.0, 0.5, pinned.split.ni), rng.normal(0.0, 2.0, pinned.split.ni)
    header = [f"q_{n}" for n in pinned.independent_q_names] + [f"dq_{n}" for n in pinned.independent_coordinates]
    header += [f"ddq_{n}" for n in pinned.independent_coordinates]
    (tmp_path / "in.csv").write_text(",".join(header) + "\n" + ",".join(repr(float(x)) for x in np.r_[qi, dqi, ddqi]) + "\n")
    assert main(["inverse-dynamics", str(path), "-i", str(tmp_path / "in.csv"), "-o", str(tmp_path / "out.csv")]) == 0
    lines = (tmp_path / "out.csv").read_text().splitlines()
    columns = lines[0].split(",")
    row = dict(zip(columns, (float(x) for x in lines[1].split(","))))
    tau = np.array([row[f"tau_{n}"] for n in pinned.independent_coordinates])
    q, v, _ = pinned.complete_independent(qi, dqi, ddqi)
    ref = TrajectoryOracle(path, pinned).inverse_dynamics(q, dqi, ddqi)
    assert np.linalg.norm(tau - ref) <= 1e-9 * np.linalg.norm(ref), (tau, ref)
