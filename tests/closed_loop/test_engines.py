"""closed_loop on five mechanisms it was not written for, each as URDF + sidecar and as MJCF, against MuJoCo.

The fixtures (tests/fixtures/closed_loop, written by make_fixtures.py): a spatial Delta with
ball-ended rods (free spins), a planar five-bar closed by a 6D weld (redundant rows), a
spherical parallel manipulator with one axis off by 1e-7 m (numerical over-constraint), a leg
with a four-bar knee and a ball-ended push rod, and a floating base carrying a four-bar leg.
The oracle (tests/trajectory_oracle.py) shares nothing with the engines: it assembles paths of the
independent coordinates with MuJoCo's kinematics, differentiates them by central differences and reduces
MuJoCo's own inverse dynamics (``mj_inverse``) by virtual work.
"""

from __future__ import annotations

from conftest import independent_samples

from pathlib import Path

import numpy as np
import pytest
from trajectory_oracle import TrajectoryOracle

import closed_loop as cl
from closed_loop.loaders.mjcf import load_mjcf

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"
NAMES = ("delta", "fivebar", "spm", "leg", "floating")
# name: (closure rows, rank, free joints)
STRUCTURE = {
    "delta": (6, 6, {f"elbow_{i}_{a}" for i in range(3) for a in "xz"} | {"elbow_1_y", "elbow_2_y"}),
    "fivebar": (6, 3, set()),
    "spm": (12, 6, set()),
    "leg": (6, 5, {"rod_end_x", "rod_end_z"}),
    "floating": (3, 2, {"base"}),
}


def load(name: str, kind: str) -> cl.ClosedLoopMechanism:
    if kind == "urdf":
        return cl.load(FIXTURES / f"{name}.urdf", FIXTURES / f"{name}.loops.toml")
    return load_mjcf(FIXTURES / f"{name}.xml")


@pytest.fixture(scope="module", params=[(n, k) for n in NAMES for k in ("urdf", "mjcf")], ids=lambda p: f"{p[0]}-{p[1]}")
def case(request):
    name, kind = request.param
    mech = load(name, kind)
    return name, mech, TrajectoryOracle(FIXTURES / f"{name}.xml", mech)




def test_structure(case):
    name, mech, _ = case
    rows, rank, free = STRUCTURE[name]
    assert (mech.split.nc, mech.split.rank, set(mech.free_joints)) == (rows, rank, free)
    assert mech.split.ni == mech.split.nv - mech.split.rank and set(mech.actuated_joints) <= set(mech.independent_joints)


def test_inverse_and_forward_dynamics_agree_with_mujoco(case):
    name, mech, oracle = case
    qi, dqi, ddqi = independent_samples(mech, 4, seed=len(name))
    tau, _ = mech.inverse_dynamics_independent(qi, dqi, ddqi)
    q, v, acc = mech.complete_independent(qi, dqi, ddqi)
    tau_a = np.random.default_rng(1).normal(0.0, 1.0, (len(qi), mech.split.na))
    a, _ = mech.forward_dynamics_independent(qi, dqi, tau_a)
    # the over-constrained SPM: the oracle's least-squares closure of every row, a mechanism 1e-7 m away
    rel = 1e-7 if name == "spm" else 1e-9
    for k in range(len(qi)):
        assert oracle.closure_error(q[k]) < (2e-7 if name == "spm" else 1e-12)
        # the dependent velocities and accelerations: the differences of MuJoCo's assembled path
        _, qvel, qacc = oracle.motion(q[k], dqi[k], ddqi[k])
        _, qvel_e, qacc_e = oracle.to_mujoco(q[k], v[k], acc[k])
        assert np.linalg.norm(qvel - qvel_e) <= (rel if name == "spm" else 1e-10) * np.linalg.norm(qvel), (qvel, qvel_e)
        assert np.linalg.norm(qacc - qacc_e) <= (rel if name == "spm" else 1e-8) * np.linalg.norm(qacc), (qacc, qacc_e)
        ref = oracle.inverse_dynamics(q[k], dqi[k], ddqi[k])
        assert np.linalg.norm(tau[k] - ref) <= rel * np.linalg.norm(ref), (tau[k], ref)
        # forward dynamics judged in force (as closed-loop compare does): MuJoCo's inverse dynamics of the
        # accelerations found is the actuator forces; in acceleration it would inherit cond(G^T M G)
        force, ref_f = oracle.inverse_dynamics(q[k], dqi[k], a[k, mech.split.ind_v]), oracle.actuator_forces(tau_a[k])
        scale = max(np.linalg.norm(ref_f), np.linalg.norm(ref))  # the forces of the samples
        assert np.linalg.norm(force - ref_f) <= rel * scale, (force, ref_f)
    assert np.linalg.norm(tau) > 1e-2  # not vacuous


def test_inverse_then_forward_dynamics_is_the_identity(case):
    # the actuated forces of a motion whose unactuated coordinates follow their own dynamics
    _, mech, _ = case
    qi, dqi, _ = independent_samples(mech, 2, seed=7)
    tau_a = np.random.default_rng(2).normal(0.0, 1.0, (2, mech.split.na))
    a, _ = mech.forward_dynamics_independent(qi, dqi, tau_a)
    tau, _ = mech.inverse_dynamics_independent(qi, dqi, a[:, mech.split.ind_v], method="tangent")
    np.testing.assert_allclose(tau[:, : mech.split.na], tau_a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(tau[:, mech.split.na :], 0.0, rtol=0, atol=1e-9)  # no force on the free coordinates


def test_the_fixture_files_are_those_make_fixtures_writes():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_fixtures", FIXTURES / "make_fixtures.py")
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    for name, text in make.files().items():
        assert (FIXTURES / name).read_text() == text, name
