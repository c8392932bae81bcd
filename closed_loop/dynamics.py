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
* ``method="tangent"``: the projection on the tangent space,
  :math:`\tau_a = G^T \tau_{tree}` (virtual work: :math:`G^T J^T = 0`), and
  :math:`J_f^T \lambda = \tau_{tree,f}`.

**Forward dynamics** (given :math:`q, v, \tau_a`): Pinocchio's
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
from .tangent import basis, motion

if TYPE_CHECKING:
    from .mechanism import ClosedLoopMechanism

METHODS = ("kkt", "tangent")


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
    model, data, na, act_v, free_v = mech.model, mech.data, mech.na, mech.act_v, mech.free_v
    springs = mech.springs
    n = qa_f.shape[0]
    tau_out, lam_out = np.empty((n, na)), np.empty((n, mech.nc))
    kkt = np.zeros((mech.nv, na + mech.nc))
    kkt[act_v, np.arange(na)] = 1.0
    for k, s in enumerate(iterate(mech, qa_f, lead, guess)):
        v, a = motion(mech, s, dqa_f[k], ddqa_f[k])
        tau = pin.rnea(model, data, s.q, v, a)
        if springs.idx_v.size:
            tau[springs.idx_v] += springs.stiffness * (s.q[springs.idx_q] - springs.rest)
        if method == "kkt":
            kkt[:, na:] = s.J.T
            x = least_squares(kkt, tau)
            tau_out[k], lam_out[k] = x[:na], x[na:]
        else:
            tau_f = tau[free_v]
            tau_out[k] = tau[act_v] + s.Gf.T @ tau_f
            lam_out[k] = s.factor.solve_transpose(tau_f)
    return tau_out.reshape(lead + (na,)), lam_out.reshape(lead + (mech.nc,))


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
    model, data = mech.model, mech.data
    n = q_f.shape[0]
    a_out, lam_out = np.empty((n, mech.nv)), np.empty((n, mech.nc))
    for k in range(n):
        tau = mech.springs.force(q_f[k], mech.nv)
        tau[mech.act_v] += tau_f[k]
        if mech.nc:
            a_out[k] = pin.constraintDynamics(model, data, q_f[k], v_f[k], tau, mech._rcms, mech._rcds, mech.proximal)
            lam_out[k] = -data.lambda_c
        else:
            a_out[k] = pin.aba(model, data, q_f[k], v_f[k], tau)
    return a_out.reshape(lead + (mech.nv,)), lam_out.reshape(lead + (mech.nc,))


def reduced_mass_matrix(mech: ClosedLoopMechanism, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Mass matrix in actuated coordinates :math:`G^T M(q) G` (..., na, na) at actuated coordinates ``qa``."""
    qa_f, lead = flatten(qa, mech.na, "actuated coordinates")
    out = np.empty((qa_f.shape[0], mech.na, mech.na))
    for k, s in enumerate(iterate(mech, qa_f, lead, guess)):
        M = pin.crba(mech.model, mech.data, s.q)
        M = np.triu(M) + np.triu(M, 1).T
        G = basis(mech, s.Gf)
        out[k] = G.T @ M @ G
    return out.reshape(lead + (mech.na, mech.na))
