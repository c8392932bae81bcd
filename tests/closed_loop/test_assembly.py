"""closed_loop assembly details: singular closures, guesses, the tangent basis against finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl


def slider_pin(spin_offset: float) -> cl.ClosedLoopMechanism:
    """Actuated x slider, passive y slider, passive spin about z; the spin's frame must reach a fixed target."""
    model = pin.Model()
    s = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "s")
    model.appendBodyToJoint(s, pin.Inertia(1.0, np.zeros(3), np.eye(3) * 0.01), pin.SE3.Identity())
    p = model.addJoint(s, pin.JointModelPY(), pin.SE3.Identity(), "p")
    model.appendBodyToJoint(p, pin.Inertia(0.5, np.zeros(3), np.eye(3) * 0.01), pin.SE3.Identity())
    spin = model.addJoint(p, pin.JointModelRZ(), pin.SE3.Identity(), "spin")
    model.appendBodyToJoint(spin, pin.Inertia(0.2, np.zeros(3), np.eye(3) * 0.01), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", spin, pin.SE3(np.eye(3), np.array([spin_offset, 0, 0])), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("target", 0, pin.SE3(np.eye(3), np.array([0.3, 0.2, 0.0])), pin.FrameType.OP_FRAME))
    return cl.ClosedLoopMechanism(model, [cl.PointClosure("target", "tip")], ["s"])


def test_a_closure_that_fixes_the_actuator_is_refused_when_built():
    # the tip sits on the spin axis: the closure fixes s = 0.3 itself, and the spin is free
    with pytest.raises(cl.MechanismError, match="constrain the actuated joints themselves"):
        slider_pin(0.0)


def test_the_same_mechanism_with_an_offset_tip_assembles():
    mech = slider_pin(0.1)
    qa = np.array([[0.25], [0.3], [0.35]])
    q = mech.assemble(qa, np.array([0.0, 0.1, 0.2]))
    # tip = (s + 0.1 cos th, p + 0.1 sin th) = (0.3, 0.2)
    np.testing.assert_allclose(q[:, 0] + 0.1 * np.cos(q[:, 2]), 0.3, atol=1e-13)
    np.testing.assert_allclose(q[:, 1] + 0.1 * np.sin(q[:, 2]), 0.2, atol=1e-13)
    np.testing.assert_array_equal(q[:, 0], qa[:, 0])


def test_guesses_one_or_per_sample():
    mech = slider_pin(0.1)
    # two branches at s = 0.25: tip angle +60 deg (p = 0.113) or -60 deg (p = 0.287)
    qa = np.array([[0.25], [0.25]])
    q = mech.assemble(qa, np.array([[0.0, 0.2, 0.9], [0.0, 0.2, -0.9]]))  # one guess per sample
    np.testing.assert_allclose(q[:, 2], [np.pi / 3, -np.pi / 3], atol=1e-12)
    # one guess: the warm start carries its branch along the batch
    q = mech.assemble(np.array([[0.25], [0.3], [0.33]]), np.array([0.0, 0.2, -0.9]))
    assert np.all(np.sin(q[:, 2]) < 0)
    with pytest.raises(cl.ClosedLoopError, match="guess must have shape"):
        mech.assemble(qa, np.zeros((3, 3)))


def test_tangent_basis_is_the_derivative_of_the_assembly():
    mech = slider_pin(0.1)
    qa = np.array([0.32])
    q = mech.assemble(qa, np.array([0.0, 0.1, 0.3]))
    G = mech.tangent_basis(q)
    h = 1e-6
    qp = mech.assemble(qa + h, q)
    qm = mech.assemble(qa - h, q)
    fd = (pin.difference(mech.physics.model, qm, qp)) / (2 * h)
    np.testing.assert_allclose(G[:, 0], fd, rtol=0, atol=1e-8)
    assert np.abs(G[1:, 0]).max() > 0.1


def test_an_assembled_reference_starts_the_first_sample_along_its_tangent():
    mech = slider_pin(0.1)
    lower = mech.assemble(np.array([0.25]), np.array([0.0, 0.2, -0.9]))  # tip angle -60 deg
    qa = np.array([[0.3], [0.32]])
    assert np.all(np.sin(mech.assemble(qa)[:, 2]) > 0)  # from the neutral reference: the upper branch
    mech.q_reference = lower  # assembled: the first sample starts from it, moved by G (qa - 0.25)
    q = mech.assemble(qa)
    assert np.all(np.sin(q[:, 2]) < 0)
    np.testing.assert_allclose(q, mech.assemble(qa, lower), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(mech.assemble(qa), q)  # the start depends on the inputs only
    with pytest.raises(cl.MechanismError, match="q_reference"):
        mech.q_reference = np.zeros(2)


def test_a_reference_set_unassembled_is_assembled_at_its_own_independent_coordinates():
    mech = slider_pin(0.1)
    upper_sign = mech.reference_tangent()[2]
    open_q = np.array([0.25, 0.2, -0.9])  # tip at (0.312, 0.122), not at the target (0.3, 0.2)
    mech.q_reference = open_q
    q = mech.q_reference
    assert q[0] == 0.25 and np.sin(q[2]) < 0  # the slider kept, the loop closed on the lower branch
    np.testing.assert_allclose(q, mech.assemble(np.array([0.25]), np.array([0.0, 0.2, -0.9])), rtol=0, atol=1e-15)
    e = mech.closure_residual(q)[0]
    assert abs(e).max() <= mech.numerics.tolerance
    assert mech.residual_at_reference == abs(e).max()  # not the previous reference's
    qi_ref, G, sign = mech.reference_tangent()
    assert qi_ref[0] == 0.25 and sign == -upper_sign  # the branch check follows the new reference
    np.testing.assert_allclose(G, mech.tangent_basis(q), rtol=0, atol=1e-15)
    assert np.all(np.sin(mech.assemble(np.array([[0.28], [0.33]]))[:, 2]) < 0)


def test_a_reference_that_cannot_be_assembled_is_refused_and_the_old_one_kept():
    mech = slider_pin(0.1)
    before = mech.q_reference.copy()
    with pytest.raises(cl.MechanismError, match=r"^q_reference cannot be assembled .*out of reach[^\n]*$"):
        mech.q_reference = np.array([0.5, 0.0, 0.0])  # s = 0.5: the tip x is 0.4 .. 0.6, the target 0.3
    np.testing.assert_array_equal(mech.q_reference, before)


def test_complete_without_accelerations_gives_the_same_state():
    mech = slider_pin(0.1)
    qa, dqa = np.array([[0.25], [0.3]]), np.array([[0.4], [-0.2]])
    guess = np.array([0.0, 0.1, 0.3])
    q, v, a = mech.complete(qa, dqa, np.zeros_like(qa), guess)
    q2, v2, a2 = mech.complete(qa, dqa, None, guess)
    assert a2 is None and a.shape == (2, 3)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(v2, v)
    np.testing.assert_array_equal(v[:, 0], dqa[:, 0])
    assert np.abs(v[:, 1:]).max() > 0.01
