r"""Assembly and motion completion on MuJoCo alone (no Pinocchio kinematics).

**Assembly** (given the actuated coordinates :math:`q_a`): Newton on the closure
residual with the actuated coordinates fixed,

.. math::  \delta v_f = -J_f^{+}\, e(q), \qquad q \leftarrow q \oplus \delta v

(``mj_integratePos``; :math:`J_f` the columns of the passive dofs, :math:`^+` the
least-squares solution, so redundant closure rows are fine), until every residual
component is at most ``tolerance``. Every sample starts from the same prediction, the
assembled reference configuration moved along its tangent,
:math:`q_{ref} \oplus G_{ref} (q_a - q_{a,ref})`, so that results depend on the
sample only, never on the order of a batch.

**Completion** (given :math:`\dot q_a, \ddot q_a`): :math:`J v = 0` and
:math:`J a + \dot J v = 0` with :math:`v_a = \dot q_a`, :math:`a_a = \ddot q_a`:

.. math::  v = G \dot q_a,\quad G = \begin{bmatrix} I \\ -J_f^{+} J_a \end{bmatrix}, \qquad
           a_f = -J_f^{+} (J_a \ddot q_a + \dot J v) .
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from closed_loop.batch import flatten, flatten_like

from .errors import MujocoAssemblyError, MujocoError

if TYPE_CHECKING:
    from .mechanism import MujocoMechanism


def solve(A: np.ndarray, b: np.ndarray, regular: bool = True) -> np.ndarray:
    """``A x = b``: LU when ``A`` is square and ``regular`` is true, else (or when LU fails) the
    least-squares, least-norm solution. A square passive Jacobian J_f is regular wherever the mechanism
    is assembled (else :func:`tangent` refuses it); a square KKT matrix only when the closure rows are
    independent (:func:`independent_rows`)."""
    if regular and A.shape[0] == A.shape[1]:
        try:
            return np.linalg.solve(A, b)
        except np.linalg.LinAlgError:
            pass
    return np.linalg.lstsq(A, b, rcond=None)[0]


def independent_rows(mm: MujocoMechanism) -> bool:
    """Whether the closure rows are linearly independent at the assembled reference (cached on ``mm``):
    redundant rows (a planar loop closed by a 3D point, a weld on a ball) make square KKT systems singular."""
    flag = getattr(mm, "_independent_rows", None)
    if flag is None:
        q_ref = _reference(mm)[0]
        J = mm.closure_terms(q_ref)[1]
        sv = np.linalg.svd(J, compute_uv=False)
        flag = mm._independent_rows = bool(sv.size == 0 or np.sum(sv > 1e-10 * sv[0]) == mm.nc)
    return flag


def tangent(mm: MujocoMechanism, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G (nv, na), J_f^+ (nf, nc)) of closure Jacobian ``J`` (nc, nv); one SVD of J_f gives the
    pseudo-inverse and the rank (relative tolerance 1e-10), and a rank below nf is refused."""
    Jf = J[:, mm.free_dof]
    if Jf.size:
        U, sv, Vt = np.linalg.svd(Jf, full_matrices=False)
        rank = int(np.sum(sv > 1e-10 * sv[0]))
        pinv = (Vt[:rank].T / sv[:rank]) @ U[:, :rank].T
    else:
        rank, pinv = 0, np.zeros((Jf.shape[1], Jf.shape[0]))
    if rank < mm.free_dof.size:
        raise MujocoError("the closures leave a passive degree of freedom free at this configuration (singular)")
    G = np.zeros((mm.nv, mm.na))
    G[mm.act_dof] = np.eye(mm.na)
    G[mm.free_dof] = -pinv @ J[:, mm.act_dof]
    return G, pinv


def _newton(mm: MujocoMechanism, qpos: np.ndarray, qa: np.ndarray, index: int) -> np.ndarray:
    qpos = qpos.copy()
    qpos[mm.act_qpos] = qa
    step = np.zeros(mm.nv)
    worst = np.inf
    for _ in range(mm.max_iterations + 1):
        e, J, _ = mm.closure_terms(qpos)
        worst = float(np.abs(e).max()) if e.size else 0.0
        if worst <= mm.tolerance:
            return qpos
        if not np.isfinite(worst):
            break
        step[mm.free_dof] = -solve(J[:, mm.free_dof], e)
        mujoco.mj_integratePos(mm.model, qpos, step, 1.0)
    raise MujocoAssemblyError(
        f"sample {index}: the closures cannot be closed (residual {worst:.3g} after "
        f"{mm.max_iterations} Newton steps; out of reach?)", index=index, residual=worst,
    )  # fmt: skip


