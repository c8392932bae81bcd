"""closed_loop's structure: free joints, dropped rows, over-constraint, masked closures, other model sources."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl
from closed_loop.loaders.urdf import build_tree

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"
_spec = importlib.util.spec_from_file_location("make_fixtures", FIXTURES / "make_fixtures.py")
make = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make)


def spm(offset: float, **options) -> cl.ClosedLoopMechanism:
    mech = make.spm(offset)
    return cl.load(make.urdf("spm", mech), make.sidecar("spm", mech), **options)


def test_free_joints_are_named_and_the_actuated_api_refuses_them():
    mech = cl.load_path(FIXTURES / "delta.urdf")
    assert mech.split.na == 3 and mech.split.ni == 6
    with pytest.raises(cl.FreeJointError, match="elbow_0_x, elbow_0_z, elbow_1_x") as info:
        mech.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3))
    assert "elbow_2_z" in info.value.joints
    # the same call in independent coordinates works; the free spins carry no force when they do not accelerate
    qi = mech.q_reference[mech.split.ind_q]
    tau, _ = mech.inverse_dynamics_independent(qi, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(tau[3:], 0.0, atol=1e-12)
    assert np.abs(tau[:3]).min() > 0.1  # gravity on the shoulders


def test_a_cad_model_with_axes_missing_by_1e7_m_is_the_3_dof_mechanism():
    exact, cad = spm(0.0), spm(1e-7)
    assert (exact.split.rank, cad.split.rank, cad.split.ni) == (6, 6, 3)
    assert exact.residual_at_reference < 1e-15 and 1e-8 < cad.residual_at_reference < 2e-7
    qa = np.array([[0.1, -0.05, 0.2], [0.0, 0.15, -0.1]])
    dqa, tau = np.full((2, 3), 0.3), np.array([[0.1, 0.0, -0.1], [0.0, 0.2, 0.05]])
    a_exact = exact.forward_dynamics(qa, dqa, tau)[0][:, exact.split.act_v]
    a_cad = cad.forward_dynamics(qa, dqa, tau)[0][:, cad.split.act_v]
    np.testing.assert_allclose(a_cad, a_exact, rtol=2e-5, atol=0)
    assert np.abs(a_exact).max() > 1.0


def test_over_constraint_beyond_the_tolerance_is_its_own_error():
    with pytest.raises(cl.OverconstrainedError, match="over-constrained: the closures cannot all hold, a least-squares residual of") as info:
        spm(1e-3)
    assert 1e-4 < info.value.residual < 1e-2


def test_out_of_reach_is_its_own_error():
    # the five-bar (cranks 0.12 m, distal links 0.25 m) cannot span base joints 1.1 m apart
    mech = make.fivebar()
    for ln in mech["links"]:
        if ln["name"] == "crank_2":
            ln["xyz"] = (1.0, 0.0, 0.0)
    with pytest.raises(cl.AssemblyError, match="reference configuration cannot be assembled: .*out of reach") as info:
        cl.load(make.urdf("fivebar", mech), make.sidecar("fivebar", mech))
    assert info.value.reason == "out of reach" and info.value.residual > 0.1


def _fivebar(closure) -> cl.ClosedLoopMechanism:
    sidecar = cl.loaders.urdf.read_sidecar(FIXTURES / "fivebar.loops.toml")
    return cl.loaders.urdf.from_spec(build_tree(FIXTURES / "fivebar.urdf"), {**sidecar, "closures": [closure]})


def test_a_masked_closure_of_the_planar_axes_equals_the_weld_without_redundant_rows():
    weld = cl.load_path(FIXTURES / "fivebar.urdf")
    masked = _fivebar({"type": "masked", "frame_a": "tip_1", "frame_b": "pin_frame",
                       "mask": [True, True, False, False, False, True]})
    assert (weld.split.nc, weld.split.rank, masked.split.nc, masked.split.rank) == (6, 3, 3, 3)
    qa, dqa, ddqa = np.array([[0.2, -0.1], [-0.3, 0.25]]), np.array([[0.5, -1.0], [0.2, 0.1]]), np.ones((2, 2))
    np.testing.assert_allclose(masked.inverse_dynamics(qa, dqa, ddqa)[0], weld.inverse_dynamics(qa, dqa, ddqa)[0],
                               rtol=1e-12, atol=1e-14)
    tau = np.array([[0.05, -0.02], [0.0, 0.03]])
    np.testing.assert_allclose(masked.forward_dynamics(qa, dqa, tau)[0],
                               weld.forward_dynamics(qa, dqa, tau)[0], rtol=1e-11, atol=1e-12)


def test_a_revolute_closure_point_and_two_axes_keeps_the_third_rotation_free():
    # welding tip_1 to the pin body but leaving the rotation about z free: the pin joint 'tip' is then free
    mech = _fivebar({"type": "masked", "frame_a": "tip_1", "frame_b": "pin_frame",
                     "mask": [True, True, True, True, True, False]})
    assert (mech.split.nc, mech.split.rank, set(mech.free_joints)) == (5, 2, {"tip"})
    assert mech.independent_coordinates == ("motor_1", "motor_2", "tip")


def test_pinocchio_constraint_models_are_accepted():
    ref = cl.load_path(FIXTURES / "floating.urdf")
    model = build_tree(FIXTURES / "floating.urdf")
    fa, fb = (model.frames[model.getFrameId(n, pin.FrameType.BODY)] for n in ("coupler_tip", "rocker_tip"))
    cm = pin.PointAnchorConstraintModel(model, fa.parentJoint, fa.placement, fb.parentJoint, fb.placement)
    springs = [cl.JointSpring("rocker", 1.5, -0.2)]
    mech = cl.from_constraints(model, [cm], ["crank"], springs, gravity=[0, 0, -9.81],
                               dampers=[cl.JointDamper("coupler", 0.03)])
    assert mech.independent_coordinates == ref.independent_coordinates
    qi = ref.q_reference[ref.split.ind_q] + 0.01
    dqi, ddqi = np.linspace(-0.5, 0.5, ref.split.ni), np.linspace(1.0, -1.0, ref.split.ni)
    np.testing.assert_allclose(mech.inverse_dynamics_independent(qi, dqi, ddqi)[0],
                               ref.inverse_dynamics_independent(qi, dqi, ddqi)[0], rtol=1e-12, atol=1e-12)


MJCF = """<mujoco model="pendulum">
  <compiler angle="degree"/>
  <option gravity="0 0 -9.81"/>
  <default><joint damping="0.2"/><default class="soft"><joint stiffness="3" springref="90"/></default></default>
  <worldbody>
    <body name="arm" pos="0 0 1" euler="0 0 90">
      <joint name="shoulder" type="hinge" axis="0 1 0" class="soft"/>
      <inertial pos="0.25 0 0" mass="1" diaginertia="0.01 0.02 0.02"/>
      <site name="tip" pos="0.5 0 0"/>
    </body>
    <body name="slider" pos="0.0 0.5 0.5">
      <joint name="rail" type="slide" axis="0 0 1" damping="0"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
      <site name="hook" pos="0 0 0"/>
    </body>
  </worldbody>
  <actuator><motor joint="rail"/></actuator>
  <keyframe><key qpos="0.2 0.3"/></keyframe>
