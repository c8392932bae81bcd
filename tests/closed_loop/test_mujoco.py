"""closed_loop.mujoco on general mechanisms: MuJoCo as the independent oracle of closed_loop.

Three small mechanisms written here cover every joint and closure the builder maps:
a planar four-bar closed by a 3D point (redundant row, revolute spring with a rest
angle), a free-flying body welded to a serial RZ-RY-prismatic(unaligned) chain
(free joint, frame closure, tilted gravity) and a body on a ball joint welded to a
RX-RY-RZ wrist at an offset (ball joint, 6 rows for 3 passive dofs). Each is
compared with Pinocchio's closed_loop engine: assembly, inverse dynamics, reduced
mass matrix, hard forward dynamics; then MuJoCo-internal identities (J against
efc_J, J-dot v against a finite difference, tree force against mj_inverse, our RK4
step against mj_step) and the refusals.
"""

from __future__ import annotations

import dataclasses

from types import SimpleNamespace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl
import closed_loop.mujoco as clm
from closed_loop.mujoco import dynamics as mjd
from closed_loop.mujoco import kinematics as mjk
from closed_loop.mujoco import simulate as mjs

_I = pin.SE3.Identity()


def _se3(rpy, xyz) -> pin.SE3:
    return pin.SE3(pin.utils.rpyToMatrix(*rpy), np.asarray(xyz, dtype=float))


def _inertia(m, com, diag, off=(0.0, 0.0, 0.0)) -> pin.Inertia:
    I = np.diag(diag).astype(float)
    I[[0, 0, 1], [1, 2, 2]] = off
    I[[1, 2, 2], [0, 0, 1]] = off
    return pin.Inertia(m, np.asarray(com, dtype=float), I)


def fourbar() -> cl.ClosedLoopMechanism:
    model = pin.Model()
    crank = model.addJoint(0, pin.JointModelRZ(), _I, "crank")
    model.appendBodyToJoint(crank, _inertia(2.0, (0.05, 0, 0), (1e-4, 2e-3, 2e-3)), _I)
    coupler = model.addJoint(crank, pin.JointModelRZ(), _se3((0, 0, 0), (0.1, 0, 0)), "coupler")
    model.appendBodyToJoint(coupler, _inertia(1.2, (0.17, 0.01, 0), (2e-3, 1e-2, 1.1e-2), (1e-4, 0, 0)), _I)
    rocker = model.addJoint(0, pin.JointModelRZ(), _se3((0, 0, 0), (0.4, 0, 0)), "rocker")
    model.appendBodyToJoint(rocker, _inertia(1.0, (0.15, 0, 0), (1e-4, 7e-3, 7e-3)), _I)
    model.addFrame(pin.Frame("coupler_tip", coupler, _se3((0, 0, 0), (0.35, 0, 0)), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("rocker_tip", rocker, _se3((0, 0, 0.4), (0.30, 0, 0)), pin.FrameType.OP_FRAME))
    mech = cl.ClosedLoopMechanism(model, [cl.PointClosure("coupler_tip", "rocker_tip")], ["crank"],
                                  [cl.JointSpring("rocker", 3.0, 1.2)], gravity=[0.0, -9.81, 0.0])
    mech.q_reference = mech.assemble(np.array([0.3]))
    return mech


def welded() -> cl.ClosedLoopMechanism:
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), _I, "j1")
    model.appendBodyToJoint(j1, _inertia(2.0, (0.1, 0, 0), (0.01, 0.02, 0.02), (1e-3, 0, 2e-3)), _I)
    j2 = model.addJoint(j1, pin.JointModelRY(), _se3((0.1, 0, 0), (0.2, 0.0, 0.1)), "j2")
    model.appendBodyToJoint(j2, _inertia(1.5, (0.0, 0.05, 0), (0.02, 0.01, 0.02)), _I)
    j3 = model.addJoint(j2, pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8])), _se3((0, 0, 0), (0, 0.3, 0)),
                        "j3")
    model.appendBodyToJoint(j3, _inertia(0.8, (0, 0, 0), (0.005, 0.005, 0.002)), _I)
    model.addFrame(pin.Frame("tip", j3, _se3((0.2, -0.4, 0.9), (0.05, 0.12, -0.03)), pin.FrameType.OP_FRAME))
    body = model.addJoint(0, pin.JointModelFreeFlyer(), _se3((0.3, 0.2, -0.1), (0.1, -0.2, 0.3)), "body")
    model.appendBodyToJoint(body, _inertia(1.7, (0.03, -0.01, 0.02), (0.02, 0.015, 0.01), (1e-3, 0, 2e-3)), _I)
    model.addFrame(pin.Frame("anchor", body, _se3((-0.7, 0.1, 0.3), (-0.02, 0.04, 0.08)), pin.FrameType.OP_FRAME))
    return cl.ClosedLoopMechanism(model, [cl.FrameClosure("tip", "anchor")], ["j1", "j2", "j3"],
                                  gravity=[0.3, 0.0, -9.81])


