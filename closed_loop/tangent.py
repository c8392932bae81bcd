r"""Velocities and accelerations on the constraint manifold.

Differentiating :math:`e(q) = 0` once and twice along a motion gives

.. math::  J v = 0, \qquad J a + \dot J v = 0 .

(:math:`J` the kept rows, :mod:`.structure`). With :math:`J = [J_a\ J_f]` split into
independent (index a) and dependent (index f) columns, the
velocities are :math:`v = G\,\dot q_a` with the tangent basis

.. math::  G = \begin{bmatrix} I_{n_a} \\ G_f \end{bmatrix}, \qquad J_f G_f = -J_a

(rows placed at the independent and dependent velocity indices), and the accelerations

.. math::  a = G\,\ddot q_a + a_0, \qquad a_{0,a} = 0, \quad J_f\,a_{0,f} = -\dot J v .

Both are solves with the closure system :math:`K = [S; -J]` of :mod:`.linalg`,
whose inverse every assembled sample carries:
:math:`v = K^{-1} [\dot q_a; 0] = G \dot q_a` and
:math:`a = K^{-1} [\ddot q_a; \dot J v]`.
:math:`\dot J v` is Pinocchio's closure acceleration residual evaluated with
``a = 0`` (``constraint_acceleration_error`` of the anchor constraints after
``forwardKinematics(q, v, 0)``), which is the exact second time derivative of
:math:`e` along ``v``. Redundant closure rows are dropped before (:mod:`.structure`),
so :math:`K` is square.
"""

from __future__ import annotations

import numpy as np

from closed_loop.batch import flatten, flatten_like
from closed_loop.assembly import Assembled, iterate
from closed_loop.records import Mechanism


def tangent_basis(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """Tangent bases G (..., nv, ni) at configurations ``q`` (..., nq), which should be assembled."""
    flat, lead = flatten(q, mech.split.nq, "configurations")
    out = np.empty((flat.shape[0], mech.split.nv, mech.split.ni))
    for k, x in enumerate(flat):
        out[k] = mech.split.layout.system(mech.physics.stack.position_kept(x)[1]).G
    return out.reshape(lead + (mech.split.nv, mech.split.ni))


def motion(mech: Mechanism, s: Assembled, dqi: np.ndarray, ddqi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v, a) (nv,) of one assembled sample ``s`` for independent velocity ``dqi`` and acceleration ``ddqi``."""
    system = s.factor
    v = system.G.dot(dqi)
    return v, system.inverse.dot(mech.physics.stack.bias(s.q, v, ddqi))


def complete(
    mech: Mechanism,
    qi: np.ndarray,
    dqi: np.ndarray,
    ddqi: np.ndarray | None,
    guess: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    r"""Consistent (q (..., nq), v (..., nv), a (..., nv)) for independent ``qi`` (..., ni_q), ``dqi``, ``ddqi`` (..., ni).

    ``q`` is assembled (:mod:`.assembly`, ``guess`` as there); ``v`` and ``a``
    satisfy :math:`J v = 0` and :math:`J a + \dot J v = 0` with the independent
    components equal to ``dqi`` and ``ddqi``. With ``ddqi=None`` only ``(q, v)``
    are computed (``a`` is ``None``): the state that forward dynamics starts from.
    """
    qi_f, lead = flatten(qi, mech.split.ind_q.size, "independent coordinates")
    dqi_f = flatten_like(dqi, mech.split.ni, lead, "independent velocities")
    ddqi_f = None if ddqi is None else flatten_like(ddqi, mech.split.ni, lead, "independent accelerations")
    n = qi_f.shape[0]
    q, v = np.empty((n, mech.split.nq)), np.empty((n, mech.split.nv))
    a = None if ddqi_f is None else np.empty((n, mech.split.nv))
    for k, s in enumerate(iterate(mech, qi_f, lead, guess)):
        q[k] = s.q
        if a is None:
            v[k] = s.factor.G.dot(dqi_f[k])
        else:
            v[k], a[k] = motion(mech, s, dqi_f[k], ddqi_f[k])
    return (
        q.reshape(lead + (mech.split.nq,)),
        v.reshape(lead + (mech.split.nv,)),
        None if a is None else a.reshape(lead + (mech.split.nv,)),
    )
