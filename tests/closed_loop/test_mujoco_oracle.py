"""closed_loop.mujoco as closed_loop's independent oracle on every fixture.

For each mechanism of tests/fixtures/closed_loop, loaded as URDF + sidecar and as MJCF (plus the
five-bar with its weld replaced by a masked revolute closure), ``closed_loop.mujoco.build(mech)``
gives the same tree on MuJoCo; MuJoCo's own assembly (Gauss-Newton on its site positions), its
mass matrix, bias and passive forces, closure Jacobian and J-dot-v, reduced by the KKT equations
in the *independent* coordinates (free spins, floating base included), must give closed_loop's
configuration, inverse and forward dynamics. Tolerances: 1e-9 relative; the SPM's closures are
over-constrained by 1e-7 m (axes that miss the centre), which each engine resolves its own way
(closed_loop drops rows, MuJoCo keeps independent row combinations and assembles in least
squares), so there the two mechanisms differ by ~1e-9 and the bound is 1e-8.
"""

from __future__ import annotations

import dataclasses

from conftest import independent_samples

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl
import closed_loop.mujoco as clm
from closed_loop.mujoco import kinematics as mjk

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"
NAMES = ("delta", "fivebar", "spm", "leg", "floating")
REVOLUTE = [True] * 5 + [False]  # point + rotations about x, y of frame_a: a revolute about its z


def load(variant: str) -> cl.ClosedLoopMechanism:
    name, kind = variant.split("-")
    if kind == "masked":  # the five-bar's weld as a masked revolute closure: 'tip' becomes a free spin
        toml = (FIXTURES / f"{name}.loops.toml").read_text()
        return cl.load(FIXTURES / f"{name}.urdf", toml.replace('type = "frame"', f'type = "masked"\nmask = {str(REVOLUTE).lower()}'))
    return cl.load_path(FIXTURES / f"{name}.{'urdf' if kind == 'urdf' else 'xml'}")


VARIANTS = [f"{n}-{k}" for n in NAMES for k in ("urdf", "mjcf")] + ["fivebar-masked"]


@pytest.fixture(scope="module", params=VARIANTS)
def case(request):
    mech = load(request.param)
    return request.param, mech, clm.build(mech)




def rel(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(x - ref) / np.linalg.norm(ref))


def bound(variant: str) -> float:
    return 1e-8 if variant.startswith("spm") else 1e-9


def test_the_same_coordinates(case):
    variant, mech, mm = case
    assert (mm.split.ni, mm.split.na, mm.split.ni_q) == (mech.split.ni, mech.split.na, mech.split.ind_q.size)
    np.testing.assert_array_equal(mm.split.ind_dof[: mm.split.na], mm.split.act_dof)  # the actuated ones first, as in closed_loop
    assert set(mm.split.dep_dof) == set(range(mm.split.nv)) - set(mm.split.ind_dof)
    assert mm.split.euclidean == (variant.split("-")[0] != "floating")
    if variant == "fivebar-masked":
        assert (mech.free_joints, mm.split.nc, len(mm.compiled.site_pairs)) == (("tip",), 6, 2)  # two connects


def test_assembly_matches_closed_loop(case):
    variant, mech, mm = case
    qi, _, _ = independent_samples(mech, 4, seed=11)
    q_cl = mech.assemble_independent(qi)
    q_mj = mm.assemble_independent(qi)  # Pinocchio's coordinates
    worst = max(np.abs(pin.difference(mech.physics.model, a, b)).max() for a, b in zip(q_cl, q_mj))
    assert worst < (1e-7 if variant.startswith("spm") else 1e-11)
    for k in range(len(qi)):  # MuJoCo's closure residual at its own assembly
        e = mm.closure_terms(mjk.assemble(mm, qi[k]))[0]
        assert np.abs(e).max() < (2e-7 if variant.startswith("spm") else 1e-13)


def test_inverse_and_forward_dynamics_match_closed_loop(case):
    variant, mech, mm = case
    qi, dqi, ddqi = independent_samples(mech, 4, seed=len(variant))
    tau_cl, _ = mech.inverse_dynamics_independent(qi, dqi, ddqi)
    tau_mj, _ = mm.inverse_dynamics_independent(qi, dqi, ddqi)
    assert rel(tau_mj, tau_cl) < bound(variant), (tau_mj, tau_cl)
    assert np.linalg.norm(tau_cl) > 1e-2  # not vacuous
    tau_a = np.random.default_rng(5).normal(0.0, 1.0, (len(qi), mech.split.na))
    a_cl, _ = mech.forward_dynamics_independent(qi, dqi, tau_a)
    a_mj, _ = mm.forward_dynamics_independent(qi, dqi, tau_a)
    assert rel(a_mj[:, mech.split.ind_v], a_cl[:, mech.split.ind_v]) < bound(variant)
    assert rel(a_mj, a_cl) < 10 * bound(variant)  # the dependent accelerations too