def wrist() -> cl.ClosedLoopMechanism:
    model = pin.Model()
    parent = 0
    for i, joint in enumerate((pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ())):
        parent = model.addJoint(parent, joint, _I if i else _se3((0, 0, 0), (0, 0, 0.5)), f"w{i}")
        model.appendBodyToJoint(parent, _inertia(0.5, (0.01 * i, 0.02, 0), (2e-3, 2.5e-3, 3e-3)), _I)
    model.addFrame(pin.Frame("hand", parent, _se3((0.1, 0.2, 0.3), (0.2, 0.0, 0.05)), pin.FrameType.OP_FRAME))
    ball = model.addJoint(0, pin.JointModelSpherical(), _se3((0, 0, 0), (0, 0, 0.5)), "ball")
    model.appendBodyToJoint(ball, _inertia(1.1, (0.1, 0.0, 0.02), (4e-3, 5e-3, 6e-3), (2e-4, 1e-4, 0)), _I)
    model.addFrame(pin.Frame("grip", ball, _se3((0.1, 0.2, 0.3), (0.2, 0.0, 0.05)), pin.FrameType.OP_FRAME))
    return cl.ClosedLoopMechanism(model, [cl.FrameClosure("hand", "grip")], ["w0", "w1", "w2"],
                                  gravity=[0.0, 0.0, -9.81])


MECHANISMS = {"fourbar": (fourbar, 0.3, 0.4), "welded": (welded, 0.0, 0.6), "wrist": (wrist, 0.0, 0.5)}


@pytest.fixture(scope="module", params=sorted(MECHANISMS))
def case(request):
    make, centre, spread = MECHANISMS[request.param]
    mech = make()
    rng = np.random.default_rng(5)
    n = 12
    qa = centre + rng.uniform(-spread, spread, (n, mech.split.na))
    motion = qa, rng.uniform(-2, 2, (n, mech.split.na)), rng.uniform(-5, 5, (n, mech.split.na))
    return mech, clm.build(mech), motion


def _same_configuration(mech, q1, q2):
    return max(np.abs(pin.difference(mech.physics.model, a, b)).max() for a, b in zip(q1, q2))


def test_assembly_matches_pinocchio_and_closes(case):
    mech, mm, (qa, _, _) = case
    qpos = mjk.assemble(mm, qa)  # MuJoCo's qpos
    assert np.abs(qpos[:, mm.split.act_qpos] - qa).max() == 0.0
    np.testing.assert_array_equal(mm.assemble(qa), mm.compiled.map.q_from_mujoco(qpos))  # the method answers Pinocchio's q
    assert _same_configuration(mech, mm.assemble(qa), mech.assemble(qa)) < 1e-12
    assert max(np.abs(mm.closure_terms(q)[0]).max() for q in qpos) <= mm.numerics.tolerance


def test_assembly_does_not_depend_on_batch_order(case):
    _, mm, (qa, _, _) = case
    assert np.array_equal(mm.assemble(qa)[::-1], mm.assemble(qa[::-1]))


def test_the_structure_is_the_mechanisms():
    for make, redundant in ((fourbar, True), (wrist, True), (welded, False)):
        mech = make()
        mm = clm.build(mech)  # a 3D point on a planar loop (3 rows, rank 2); a weld on a ball (6, 3); a weld (6, 6)
        assert (mm.split.rank, mm.numerics.redundant, mm.numerics.rcond_min) == (mech.split.rank, redundant, mech.numerics.rcond_min)
        assert mm.split.dep_dof.size == mech.split.rank and mm.numerics.redundant_tolerance == mech.numerics.redundant_tolerance


