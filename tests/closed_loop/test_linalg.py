"""closed_loop.linalg: the closure system K = [S; -J], its inverse, tangent basis and condition number."""

from __future__ import annotations

import numpy as np
import pytest

from closed_loop.errors import ClosedLoopError
from closed_loop.linalg import ClosureLayout, least_squares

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
    free = layout.dep_v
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
    J[:, layout.dep_v[2]] = 0.0
    system = layout.system(J)
    assert system.rcond == 0.0 and system.singular(1e-10)
    J[:, layout.dep_v[2]] = 1e-14 * np.arange(J.shape[0])
    assert layout.system(J).singular(1e-10)


def test_a_closure_system_that_is_not_square_is_refused(case):
    _, J = case
    with pytest.raises(ClosedLoopError, match="not square"):
        ClosureLayout(NV, ACT, J.shape[0] + 2)


@pytest.mark.parametrize("flip", [False, True])
def test_the_branch_sign_is_that_of_det_k_where_the_pivot_product_underflows(flip):
    # 300 velocities, pivots ~ 1e-2: their product (~1e-600) is 0.0 in floating point, the sign is not
    nv, act = 300, np.array([0, 7, 150])
    rng = np.random.default_rng(3)
    J = 1e-3 * rng.normal(size=(nv - act.size, nv))
    if flip:
        J[0] *= -1.0
    layout = ClosureLayout(nv, act, nv - act.size)
    S = np.zeros((act.size, nv))
    S[np.arange(act.size), act] = 1.0
    expected, logdet = np.linalg.slogdet(np.vstack([S, -J]))
    assert logdet < -800.0  # the pivot product underflows
    assert layout.system(J).sign == int(expected)
    flipped = J.copy()
    flipped[0] *= -1.0  # one row changes sign: so does det K
    assert layout.system(flipped).sign == -int(expected)


def test_least_squares_square_and_tall():
    rng = np.random.default_rng(2)
    A, b = rng.normal(size=(4, 4)), rng.normal(size=4)
    np.testing.assert_allclose(A @ least_squares(A, b), b, rtol=0, atol=1e-12)
    tall = np.vstack([A, A[:1]])  # consistent redundant row
    rhs = np.append(b, b[0])
    np.testing.assert_allclose(tall @ least_squares(tall, rhs), rhs, rtol=0, atol=1e-12)
    singular = A.copy()
    singular[3] = singular[0]  # square, singular: the least-norm solution of the consistent system
    x = least_squares(singular, np.append(b[:3], b[0]))
    np.testing.assert_allclose(singular @ x, np.append(b[:3], b[0]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(x, np.linalg.pinv(singular) @ np.append(b[:3], b[0]), rtol=0, atol=1e-12)
