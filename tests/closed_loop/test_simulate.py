"""Forward simulation of closed-loop mechanisms (closed_loop.simulate): against an independent
hard-constraint integration, energy conservation, the time grid and the piecewise-linear forces."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import closed_loop as cl
from closed_loop import simulate as sim

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"


def _tracking_forces(mech, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forces (n, na) that drive the five-bar along a smooth motion about its reference (inverse dynamics),
    and that motion's start (positions, velocities)."""
    qr = mech.independent_positions(mech.q_reference)
    amp, w = np.array([0.2, -0.15]), np.array([2.0, 3.0])  # rad, rad/s
    q = qr + amp * np.sin(w * t[:, None])
    dq, ddq = amp * w * np.cos(w * t[:, None]), -amp * w * w * np.sin(w * t[:, None])
    return mech.inverse_dynamics_independent(q, dq, ddq)[0], q[0], dq[0]


def _constraint_dynamics_run(path: Path, q0, v0, forces: sim.PiecewiseLinear, knots: np.ndarray) -> np.ndarray:
    """The same motion by Pinocchio's constraintDynamics on the full tree (6D closure of the sidecar, index-1
    DAE integrated by scipy's DOP853 between consecutive knots), from the URDF and sidecar read here:
    full configurations (len(knots), nq) at the knots."""
    side = tomllib.loads(path.with_suffix(".loops.toml").read_text())
    model = pin.buildModelFromUrdf(str(path))
    model.gravity = pin.Motion(np.array(side["gravity_m_per_s2"]), np.zeros(3))
    data = model.createData()
    (closure,) = side["closures"]
    fa, fb = (model.frames[model.getFrameId(closure[k])] for k in ("frame_a", "frame_b"))
    rcm = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, model, fa.parentJoint, fa.placement,
                                   fb.parentJoint, fb.placement, pin.ReferenceFrame.LOCAL)
    models = pin.StdVec_RigidConstraintModel()
    models.append(rcm)
    datas = pin.StdVec_RigidConstraintData()
    datas.append(rcm.createData())
    pin.initConstraintDynamics(model, data, models, datas)
    settings = pin.ProximalSettings(1e-14, 1e-12, 1e-10, 100)  # mu > 0: the planar weld's 3 redundant rows

    def joint(name):
        return model.joints[model.getJointId(name)]

    act = [joint(n).idx_v for n in side["actuated_joints"]]
    springs = [(joint(s["joint"]), s["stiffness"], s["rest"]) for s in side.get("springs", [])]
    dampers = [(joint(d["joint"]), d["damping"]) for d in side.get("dampers", [])]

    def f(t, y):
        q, v = y[: model.nq], y[model.nq :]
        tau = np.zeros(model.nv)
        tau[act] = forces(t)
        for j, k, rest in springs:
            tau[j.idx_v] -= k * (q[j.idx_q] - rest)
        for j, d in dampers:
            tau[j.idx_v] -= d * v[j.idx_v]
        return np.concatenate([v, pin.constraintDynamics(model, data, q, v, tau, models, datas, settings)])

    ys = [np.concatenate([q0, v0])]
    for a, b in zip(knots[:-1], knots[1:]):
        ys.append(solve_ivp(f, (a, b), ys[-1], method="DOP853", rtol=1e-13, atol=1e-14).y[:, -1])
    return np.array(ys)[:, : model.nq]


def test_fivebar_agrees_with_hard_constraint_integration():
    path = FIXTURES / "fivebar.urdf"
    mech = cl.load_path(path)
    knots = np.linspace(0.0, 1.0, 101)  # s
    tau, qi0, dqi0 = _tracking_forces(mech, knots)
    forces = sim.PiecewiseLinear(knots, tau)
    run = sim.Simulation(mech, forces)
    x0 = run.start(0.0, qi0, dqi0)
    states = list(run.run(x0, sim.time_grid(0.0, 1.0, 1e-4, knots=knots)))
    t = np.array([x.t for x in states])
    assert t.size == 10001 and t[-1] == 1.0
    at_knots = np.searchsorted(t, knots)
    np.testing.assert_array_equal(t[at_knots], knots)  # a row at every time of the forces table
    ours = np.array([x.qi for x in states])[at_knots]
    q_ref = _constraint_dynamics_run(path, x0.q, x0.v, forces, knots)
    reference = q_ref[:, mech.split.ind_q]
    assert np.abs(ours - reference).max() < 1e-8  # rad, over 1 s at 1e-4 s
    assert np.abs(reference - reference[0]).max() > 0.1  # the mechanism did move
    assert max(np.abs(mech.closure_residual(x.q)[0]).max() for x in states) < 1e-12  # m or rad


@pytest.mark.parametrize("model", ["floating.urdf", "fivebar.xml"])
def test_unforced_undamped_motion_conserves_energy(model):
    mech = cl.load_path(FIXTURES / model)
    mech.set_damping(np.zeros(mech.split.nv))  # springs and gravity stay
    run = sim.Simulation(mech, sim.PiecewiseLinear(np.array([0.0, 1.0]), np.zeros((2, mech.split.na))))
    x0 = run.start(0.0, mech.independent_positions(mech.q_reference), np.ones(mech.split.ni))  # rad/s, m/s
    energy, kinetic = [], []
    for x in run.run(x0, sim.time_grid(0.0, 1.0, 1e-3 if model.startswith("floating") else 2.5e-4)):
        energy.append(sim.energy(mech, x.q, x.v))
        kinetic.append(sim.kinetic_energy(mech, x.q, x.v))
    energy, kinetic = np.array(energy), np.array(kinetic)
    assert np.ptp(kinetic) > 0.1 * kinetic.max() > 0.0  # energy moved between kinetic and potential
    assert np.abs(energy - energy[0]).max() < 1e-9 * kinetic.max()  # J
    # the energy is the tree's: kinetic 1/2 v^T M v plus potential that turns into it
    x = x0
    M = pin.crba(mech.physics.model, mech.physics.data, x.q)
    M = np.triu(M) + np.triu(M, 1).T
    assert sim.kinetic_energy(mech, x.q, x.v) == pytest.approx(0.5 * x.v @ M @ x.v, rel=1e-12)


