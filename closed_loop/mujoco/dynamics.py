r"""Inverse dynamics, hard-constraint forward dynamics and the reduced mass matrix on MuJoCo.

MuJoCo's equations of motion of the cut-open tree with the closure forces read

.. math::  M a + c = \tau_{pass} + S_a^T \tau_a + J^T \lambda

with ``M`` (``mj_fullM`` of ``data.M``), the bias :math:`c` (``qfrc_bias``: Coriolis,
centrifugal and gravity), the passive forces :math:`\tau_{pass}` (``qfrc_passive``:
joint springs :math:`-k(q - q_{ref})` and damping :math:`-d\,v`) and the closure rows
:math:`J`, :math:`\dot J v` of :mod:`.mechanism`; :math:`S_a` selects the actuated dofs,
:math:`S_i` the independent ones (:mod:`.kinematics`; the actuated ones when nothing is free).

* **Inverse dynamics** (:math:`q_i, \dot q_i, \ddot q_i` given): complete to a
  consistent :math:`(q, v, a)` (:mod:`.kinematics`), then the tree force
  :math:`\tau_{tree} = M a + c - \tau_{pass}` (``mj_mulM`` + ``qfrc_bias`` - ``qfrc_passive``,
  the same as ``mj_inverse`` with the equalities disabled) and the KKT least-squares solve
  :math:`[S_i^T\ J^T]\,[\tau_i; \lambda] = \tau_{tree}` (LU when square, i.e. no redundant row, else
  ``numpy.linalg.lstsq``: with redundant closure rows :math:`\tau_i` stays unique, :math:`\lambda` is the
  least-norm one). In independent coordinates this is Eq. (47) of the paper, :math:`\tau_i = G^T \tau_{tree}`;
  a non-zero force on an unactuated independent coordinate says the motion is not its free motion.
  Forces on a free joint are mapped to Pinocchio's axes (:meth:`.coordinates.CoordinateMap.force_from_mujoco`).
* **Forward dynamics with hard constraints** (:math:`q, v` assembled and tangent, :math:`\tau_a`):

  .. math::  \begin{bmatrix} M & -J^T \\ J & 0 \end{bmatrix}
             \begin{bmatrix} a \\ \lambda \end{bmatrix} =
             \begin{bmatrix} S_a^T\tau_a + \tau_{pass} - c \\ -\dot J v \end{bmatrix}

  (LU; redundant rows replaced by the mechanism's rank of independent combinations,
  :func:`independent_combinations`) -- not MuJoCo's soft solver: the exact
  constrained acceleration.
* **Reduced mass matrix**: :math:`G^T M G` (ni x ni), in MuJoCo's independent velocities (Pinocchio's
  when no free joint is independent).

For numerically over-constrained closures the rows :math:`J` are the exact rows :math:`J_F` of
:math:`F = U_r^T e = 0` and :math:`\dot J v` its velocity-product term (:func:`.kinematics.exact_rows`,
:func:`acceleration_rows`), in all three: they are also the directions of the closure forces; the multipliers
of every row are :math:`U_r \lambda_r`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from closed_loop import flatten, flatten_like, least_squares, projection

from closed_loop.mujoco.kinematics import exact_rows, iterate_assembly, iterate_states, mapped_positions, tangent
from closed_loop.mujoco.records import Mechanism


def _massless(mm: Mechanism, f):
    """``f(model, data)`` at the state of ``mm.compiled.data``, placeholder masses removed: 2 f(eps) - f(2 eps) (exact,
    f being linear in the inertias) with the twin model of :func:`~closed_loop.mujoco.builder.doubled_placeholders`."""
    value = f(mm.compiled.model, mm.compiled.data)
    if mm.compiled.twin is None:
        return value
    td = mm.compiled.twin_data
    td.qpos[:], td.qvel[:] = mm.compiled.data.qpos, mm.compiled.data.qvel
    mujoco.mj_fwdPosition(mm.compiled.twin, td)
    mujoco.mj_fwdVelocity(mm.compiled.twin, td)
    return 2.0 * value - f(mm.compiled.twin, td)


def bias_force(mm: Mechanism) -> np.ndarray:
    r""":math:`c - \tau_{pass}` (nv,) at the state of ``mm.compiled.data`` (after ``mj_fwdVelocity``)."""
    return _massless(mm, lambda m, d: d.qfrc_bias - d.qfrc_passive)


def tree_force(mm: Mechanism, qacc: np.ndarray) -> np.ndarray:
    r""":math:`M a + c - \tau_{pass}` (nv,) at the state of ``mm.compiled.data`` (after ``mj_fwdVelocity``)."""

    def f(m, d):
        out = np.empty(mm.split.nv)
        mujoco.mj_mulM(m, d, out, qacc)
        return out + d.qfrc_bias - d.qfrc_passive

    return _massless(mm, f)


def full_mass_matrix(mm: Mechanism) -> np.ndarray:
    """The tree's mass matrix (nv, nv), kg or kg m^2, at the configuration of ``mm.compiled.data``."""

    def f(m, d):
        M = np.empty((mm.split.nv, mm.split.nv))
        mujoco.mj_fullM(m, d, M)
        return M

    return _massless(mm, f)


