r"""The exact kinematics of numerically over-constrained closures: the derivatives of :math:`U_r^T e`.

A CAD model whose joint axes meet only to ~1e-7 m gives closure rows :math:`e(q)` (:math:`n_c`) whose
Jacobian :math:`J` has :math:`r` singular values of order one and a few tiny ones. No configuration
closes every row; every engine assembles on the least-squares set

.. math::  F(q) = U_r(q)^T e(q) = 0

(:math:`U_r` the dominant :math:`r`-dimensional left singular subspace of :math:`J`; the set does not
depend on the basis chosen inside it, nor on the axes the rows are written in: rotating the rows of
a closure rotates :math:`U_r` with them). Its velocity and acceleration constraints are the exact time
derivatives of :math:`F` along the motion:

.. math::  \dot F = \underbrace{(U_r^T J + C)}_{J_F}\, v = 0, \qquad C_{:,j} = (\partial_j U_r)^T e,

.. math::  \ddot F = J_F\, a + U_r^T \dot J v + 2\, \dot U_r^T J v + \ddot U_r^T e = 0 .

:math:`J v` is not zero on this set (only :math:`J_F v` is), and :math:`e` is of the size of the CAD
gap, so the two terms of :math:`\dot U_r` are of relative size :math:`|e| / \sigma_r`: 1e-10 where the
rows are written in axes that turn with the dropped directions (frame_a axes of a ball closure), but
1e-5 in world axes (a 5 cm SPM). Dropping them (a frozen basis) is what made the MuJoCo engines
disagree with ``closed_loop`` by 1e-5. :math:`J_F` is also the direction of the closure forces,
:math:`J_F^T \lambda` (the gradient of the constraint that holds).

Both terms multiply :math:`e` or :math:`\dot U_r` and are small, so first-order formulas with simple
differences give them to rounding: :math:`C` from the perturbation of the SVD (:func:`basis_rate`, the
Jacobian's derivatives by forward differences); the whole velocity-product term from the second
difference of :math:`F` itself along the path of zero acceleration, the basis at :math:`x` aligned to
:math:`U_0 = U(q)` by orthogonal Procrustes (:func:`dominant_basis`, :func:`projected`),

.. math::  U_r^T \dot J v + 2\,\dot U_r^T J v + \ddot U_r^T e = \frac{d^2}{ds^2} F(q \oplus s v)
           = \tfrac43 D(h) - \tfrac13 D(2h),\qquad D(h) = \frac{F(q \oplus h v) + F(q \ominus h v) - 2 F(q)}{h^2}

(Richardson; :math:`h |v|_\infty` = :data:`CURVATURE_STEP`; :func:`curvature`), whose rounding is that of
:math:`F` (~4e-16 on a 5 cm SPM) over :math:`h^2`: :math:`F` is itself small there (:math:`F(q) = 0`,
:math:`J_F v = 0`), and no :math:`\dot J v` nor exact row Jacobian is needed. :func:`rate` gives :math:`J_F` the
same way, for rows whose Jacobian is not exact (``mujoco-file``). Nothing here knows an engine: ``rows(x)``
gives :math:`(e, J)` at configuration :math:`x` in the engine's own axes, ``step(x, dv)`` the
configuration :math:`x \oplus dv`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: step (rad or m of a dof) of the forward differences of the rows' Jacobian in :func:`basis_rate`
RATE_STEP = 1e-7
#: largest move (rad or m of any dof) of the second differences of :func:`curvature`
#: (measured on spm_cad, error of d2F/ds2 against the motion's own F: 3e-8 at 1e-4, 4e-10 at 1e-3 (rounding of F,
#: ~4e-16, over h^2), 3e-11 at 3e-3, 6e-10 at 1e-2 (truncation))
CURVATURE_STEP = 3e-3
#: step (rad or m of a dof) of the Richardson first differences of :func:`rate`
DIFFERENCE_STEP = 1e-3

Rows = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
Step = Callable[[np.ndarray, np.ndarray], np.ndarray]


def dominant_basis(J: np.ndarray, r: int, reference: np.ndarray | None = None) -> np.ndarray:
    r""":math:`U_r` (nc, r) of ``J`` (nc, nv): its r leading left singular vectors, rotated inside their span to
    the nearest of ``reference`` (nc, r) (orthogonal Procrustes: :math:`U \leftarrow U A B^T` with
    :math:`U^T E = A S B^T`), so that nearby configurations get nearby bases."""
    U = np.linalg.svd(J, full_matrices=False)[0][:, :r]
    if reference is not None:
        A, _, Bt = np.linalg.svd(U.T.dot(reference))
        U = U.dot(A.dot(Bt))
    return U


def basis_rate(rows: Rows, step: Step, q: np.ndarray, U0: np.ndarray, e0: np.ndarray, nv: int) -> np.ndarray:
    r""":math:`C` (r, nv), :math:`C_{:,k} = (\partial_k U_r)^T e` at ``q`` (module docstring); ``U0``, ``e0`` the
    (aligned) basis and the residual there, ``rows(q)`` the Jacobian whose subspace ``U0`` spans. The exact
    velocity rows are :math:`U_0^T J + C`.

    First-order perturbation of the SVD :math:`J = \sum_i \sigma_i u_i v_i^T` (:math:`u_i` a full basis,
    :math:`\sigma_i = 0`, :math:`v_i = 0` beyond the columns): for a kept :math:`j \le r` and a dropped
    :math:`i > r`, :math:`u_i^T \partial u_j = (\sigma_j\, u_i^T \partial J\, v_j + \sigma_i\, u_j^T \partial J\, v_i)
    / (\sigma_j^2 - \sigma_i^2)`, and :math:`e \perp U_r` on the set, so

    .. math::  C_{jk} = \sum_{i > r} (u_i^T e)\,
               \frac{\sigma_j\, u_i^T \partial_k J\, v_j + \sigma_i\, u_j^T \partial_k J\, v_i}{\sigma_j^2 - \sigma_i^2}

    (rotated onto ``U0``), with :math:`\partial_k J` by forward differences of step :data:`RATE_STEP`: they are
    multiplied by :math:`|e| / \sigma_r`, so truncation and rounding stay below 1e-14 of the rows. One
    evaluation of the rows per dof, one SVD."""
    e, J = rows(q)
    r = U0.shape[1]
    U, sv, Vt = np.linalg.svd(J, full_matrices=True)
    nc = J.shape[0]
    sigma = np.zeros(nc)
    sigma[: sv.size] = sv
    V = np.zeros((nv, nc))  # v_i as columns, zero beyond the columns
    m = min(nc, nv)
    V[:, :m] = Vt[:m].T
    dv = np.zeros(nv)
    dJ = np.empty((nv,) + J.shape)
    for k in range(nv):
        dv[k] = RATE_STEP
        dJ[k] = (rows(step(q, dv))[1] - J) / RATE_STEP
        dv[k] = 0.0
    A = np.matmul(np.matmul(U.T, dJ), V)  # A[k, i, j] = u_i^T dJ_k v_j
    c = U[:, r:].T.dot(e0)  # (nc - r,)
    s_kept, s_drop = sigma[:r], sigma[r:]
    denominator = s_kept[None, :] ** 2 - s_drop[:, None] ** 2  # (nc - r, r)
    first = s_kept[None, None, :] * A[:, r:, :r]  # sigma_j u_i^T dJ v_j, (nv, nc - r, r)
    second = s_drop[None, :, None] * np.swapaxes(A[:, :r, r:], 1, 2)  # sigma_i u_j^T dJ v_i
    C_svd = np.tensordot(c, (first + second) / denominator, axes=([0], [1])).T  # (r, nv), the SVD's basis U[:, :r]
    R = U[:, :r].T.dot(U0)  # U0 = U[:, :r] R
    return R.T.dot(C_svd)


def projected(rows: Rows, U0: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    r""":math:`x \mapsto U(x)^T e(x)`, the residual :math:`F` with the basis aligned to ``U0`` (:func:`dominant_basis`)."""
    r = U0.shape[1]

    def F(x: np.ndarray) -> np.ndarray:
        e, J = rows(x)
        return dominant_basis(J, r, U0).T.dot(e)

    return F


def curvature(F: Callable[[np.ndarray], np.ndarray], step: Step, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    r""":math:`\frac{d^2}{ds^2} F(q \oplus s v)` at :math:`s = 0` (r,): the whole velocity-product term
    :math:`U_r^T \dot J v + 2 \dot U_r^T J v + \ddot U_r^T e` of :math:`\ddot F = J_F a + \dots` along the path of
    zero acceleration, by the Richardson-extrapolated central second difference (:math:`h |v|_\infty` =
    :data:`CURVATURE_STEP`). :math:`F` is small there (:math:`F(q) = 0` and :math:`J_F v = 0` on the manifold): the
    error is the rounding of :math:`F` over :math:`h^2` (3e-11 of the term on a 5 cm SPM, measured); this needs no
    :math:`\dot J v`, nor rows whose Jacobian is exact."""
    speed = float(np.abs(v).max(initial=0.0))
    if speed == 0.0:
        return np.zeros_like(F(q))
    h, f0 = CURVATURE_STEP / speed, F(q)

    def D(k: float) -> np.ndarray:
        return (F(step(q, k * v)) + F(step(q, -k * v)) - 2.0 * f0) / (k * k)

    return (4.0 * D(h) - D(2.0 * h)) / 3.0


def rate(F: Callable[[np.ndarray], np.ndarray], step: Step, q: np.ndarray, nv: int) -> np.ndarray:
    r""":math:`J_F = \partial F / \partial q` (r, nv) by Richardson-extrapolated central differences (step
    :data:`DIFFERENCE_STEP` per dof): for rows whose own Jacobian is not the exact derivative of their residual
    (MuJoCo's weld rows, the derivative of its quaternion error only where it vanishes); truncation
    :math:`h^4`, rounding :math:`\epsilon |J|` (F is of the size of :math:`h J` there)."""
    dv, out = np.zeros(nv), []
    h = DIFFERENCE_STEP

    def D(j: int, k: float) -> np.ndarray:
        dv[j] = k
        plus = F(step(q, dv))
        dv[j] = -k
        minus = F(step(q, dv))
        dv[j] = 0.0
        return (plus - minus) / (2.0 * k)

    for j in range(nv):
        out.append((4.0 * D(j, h) - D(j, 2.0 * h)) / 3.0)
    return np.array(out).T