def test_the_reference_follows_the_mechanisms_reference():
    mech = fourbar()
    mm = clm.build(mech)
    qa = np.array([[0.25], [0.35]])
    first = mjk.assemble(mm, qa)
    other = mech.assemble(np.array([0.3]), np.array([0.3, -1.3, -2.0]))  # the other assembly branch at qa = 0.3
    mech.q_reference = other
    np.testing.assert_array_equal(mm.qpos_reference, mm.compiled.map.q_to_mujoco(mech.q_reference))
    assert np.abs(mm.reference()[0] - mm.compiled.map.q_to_mujoco(other)).max() < 1e-12
    second = mjk.assemble(mm, qa)
    assert np.abs(second[:, 1] - first[:, 1]).min() > 1.0  # the coupler on the other branch
    assert _same_configuration(mech, mm.compiled.map.q_from_mujoco(second), mech.assemble(qa)) < 1e-12


def test_inverse_dynamics_matches_pinocchio(case):
    mech, mm, motion = case
    tau, _ = mm.inverse_dynamics(*motion)
    ref, _ = mech.inverse_dynamics(*motion, method="kkt")
    assert np.abs(tau - ref).max() < 1e-10 * max(1.0, np.abs(ref).max())
    assert np.abs(ref).max() > 0.1  # the forces are not trivially zero


def test_reduced_mass_matrix_and_hard_forward_dynamics_match_pinocchio(case):
    mech, mm, (qa, dqa, ddqa) = case
    M = mm.mass_matrix(qa)
    assert np.abs(M - mech.mass_matrix(qa)).max() < 1e-12 * np.abs(M).max()
    np.testing.assert_array_equal(M, mm.mass_matrix_independent(qa))
    tau, _ = mech.inverse_dynamics(qa, dqa, ddqa)
    a, _ = mm.forward_dynamics(qa, dqa, tau)  # Pinocchio's accelerations
    assert np.abs(a[:, mech.split.act_v] - ddqa).max() < 1e-9
    qpos, qvel, qacc = mjk.complete(mm, qa, dqa, ddqa)
    a2, _ = mjd.forward_dynamics_tree(mm, qpos, qvel, tau)  # MuJoCo's coordinates
    assert np.abs(a2 - qacc).max() < 1e-9
    q, v, a_pin = mm.complete(qa, dqa, ddqa)  # the same state in Pinocchio's coordinates
    a3, _ = mm.forward_dynamics_tree(q, v, tau)
    assert np.abs(a3 - a_pin).max() < 1e-9


def test_completion_is_tangent_and_maps_to_pinocchio(case):
    mech, mm, (qa, dqa, ddqa) = case
    qpos, qvel, qacc = mjk.complete(mm, qa, dqa, ddqa)
    q, v, a = mech.complete(qa, dqa, ddqa)
    q_mm, v_mm, a_mm = mm.complete(qa, dqa, ddqa)  # the method answers Pinocchio's (q, v, a)
    np.testing.assert_array_equal(q_mm, mm.compiled.map.q_from_mujoco(qpos))
    np.testing.assert_array_equal(v_mm, mm.compiled.map.v_from_mujoco(q_mm, qvel))
    np.testing.assert_array_equal(a_mm, mm.compiled.map.a_from_mujoco(q_mm, v_mm, qacc))
    cmap = mm.compiled.map
    assert np.abs(cmap.v_from_mujoco(q, qvel) - v).max() < 1e-11
    assert np.abs(cmap.a_from_mujoco(q, v, qacc) - a).max() < 1e-9
    assert np.abs(cmap.v_to_mujoco(q, v) - qvel).max() < 1e-11
    assert np.abs(cmap.a_to_mujoco(q, v, a) - qacc).max() < 1e-9
    for k in range(len(qa)):
        _, J, Jdv = mm.closure_terms(qpos[k], qvel[k])
        assert np.abs(J @ qvel[k]).max() < 1e-12
        assert np.abs(J @ qacc[k] + Jdv).max() < 1e-10


