"""closed_loop.linalg: the closure system K = [S; -J], its inverse, tangent basis and condition number."""

from __future__ import annotations

import numpy as np
import pytest

from closed_loop.linalg import ClosureLayout, least_squares, newton_step

NV, ACT = 7, np.array([1, 4])  # two actuated velocities among seven, five closure rows


@pytest.fixture
def case():
    rng = np.random.default_rng(8)
    layout = ClosureLayout(NV, ACT, NV - ACT.size)
    J = rng.normal(size=(NV - ACT.size, NV))
    return layout, J


def test_the_inverse_solves_the_closure_systems(case):
    layout, J = case
    system = layout.system(J)
    S = np.zeros((ACT.size, NV))
    S[np.arange(ACT.size), ACT] = 1.0
    K = np.vstack([S, -J])
    np.testing.assert_allclose(system.inverse @ K, np.eye(NV), rtol=0, atol=1e-12)
    # tangent basis: J G = 0, unit actuated rows (exactly), G_f = -J_f^-1 J_a
    G = system.G
    np.testing.assert_allclose(J @ G, 0.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(G[ACT], np.eye(ACT.size))
    free = layout.free_v
    np.testing.assert_allclose(system.Gf, -np.linalg.solve(J[:, free], J[:, ACT]), rtol=0, atol=1e-12)
    # accelerations: K a = [dda; b] gives S a = dda exactly and J a = -b
    dda, b = np.array([0.3, -1.2]), np.linspace(-1.0, 2.0, NV - ACT.size)
    a = system.solve(np.concatenate([dda, b]))
    np.testing.assert_array_equal(a[ACT], dda)
    np.testing.assert_allclose(J @ a, -b, rtol=0, atol=1e-12)
    # the transposed (KKT) system: S^T x_a - J^T x_c = tau
    tau = np.arange(NV, dtype=float)
    x = system.solve_transpose(tau)
    np.testing.assert_allclose(S.T @ x[: ACT.size] - J.T @ x[ACT.size :], tau, rtol=0, atol=1e-12)
    np.testing.assert_allclose(system.rcond, 1.0 / np.linalg.cond(K, 1), rtol=1e-12)


def test_the_work_buffer_does_not_leak_into_earlier_systems(case):
    layout, J = case
    first = layout.system(J)
    inverse = first.inverse.copy()
    layout.system(2.0 * J)
    np.testing.assert_array_equal(first.inverse, inverse)


def test_a_passive_column_the_closures_cannot_see_is_singular(case):
    layout, J = case
    J = J.copy()
    J[:, layout.free_v[2]] = 0.0
    system = layout.system(J)
    assert system.rcond == 0.0 and system.singular(1e-10)
    J[:, layout.free_v[2]] = 1e-14 * np.arange(J.shape[0])
    assert layout.system(J).singular(1e-10)


def test_redundant_closure_rows_use_the_pseudo_inverse(case):
    _, J = case
    J = np.vstack([J, J[:2] - J[2:4]])  # two redundant rows: consistent systems stay exact
    layout = ClosureLayout(NV, ACT, J.shape[0])
    system = layout.system(J)
    assert system.rcond > 1e-3 and not system.singular(1e-10)
    np.testing.assert_allclose(J @ system.G, 0.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(system.G[ACT], np.eye(ACT.size))
    ref = ClosureLayout(NV, ACT, NV - ACT.size).system(J[: NV - ACT.size])
    np.testing.assert_allclose(system.G, ref.G, rtol=0, atol=1e-12)


def test_newton_step_and_least_squares():
    rng = np.random.default_rng(2)
    A, b = rng.normal(size=(4, 4)), rng.normal(size=4)
    np.testing.assert_allclose(A @ newton_step(A, b), b, rtol=0, atol=1e-12)
    np.testing.assert_allclose(A @ least_squares(A, b), b, rtol=0, atol=1e-12)
    tall = np.vstack([A, A[:1]])  # consistent redundant row
    rhs = np.append(b, b[0])
    np.testing.assert_allclose(tall @ newton_step(tall, rhs), rhs, rtol=0, atol=1e-12)