</mujoco>
"""


def test_mjcf_defaults_degrees_keyframe_and_actuators(tmp_path):
    path = tmp_path / "pendulum.xml"
    path.write_text(MJCF)
    mech = cl.load_mjcf(path)
    assert mech.actuated_joints == ("rail",)
    assert mech.physics.springs.springs == (cl.JointSpring("shoulder", 3.0, np.pi / 2),)
    np.testing.assert_allclose(mech.physics.damping, [0.2, 0.0])  # the default class; rail's own damping="0"
    np.testing.assert_allclose(mech.physics.model.gravity.linear, [0, 0, -9.81])
    assert mech.split.nc == 0 and mech.free_joints == ("shoulder",)  # no closure: the pendulum swings freely
    np.testing.assert_array_equal(mech.q_reference, [0.2, 0.3])  # the keyframe
    # the arm points along world +y (euler 90 deg about z), the hinge axis is world -x
    data = mech.physics.model.createData()
    pin.framesForwardKinematics(mech.physics.model, data, np.zeros(2))
    np.testing.assert_allclose(data.oMf[mech.physics.model.getFrameId("tip", pin.FrameType.OP_FRAME)].translation, [0.0, 0.5, 1.0], atol=1e-15)
    # forward dynamics at rest at the keyframe: gravity, spring k (90 deg - 0.2 rad) on the free pendulum
    assert mech.independent_coordinates == ("rail", "shoulder")  # actuated first
    a, _ = mech.forward_dynamics_independent(mech.q_reference[mech.split.ind_q], np.zeros(2), np.zeros(1))
    i_hinge = 0.02 + 1.0 * 0.25**2
    torque = 3.0 * (np.pi / 2 - 0.2) + 1.0 * 9.81 * 0.25 * np.cos(0.2)  # about world -x: gravity lowers the arm
    assert a[0] == pytest.approx(torque / i_hinge, rel=1e-12)


def test_urdf_dynamics_damping_is_used():
    text = (FIXTURES / "floating.urdf").read_text().replace(
        '<joint name="rocker" type="revolute">', '<joint name="rocker" type="revolute"><dynamics damping="0.7"/>')
    sidecar = FIXTURES / "floating.loops.toml"
    mech, ref = cl.load(text, sidecar), cl.load_path(FIXTURES / "floating.urdf")
    j = mech.physics.model.joints[mech.physics.model.getJointId("rocker")]
    assert mech.physics.damping[j.idx_v] == 0.7 and ref.physics.damping[j.idx_v] == 0.0
    q, v, _ = ref.complete_independent(ref.q_reference[ref.split.ind_q], np.r_[1.0, np.zeros(6)], np.zeros(7))
    tau_d = mech.inverse_dynamics_independent(ref.q_reference[ref.split.ind_q], np.r_[1.0, np.zeros(6)], np.zeros(7))[0]
    tau_0 = ref.inverse_dynamics_independent(ref.q_reference[ref.split.ind_q], np.r_[1.0, np.zeros(6)], np.zeros(7))[0]
    G = ref.tangent_basis(q)
    np.testing.assert_allclose(tau_d - tau_0, G.T @ (0.7 * v * (np.arange(ref.split.nv) == j.idx_v)), atol=1e-12)


def test_unbounded_revolutes_are_one_coordinate_their_angle():
    # URDF 'continuous' joints become Pinocchio's unbounded revolutes (nq = 2: cos, sin; nv = 1)
    text = (FIXTURES / "leg.urdf").read_text()
    for joint in ("hip", "rod_end_z", "back_top"):
        text = text.replace(f'<joint name="{joint}" type="revolute">', f'<joint name="{joint}" type="continuous">')
    mech, ref = cl.load(text, FIXTURES / "leg.loops.toml"), cl.load_path(FIXTURES / "leg.urdf")
    assert mech.split.nq == ref.split.nq + 3 and mech.independent_coordinates == ref.independent_coordinates == (
        "hip", "knee_motor", "rod_end_z")
    qi, dqi, ddqi = np.array([[0.03, 0.02, 0.4]]), np.array([[0.5, -1.0, 2.0]]), np.array([[1.0, 2.0, -3.0]])
    np.testing.assert_allclose(mech.inverse_dynamics_independent(qi, dqi, ddqi)[0],
                               ref.inverse_dynamics_independent(qi, dqi, ddqi)[0], rtol=1e-12, atol=1e-12)
    tau = np.array([[0.2, -0.1]])
    a, a_ref = mech.forward_dynamics_independent(qi, dqi, tau)[0], ref.forward_dynamics_independent(qi, dqi, tau)[0]
    np.testing.assert_allclose(a, a_ref, rtol=1e-11, atol=1e-11)
    q = mech.assemble_independent(qi)[0]
    np.testing.assert_allclose(mech.independent_positions(q), qi[0], rtol=0, atol=1e-15)


def test_the_user_chooses_which_joint_carries_a_free_spin():
    sidecar = cl.loaders.urdf.read_sidecar(FIXTURES / "leg.loops.toml")
    tree = build_tree(FIXTURES / "leg.urdf")
    default = cl.loaders.urdf.from_spec(tree, sidecar)
    chosen = cl.loaders.urdf.from_spec(tree, {**sidecar, "independent_joints": ["rod_end_x"]})
    assert default.independent_coordinates[2] == "rod_end_z" and chosen.independent_coordinates[2] == "rod_end_x"
    # the same motion of the actuated joints with the spin at rest: the same actuator forces
    qi = np.array([[0.02, 0.01, 0.0]])
    z = np.zeros((1, 3))
    np.testing.assert_allclose(chosen.inverse_dynamics_independent(qi, z, z)[0][:, :2],
                               default.inverse_dynamics_independent(qi, z, z)[0][:, :2], rtol=1e-9)
    with pytest.raises(cl.MechanismError, match="the closures determine them"):
        cl.loaders.urdf.from_spec(tree, {**sidecar, "independent_joints": ["front_top"]})
    with pytest.raises(cl.MechanismError, match="is actuated"):
        cl.loaders.urdf.from_spec(tree, {**sidecar, "independent_joints": ["hip"]})