def _reference(mm: MujocoMechanism) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(assembled reference qpos, its actuated coordinates, its tangent basis), cached on ``mm``."""
    key = mm.qpos_reference.tobytes()
    cached = getattr(mm, "_reference_cache", None)
    if cached is None or cached[0] != key:
        q0 = mm.qpos_reference
        q = _newton(mm, q0, q0[mm.act_qpos], 0)
        _, J, _ = mm.closure_terms(q)
        cached = (key, q, q[mm.act_qpos].copy(), tangent(mm, J)[0])
        mm._reference_cache = cached
    return cached[1], cached[2], cached[3]


def iterate_assembly(mm: MujocoMechanism, qa_f: np.ndarray, guess: np.ndarray | None = None) -> Iterator[np.ndarray]:
    """Assembled qpos of each row of ``qa_f`` (N, na); ``guess`` (nq,) or (N, nq) replaces the prediction."""
    q_ref, qa_ref, G_ref = _reference(mm)
    if guess is not None:
        guess = np.asarray(guess, dtype=float)
        if guess.shape not in ((mm.nq,), (qa_f.shape[0], mm.nq)) or not np.isfinite(guess).all():
            raise MujocoError(f"guess must be finite with shape ({mm.nq},) or ({qa_f.shape[0]}, {mm.nq})")
        guess = np.broadcast_to(guess, (qa_f.shape[0], mm.nq))
    for k, qa in enumerate(qa_f):
        if guess is None:
            start = q_ref.copy()
            mujoco.mj_integratePos(mm.model, start, G_ref @ (qa - qa_ref), 1.0)
        else:
            start = guess[k]
        yield _newton(mm, start, qa, k)


def assemble(mm: MujocoMechanism, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Assembled configurations qpos (..., nq) at actuated coordinates ``qa`` (..., na)."""
    qa_f, lead = flatten(qa, mm.na, "actuated coordinates")
    out = np.array(list(iterate_assembly(mm, qa_f, guess))).reshape(lead + (mm.nq,))
    return out


def complete(mm: MujocoMechanism, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray | None = None,
             guess: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:  # fmt: skip
    """Consistent (qpos (..., nq), qvel (..., nv), qacc (..., nv) or None) from the actuated motion (..., na)."""
    qa_f, lead = flatten(qa, mm.na, "actuated coordinates")
    dqa_f = flatten_like(dqa, mm.na, lead, "actuated velocities")
    ddqa_f = None if ddqa is None else flatten_like(ddqa, mm.na, lead, "actuated accelerations")
    n = qa_f.shape[0]
    q_out, v_out, a_out = np.empty((n, mm.nq)), np.empty((n, mm.nv)), np.empty((n, mm.nv))
    for k, q in enumerate(iterate_assembly(mm, qa_f, guess)):
        q_out[k], v_out[k], a = state(mm, q, dqa_f[k], None if ddqa_f is None else ddqa_f[k])
        if a is not None:
            a_out[k] = a
    shape = lead + (mm.nv,)
    return q_out.reshape(lead + (mm.nq,)), v_out.reshape(shape), None if ddqa is None else a_out.reshape(shape)


def state(mm: MujocoMechanism, qpos: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray | None):
    """(qpos, qvel, qacc or None) of one assembled sample; leaves ``mm.data`` at (qpos, qvel) after
    ``mj_fwdPosition`` + ``mj_fwdVelocity`` (so its M, bias and passive forces are current)."""
    m, d = mm.model, mm.data
    d.qpos[:] = qpos
    mujoco.mj_fwdPosition(m, d)
    J = mm.closure_position()[1]
    G, pinv = tangent(mm, J)
    qvel = G @ dqa
    d.qvel[:] = qvel
    mujoco.mj_fwdVelocity(m, d)
    if ddqa is None:
        return qpos, qvel, None
    qacc = np.zeros(mm.nv)
    qacc[mm.act_dof] = ddqa
    qacc[mm.free_dof] = -pinv @ (J[:, mm.act_dof] @ ddqa + mm.closure_bias())
    return qpos, qvel, qacc
