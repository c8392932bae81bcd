r"""Inverse and forward dynamics of a closed-loop mechanism.

Equations of motion of the cut-open tree with the closures' forces (see
:mod:`.mechanism`):

.. math::  M a + h = S^T \tau_a + \tau_s + J^T \lambda .

**Inverse dynamics** (given :math:`q_a, \dot q_a, \ddot q_a`): complete to a
consistent :math:`(q, v, a)` (:mod:`.tangent`), compute the tree's inverse
dynamics with gravity by RNEA, less the spring forces,
:math:`\tau_{tree} = \mathrm{RNEA}(q, v, a) - \tau_s(q)`, and solve

* ``method="kkt"``: :math:`[S^T\ J^T]\,[\tau_a; \lambda] = \tau_{tree}`, one
  square LU solve (nv x (na + nc)) or, with redundant closure rows, its
  least-norm least-squares solution (``tau_a`` is still unique, ``lambda`` is
  the least-norm one);
* ``method="tangent"``: the same equations solved with the inverse of the closure
  system :math:`K = [S; -J]` (:mod:`.linalg`) that the assembly already computed,
  :math:`[\tau_a; -\lambda] = K^{-T} \tau_{tree}`: its first rows are the projection on
  the tangent space, :math:`\tau_a = G^T \tau_{tree}` (virtual work: :math:`G^T J^T = 0`),
  the others solve :math:`J_f^T \lambda = \tau_{tree,f}`. One matrix-vector product, so
  this is the fast path; ``"kkt"`` is the independent check.

**Forward dynamics** (given :math:`q, v, \tau_a`, or the actuated state
:math:`q_a, \dot q_a` to assemble first, with :math:`v = G \dot q_a`): Pinocchio's
``constraintDynamics`` on the closures converted to ``RigidConstraintModel``
(proximal solver, so redundant rows are fine), with
:math:`\tau = S^T \tau_a + \tau_s`. Its multipliers ``data.lambda_c`` belong to
the rigid constraint's Jacobian, which is :math:`-J`; they are returned with the
sign of :math:`J^T \lambda` above.

**Reduced mass matrix**: :math:`G^T M G` (na x na), the kinetic energy metric in
actuated coordinates.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ._batch import flatten, flatten_like
from .assembly import iterate
from .errors import ClosedLoopError
from .linalg import least_squares

if TYPE_CHECKING:
    from .mechanism import ClosedLoopMechanism

METHODS = ("kkt", "tangent")
_NO_MULTIPLIERS = np.zeros(0)


def inverse_dynamics(
    mech: ClosedLoopMechanism,
    qa: np.ndarray,
    dqa: np.ndarray,
    ddqa: np.ndarray,
    method: str = "kkt",
    guess: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Actuator forces ``tau_a`` (..., na) and closure multipliers ``lambda`` (..., nc).

    Inputs (..., na): actuated positions, velocities, accelerations (SI units
    of the joints: m, m/s, m/s^2 or rad, ...). Forces in N (prismatic) or N m.
    """
    if method not in METHODS:
        raise ClosedLoopError(f"unknown inverse-dynamics method {method!r} (choose from {', '.join(METHODS)})")
    qa_f, lead = flatten(qa, mech.na, "actuated coordinates")
    dqa_f = flatten_like(dqa, mech.na, lead, "actuated velocities")
    ddqa_f = flatten_like(ddqa, mech.na, lead, "actuated accelerations")
    model, data, na, rnea, bias = mech.model, mech.data, mech.na, pin.rnea, mech._bias
    springs = mech.springs
    spring_matrix = springs.matrix if springs.idx_v.size else None
    n = qa_f.shape[0]
    # per sample [tau_a; -lambda], the solution of K^T x = tau_tree (see .linalg); split after the loop
    out = np.empty((n, na + mech.nc))
    kkt = None
    if method == "kkt":
        kkt = np.zeros((mech.nv, na + mech.nc))
        kkt[mech.act_v, np.arange(na)] = 1.0
        closure_columns = kkt[:, na:]
    for k, s in enumerate(iterate(mech, qa_f, lead, guess)):
        q, system = s.q, s.factor
        v = system.G.dot(dqa_f[k])
        a = system.inverse.dot(bias(q, v, ddqa_f[k]))
        tau = rnea(model, data, q, v, a)
        if spring_matrix is not None:
            tau -= spring_matrix.dot(q)
            if springs.any_offset:
                tau -= springs.offset
        if kkt is None:
            out[k] = system.inverse.T.dot(tau)
        else:
            np.negative(s.J.T, out=closure_columns)
            out[k] = least_squares(kkt, tau)
    out[:, na:] *= -1.0
    return out[:, :na].reshape(lead + (na,)), out[:, na:].reshape(lead + (mech.nc,))


