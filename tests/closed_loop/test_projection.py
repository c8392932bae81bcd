"""The exact kinematics of numerically over-constrained closures (closed_loop.projection) in closed_loop and MuJoCo:
velocities and accelerations are the time derivatives of each engine's own assembled positions."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import closed_loop as cl

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"
#: scripts/exactness.py, whose figures this test asserts: its 8th-order differences of assembled positions
_spec = importlib.util.spec_from_file_location("exactness", Path(__file__).resolve().parents[2] / "scripts" / "exactness.py")
exactness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(exactness)


@pytest.mark.parametrize("name", ["spm", "spm_cad"])
def test_velocities_are_the_derivative_of_the_assembled_positions(name):
    mech = cl.load_path(FIXTURES / f"{name}.urdf", tolerance=1e-15)  # positions closed to rounding: differenced
    assert mech.physics.stack.projected  # numerically over-constrained
    (_, v, a, vf, af), (_, vp, ap, vpf, apf) = exactness.engines_against_differences(mech)
    assert np.abs(v - vf).max() < 1e-11 * np.abs(v).max()
    assert np.abs(a - af).max() < 1e-9 * np.abs(a).max()  # measured 8e-12 relative (the differences' own noise)
    assert np.abs(vp - vpf).max() < 1e-11 * np.abs(vp).max()  # the world-axes basis turns: 1e-5 when frozen
    assert np.abs(ap - apf).max() < 1e-9 * np.abs(ap).max()  # frozen basis, weld rows as MuJoCo's: 1e-5..1e-8


@pytest.mark.parametrize("name", ["spm", "spm_cad"])
def test_the_exact_rows_are_the_jacobian_of_the_projected_residual(name):
    # J_F = U_r^T J + C (the SVD's perturbation, frame anchors through J_log6^-1) against Richardson differences
    # of F = U_r^T e itself; without C (a frozen basis) or with Pinocchio's frame-anchor rows as they are, 1e-9..1e-7
    from closed_loop import projection

    mech = cl.load_path(FIXTURES / f"{name}.urdf", tolerance=1e-15)
    q = mech.assemble_independent(mech.independent_positions(mech.q_reference) + 0.25)
    stack = mech.physics.stack
    JF = stack.position_kept(q)[1]
    U = stack.row_basis(q)
    F = projection.projected(stack._basis_rows, U)
    assert np.abs(F(q)).max() < 1e-15  # assembled on U_r^T e = 0
    differenced = projection.rate(F, stack._step, q, mech.physics.model.nv)
    assert np.abs(JF - differenced).max() < 1e-12
    e, J = stack._basis_rows(q)
    assert np.abs(U.T @ J - differenced).max() > 1e-10  # the frozen basis is not it: the test can fail
