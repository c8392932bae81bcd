"""closed_loop with a 6D frame closure: a free-flying body welded to the tip of a serial chain.

Welded, the body moves with the chain's last link, so the mechanism's inverse
dynamics must equal plain RNEA of the chain with the body attached rigidly
(a second Pinocchio model, no closures); this checks the frame closure, the
free-flyer (quaternion) assembly and the sign of the 6D multipliers.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl

GRAVITY = np.array([0.3, 0.0, -9.81])
TIP = pin.SE3(pin.utils.rpyToMatrix(0.2, -0.4, 0.9), np.array([0.05, 0.12, -0.03]))  # on the last chain joint
ANCHOR = pin.SE3(pin.utils.rpyToMatrix(-0.7, 0.1, 0.3), np.array([-0.02, 0.04, 0.08]))  # on the body
BODY = pin.Inertia(
    1.7, np.array([0.03, -0.01, 0.02]), np.array([[0.02, 0.001, 0.0], [0.001, 0.015, 0.002], [0.0, 0.002, 0.01]])
)


_I = pin.SE3.Identity()


def _chain(model: pin.Model) -> int:
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(j1, pin.Inertia(2.0, np.array([0.1, 0, 0]), np.diag([0.01, 0.02, 0.02])), _I)
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.2, 0.0, 0.1])), "j2")
    model.appendBodyToJoint(j2, pin.Inertia(1.5, np.array([0.0, 0.05, 0]), np.diag([0.02, 0.01, 0.02])), _I)
    axis = np.array([0.6, 0.0, 0.8])
    j3 = model.addJoint(j2, pin.JointModelPrismaticUnaligned(axis), pin.SE3(np.eye(3), np.array([0.0, 0.3, 0.0])), "j3")
    model.appendBodyToJoint(j3, pin.Inertia(0.8, np.zeros(3), np.diag([0.005, 0.005, 0.002])), pin.SE3.Identity())
    return j3


def welded() -> cl.ClosedLoopMechanism:
    model = pin.Model()
    j3 = _chain(model)
    model.addFrame(pin.Frame("tip", j3, TIP, pin.FrameType.OP_FRAME))
    body = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "body")
    model.appendBodyToJoint(body, BODY, pin.SE3.Identity())
    model.addFrame(pin.Frame("anchor", body, ANCHOR, pin.FrameType.OP_FRAME))
    return cl.ClosedLoopMechanism(model, [cl.FrameClosure("tip", "anchor")], ["j1", "j2", "j3"], gravity=GRAVITY)


def rigid() -> pin.Model:
    model = pin.Model()
    j3 = _chain(model)
    model.appendBodyToJoint(j3, BODY, TIP * ANCHOR.inverse())
    model.gravity = pin.Motion(GRAVITY, np.zeros(3))
    return model


@pytest.fixture(scope="module")
def motion():
    rng = np.random.default_rng(11)
    n = 25
    return rng.uniform(-1.0, 1.0, (n, 3)), rng.uniform(-2, 2, (n, 3)), rng.uniform(-5, 5, (n, 3))


def test_assembly_puts_the_body_on_the_tip(motion):
    qa, _, _ = motion
    mech = welded()
    q = mech.assemble(qa)
    ref = rigid()
    data = ref.createData()
    for k in range(len(qa)):
        pin.forwardKinematics(ref, data, qa[k])
        want = data.oMi[3] * TIP * ANCHOR.inverse()
        got = pin.XYZQUATToSE3(q[k, 3:])
        assert np.abs(pin.log6(want.inverse() * got).vector).max() < 1e-12
        assert abs(np.linalg.norm(q[k, 6:]) - 1.0) < 1e-15
    assert np.abs(mech.residuals(q).position).max() < 1e-12


@pytest.mark.parametrize("method", ["kkt", "tangent"])
def test_inverse_dynamics_equals_rnea_of_the_rigid_chain(motion, method):
    qa, dqa, ddqa = motion
    ref = rigid()
    data = ref.createData()
    want = np.array([pin.rnea(ref, data, *x) for x in zip(qa, dqa, ddqa)])
    tau, lam = welded().inverse_dynamics(qa, dqa, ddqa, method=method)
    assert lam.shape == (len(qa), 6)
    np.testing.assert_allclose(tau, want, rtol=0, atol=1e-10)


def test_round_trip_and_multipliers(motion):
    qa, dqa, ddqa = motion
    mech = welded()
    q, v, a = mech.complete(qa, dqa, ddqa)
    res = mech.residuals(q, v, a)
    assert res.max_abs() < 1e-11
    t1, l1 = mech.inverse_dynamics(qa, dqa, ddqa, "kkt")
    t2, l2 = mech.inverse_dynamics(qa, dqa, ddqa, "tangent")
    np.testing.assert_allclose(t1, t2, rtol=0, atol=1e-10)
    np.testing.assert_allclose(l1, l2, rtol=0, atol=1e-10)
    a_fd, l_fd = mech.forward_dynamics_tree(q, v, t1)
    np.testing.assert_allclose(a_fd, a, rtol=0, atol=1e-10)
    np.testing.assert_allclose(l_fd, l1, rtol=0, atol=1e-9)


def test_reduced_mass_matrix_is_that_of_the_rigid_chain(motion):
    qa, _, _ = motion
    ref = rigid()
    data = ref.createData()
    M = welded().mass_matrix(qa)
    for k in range(len(qa)):
        Mk = pin.crba(ref, data, qa[k])
        np.testing.assert_allclose(M[k], np.triu(Mk) + np.triu(Mk, 1).T, rtol=0, atol=1e-12)
