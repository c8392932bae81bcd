"""The MuJoCo model the builder writes (closed_loop.mujoco) keeps the loaded semantics: armature, q = qpos,
and massless bodies whose placeholder masses change no result (removed exactly by the doubled twin)."""

from __future__ import annotations

import dataclasses

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import independent_samples

import closed_loop as cl
import closed_loop.mujoco as clm

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "mjcf"
_I = pin.SE3.Identity()


def gimbal() -> cl.ClosedLoopMechanism:
    """Three orthogonal revolutes through one point; only the last carries a (small) body: two massless bodies."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), _I, "j1")
    j2 = model.addJoint(j1, pin.JointModelRY(), _I, "j2")
    j3 = model.addJoint(j2, pin.JointModelRX(), pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.0])), "j3")
    model.appendBodyToJoint(j3, pin.Inertia(0.01, np.array([0.05, 0.0, 0.0]), np.diag([1e-6, 1e-6, 1e-6])), _I)
    return cl.ClosedLoopMechanism(model, [], ["j1", "j2", "j3"])


def test_placeholder_masses_change_no_result():
    mech = gimbal()
    mm = clm.build(mech)
    assert list(mm.compiled.placeholders) == ["j1", "j2"] and mm.compiled.twin is not None
    rng = np.random.default_rng(0)
    qi, dqi, ddqi = rng.normal(size=(4, 3)), rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    tau = mech.inverse_dynamics_independent(qi, dqi, ddqi)[0]
    assert np.abs(mm.inverse_dynamics_independent(qi, dqi, ddqi)[0] - tau).max() <= 1e-14 * np.abs(tau).max()
    a = mech.forward_dynamics_independent(qi, dqi, tau)[0]
    assert np.abs(mm.forward_dynamics_independent(qi, dqi, tau)[0] - a).max() <= 1e-12 * np.abs(a).max()
    M = mech.mass_matrix_independent(qi)
    assert np.abs(mm.mass_matrix_independent(qi) - M).max() <= 1e-14 * np.abs(M).max()
    mm.compiled = dataclasses.replace(mm.compiled, twin=None, twin_data=None)  # the placeholders left in: the error the twin removes is larger than the bound above
    assert np.abs(mm.inverse_dynamics_independent(qi, dqi, ddqi)[0] - tau).max() > 1e-13 * np.abs(tau).max()


@pytest.mark.parametrize("name", ["armature", "ref", "defaults", "ball_rod", "pinned_free"])
def test_the_mujoco_engine_of_a_loaded_mjcf_agrees(name):
    mech = cl.load_mjcf(FIXTURES / f"{name}.xml")
    mm = clm.build(mech)
    np.testing.assert_array_equal(mm.compiled.model.dof_armature, mech.physics.model.armature)
    qi, dqi, ddqi = independent_samples(mech, 3, seed=7)
    tau = mech.inverse_dynamics_independent(qi, dqi, ddqi)[0]
    np.testing.assert_allclose(mm.inverse_dynamics_independent(qi, dqi, ddqi)[0], tau, rtol=1e-10, atol=1e-12)
    tau_a = np.full((len(qi), mech.split.na), 0.3)
    a = mech.forward_dynamics_independent(qi, dqi, tau_a)[0][:, mech.split.ind_v]
    np.testing.assert_allclose(mm.forward_dynamics_independent(qi, dqi, tau_a)[0][:, mech.split.ind_v], a, rtol=1e-9, atol=1e-11)


def test_the_builder_writes_ref_back():
    mech = cl.load_mjcf(FIXTURES / "ref.xml")  # hinge refs 30 and -20 degrees, slide ref 0.05 m, keyframe reference
    mm = clm.build(mech)
    np.testing.assert_allclose(mm.compiled.model.qpos0, mech.q_reference, rtol=0, atol=1e-15)  # qpos0 is the reference
    pinned = cl.load_mjcf(FIXTURES / "pinned_free.xml")
    mm = clm.build(pinned)
    np.testing.assert_allclose(mm.compiled.map.q_from_mujoco(mm.compiled.model.qpos0), pinned.q_reference, rtol=0, atol=1e-15)
