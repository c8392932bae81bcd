"""What the operation modules read of a mechanism: three frozen records and five methods (closed_loop.records)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from test_fourbar import fourbar

from closed_loop import assembly, dynamics, residuals, tangent
from closed_loop.records import Mechanism

MEMBERS = ("physics", "split", "numerics", "q_reference", "independent_positions", "set_independent",
           "reference_tangent", "reference")


def test_the_protocol_is_a_handful_of_names():
    declared = set(Mechanism.__annotations__) | {n for n in vars(Mechanism) if not n.startswith("_")}
    assert declared == set(MEMBERS)


def test_the_operations_need_nothing_but_the_protocol():
    mech = fourbar()
    only = SimpleNamespace(**{name: getattr(mech, name) for name in MEMBERS})
    qa = np.linspace(0.3, 0.9, 5)[:, None]  # crank angles, rad
    dqa, ddqa = np.full((5, 1), 1.5), np.full((5, 1), -0.7)  # rad/s, rad/s^2
    q = assembly.assemble(only, qa)
    np.testing.assert_array_equal(q, mech.assemble(qa))
    np.testing.assert_array_equal(tangent.tangent_basis(only, q), mech.tangent_basis(q))
    tau, lam = dynamics.inverse_dynamics_independent(only, qa, dqa, ddqa)
    tau_m, lam_m = mech.inverse_dynamics(qa, dqa, ddqa)
    np.testing.assert_array_equal(tau, tau_m)
    np.testing.assert_array_equal(lam, lam_m)
    assert residuals.residuals(only, q).max_abs() <= mech.numerics.tolerance


def test_the_split_is_decided_once_and_frozen():
    mech = fourbar()
    s = mech.split
    # a planar loop closed by a 3D point closure: 3 rows of rank 2, the crank independent, the rest dependent
    assert (s.nq, s.nv, s.na, s.nc, s.rank, s.ni) == (3, 3, 1, 3, 2, 1)
    assert s.act_v.tolist() == s.ind_v.tolist() == s.ind_q.tolist() == [0] and s.dep_v.tolist() == [1, 2]
    assert s.kept_rows.size == 2 and s.euclidean_independent and s.rigid_constraints is None
    # one way to read a mechanism: the records, no alias of their fields on the mechanism
    assert not any(hasattr(mech, name) for name in ("ni", "rank", "tolerance", "model", "nv", "ind_v", "stack"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.ni = 2
    with pytest.raises(ValueError, match="read-only"):
        s.ind_v[0] = 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        mech.numerics.tolerance = 1.0


def test_new_damping_is_a_new_physics_record_that_the_operations_read():
    mech = fourbar()
    before = mech.physics
    qa, dqa, ddqa = np.array([[0.5]]), np.array([[2.0]]), np.array([[0.0]])  # rad, rad/s, rad/s^2
    tau0 = mech.inverse_dynamics(qa, dqa, ddqa)[0]
    d = np.array([0.1, 0.2, 0.3])  # N m s/rad per joint
    mech.set_damping(d)
    assert mech.physics is not before and not before.damped and mech.physics.damped
    assert mech.physics.model is before.model and before.damping.tolist() == [0.0, 0.0, 0.0]
    q, v, _ = mech.complete(qa, dqa, None)
    G = mech.tangent_basis(q)[0]
    # the damping force -d v on the tree, carried to the crank by virtual work: tau_a grows by G^T (d v)
    np.testing.assert_allclose(mech.inverse_dynamics(qa, dqa, ddqa)[0] - tau0, [G.T @ (d * v[0])], rtol=1e-12)
