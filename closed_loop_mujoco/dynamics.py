r"""Inverse dynamics, hard-constraint forward dynamics and the reduced mass matrix on MuJoCo.

MuJoCo's equations of motion of the cut-open tree with the closure forces read

.. math::  M a + c = \tau_{pass} + S^T \tau_a + J^T \lambda

with ``M`` (``mj_fullM`` of ``data.M``), the bias :math:`c` (``qfrc_bias``: Coriolis,
centrifugal and gravity), the passive forces :math:`\tau_{pass}` (``qfrc_passive``:
joint springs :math:`-k(q - q_{ref})` and damping) and the closure rows
:math:`J`, :math:`\dot J v` of :mod:`.mechanism`; :math:`S` selects the actuated dofs.

* **Inverse dynamics** (:math:`q_a, \dot q_a, \ddot q_a` given): complete to a
  consistent :math:`(q, v, a)` (:mod:`.kinematics`), then the tree force
  :math:`\tau_{tree} = M a + c - \tau_{pass}` (``mj_mulM`` + ``qfrc_bias`` - ``qfrc_passive``,
  the same as ``mj_inverse`` with the equalities disabled) and the KKT least-squares solve
  :math:`[S^T\ J^T]\,[\tau_a; \lambda] = \tau_{tree}` (LU when square and the rows independent, else ``numpy.linalg.lstsq``:
  with redundant closure rows ``tau_a`` stays unique, ``lambda`` is the least-norm one).
  In actuated coordinates this is Eq. (47) of the paper, :math:`\tau_a = G^T \tau_{tree}`.
* **Forward dynamics with hard constraints** (:math:`q, v` assembled and tangent, :math:`\tau_a`):

  .. math::  \begin{bmatrix} M & -J^T \\ J & 0 \end{bmatrix}
             \begin{bmatrix} a \\ \lambda \end{bmatrix} =
             \begin{bmatrix} S^T\tau_a + \tau_{pass} - c \\ -\dot J v \end{bmatrix}

  (least squares as above) -- not MuJoCo's soft solver: the exact constrained acceleration.
* **Reduced mass matrix**: :math:`G^T M G` (na x na), invariant under the change of
  velocity coordinates (:mod:`.coordinates`), so equal to Pinocchio's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from closed_loop.batch import flatten, flatten_like

from .kinematics import independent_rows, iterate_assembly, solve, state, tangent

if TYPE_CHECKING:
    from .mechanism import MujocoMechanism


def tree_force(mm: MujocoMechanism, qacc: np.ndarray) -> np.ndarray:
    r""":math:`M a + c - \tau_{pass}` (nv,) at the state of ``mm.data`` (after ``mj_fwdVelocity``)."""
    out = np.empty(mm.nv)
    mujoco.mj_mulM(mm.model, mm.data, out, qacc)
    return out + mm.data.qfrc_bias - mm.data.qfrc_passive


def full_mass_matrix(mm: MujocoMechanism) -> np.ndarray:
    """The tree's mass matrix (nv, nv), kg or kg m^2, at the configuration of ``mm.data``."""
    M = np.empty((mm.nv, mm.nv))
    mujoco.mj_fullM(mm.model, mm.data, M)
    return M


def inverse_dynamics(mm: MujocoMechanism, qa, dqa, ddqa, guess=None) -> tuple[np.ndarray, np.ndarray]:
    """Actuator forces (..., na) (N or N m) and closure multipliers (..., nc) for the actuated motion (..., na)."""
    qa_f, lead = flatten(qa, mm.na, "actuated coordinates")
    dqa_f = flatten_like(dqa, mm.na, lead, "actuated velocities")
    ddqa_f = flatten_like(ddqa, mm.na, lead, "actuated accelerations")
    n, na = qa_f.shape[0], mm.na
    out = np.empty((n, na + mm.nc))
    kkt = np.zeros((mm.nv, na + mm.nc))
    kkt[mm.act_dof, np.arange(na)] = 1.0
    regular = independent_rows(mm)
    for k, q in enumerate(iterate_assembly(mm, qa_f, guess)):
        _, _, qacc = state(mm, q, dqa_f[k], ddqa_f[k])
        kkt[:, na:] = mm.closure_position()[1].T
        out[k] = solve(kkt, tree_force(mm, qacc), regular)
    return out[:, :na].reshape(lead + (na,)), out[:, na:].reshape(lead + (mm.nc,))