def inverse_dynamics_independent(mm: Mechanism, qi, dqi, ddqi, guess=None) -> tuple[np.ndarray, np.ndarray]:
    """Generalized forces (..., ni) (N or N m, Pinocchio's axes) on the independent coordinates and closure
    multipliers (..., nc) for the independent motion: positions (..., ni_q), velocities, accelerations (..., ni)."""
    qi_f, lead = flatten(qi, mm.split.ni_q, "independent coordinates")
    dqi_f = flatten_like(dqi, mm.split.ni, lead, "independent velocities")
    ddqi_f = flatten_like(ddqi, mm.split.ni, lead, "independent accelerations")
    n, ni = qi_f.shape[0], mm.split.ni
    out = np.empty((n, ni + mm.split.nc))
    kkt = np.zeros((mm.split.nv, ni + (mm.split.rank if mm.numerics.over_constrained else mm.split.nc)))
    kkt[mm.split.ind_dof, np.arange(ni)] = 1.0
    for k, (qpos, _, qacc, J) in enumerate(iterate_states(mm, qi_f, dqi_f, ddqi_f, guess)):
        kkt[:, ni:] = J.T  # over-constrained: the exact rows J_F, whose multipliers are mapped by U_r
        x = least_squares(kkt, tree_force(mm, qacc))
        if mm.numerics.over_constrained:
            x = np.concatenate((x[:ni], dominant_rows(mm, qpos) @ x[ni:]))
        out[k] = x
        if not mm.split.euclidean:  # forces on free joints: MuJoCo's world axes -> Pinocchio's body axes
            f = np.zeros(mm.split.nv)
            f[mm.split.ind_dof] = out[k, :ni]
            cmap = mm.compiled.map
            out[k, :ni] = cmap.force_from_mujoco(cmap.q_from_mujoco(qpos), f)[mm.mechanism.split.ind_v]
    return out[:, :ni].reshape(lead + (ni,)), out[:, ni:].reshape(lead + (mm.split.nc,))


def independent_combinations(mm: Mechanism, J: np.ndarray, b: np.ndarray):
    """(J_r, b_r, U_r): ``J`` (nc, nv) and ``b`` (nc,) reduced to their r = ``mm.split.rank`` leading row
    combinations :math:`U_r^T J`, :math:`U_r^T b` (SVD; the rank is the mechanism's, :mod:`closed_loop.structure`),
    or ``J``, ``b``, None when no row is redundant. Rows dependent to within the mechanism's ``rank_rtol`` but not
    exactly (closures over-constrained by a CAD tolerance) would otherwise lock the mechanism."""
    if not mm.numerics.redundant:
        return J, b, None
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    r = mm.split.rank
    return sv[:r, None] * Vt[:r], U[:, :r].T @ b, U[:, :r]


def dominant_rows(mm: Mechanism, qpos: np.ndarray) -> np.ndarray:
    r""":math:`U_r` (nc, r) at ``qpos``: the row combinations of over-constrained closures (multipliers of every row
    :math:`U_r \lambda_r`); leaves ``mm.compiled.data`` at ``qpos`` (``mj_kinematics``) -- call it when done with the data."""
    return projection.dominant_basis(mm.closure_terms(qpos)[1], mm.split.rank)


def acceleration_rows(mm: Mechanism, qpos: np.ndarray, qvel: np.ndarray):
    r"""(J_r, b_r, U or None): the independent closure rows and right-hand sides :math:`J_r a = b_r` at (``qpos``,
    ``qvel``), ``mm.compiled.data`` left there after ``mj_fwdVelocity``: the exact rows of :math:`U_r^T e = 0`
    (:func:`.kinematics.exact_rows`) for numerically over-constrained closures, else
    :func:`independent_combinations` of :math:`J, -\dot J v`."""
    if mm.numerics.over_constrained:
        J, b, U = exact_rows(mm, qpos, qvel)
        return J, -b, U
    e, J, bias = mm.closure_terms(qpos, qvel)
    return independent_combinations(mm, J, -bias)