def test_mujoco_inverse_of_closed_loop_forward_dynamics_gives_back_the_forces(case):
    # the free motion under tau_a: MuJoCo's inverse dynamics returns tau_a on the actuated coordinates
    # and zero force on the unactuated independent ones (free spins, floating base)
    variant, mech, mm = case
    qi, dqi, _ = independent_samples(mech, 3, seed=2)
    tau_a = np.random.default_rng(3).normal(0.0, 1.0, (3, mech.split.na))
    a, _ = mech.forward_dynamics_independent(qi, dqi, tau_a)
    tau, _ = mm.inverse_dynamics_independent(qi, dqi, a[:, mech.split.ind_v])
    scale = np.abs(tau_a).max()
    np.testing.assert_allclose(tau[:, : mech.split.na], tau_a, rtol=0, atol=10 * bound(variant) * scale)
    np.testing.assert_allclose(tau[:, mech.split.na :], 0.0, rtol=0, atol=10 * bound(variant) * scale)


def test_reduced_mass_matrix_matches_closed_loop(case):
    variant, mech, mm = case
    qi, _, _ = independent_samples(mech, 2, seed=4)
    # G^T M G in the independent coordinates, both in Pinocchio's velocities (a free joint's linear one in its frame)
    M_cl, M_mj = mech.mass_matrix_independent(qi), mm.mass_matrix_independent(qi)
    assert M_mj.shape == (2, mech.split.ni, mech.split.ni)
    assert rel(M_mj, M_cl) < bound(variant)


def test_actuated_api_names_the_free_joints():
    mm = clm.build(load("delta-urdf"))
    with pytest.raises(clm.MujocoError, match="elbow_0_x") as info:
        mm.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3))
    assert "\n" not in str(info.value) and "_independent" in str(info.value)


@pytest.mark.parametrize("mask", [[True] * 4 + [False] * 2, [True, True, False, True, False, False]])
def test_closures_mujoco_cannot_express_are_refused_in_one_line(mask):
    toml = (FIXTURES / "fivebar.loops.toml").read_text()
    mech = cl.load(FIXTURES / "fivebar.urdf", toml.replace('type = "frame"', f'type = "masked"\nmask = {str(mask).lower()}'))
    with pytest.raises(clm.MujocoError, match="has no MuJoCo equality") as info:
        clm.build(mech)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("mask", [[True, True, False, False, False, False], [False] * 3 + [True] * 3,
                                  [True, False, True, True, True, False]])
def test_masked_closures_on_massless_carriers_match_closed_loop(mask):
    # free linear axes of a masked closure: massless slides (and a hinge) carry frame_a's site, the placeholder
    # masses removed exactly; the dynamics are closed_loop's to rounding
    from closed_loop.compare import build_engines, cross_check

    toml = (FIXTURES / "fivebar.loops.toml").read_text()
    mech = cl.load(FIXTURES / "fivebar.urdf", toml.replace('type = "frame"', f'type = "masked"\nmask = {str(mask).lower()}'))
    mm = clm.build(mech)
    assert mm.split.carried == mask[:3].count(False) + (1 if mask[3:].count(False) == 1 else 0)
    engines, _ = build_engines(mech, None, ["pinocchio", "mujoco"])
    result = cross_check(mech, engines, samples=4, seed=3, tolerance=1e-11)
    assert result["passes"], result["pairs"]
    # MuJoCo's soft constraints cannot hold a massless carrier (their impedance scales with the inverse mass)
    from closed_loop.mujoco import simulate as mjsim

    with pytest.raises(clm.MujocoError, match="pinocchio model") as info:
        mjsim.replay(mm, np.array([0.0, 0.01]), np.zeros((2, mm.split.na)), mm.qpos_reference, np.zeros(mm.split.nv), 1e-3)
    assert "\n" not in str(info.value)


def test_the_terms_are_mujocos_own(case):
    # the closure rows span MuJoCo's own equality Jacobian efc_J, and the tree force M a + c - tau_pass is
    # mj_inverse with the equalities disabled, at states MuJoCo assembled and completed itself
    import mujoco

    from closed_loop.mujoco import dynamics as mjd

    variant, mech, mm = case
    qi, dqi, ddqi = independent_samples(mech, 2, seed=9)
    qpos, qvel, qacc = mjk.complete(mm, qi, dqi, ddqi)  # MuJoCo's coordinates
    m, d = mm.compiled.model, mujoco.MjData(mm.compiled.model)
    for q, v, a in zip(qpos, qvel, qacc):
        J = mm.closure_terms(q, v)[1]
        data = mm.compiled.data
        efc = data.efc_J.reshape(data.nefc, mm.split.nv)[data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]
        def rank(A):  # closed_loop's relative tolerance, which also drops the SPM's near-dependent rows
            sv = np.linalg.svd(A, compute_uv=False)
            return int(np.sum(sv > mech.numerics.rank_rtol * sv[0]))

        assert rank(J) == rank(np.vstack([J, efc])) == mech.split.rank
        tol = 1e-6 if variant.startswith("spm") else 1e-12  # the SPM's v is tangent in least squares
        assert np.abs(J @ v).max() < tol and np.abs(efc @ v).max() < tol  # tangent in MuJoCo's own terms
        flags = m.opt.disableflags
        try:
            m.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_EQUALITY
            d.qpos[:], d.qvel[:], d.qacc[:] = q, v, a
            mujoco.mj_inverse(m, d)
        finally:
            m.opt.disableflags = flags
        compiled = mm.compiled
        mm.compiled = dataclasses.replace(compiled, twin=None)  # MuJoCo's own model, placeholder masses included
        try:
            tree = mjd.tree_force(mm, a)
        finally:
            mm.compiled = compiled
        assert np.abs(tree - d.qfrc_inverse).max() <= 1e-12 * max(1.0, np.abs(tree).max())