def _hard_acceleration(mm: MujocoMechanism, tau_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a, lambda) at the state of ``mm.data`` (after ``mj_fwdVelocity``)."""
    nv, nc, d = mm.nv, mm.nc, mm.data
    J = mm.closure_position()[1]
    K = np.zeros((nv + nc, nv + nc))
    K[:nv, :nv] = full_mass_matrix(mm)
    K[:nv, nv:] = -J.T
    K[nv:, :nv] = J
    rhs = np.empty(nv + nc)
    rhs[:nv] = d.qfrc_passive - d.qfrc_bias
    rhs[mm.act_dof] += tau_a
    rhs[nv:] = -mm.closure_bias()
    x = solve(K, rhs, independent_rows(mm))
    return x[:nv], x[nv:]


def forward_dynamics(mm: MujocoMechanism, qpos, qvel, tau_a) -> tuple[np.ndarray, np.ndarray]:
    """Hard-constraint accelerations qacc (..., nv) and multipliers (..., nc) at assembled ``qpos`` (..., nq),
    tangent ``qvel`` (..., nv), under actuator forces ``tau_a`` (..., na)."""
    q_f, lead = flatten(qpos, mm.nq, "configurations")
    v_f = flatten_like(qvel, mm.nv, lead, "velocities")
    tau_f = flatten_like(tau_a, mm.na, lead, "actuator forces")
    a_out, lam_out = np.empty((q_f.shape[0], mm.nv)), np.empty((q_f.shape[0], mm.nc))
    m, d = mm.model, mm.data
    for k in range(q_f.shape[0]):
        d.qpos[:], d.qvel[:] = q_f[k], v_f[k]
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        a_out[k], lam_out[k] = _hard_acceleration(mm, tau_f[k])
    return a_out.reshape(lead + (mm.nv,)), lam_out.reshape(lead + (mm.nc,))


def actuated_forward_dynamics(mm: MujocoMechanism, qa, dqa, tau_a, guess=None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`forward_dynamics` from the actuated state: assemble ``qa`` (..., na), ``v = G dqa``, then
    (qacc (..., nv), multipliers (..., nc)) under ``tau_a`` (..., na)."""
    qa_f, lead = flatten(qa, mm.na, "actuated coordinates")
    dqa_f = flatten_like(dqa, mm.na, lead, "actuated velocities")
    tau_f = flatten_like(tau_a, mm.na, lead, "actuator forces")
    a_out, lam_out = np.empty((qa_f.shape[0], mm.nv)), np.empty((qa_f.shape[0], mm.nc))
    for k, q in enumerate(iterate_assembly(mm, qa_f, guess)):
        state(mm, q, dqa_f[k], None)
        a_out[k], lam_out[k] = _hard_acceleration(mm, tau_f[k])
    return a_out.reshape(lead + (mm.nv,)), lam_out.reshape(lead + (mm.nc,))


def reduced_mass_matrix(mm: MujocoMechanism, qa, guess=None) -> np.ndarray:
    """Mass matrix in actuated coordinates :math:`G^T M G` (..., na, na) at actuated coordinates ``qa``."""
    qa_f, lead = flatten(qa, mm.na, "actuated coordinates")
    out = np.empty((qa_f.shape[0], mm.na, mm.na))
    for k, q in enumerate(iterate_assembly(mm, qa_f, guess)):
        mm.data.qpos[:] = q
        mujoco.mj_fwdPosition(mm.model, mm.data)
        G = tangent(mm, mm.closure_position()[1])[0]
        out[k] = G.T @ full_mass_matrix(mm) @ G
    return out.reshape(lead + (mm.na, mm.na))
