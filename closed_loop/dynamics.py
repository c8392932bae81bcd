r"""Inverse and forward dynamics of a closed-loop mechanism, in independent coordinates.

Equations of motion of the cut-open tree with the forces of the kept closure rows
:math:`J` (see :mod:`.mechanism`, :mod:`.structure`):

.. math::  M a + h = S_a^T \tau_a + \tau_s + \tau_d + J^T \lambda .

(:math:`\tau_s`, :math:`\tau_d`: the joints' springs and dampers and the fixed tendons', :mod:`.tendons`;
:math:`J` holds the couplings' joint-space rows too, :mod:`.couplings`.) The independent coordinates :math:`q_i` are the actuated ones followed by the unactuated
ones no closure determines (free joints, floating bases); :math:`S_i` selects them from
``v``. With :math:`K = [S_i; -J]` (square, :mod:`.linalg`) and :math:`G = K^{-1}[:, :n_i]`:

**Inverse dynamics** (given :math:`q_i, \dot q_i, \ddot q_i`): complete to a consistent
:math:`(q, v, a)` (:mod:`.tangent`), :math:`\tau_{tree} = \mathrm{RNEA}(q, v, a) - \tau_s - \tau_d`, and solve
:math:`S_i^T \tau_i + J^T \lambda = \tau_{tree}` for the generalized force :math:`\tau_i` on each
independent coordinate (on an unactuated one, a non-zero value says the motion is not
dynamically consistent):

* ``method="kkt"``: :math:`[S_i^T\ J^T]\,[\tau_i; \lambda] = \tau_{tree}`, one square LU solve;
* ``method="tangent"``: :math:`[\tau_i; -\lambda] = K^{-T} \tau_{tree}` with the inverse the
  assembly computed (first rows: :math:`\tau_i = G^T \tau_{tree}`, virtual work). The fast path.

**Forward dynamics** (given :math:`q, v` on the manifold and :math:`\tau_a`): the accelerations
are :math:`a = G\,\ddot q_i + a_0` with :math:`a_0 = K^{-1} [0; \dot J v]`, and projecting the
equations of motion on the tangent space (:math:`G^T J^T = 0`) gives the reduced system

.. math::  (G^T M G)\,\ddot q_i = G^T (S_a^T \tau_a + \tau_s + \tau_d - h - M a_0),

the true underactuated dynamics (no actuation on the free coordinates). The multipliers
follow from :math:`[0; -\lambda] = K^{-T}(M a + h - S_a^T\tau_a - \tau_s - \tau_d)`. This is
the KKT system of Pinocchio's ``constraintDynamics``, solved on the kept rows only; when every
closure row is kept and unmasked, ``constraintDynamics`` itself is used (proximal solver,
``mech.numerics.proximal``; its multipliers belong to the rigid constraint Jacobian :math:`-J`), since it
cannot drop dependent or masked rows. Multipliers are returned per closure row (nc), zero on
the dropped rows.

**Over-constrained closures** (rows dependent only to within the rank tolerance, e.g. from CAD): the
kept rows are, at every configuration, the projection on the dominant singular subspace of the full
closure Jacobian (:mod:`.constraint_stack`), so nothing depends on which rows were dropped, and the
multipliers of every row are :math:`U_r \lambda`.

**Reduced mass matrix**: :math:`G^T M G` (ni x ni), the kinetic energy metric in independent
coordinates.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from closed_loop.batch import flatten, flatten_like
from closed_loop.assembly import iterate
from closed_loop.errors import ClosedLoopError
from closed_loop.linalg import ClosureSystem, least_squares
from closed_loop.records import Mechanism
from closed_loop.tangent import motion

METHODS = ("kkt", "tangent")
SOLVERS = ("auto", "reduced")


def inverse_dynamics_independent(
    mech: Mechanism,
    qi: np.ndarray,
    dqi: np.ndarray,
    ddqi: np.ndarray,
    method: str = "kkt",
    guess: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalized forces ``tau_i`` (..., ni) on the independent coordinates and multipliers (..., nc).

    Inputs: independent positions (..., ni_q), velocities and accelerations (..., ni) (SI units
    of the joints: m, m/s, m/s^2 or rad, ...). Forces in N (prismatic) or N m.
    """
    if method not in METHODS:
        raise ClosedLoopError(f"unknown inverse-dynamics method {method!r} (choose from {', '.join(METHODS)})")
    ni = mech.split.ni
    qi_f, lead = flatten(qi, mech.split.ind_q.size, "independent coordinates")
    dqi_f = flatten_like(dqi, ni, lead, "independent velocities")
    ddqi_f = flatten_like(ddqi, ni, lead, "independent accelerations")
    model, data, rnea = mech.physics.model, mech.physics.data, pin.rnea
    springs, damping = mech.physics.springs, mech.physics.damping
    spring_matrix = springs.matrix if springs.idx_v.size or springs.tendon_springs else None
    tendon_damping = springs.damping_matrix
    damped = mech.physics.damped
    n = qi_f.shape[0]
    # per sample [tau_i; -lambda], the solution of K^T x = tau_tree (see .linalg); split after the loop
    out = np.empty((n, ni + mech.split.rank))
    kkt = None
    if method == "kkt":
        kkt = np.zeros((mech.split.nv, ni + mech.split.rank))
        kkt[mech.split.ind_v, np.arange(ni)] = 1.0
        closure_columns = kkt[:, ni:]
    bases = np.empty((n, mech.split.nc, mech.split.rank)) if mech.physics.stack.projected else None
    for k, s in enumerate(iterate(mech, qi_f, lead, guess)):
        q, system = s.q, s.factor
        if bases is not None:
            bases[k] = mech.physics.stack.row_basis(q)
        v, a = motion(mech, s, dqi_f[k], ddqi_f[k])
        tau = rnea(model, data, q, v, a)
        if spring_matrix is not None:
            tau -= spring_matrix.dot(q)
            if springs.any_offset:
                tau -= springs.offset
        if damped:
            tau += damping * v
        if tendon_damping is not None:
            tau += tendon_damping.dot(v)
        if kkt is None:
            out[k] = system.inverse.T.dot(tau)
        else:
            np.negative(s.J.T, out=closure_columns)
            out[k] = least_squares(kkt, tau)
    return out[:, :ni].reshape(lead + (ni,)), _multipliers(mech, -out[:, ni:], bases).reshape(lead + (mech.split.nc,))


