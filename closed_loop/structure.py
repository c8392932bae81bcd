r"""Which closure rows are independent, which coordinates are independent, and which joints move freely.

At an assembled configuration with closure Jacobian :math:`J` (:math:`n_c \times n_v`):

* **Rank.** One rank-revealing factorization (SVD) with one relative tolerance:
  :math:`r = \#\{\sigma_i > \text{rtol}\,\sigma_1\}`. The :math:`r` rows kept are those
  picked first by a column-pivoted QR of :math:`J^T` (Businger-Golub); the others are
  *redundant* (a planar loop closed by a 3D or 6D closure) or *numerically
  over-constraining* (axes that meet only nearly); every later operation uses the
  kept rows :math:`J_k` only.
* **Free joints.** With the actuated velocities held, the passive velocities
  :math:`v_p` that keep the closures satisfied are the null space of
  :math:`J_{k,p}`; the joints with a component in it move without changing any closure
  (a rod spinning between two balls, a body between coaxial revolutes, a floating base,
  a sprung joint that no loop determines).
* **Independent coordinates.** The :math:`r` *dependent* velocities :math:`D` are
  chosen by a column-pivoted QR of :math:`J_{k,p}` (joints of several velocities with
  :math:`n_q \ne n_v`, e.g. free flyers or balls, are dependent or independent in blocks as a whole,
  :func:`.coordinates.split_blocks`: a block with free motion inside, e.g. a ball-ended rod's
  spin, is independent); the *independent* ones are the
  actuated velocities followed by the remaining passive ones (those the user prefers
  independent are picked last as dependent ones), so that
  :math:`J_{k,D}` (:math:`r \times r`) is regular and every motion is
  :math:`v = G\,\dot q_i`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from scipy.linalg import qr

from closed_loop import coordinates
from closed_loop.errors import FreeJointError

#: Default relative rank tolerance: rows whose singular values fall below 1e-5 of the largest
#: (e.g. a CAD model whose axes meet only to ~3e-7 m: 2e-7..7e-6) count as dependent.
RANK_RTOL = 1e-5


#: singular values below this fraction of the largest are exactly redundant rows (rounding), above it and
#: below ``RANK_RTOL`` numerically over-constraining ones
EXACT_REDUNDANCY = 1e-11


class Structure(NamedTuple):
    """The result of :func:`analyse` (indices into the closure rows and into ``v``)."""

    rank: int
    rows: np.ndarray
    singular_values: np.ndarray
    dependent_v: np.ndarray
    independent_v: np.ndarray
    free_joints: tuple[str, ...]
    passive_rank: int


def over_constraint(singular_values: np.ndarray, rank: int) -> float:
    """The largest dropped singular value (beyond ``rank``) relative to the largest one when it is above
    :data:`EXACT_REDUNDANCY` (rows only numerically dependent: closures over-constrained by a tolerance, e.g.
    from CAD), else 0."""
    sv = np.asarray(singular_values)
    if not (sv.size > rank and sv[0] > 0):
        return 0.0
    worst = float(sv[rank:].max() / sv[0])
    return worst if worst > EXACT_REDUNDANCY else 0.0


def inconsistent(s: Structure) -> bool:
    """Whether the dropped rows of ``s`` are only numerically dependent (:func:`over_constraint`)."""
    return over_constraint(s.singular_values, s.rank) > 0.0


def rank(J: np.ndarray, rtol: float) -> tuple[int, np.ndarray]:
    """(rank, singular values) of ``J`` with the relative tolerance ``rtol``."""
    if J.size == 0:
        return 0, np.zeros(0)
    s = np.linalg.svd(J, compute_uv=False)
    return int(np.count_nonzero(s > rtol * s[0])) if s[0] > 0 else 0, s


def analyse(
    model: pin.Model, J: np.ndarray, act_v: np.ndarray, rtol: float = RANK_RTOL, prefer_v: np.ndarray = ()
) -> Structure:
    """The row and coordinate structure of the closures of ``model`` with Jacobian ``J`` (nc, nv).

    ``prefer_v``: unactuated velocities to make independent if the closures allow it (their columns
    enter the pivoted QR scaled by 1e-9, so that it picks them last).
    """
    nv = model.nv
    r, s = rank(J, rtol)
    if r:
        _, _, piv = qr(J.T, mode="economic", pivoting=True)
        rows = np.sort(piv[:r])
    else:
        rows = np.zeros(0, dtype=int)
    Jk = J[rows]
    passive = np.setdiff1d(np.arange(nv), act_v)
    Jp = Jk[:, passive]
    floor = rtol * (s[0] if s.size else 1.0)
    rp = _count(Jp, floor)
    if rp < r:  # the closures restrict the actuated joints: the caller tells over-constraint from over-actuation
        return Structure(r, rows, s, np.zeros(0, dtype=int), np.asarray(act_v), (), rp)
    free = _free_joints(model, Jp, passive, r)
    optional, seen_blocks = [], []
    passive_set = set(passive.tolist())
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nq != j.nv and j.nv > 1:  # blocks dependent or independent as a whole (coordinates.blocks)
            for block in coordinates.blocks(model, jid):
                vs = [v for v in block if v in passive_set]
                if vs and r and np.linalg.norm(Jk[:, vs]) > floor:
                    seen_blocks.append(vs)
        else:
            optional.extend(v for v in range(j.idx_v, j.idx_v + j.nv) if v in passive_set)
    forced, released = coordinates.split_blocks(Jk, seen_blocks, lambda A: _count(A, floor))
    dependent = list(forced)
    need = r - len(forced)
    if need > 0:
        A = Jk[:, optional]
        if forced:
            Q, _ = np.linalg.qr(Jk[:, forced])
            A = A - Q @ (Q.T @ A)
        A = A * np.where(np.isin(optional, prefer_v), 1e-9, 1.0)
        _, _, piv = qr(A, mode="economic", pivoting=True)
        dependent += [optional[i] for i in piv[:need]]
    if released and _count(Jk[:, dependent], floor) < r:
        names = sorted({model.names[joint_of(model, b[0])] for b in released})
        raise FreeJointError(
            f"joint(s) {', '.join(names)} move without changing any closure within a multi-dof joint, and the other "
            "joints cannot close the loops with it held; write such a joint as 1-dof joints"
        )
    dependent_v = np.sort(np.array(dependent, dtype=int))
    rest = np.setdiff1d(passive, dependent_v)
    independent_v = np.concatenate([np.asarray(act_v, dtype=int), rest]).astype(int)
    return Structure(r, rows, s, dependent_v, independent_v, free, rp)


def _count(A: np.ndarray, floor: float) -> int:
    """Number of singular values of ``A`` above ``floor``."""
    return int(np.count_nonzero(np.linalg.svd(A, compute_uv=False) > floor)) if A.size else 0


def joint_of(model: pin.Model, v: int) -> int:
    """The joint of velocity index ``v``."""
    return next(j for j in range(1, model.njoints) if model.joints[j].idx_v <= v < model.joints[j].idx_v + model.joints[j].nv)


def _free_joints(model: pin.Model, Jp: np.ndarray, passive: np.ndarray, r: int) -> tuple[str, ...]:
    """Joints with a component in the null space of the passive closure Jacobian ``Jp`` of rank ``r``."""
    if passive.size == r:
        return ()
    if Jp.shape[0]:
        _, _, Vt = np.linalg.svd(Jp, full_matrices=True)
        N = Vt[r:].T
    else:
        N = np.eye(passive.size)
    moving = np.linalg.norm(N, axis=1) > 1e-6
    return tuple(sorted({model.names[joint_of(model, int(v))] for v in passive[moving]}))