def test_coordinate_maps_round_trip_and_carry_the_mass_matrix(case):
    mech, mm, (qa, _, _) = case
    q = mech.assemble(qa)
    cmap = mm.compiled.map
    assert _same_configuration(mech, cmap.q_from_mujoco(cmap.q_to_mujoco(q)), q) < 1e-14
    d = mm.compiled.data
    for k in range(3):
        d.qpos[:] = cmap.q_to_mujoco(q[k])
        mujoco.mj_fwdPosition(mm.compiled.model, d)
        T = cmap.velocity_matrix(q[k])
        M_pin = pin.crba(mech.physics.model, mech.physics.data, q[k])
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        assert np.abs(T.T @ mjd.full_mass_matrix(mm) @ T - M_pin).max() < 1e-13


def test_jacobian_is_mujocos_equality_jacobian_and_jdot_v_is_the_derivative(case):
    _, mm, (qa, dqa, _) = case
    qpos, qvel, _ = mjk.complete(mm, qa[:3], dqa[:3], None)
    for q, v in zip(qpos, qvel):
        _, J, Jdv = mm.closure_terms(q, v)
        d = mm.compiled.data
        eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        efc = d.efc_J.reshape(d.nefc, mm.split.nv)[eq]
        assert np.abs(efc[:3] + J[:3]).max() < 1e-14  # connect / weld translation: MuJoCo's rows are p_a - p_b
        h = 1e-6  # d/dt (J v) along the motion with v frozen: central difference
        Js = []
        for s in (-h, h):
            qs = q.copy()
            mujoco.mj_integratePos(mm.compiled.model, qs, v, s)
            Js.append(mm.closure_terms(qs)[1] @ v)
        assert np.abs((Js[1] - Js[0]) / (2 * h) - Jdv).max() < 1e-7 * max(1.0, np.abs(Jdv).max())


def test_tree_force_equals_mj_inverse_without_equalities(case):
    _, mm, motion = case
    qpos, qvel, qacc = mjk.complete(mm, *(x[:2] for x in motion))
    m = mm.compiled.model
    d = mujoco.MjData(m)
    flags = m.opt.disableflags
    try:
        m.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_EQUALITY
        for k in range(2):
            mm.compiled.data.qpos[:], mm.compiled.data.qvel[:] = qpos[k], qvel[k]
            mujoco.mj_fwdPosition(m, mm.compiled.data)
            mujoco.mj_fwdVelocity(m, mm.compiled.data)
            d.qpos[:], d.qvel[:], d.qacc[:] = qpos[k], qvel[k], qacc[k]
            mujoco.mj_inverse(m, d)
            assert np.abs(mjd.tree_force(mm, qacc[k]) - d.qfrc_inverse).max() < 1e-12 * max(1, np.abs(d.qfrc_inverse).max())
    finally:
        m.opt.disableflags = flags


@pytest.mark.parametrize("h", [1e-3, 1e-4])
def test_rk4_step_with_constant_forces_is_mj_step(case, h):
    """Exactly mj_step on hinges and slides; with a free or ball joint the two differ by O(h^3)."""
    mech, mm, (qa, dqa, _) = case
    qpos, qvel, _ = mjk.complete(mm, qa[0], dqa[0], None)
    m, ctrl = mm.compiled.model, np.full(mm.split.na, 0.7)
    m.opt.timestep = h
    q1, v1, _ = mjs.rk4_step(mm, qpos, qvel, h, np.broadcast_to(ctrl, (4, mm.split.na)))
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
    mujoco.mj_step(m, d)
    rotational = any(j.shortname() in ("JointModelFreeFlyer", "JointModelSpherical") for j in mech.physics.model.joints)
    tol = 1e-15 if not rotational else 1e3 * h**3
    assert np.abs(d.qpos - q1).max() <= tol and np.abs(d.qvel - v1).max() <= tol


def test_replay_of_pinocchio_forces_stays_on_the_motion_when_hardened():
    mech = fourbar()
    mm = clm.build(mech)
    t = np.linspace(0.0, 0.2, 201)
    qa, dqa, ddqa = (0.3 + 2.0 * t**2)[:, None], (4.0 * t)[:, None], np.full((t.size, 1), 4.0)
    tau, _ = mech.inverse_dynamics(qa, dqa, ddqa)
    qpos0, qvel0, _ = mjk.complete(mm, qa[0], dqa[0], None)
    soft, hard = mjs.hardness_study(mm, t, tau, qpos0, qvel0, qa, 1e-4, [clm.DEFAULT, clm.HARDENED])
    assert hard["max_error"] < 1e-7 < soft["max_error"]
    assert mm.numerics.settings == clm.DEFAULT  # restored
    assert mm.compiled.model.eq_solref[0, 0] == pytest.approx(0.02)


