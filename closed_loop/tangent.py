r"""Velocities and accelerations on the constraint manifold.

Differentiating :math:`e(q) = 0` once and twice along a motion gives

.. math::  J v = 0, \qquad J a + \dot J v = 0 .

With :math:`J = [J_a\ J_f]` split into actuated and passive columns, the
velocities are :math:`v = G\,\dot q_a` with the tangent basis

.. math::  G = \begin{bmatrix} I_{n_a} \\ G_f \end{bmatrix}, \qquad J_f G_f = -J_a

(rows placed at the actuated and passive velocity indices), and the accelerations

.. math::  a = G\,\ddot q_a + a_0, \qquad a_{0,a} = 0, \quad J_f\,a_{0,f} = -\dot J v .

Both are solves with the closure system :math:`K = [S; -J]` of :mod:`.linalg`,
whose inverse every assembled sample carries:
:math:`v = K^{-1} [\dot q_a; 0] = G \dot q_a` and
:math:`a = K^{-1} [\ddot q_a; \dot J v]`.
:math:`\dot J v` is Pinocchio's closure acceleration residual evaluated with
``a = 0`` (``constraint_acceleration_error`` of the anchor constraints after
``forwardKinematics(q, v, 0)``), which is the exact second time derivative of
:math:`e` along ``v``. Redundant closure rows (``nc > nf``) are handled by the
pseudo-inverse; the systems are consistent by construction.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ._batch import flatten, flatten_like
from .assembly import Assembled, iterate

if TYPE_CHECKING:
    from .mechanism import ClosedLoopMechanism


def basis(mech: ClosedLoopMechanism, Gf: np.ndarray) -> np.ndarray:
    """The full tangent basis G (nv, na) from its passive rows ``Gf`` (nf, na)."""
    G = np.zeros((mech.nv, mech.na))
    G[mech.act_v, np.arange(mech.na)] = 1.0
    G[mech.free_v] = Gf
    return G


def tangent_basis(mech: ClosedLoopMechanism, q: np.ndarray) -> np.ndarray:
    """Tangent bases G (..., nv, na) at configurations ``q`` (..., nq), which should be assembled."""
    flat, lead = flatten(q, mech.nq, "configurations")
    out = np.empty((flat.shape[0], mech.nv, mech.na))
    for k, x in enumerate(flat):
        out[k] = mech._layout.system(mech._position(x)[1]).G
    return out.reshape(lead + (mech.nv, mech.na))


def motion(mech: ClosedLoopMechanism, s: Assembled, dqa: np.ndarray, ddqa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v, a) (nv,) of one assembled sample ``s`` for actuated velocity ``dqa`` and acceleration ``ddqa``."""
    system = s.factor
    v = system.G.dot(dqa)
    return v, system.inverse.dot(mech._bias(s.q, v, ddqa))


def complete(
    mech: ClosedLoopMechanism,
    qa: np.ndarray,
    dqa: np.ndarray,
    ddqa: np.ndarray | None,
    guess: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    r"""Consistent (q (..., nq), v (..., nv), a (..., nv)) for actuated ``qa``, ``dqa``, ``ddqa`` (..., na).

    ``q`` is assembled (:mod:`.assembly`, ``guess`` as there); ``v`` and ``a``
    satisfy :math:`J v = 0` and :math:`J a + \dot J v = 0` with the actuated
    components equal to ``dqa`` and ``ddqa``. With ``ddqa=None`` only ``(q, v)``
    are computed (``a`` is ``None``): the state that forward dynamics starts from.
    """
    qa_f, lead = flatten(qa, mech.na, "actuated coordinates")
    dqa_f = flatten_like(dqa, mech.na, lead, "actuated velocities")
    ddqa_f = None if ddqa is None else flatten_like(ddqa, mech.na, lead, "actuated accelerations")
    n = qa_f.shape[0]
    q, v = np.empty((n, mech.nq)), np.empty((n, mech.nv))
    a = None if ddqa_f is None else np.empty((n, mech.nv))
    for k, s in enumerate(iterate(mech, qa_f, lead, guess)):
        q[k] = s.q
        if a is None:
            v[k] = s.factor.G.dot(dqa_f[k])
        else:
            v[k], a[k] = motion(mech, s, dqa_f[k], ddqa_f[k])
    return (
        q.reshape(lead + (mech.nq,)),
        v.reshape(lead + (mech.nv,)),
        None if a is None else a.reshape(lead + (mech.nv,)),
    )