def _hard_acceleration(mm: Mechanism, tau_a: np.ndarray, rows) -> tuple[np.ndarray, np.ndarray]:
    """(a, lambda) at the state of ``mm.compiled.data`` (after ``mj_fwdVelocity``), closure rows ``rows``
    (:func:`acceleration_rows`) there."""
    nv = mm.split.nv
    J, b, U = rows
    nc = J.shape[0]
    K = np.zeros((nv + nc, nv + nc))
    K[:nv, :nv] = full_mass_matrix(mm)
    K[:nv, nv:] = -J.T
    K[nv:, :nv] = J
    rhs = np.empty(nv + nc)
    rhs[:nv] = -bias_force(mm)
    rhs[mm.split.act_dof] += tau_a
    rhs[nv:] = b
    x = least_squares(K, rhs)
    return x[:nv], (x[nv:] if U is None else U @ x[nv:])


def forward_dynamics_tree(mm: Mechanism, qpos, qvel, tau_a) -> tuple[np.ndarray, np.ndarray]:
    """Hard-constraint accelerations qacc (..., nv) and multipliers (..., nc) at assembled ``qpos`` (..., nq),
    tangent ``qvel`` (..., nv), under actuator forces ``tau_a`` (..., na)."""
    q_f, lead = flatten(qpos, mm.split.nq, "configurations")
    v_f = flatten_like(qvel, mm.split.nv, lead, "velocities")
    tau_f = flatten_like(tau_a, mm.split.na, lead, "actuator forces")
    a_out, lam_out = np.empty((q_f.shape[0], mm.split.nv)), np.empty((q_f.shape[0], mm.split.nc))
    for k in range(q_f.shape[0]):
        a_out[k], lam_out[k] = _hard_acceleration(mm, tau_f[k], acceleration_rows(mm, q_f[k], v_f[k]))
    return a_out.reshape(lead + (mm.split.nv,)), lam_out.reshape(lead + (mm.split.nc,))


def forward_dynamics_independent(mm: Mechanism, qi, dqi, tau_a, guess=None, *, pinocchio: bool = True):
    """:func:`forward_dynamics_tree` from the independent state: assemble ``qi`` (..., ni_q), ``v = G dqi``
    (..., ni), then (accelerations (..., nv), multipliers (..., nc)) under ``tau_a`` (..., na); the
    accelerations in Pinocchio's coordinates, or MuJoCo's (qacc) with ``pinocchio=False``."""
    qi_f, lead = flatten(qi, mm.split.ni_q, "independent coordinates")
    dqi_f = flatten_like(dqi, mm.split.ni, lead, "independent velocities")
    tau_f = flatten_like(tau_a, mm.split.na, lead, "actuator forces")
    nv = mm.mechanism.physics.model.nv if pinocchio else mm.split.nv
    a_out, lam_out = np.empty((qi_f.shape[0], nv)), np.empty((qi_f.shape[0], mm.split.nc))
    for k, (qpos, qvel, _, _) in enumerate(iterate_states(mm, qi_f, dqi_f, None, guess)):
        qacc, lam_out[k] = _hard_acceleration(mm, tau_f[k], acceleration_rows(mm, qpos, qvel))
        if pinocchio:
            q = mm.compiled.map.q_from_mujoco(qpos)
            qacc = mm.compiled.map.a_from_mujoco(q, mm.compiled.map.v_from_mujoco(q, qvel), qacc)
        a_out[k] = qacc
    return a_out.reshape(lead + (nv,)), lam_out.reshape(lead + (mm.split.nc,))


def mass_matrix_independent(mm: Mechanism, qi, guess=None) -> np.ndarray:
    r"""Mass matrix in independent coordinates :math:`G^T M G` (..., ni, ni) at independent positions ``qi``, in
    Pinocchio's independent velocities (:math:`T_i^T G^T M G\,T_i`, :math:`T_i` MuJoCo's independent velocities of
    Pinocchio's, the identity but for free joints)."""
    qi_f, lead = flatten(qi, mm.split.ni_q, "independent coordinates")
    out = np.empty((qi_f.shape[0], mm.split.ni, mm.split.ni))
    for k, q in enumerate(iterate_assembly(mm, mapped_positions(mm, qi_f), guess)):
        J = exact_rows(mm, q)[0] if mm.numerics.over_constrained else None
        mm.compiled.data.qpos[:] = q
        mujoco.mj_fwdPosition(mm.compiled.model, mm.compiled.data)
        G = tangent(mm, mm.closure_position()[1] if J is None else J)[0]
        out[k] = G.T @ full_mass_matrix(mm) @ G
        if not mm.split.euclidean:
            T = mm.compiled.map.velocity_matrix(mm.compiled.map.q_from_mujoco(q))
            Ti = T[np.ix_(mm.split.ind_dof, mm.mechanism.split.ind_v)]
            out[k] = Ti.T @ out[k] @ Ti
    return out.reshape(lead + (mm.split.ni, mm.split.ni))