def test_settings_are_applied_and_checked():
    mm = clm.build(fourbar(), clm.HARDENED)
    assert tuple(mm.compiled.model.eq_solref[0]) == (2e-4, 1.0) and mm.compiled.model.eq_solimp[0, 1] == 0.9999
    with pytest.raises(clm.MujocoError, match="dmin, dmax"):
        clm.ConstraintSettings(dmax=1.0)
    with pytest.raises(clm.MujocoError, match="timeconst"):
        clm.ConstraintSettings(timeconst=-1.0)


def test_the_mujoco_mechanism_is_read_through_three_frozen_records():
    mech = fourbar()
    mm = clm.build(mech, tolerance=1e-13)
    s, n, c = mm.split, mm.numerics, mm.compiled
    # a planar loop closed by a 3D connect: 3 rows of rank 2, the crank independent, the two other hinges dependent
    assert (s.nq, s.nv, s.na, s.nc, s.ni, s.ni_q, s.rank, s.carried) == (3, 3, 1, 3, 1, 1, 2, 0)
    assert s.act_dof.tolist() == s.ind_dof.tolist() == [c.map.dof[0]] and s.euclidean
    assert sorted(s.dep_dof.tolist() + s.ind_dof.tolist()) == [0, 1, 2] and c.model.nv == s.nv
    assert (n.redundant, n.over_constrained, n.tolerance, n.rcond_min) == (True, False, 1e-13, mech.numerics.rcond_min)
    assert c.welds == (False,) and c.twin is None and c.placeholders == ()
    # one way to read each thing: no alias of a record's field on the mechanism
    assert not any(hasattr(mm, name) for name in ("nv", "ni", "rank", "model", "data", "map", "tolerance", "settings"))
    for record, field in ((s, "ni"), (n, "tolerance"), (c, "model")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(record, field, None)
    for index in (s.act_qpos, s.act_dof, s.ind_dof, s.ind_qpos, s.dep_dof):
        with pytest.raises(ValueError, match="read-only"):
            index[0] = 1
    # new settings are a new numerics record (frozen), written into MuJoCo's model
    mm.set_settings(clm.HARDENED)
    assert mm.numerics is not n and mm.numerics.settings == clm.HARDENED and n.settings == clm.DEFAULT
    assert mm.numerics.tolerance == n.tolerance and c.model.eq_solref[0, 0] == 2e-4


def test_builder_copies_springs_gravity_and_motors():
    mm = clm.build(fourbar())
    m = mm.compiled.model
    rocker = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rocker")
    assert m.jnt_stiffness[rocker] == 3.0 and m.qpos_spring[m.jnt_qposadr[rocker]] == 1.2
    assert np.array_equal(m.opt.gravity, [0.0, -9.81, 0.0]) and m.nu == 1 and m.neq == 1
    assert list(mm.compiled.placeholders) == []


def test_massless_body_gets_a_placeholder():
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), _I, "j1")
    j2 = model.addJoint(j1, pin.JointModelRY(), _I, "j2")  # massless: MuJoCo refuses mass 0
    model.appendBodyToJoint(j2, _inertia(1.0, (0.1, 0, 0), (1e-3, 1e-3, 1e-3)), _I)
    mm = clm.build(cl.ClosedLoopMechanism(model, [], ["j1", "j2"]))
    assert list(mm.compiled.placeholders) == ["j1"]
    assert mm.compiled.model.body_mass[1] == clm.builder.PLACEHOLDER_MASS


@pytest.mark.parametrize("mask, ok", [((True,) * 3 + (False,) * 3, True), ((True,) * 4 + (False,) * 2, False)])
def test_masked_closures_are_mapped_or_refused(mask, ok):
    closure = cl.MaskedClosure("tip", "anchor", mask)
    if ok:
        assert clm.builder._equality_kind(closure) == mujoco.mjtEq.mjEQ_CONNECT
    else:
        with pytest.raises(clm.MujocoError, match="mask"):
            clm.builder._equality_kind(closure)


