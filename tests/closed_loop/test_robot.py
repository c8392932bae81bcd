"""closed_loop on a tree with no closures (UR5 of example-robot-data): everything is plain Pinocchio."""

from __future__ import annotations

import importlib.metadata
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl

UR5 = "robots/ur_description/urdf/ur5_robot.urdf"


def ur5_model() -> pin.Model:
    """The UR5 tree (example-robot-data >= 6 ships the URDF under its cmeel prefix, no Python loader)."""
    try:
        import example_robot_data  # type: ignore[import-not-found]
    except ImportError:
        pass
    else:  # pragma: no cover - older releases
        return example_robot_data.load("ur5").model
    dist = importlib.metadata.distribution("example-robot-data")
    path = Path(dist.locate_file(f"cmeel.prefix/share/example-robot-data/{UR5}"))
    if not path.is_file():
        if os.environ.get("CI") == "true":  # CI must run this test, not skip it
            pytest.fail(f"example-robot-data has no {UR5} at {path}")
        pytest.skip(f"example-robot-data has no {UR5}")
    return pin.buildModelFromUrdf(str(path))


@pytest.fixture(scope="module")
def robot():
    model = ur5_model()
    joints = [model.names[j] for j in range(1, model.njoints)]
    mech = cl.ClosedLoopMechanism(model, [], joints, gravity=[0.5, -1.0, -9.81])
    reference = pin.Model(model)
    reference.gravity = pin.Motion(np.array([0.5, -1.0, -9.81]), np.zeros(3))
    rng = np.random.default_rng(3)
    n = 20
    q = rng.uniform(-np.pi, np.pi, (n, model.nq))
    return mech, reference, q, rng.uniform(-2, 2, (n, model.nv)), rng.uniform(-5, 5, (n, model.nv))


def test_inverse_dynamics_is_rnea(robot):
    mech, ref, q, v, a = robot
    data = ref.createData()
    want = np.array([pin.rnea(ref, data, *x) for x in zip(q, v, a)])
    for method in ("kkt", "tangent"):
        tau, lam = mech.inverse_dynamics(q, v, a, method=method)
        assert lam.shape == (len(q), 0)
        np.testing.assert_allclose(tau, want, rtol=0, atol=1e-10)
    assert np.abs(want).max() > 10.0


def test_assembly_and_completion_are_the_identity(robot):
    mech, _, q, v, a = robot
    q2, v2, a2 = mech.complete(q, v, a)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_allclose(v2, v, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a2, a, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(mech.tangent_basis(q[0]), np.eye(mech.split.nv))


def test_forward_dynamics_is_aba_and_mass_matrix_is_crba(robot):
    mech, ref, q, v, a = robot
    data = ref.createData()
    tau = np.array([pin.rnea(ref, data, *x) for x in zip(q, v, a)])
    a_fd, _ = mech.forward_dynamics_tree(q, v, tau)
    np.testing.assert_allclose(a_fd, a, rtol=0, atol=1e-9)
    a_act, lam = mech.forward_dynamics(q, v, tau)  # every joint actuated: the same
    np.testing.assert_array_equal(a_act, a_fd)
    assert lam.shape == (len(q), 0)
    M = mech.mass_matrix(q)
    for k in range(len(q)):
        Mk = pin.crba(ref, data, q[k])
        np.testing.assert_allclose(M[k], np.triu(Mk) + np.triu(Mk, 1).T, rtol=0, atol=1e-12)


def test_a_joint_spring_adds_its_force():
    model = ur5_model()
    joints = [model.names[j] for j in range(1, model.njoints)]
    spring = cl.JointSpring(joints[1], 50.0, 0.3)
    plain = cl.ClosedLoopMechanism(model, [], joints)
    sprung = cl.ClosedLoopMechanism(model, [], joints, [spring])
    q = np.linspace(-1.0, 1.0, model.nq)
    v = np.zeros(model.nv)
    diff = sprung.inverse_dynamics(q, v, v)[0] - plain.inverse_dynamics(q, v, v)[0]
    want = np.zeros(model.nv)
    want[model.joints[model.getJointId(joints[1])].idx_v] = 50.0 * (q[1] - 0.3)
    np.testing.assert_allclose(diff, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sprung.spring_forces(q), -want, rtol=0, atol=1e-15)
