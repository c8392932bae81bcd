"""Assembly keeps to the reference's branch by continuity, even where det [S; -J] changes sign on the way.

Fixture: a planar parallelogram four-bar (crank = rocker = a, coupler = ground = d), cut at
the coupler-rocker pin. For a crank angle th2 it closes in two modes: the parallelogram,
rocker th4 = th2 with the coupler's joint at -th2 (coupler parallel to the ground), and the
crossed (anti-parallelogram) one. The two modes meet where every bar is in line (th2 = 0),
a singularity of the closure system K = [S; -J] that the parallelogram passes through
smoothly while det K changes sign. From a reference at th2 = 0.5 rad a long jump to
th2 = -0.45 rad must stay a parallelogram, as a continuation in small steps does; the sign
of det K alone would pick the crossed mode (or refuse the sample).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import closed_loop as cl

CRANK, GROUND = 0.1, 0.3  # m: crank = rocker, coupler = ground
TH_REF, TH_FAR = 0.5, -0.45  # rad


def _bar(mass: float, length: float) -> pin.Inertia:
    """Uniform bar along local x (kg, m)."""
    izz = mass * length**2 / 12.0
    return pin.Inertia(mass, np.array([length / 2.0, 0.0, 0.0]), np.diag([1e-6, izz, izz]))


def parallelogram() -> cl.ClosedLoopMechanism:
    """The parallelogram four-bar, crank actuated, reference in the parallelogram mode at TH_REF."""
    model = pin.Model()
    crank = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "crank")
    model.appendBodyToJoint(crank, _bar(1.0, CRANK), pin.SE3.Identity())
    coupler = model.addJoint(crank, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([CRANK, 0, 0])), "coupler")
    model.appendBodyToJoint(coupler, _bar(2.0, GROUND), pin.SE3.Identity())
    rocker = model.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([GROUND, 0, 0])), "rocker")
    model.appendBodyToJoint(rocker, _bar(1.0, CRANK), pin.SE3.Identity())
    for name, joint, x in (("coupler_tip", coupler, GROUND), ("rocker_tip", rocker, CRANK)):
        model.addFrame(pin.Frame(name, joint, pin.SE3(np.eye(3), np.array([x, 0, 0])), pin.FrameType.OP_FRAME))
    return cl.ClosedLoopMechanism(
        model,
        [cl.PointClosure("coupler_tip", "rocker_tip")],
        ["crank"],
        q_reference=np.array([TH_REF, -TH_REF, TH_REF]),
        gravity=np.array([0.0, -9.81, 0.0]),
    )


def _parallelogram_q(th2: np.ndarray) -> np.ndarray:
    """(crank, coupler, rocker) joint angles (rad) of the parallelogram mode."""
    th2 = np.asarray(th2, dtype=float)
    return np.stack([th2, -th2, th2], axis=-1)


def test_a_long_jump_stays_a_parallelogram_where_det_k_changes_sign():
    mech = parallelogram()
    # the crossed mode exists at TH_FAR, and det K differs in sign between the two ends of the parallelogram
    qi_ref, _, sign_ref = mech.reference_tangent()
    assert np.allclose(qi_ref, [TH_REF])
    far = cl.assembly.solve(mech, np.array([TH_FAR]), _parallelogram_q(TH_FAR))
    assert far.factor.sign == -sign_ref
    q = mech.assemble(np.array([[TH_FAR]]))[0]
    assert np.abs(q - _parallelogram_q(TH_FAR)).max() < 1e-10
    # the same as a continuation in 200 small steps (a trajectory), and the loop is closed
    path = np.linspace(TH_REF, TH_FAR, 201)[1:, None]
    assert np.abs(mech.assemble(path)[-1] - q).max() < 1e-10
    assert np.abs(mech.residuals(q[None]).position).max() < 1e-12


def test_sparse_samples_across_the_singularity_stay_parallelograms_in_any_order():
    mech = parallelogram()
    th2 = np.array([0.3, -0.45, 0.45, -0.2, 0.05, -0.6, 0.6])  # rad, none exactly in line
    want = _parallelogram_q(th2)
    for order in (np.arange(th2.size), np.arange(th2.size)[::-1], np.array([1, 5, 0, 3, 6, 2, 4])):
        q = np.empty_like(want)
        q[order] = mech.assemble(th2[order, None])
        assert np.abs(q - want).max() < 1e-10
