"""closed_loop.load (URDF tree + TOML sidecar) and the declaration checks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl

A, B, C, D = 0.10, 0.35, 0.30, 0.40
MASS = {"crank": 2.0, "coupler": 1.2, "rocker": 1.0}
LENGTH = {"crank": A, "coupler": B, "rocker": C}


def _link(name: str) -> str:
    m, L = MASS[name], LENGTH[name]
    i = m * L**2 / 12
    return (
        f'<link name="{name}"><inertial><origin xyz="{L / 2!r} 0 0"/><mass value="{m!r}"/>'
        f'<inertia ixx="1e-6" iyy="{i!r}" izz="{i!r}" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    )


def _joint(name: str, kind: str, parent: str, child: str, x: float) -> str:
    limit = '<axis xyz="0 0 1"/><limit lower="-100" upper="100" effort="1" velocity="1"/>' if kind == "revolute" else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{x!r} 0 0"/>{limit}</joint>'
    )


FOURBAR_URDF = (
    '<?xml version="1.0"?><robot name="fourbar"><link name="ground"/>'
    + "".join(_link(n) for n in MASS)
    + '<link name="coupler_tip"/><link name="rocker_tip"/>'
    + _joint("crank", "revolute", "ground", "crank", 0.0)
    + _joint("coupler", "revolute", "crank", "coupler", A)
    + _joint("rocker", "revolute", "ground", "rocker", D)
    + _joint("coupler_tip_fix", "fixed", "coupler", "coupler_tip", B)
    + _joint("rocker_tip_fix", "fixed", "rocker", "rocker_tip", C)
    + "</robot>"
)

FOURBAR_SIDECAR = """
actuated_joints = ["crank"]
gravity_m_per_s2 = [0.0, -9.81, 0.0]
[[closures]]
type = "point"
frame_a = "coupler_tip"
frame_b = "rocker_tip"
[[springs]]
joint = "rocker"
stiffness = 3.0
rest = 1.2
"""

_CLOSURE_BLOCK = FOURBAR_SIDECAR[FOURBAR_SIDECAR.index("[[closures]]") : FOURBAR_SIDECAR.index("[[springs]]")]


def _by_hand() -> cl.ClosedLoopMechanism:
    model = pin.Model()
    parent = {"crank": 0, "coupler": 1, "rocker": 0}
    x = {"crank": 0.0, "coupler": A, "rocker": D}
    for name, m in MASS.items():
        j = model.addJoint(parent[name], pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([x[name], 0, 0])), name)
        L = LENGTH[name]
        inertia = pin.Inertia(m, np.array([L / 2, 0, 0]), np.diag([1e-6, m * L**2 / 12, m * L**2 / 12]))
        model.appendBodyToJoint(j, inertia, pin.SE3.Identity())
    model.addFrame(pin.Frame("coupler_tip", 2, pin.SE3(np.eye(3), np.array([B, 0, 0])), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("rocker_tip", 3, pin.SE3(np.eye(3), np.array([C, 0, 0])), pin.FrameType.OP_FRAME))
    return cl.ClosedLoopMechanism(
        model,
        [cl.PointClosure("coupler_tip", "rocker_tip")],
        ["crank"],
        [cl.JointSpring("rocker", 3.0, 1.2)],
        [0, -9.81, 0],
    )


def test_loaded_mechanism_equals_the_one_built_by_hand(tmp_path):
    urdf = tmp_path / "fourbar.urdf"
    urdf.write_text(FOURBAR_URDF)
    side = tmp_path / "fourbar.loops.toml"
    side.write_text(FOURBAR_SIDECAR)
    guess = np.array([0.0, 1.0, 1.85])
    th = np.linspace(0, 6, 25)[:, None]
    w, al = np.cos(th), 5 * np.sin(3 * th)
    want = _by_hand().inverse_dynamics(th, w, al, guess=guess)[0]
    for mech in (cl.load(FOURBAR_URDF, FOURBAR_SIDECAR), cl.load(urdf, side), cl.load(str(urdf), str(side))):
        assert mech.split.nq == 3 and mech.split.na == 1 and mech.split.nc == 3
        np.testing.assert_allclose(mech.physics.model.gravity.linear, [0, -9.81, 0])
        np.testing.assert_allclose(mech.inverse_dynamics(th, w, al, guess=guess)[0], want, rtol=0, atol=1e-12)
    assert np.abs(want).max() > 0.1


def test_gravity_is_optional_and_keeps_pinocchio_s_default():
    side = FOURBAR_SIDECAR.replace("gravity_m_per_s2 = [0.0, -9.81, 0.0]\n", "")
    mech = cl.load(FOURBAR_URDF, side)
    np.testing.assert_allclose(mech.physics.model.gravity.linear, pin.Model().gravity.linear)


@pytest.mark.parametrize(
    "edit, message",
    [
        (("frame_b = \"rocker_tip\"", "frame_b = \"nowhere\""), "unknown frame 'nowhere'"),
        (("type = \"point\"", "type = \"ball\""), "type must be one of point, frame, masked"),
        (("type = \"point\"", "type = \"point\"\nframe_c = \"x\""), "unknown key 'frame_c'"),
        (("actuated_joints = [\"crank\"]", "actuated_joints = [\"crank\", \"crank\"]"), "listed twice"),
        (("actuated_joints = [\"crank\"]", "actuated_joints = [\"elbow\"]"), "unknown joint 'elbow'"),
        (("actuated_joints = [\"crank\"]", ""), "missing 'actuated_joints'"),
        (("joint = \"rocker\"", "joint = \"coupler\"\njoint2 = 1"), "unknown key 'joint2'"),
        (("stiffness = 3.0", "stiffness = -3.0"), "stiffness must be >= 0"),
        (("stiffness = 3.0", "stiffness = \"soft\""), "stiffness must be a finite number"),
        (("gravity_m_per_s2 = [0.0, -9.81, 0.0]", "gravity_m_per_s2 = [0.0, 9.81]"), "gravity must be 3 finite"),
        (("[[closures]]", "colsures = 1\n[[closures]]"), "unknown key 'colsures'"),
        (("frame_a = \"coupler_tip\"", "frame_a = \"rocker\""), "both frames are on joint 'rocker'"),
        (("stiffness = 3.0", "stiffness = 1" + "0" * 400), "stiffness must be a finite number, got an integer of 401"),
        (("[0.0, -9.81, 0.0]", "[0.0, -9" + "9" * 400 + ", 0.0]"), "gravity_m_per_s2. must be a finite number, got an integer of 401 digits"),
        (("type = \"point\"", "type = \"masked\""), "missing key 'mask'"),
        (("type = \"point\"", "type = \"masked\"\nmask = [true, false]"), "mask must be 6 booleans"),
        (("type = \"point\"", "type = \"point\"\nmask = [true, true, true, false, false, false]"), "belongs to type"),
        (("type = \"point\"", "type = \"point\"\ntolerance_m = -1.0"), "tolerance must be > 0"),
        (("rest = 1.2", "rest = 1.2\n[[dampers]]\njoint = \"rocker\"\ndamping = -1.0"), "coefficient must be >= 0"),
        (("rest = 1.2", "rest = 1.2\n[[dampers]]\njoint = \"rocker\""), "missing key 'damping'"),
    ],
)
def test_bad_sidecars_are_rejected_with_the_offending_item(edit, message):
    old, new = edit
    assert old in FOURBAR_SIDECAR
    with pytest.raises(cl.MechanismError, match=message):
        cl.load(FOURBAR_URDF, FOURBAR_SIDECAR.replace(old, new, 1))


def test_bad_files_and_inputs(tmp_path):
    with pytest.raises(cl.MechanismError, match="cannot read URDF file"):
        cl.load(tmp_path / "missing.urdf", FOURBAR_SIDECAR)
    (tmp_path / "binary.urdf").write_bytes(bytes(range(256)) * 4)
    with pytest.raises(cl.MechanismError, match="URDF file '.*binary.urdf' is not UTF-8 text"):
        cl.load(tmp_path / "binary.urdf", FOURBAR_SIDECAR)
    with pytest.raises(cl.MechanismError, match="not valid TOML"):
        cl.load(FOURBAR_URDF, "actuated_joints = [")
    mech = cl.load(FOURBAR_URDF, FOURBAR_SIDECAR)
    with pytest.raises(cl.ClosedLoopError, match=r"shape \(\.\.\., 1\)"):
        mech.assemble(np.zeros((4, 2)))
    with pytest.raises(cl.ClosedLoopError, match="leading shape"):
        mech.inverse_dynamics(np.zeros((4, 1)), np.zeros((3, 1)), np.zeros((4, 1)))
    with pytest.raises(cl.ClosedLoopError, match="unknown inverse-dynamics method"):
        mech.inverse_dynamics(np.zeros(1), np.zeros(1), np.zeros(1), method="newton")
    with pytest.raises(cl.ClosedLoopError, match="finite"):
        mech.assemble(np.array([np.nan]))


def test_springs_need_one_dof_joints():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "hinge")
    model.appendBodyToJoint(j, pin.Inertia.Identity(), pin.SE3.Identity())
    j = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "float")
    model.appendBodyToJoint(j, pin.Inertia.Identity(), pin.SE3.Identity())
    with pytest.raises(cl.MechanismError, match="only 1-dof joints"):
        cl.ClosedLoopMechanism(model, [], ["hinge"], [cl.JointSpring("float", 1.0)])