def forward_dynamics(
    mech: ClosedLoopMechanism, q: np.ndarray, v: np.ndarray, tau_a: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    r"""Accelerations ``a`` (..., nv) and multipliers ``lambda`` (..., nc) for actuator forces ``tau_a`` (..., na).

    ``q`` (..., nq) should be assembled and ``v`` (..., nv) tangent (:math:`J v = 0`),
    e.g. from :meth:`~closed_loop.mechanism.ClosedLoopMechanism.complete`; the
    resulting ``a`` then satisfies :math:`J a + \dot J v = 0` (no Baumgarte terms).
    """
    q_f, lead = flatten(q, mech.nq, "configurations")
    v_f = flatten_like(v, mech.nv, lead, "velocities")
    tau_f = flatten_like(tau_a, mech.na, lead, "actuator forces")
    n = q_f.shape[0]
    a_out, lam_out = np.empty((n, mech.nv)), np.empty((n, mech.nc))
    for k in range(n):
        a_out[k], lam_out[k] = _acceleration(mech, q_f[k], v_f[k], tau_f[k])
    return a_out.reshape(lead + (mech.nv,)), lam_out.reshape(lead + (mech.nc,))


def actuated_forward_dynamics(
    mech: ClosedLoopMechanism, qa: np.ndarray, dqa: np.ndarray, tau_a: np.ndarray, guess: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`forward_dynamics` from the actuated state: assemble ``qa`` (..., na) (``guess`` as in
    :mod:`.assembly`), ``v = G dqa``, then accelerations (..., nv) and multipliers (..., nc) under ``tau_a``."""
    qa_f, lead = flatten(qa, mech.na, "actuated coordinates")
    dqa_f = flatten_like(dqa, mech.na, lead, "actuated velocities")
    tau_f = flatten_like(tau_a, mech.na, lead, "actuator forces")
    n = qa_f.shape[0]
    a_out, lam_out = np.empty((n, mech.nv)), np.empty((n, mech.nc))
    for k, s in enumerate(iterate(mech, qa_f, lead, guess)):
        a_out[k], lam_out[k] = _acceleration(mech, s.q, s.factor.G.dot(dqa_f[k]), tau_f[k])
    return a_out.reshape(lead + (mech.nv,)), lam_out.reshape(lead + (mech.nc,))


def _acceleration(mech: ClosedLoopMechanism, q: np.ndarray, v: np.ndarray, tau_a: np.ndarray):
    """(a, lambda) of one sample: ``constraintDynamics`` (``aba`` without closures) under S^T tau_a + tau_s."""
    springs = mech.springs
    tau = springs.matrix.dot(q)  # tau_s = matrix q + offset
    if springs.any_offset:
        tau += springs.offset
    tau[mech.act_v] += tau_a
    if not mech.nc:
        return pin.aba(mech.model, mech.data, q, v, tau), _NO_MULTIPLIERS
    a = pin.constraintDynamics(mech.model, mech.data, q, v, tau, mech._rcms, mech._rcds, mech.proximal)
    return a, -mech.data.lambda_c


def reduced_mass_matrix(mech: ClosedLoopMechanism, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Mass matrix in actuated coordinates :math:`G^T M(q) G` (..., na, na) at actuated coordinates ``qa``."""
    qa_f, lead = flatten(qa, mech.na, "actuated coordinates")
    out = np.empty((qa_f.shape[0], mech.na, mech.na))
    for k, s in enumerate(iterate(mech, qa_f, lead, guess)):
        M = pin.crba(mech.model, mech.data, s.q)
        M = np.triu(M) + np.triu(M, 1).T
        out[k] = s.G.T.dot(M).dot(s.G)
    return out.reshape(lead + (mech.na, mech.na))