def _multipliers(mech: Mechanism, lam_kept: np.ndarray, bases: np.ndarray | None = None) -> np.ndarray:
    r"""Multipliers (N, nc) of every closure row from those of the kept rows (N, rank): zero on the dropped rows,
    or, for projected rows (``bases`` (N, nc, rank), :mod:`.constraint_stack`), :math:`U_r \lambda_k`."""
    if mech.split.rank == mech.split.nc:
        return lam_kept
    if bases is not None:
        return np.einsum("nij,nj->ni", bases, lam_kept)
    out = np.zeros((lam_kept.shape[0], mech.split.nc))
    out[:, mech.split.kept_rows] = lam_kept
    return out


def applied_forces(mech: Mechanism, q: np.ndarray, v: np.ndarray, tau_a: np.ndarray) -> np.ndarray:
    r"""Generalized applied force :math:`S_a^T \tau_a + \tau_s(q) + \tau_d(v)` (nv,) of one sample."""
    springs = mech.physics.springs
    tau = springs.matrix.dot(q)  # tau_s = matrix q + offset
    if springs.any_offset:
        tau += springs.offset
    if mech.physics.damped:
        tau -= mech.physics.damping * v
    if springs.damping_matrix is not None:  # fixed tendons' dampers
        tau -= springs.damping_matrix.dot(v)
    tau[mech.split.act_v] += tau_a
    return tau