def test_floating_base_rk4_is_fourth_order():
    mech = cl.load_path(FIXTURES / "floating.urdf")
    run = sim.Simulation(mech, sim.PiecewiseLinear(np.array([0.0, 0.2]), np.full((2, mech.split.na), 0.3)))
    x0 = run.start(0.0, mech.independent_positions(mech.q_reference), np.linspace(-1.0, 1.0, mech.split.ni))
    ends = [list(run.run(x0, sim.time_grid(0.0, 0.2, h)))[-1] for h in (0.02, 0.01, 0.005)]
    e1, e2 = (np.abs(pin.difference(mech.physics.model, a.q, b.q)).max() for a, b in zip(ends[:-1], ends[1:]))
    assert 12.0 < e1 / e2 < 20.0  # 2^4 = 16: the quaternion of the base is integrated at order 4 too
    q = ends[-1].qi[mech.independent_q_names.index("base_3") : mech.independent_q_names.index("base_6") + 1]
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)


def test_time_grid_lands_on_every_knot():
    g = sim.time_grid(0.0, 1.0, 0.3, knots=np.array([0.0, 0.45, 0.6 + 1e-12, 1.0, 2.0]))
    np.testing.assert_array_equal(g, [0.0, 0.3, 0.45, 0.6 + 1e-12, 3 * 0.3, 1.0])  # 0.6 + 1e-12 replaces 2 * 0.3
    assert sim.time_grid(0.0, 4.0, 1e-3).size == 4001
    for bad in ((0.0, 1.0, 0.0), (1.0, 1.0, 0.1), (0.0, float("nan"), 0.1)):
        with pytest.raises(cl.ClosedLoopError):
            sim.time_grid(*bad)


def test_piecewise_linear_scalar_and_vector_agree():
    f = sim.PiecewiseLinear(np.array([0.0, 1.0, 3.0]), np.array([[0.0, 1.0], [2.0, 1.0], [0.0, 5.0]]))
    times = np.array([-1.0, 0.0, 0.25, 1.0, 2.0, 3.0, 4.0])  # outside: the end segments continued
    expected = [[-2.0, 1.0], [0.0, 1.0], [0.5, 1.0], [2.0, 1.0], [1.0, 3.0], [0.0, 5.0], [-1.0, 7.0]]
    np.testing.assert_allclose(f(times), expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose([f(float(s)) for s in times], expected, rtol=0, atol=1e-15)
    with pytest.raises(cl.ClosedLoopError, match="increase"):
        sim.PiecewiseLinear(np.array([0.0, 1.0, 1.0]), np.zeros((3, 2)))


def test_leaving_the_reachable_set_keeps_the_states_before():
    mech = cl.load_path(FIXTURES / "spm.urdf")  # unforced, it falls out of its reachable set under gravity
    run = sim.Simulation(mech, sim.PiecewiseLinear(np.array([0.0, 1.0]), np.zeros((2, mech.split.na))))
    x0 = run.start(0.0, mech.independent_positions(mech.q_reference), np.zeros(mech.split.ni))
    seen = []
    with pytest.raises(sim.SimulationError, match=r"left the reachable set at t = 0\.1\d+ s") as info:
        for x in run.run(x0, sim.time_grid(0.0, 1.0, 1e-3)):
            seen.append(x.t)
    assert seen[-1] < info.value.t <= seen[-1] + 1e-3


def test_energy_is_mujocos_with_armature_on_unaligned_hinges():
    """The energy of a state is MuJoCo's own (mjENBL_ENERGY: kinetic from its mass matrix with dof_armature,
    potential from gravity and joint springs) on a model whose hinges are unaligned (axis y) and carry armature:
    Pinocchio 4.1's computeKineticEnergy leaves the armature out on such joints (0.047 J instead of 0.547 J
    on one joint)."""
    import mujoco

    path = Path(__file__).resolve().parents[1] / "fixtures" / "mjcf" / "armature.xml"
    mech = cl.load_path(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(3):
        qpos, qvel = rng.uniform(-1, 1, m.nq), rng.uniform(-2, 2, m.nv)  # tree states: hinges only, q = qpos
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(m, d)
        q = mech.q_reference.copy()
        v = np.zeros(mech.split.nv)
        for j in range(m.njnt):  # by name: the two trees may order joints differently
            jm = mech.physics.model.joints[mech.physics.model.getJointId(m.joint(j).name)]
            q[jm.idx_q], v[jm.idx_v] = qpos[m.jnt_qposadr[j]], qvel[m.jnt_dofadr[j]]
        kinetic = sim.kinetic_energy(mech, q, v)
        assert kinetic == pytest.approx(d.energy[1], rel=1e-13, abs=0.0)
        assert sim.energy(mech, q, v) == pytest.approx(d.energy[0] + d.energy[1], rel=1e-12, abs=1e-14)
        assert np.dot(mech.physics.model.armature, v * v) > 1e-3 * kinetic  # the armature is a visible share of it