def test_unsupported_joints_are_refused():
    model = pin.Model()
    model.addJoint(0, pin.JointModelRUBZ(), _I, "spin")  # unbounded revolute: nq = 2, nv = 1
    model.appendBodyToJoint(1, _inertia(1.0, (0, 0, 0), (1, 1, 1)), _I)
    with pytest.raises(clm.MujocoError, match="JointModelRUBZ has no MuJoCo counterpart"):
        clm.build(_bare(model))


def _bare(model: pin.Model) -> SimpleNamespace:
    """What the builder reads of a mechanism, for a tree closed_loop itself would refuse (no closures,
    nothing actuated)."""
    return SimpleNamespace(physics=SimpleNamespace(model=model, springs=cl.springs.SpringSet(model, ()),
                                                   damping=np.zeros(model.nv)), closures=(), actuated_joints=())


def test_free_flyer_below_a_joint_is_refused():
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), _I, "j1")
    model.appendBodyToJoint(j1, _inertia(1.0, (0, 0, 0), (1, 1, 1)), _I)
    ff = model.addJoint(j1, pin.JointModelFreeFlyer(), _I, "ff")
    model.appendBodyToJoint(ff, _inertia(1.0, (0, 0, 0), (1, 1, 1)), _I)
    with pytest.raises(clm.MujocoError, match="free joint only on a child of the world"):
        clm.build(_bare(model))


def test_mechanism_damping_becomes_joint_damping_in_the_passive_force():
    mech = fourbar()
    mech.set_damping(np.array([0.1, 0.2, 0.3]))  # N m s/rad per velocity, as a damping-aware closed_loop may carry
    mm = clm.build(mech)
    np.testing.assert_array_equal(mm.compiled.model.dof_damping, [0.1, 0.2, 0.3])
    qpos, qvel, _ = mjk.complete(mm, np.array([0.4]), np.array([1.5]), None)
    d = mm.compiled.data
    spring = np.zeros(3)
    rocker = mujoco.mj_name2id(mm.compiled.model, mujoco.mjtObj.mjOBJ_JOINT, "rocker")
    spring[mm.compiled.model.jnt_dofadr[rocker]] = -3.0 * (qpos[mm.compiled.model.jnt_qposadr[rocker]] - 1.2)
    np.testing.assert_allclose(d.qfrc_passive, spring - mech.physics.damping * qvel, rtol=0, atol=1e-14)
    with pytest.raises(cl.MechanismError, match="damping must be 3 finite numbers"):
        mech.set_damping(np.array([0.1, 0.2]))  # closed_loop refuses a wrong shape before MuJoCo sees it


# ------------------------------------------------------------------ far samples stay on the reference's branch
def test_a_far_sample_assembles_on_the_reference_branch():
    # the leg's rod ends on a three-hinge ball: one Gauss-Newton run from the reference's prediction 1.5 rad
    # away used to land on joint angles many turns away (57 rad); the continuation from the reference
    # (steps of at most CONTINUATION_STEP) follows the branch, as Pinocchio's small warm-started steps do
    from pathlib import Path

    mech = cl.load_path(Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop" / "leg.xml")
    mm = clm.build(mech)
    ref = mech.q_reference[mech.split.ind_q]
    for shift in (1.5, -1.5):
        branch = mech.q_reference.copy()
        for t in np.linspace(0.0, 1.0, 31)[1:]:  # Pinocchio in steps of 0.05 rad: the reference's branch
            branch = mech.assemble_independent((ref + t * shift)[None], branch)[0]
        q_mj = mm.assemble_independent(ref + shift)  # Pinocchio's coordinates
        np.testing.assert_allclose(q_mj, branch, rtol=0, atol=1e-9)


def test_a_guess_is_a_pinocchio_configuration(case):
    # every method of MujocoMechanism takes and answers Pinocchio's coordinates, a guess included
    mech, mm, (qa, _, _) = case
    q = mm.assemble(qa)
    np.testing.assert_array_equal(mm.assemble(qa, guess=q), mm.compiled.map.q_from_mujoco(mjk.assemble(mm, qa, mm.compiled.map.q_to_mujoco(q))))
    with pytest.raises(clm.MujocoError, match="guess must be finite Pinocchio configurations"):
        mm.assemble(qa, guess=np.zeros(mm.split.nq + 1))