def forward_dynamics_tree(
    mech: Mechanism, q: np.ndarray, v: np.ndarray, tau_a: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    r"""Accelerations ``a`` (..., nv) and multipliers ``lambda`` (..., nc) for actuator forces ``tau_a`` (..., na).

    ``q`` (..., nq) should be assembled and ``v`` (..., nv) tangent (:math:`J v = 0`),
    e.g. from :meth:`~closed_loop.mechanism.Mechanism.complete`; the
    resulting ``a`` then satisfies :math:`J a + \dot J v = 0` (no Baumgarte terms).
    """
    q_f, lead = flatten(q, mech.split.nq, "configurations")
    v_f = flatten_like(v, mech.split.nv, lead, "velocities")
    tau_f = flatten_like(tau_a, mech.split.na, lead, "actuator forces")
    n = q_f.shape[0]
    a_out, lam_out = np.empty((n, mech.split.nv)), np.empty((n, mech.split.rank))
    bases = np.empty((n, mech.split.nc, mech.split.rank)) if mech.physics.stack.projected else None
    for k in range(n):
        a_out[k], lam_out[k] = _acceleration(mech, q_f[k], v_f[k], tau_f[k])
        if bases is not None:
            bases[k] = mech.physics.stack.row_basis(q_f[k])
    return a_out.reshape(lead + (mech.split.nv,)), _multipliers(mech, lam_out, bases).reshape(lead + (mech.split.nc,))


def forward_dynamics_independent(
    mech: Mechanism, qi: np.ndarray, dqi: np.ndarray, tau_a: np.ndarray, guess: np.ndarray | None = None,
    solver: str = "auto",
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`forward_dynamics_tree` from the independent state: assemble ``qi`` (..., ni_q) (``guess`` as in
    :mod:`.assembly`), ``v = G dqi``, then accelerations (..., nv) and multipliers (..., nc) under ``tau_a`` (..., na).

    ``solver``: ``"auto"`` (``constraintDynamics`` when every row is kept unmasked, else the reduced solve)
    or ``"reduced"`` (always the reduced solve of the module docstring)."""
    if solver not in SOLVERS:
        raise ClosedLoopError(f"unknown forward-dynamics solver {solver!r} (choose from {', '.join(SOLVERS)})")
    qi_f, lead = flatten(qi, mech.split.ind_q.size, "independent coordinates")
    dqi_f = flatten_like(dqi, mech.split.ni, lead, "independent velocities")
    tau_f = flatten_like(tau_a, mech.split.na, lead, "actuator forces")
    n = qi_f.shape[0]
    a_out, lam_out = np.empty((n, mech.split.nv)), np.empty((n, mech.split.rank))
    bases = np.empty((n, mech.split.nc, mech.split.rank)) if mech.physics.stack.projected else None
    for k, s in enumerate(iterate(mech, qi_f, lead, guess)):
        a_out[k], lam_out[k] = _acceleration(mech, s.q, s.factor.G.dot(dqi_f[k]), tau_f[k], s.factor,
                                             solver == "reduced")
        if bases is not None:
            bases[k] = mech.physics.stack.row_basis(s.q)
    return a_out.reshape(lead + (mech.split.nv,)), _multipliers(mech, lam_out, bases).reshape(lead + (mech.split.nc,))


def _acceleration(mech: Mechanism, q: np.ndarray, v: np.ndarray, tau_a: np.ndarray, system: ClosureSystem | None = None,
                  reduced: bool = False):
    """(a (nv,), lambda (rank,)) of one sample by the reduced KKT solve of the module docstring.

    ``system``: the closure system at ``q`` if the caller has it; built here only for the reduced solve."""
    model, data = mech.physics.model, mech.physics.data
    tau = applied_forces(mech, q, v, tau_a)
    if not mech.split.nc:
        return pin.aba(model, data, q, v, tau), np.zeros(0)
    if mech.split.rigid_constraints is not None and not reduced:
        a = pin.constraintDynamics(model, data, q, v, tau, *mech.split.rigid_constraints, mech.numerics.proximal)
        return a, -data.lambda_c
    if system is None:
        system = mech.split.layout.system(mech.physics.stack.position_kept(q)[1])
    M = _mass(model, data, q)
    h = pin.nonLinearEffects(model, data, q, v)
    G, ni = system.G, mech.split.ni
    a0 = system.inverse[:, ni:].dot(mech.physics.stack.bias(q, v))
    rhs = G.T.dot(tau - h - M.dot(a0))
    a = G.dot(np.linalg.solve(G.T.dot(M).dot(G), rhs)) + a0
    lam = -system.inverse.T.dot(M.dot(a) + h - tau)[ni:]
    return a, lam


def _mass(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """The joint-space mass matrix (nv, nv), both triangles (``crba`` fills the upper one)."""
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def mass_matrix_independent(mech: Mechanism, qi: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Mass matrix in independent coordinates :math:`G^T M(q) G` (..., ni, ni) at independent coordinates ``qi``."""
    qi_f, lead = flatten(qi, mech.split.ind_q.size, "independent coordinates")
    out = np.empty((qi_f.shape[0], mech.split.ni, mech.split.ni))
    for k, s in enumerate(iterate(mech, qi_f, lead, guess)):
        out[k] = s.G.T.dot(_mass(mech.physics.model, mech.physics.data, s.q)).dot(s.G)
    return out.reshape(lead + (mech.split.ni, mech.split.ni))
