"""closed_loop.constraint_stack: the stacked residual, Jacobian and bias against Pinocchio's constraints one by one."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl

_I = pin.SE3.Identity()
_BODY = pin.Inertia(1.0, np.array([0.01, 0.02, 0.0]), np.diag([0.01, 0.02, 0.03]))


def _configuration(mech: cl.ClosedLoopMechanism, rng: np.random.Generator) -> np.ndarray:
    return pin.normalize(mech.physics.model, rng.uniform(-1.0, 1.0, mech.split.nq))


def two_closures() -> cl.ClosedLoopMechanism:
    """A free body welded to a 3-joint arm (frame closure, 6 rows) whose grip is held at a fixed point
    (point closure, 3 rows): a rigid structure, no actuator."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), _I, "j1")
    model.appendBodyToJoint(j1, _BODY, _I)
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.2, 0.0, 0.1])), "j2")
    model.appendBodyToJoint(j2, _BODY, _I)
    j3 = model.addJoint(j2, pin.JointModelPX(), pin.SE3(np.eye(3), np.array([0.0, 0.3, 0.0])), "j3")
    model.appendBodyToJoint(j3, _BODY, _I)
    body = model.addJoint(0, pin.JointModelFreeFlyer(), _I, "body")
    model.appendBodyToJoint(body, _BODY, _I)
    frames = (("tip", j2, [0.1, 0.0, 0.05]), ("grip", j3, [0.0, 0.1, 0.0]), ("a", body, [0.0, 0.0, 0.1]))
    for name, joint, p in frames:
        rotation = pin.utils.rpyToMatrix(*(3.0 * np.array(p)))  # some rotation, different per frame
        model.addFrame(pin.Frame(name, joint, pin.SE3(rotation, np.array(p)), pin.FrameType.OP_FRAME))
    data = model.createData()  # the fixed point: where the grip is at arm angles (0.3, 0.2) and slide 0.1
    pin.framesForwardKinematics(model, data, np.r_[0.3, 0.2, 0.1, np.zeros(6), 1.0])
    target = pin.SE3(np.eye(3), data.oMf[model.getFrameId("grip", pin.FrameType.OP_FRAME)].translation.copy())
    model.addFrame(pin.Frame("fixed", 0, target, pin.FrameType.OP_FRAME))
    closures = [cl.FrameClosure("tip", "a"), cl.PointClosure("fixed", "grip")]
    return cl.ClosedLoopMechanism(model, closures, [])


@pytest.fixture(scope="module")
def mech():
    return two_closures()


def _one_by_one(mech: cl.ClosedLoopMechanism, q: np.ndarray, v: np.ndarray):
    """(e, J, Jdot v) from fresh Pinocchio constraint objects, stacked by hand."""
    model, data = mech.physics.model, mech.physics.model.createData()
    cms = [cm for c in mech.closures for cm in c.build(model)[0]]
    cds = [cm.createData() for cm in cms]
    pin.computeJointJacobians(model, data, q)
    e, J = [], []
    for cm, cd in zip(cms, cds):
        cm.calc(model, data, cd)
        e.append(cd.constraint_position_error.copy())
        J.append(cm.jacobian(model, data, cd))
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    b = []
    for cm, cd in zip(cms, cds):
        cm.calc(model, data, cd)
        b.append(cd.constraint_acceleration_error.copy())
    return np.concatenate(e), np.vstack(J), np.concatenate(b)


def test_stacked_residual_jacobian_and_bias(mech):
    rng = np.random.default_rng(4)
    assert mech.split.nc == 9
    first = None
    for _ in range(3):
        q = _configuration(mech, rng)
        v = rng.normal(size=mech.split.nv)
        e, J = mech.closure_residual(q)
        e_ref, J_ref, b_ref = _one_by_one(mech, q, v)
        np.testing.assert_allclose(e, e_ref, rtol=0, atol=1e-15)
        np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-15)
        np.testing.assert_allclose(mech.closure_bias(q, v), b_ref, rtol=0, atol=1e-13)
        head = np.array([1.0, -2.0])
        np.testing.assert_array_equal(mech.closure_bias(q, v, head), np.concatenate([head, mech.closure_bias(q, v)]))
        assert np.abs(e).max() > 1e-3 and np.abs(b_ref).max() > 1e-3  # not vacuous
        if first is None:
            first = (q, e.copy(), J.copy(), e, J)
    # results are fresh arrays: later evaluations do not overwrite them
    q, e_copy, J_copy, e, J = first
    np.testing.assert_array_equal(e, e_copy)
    np.testing.assert_array_equal(J, J_copy)


def test_the_point_rows_are_the_derivative_of_the_residual(mech):
    # (a frame closure's rows are the derivative of its log6 residual only where it vanishes)
    q = _configuration(mech, np.random.default_rng(5))
    _, J = mech.closure_residual(q)
    h = 1e-7
    for i in range(mech.split.nv):
        dv = np.zeros(mech.split.nv)
        dv[i] = h
        ep, _ = mech.closure_residual(pin.integrate(mech.physics.model, q, dv))
        em, _ = mech.closure_residual(pin.integrate(mech.physics.model, q, -dv))
        np.testing.assert_allclose((ep - em)[6:] / (2 * h), J[6:, i], rtol=0, atol=5e-6)
    assert np.abs(J[6:]).max() > 0.1
