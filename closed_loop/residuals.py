r"""Closure residuals for diagnostics.

At a configuration ``q``, velocity ``v`` and acceleration ``a`` of the tree,
the stacked residuals of the closures (:mod:`.closures`) are

.. math::  e(q), \qquad \dot e = J v, \qquad \ddot e = J a + \dot J v

(Pinocchio's ``constraint_position_error``, ``constraint_velocity_error`` and
``constraint_acceleration_error``), in m, m/s, m/s^2 for point closures and
(m, rad), ... for frame closures. A consistent motion has all three zero.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from closed_loop.batch import flatten, flatten_like
from closed_loop.records import Mechanism


class Residuals(NamedTuple):
    """Closure residuals (..., nc) at position, velocity and acceleration level (``None`` if not asked)."""

    position: np.ndarray
    velocity: np.ndarray | None
    acceleration: np.ndarray | None

    def max_abs(self) -> float:
        """Largest absolute component over all levels present."""
        parts = [x for x in self if x is not None and x.size]
        return max((float(np.abs(x).max()) for x in parts), default=0.0)


def residuals(
    mech: Mechanism, q: np.ndarray, v: np.ndarray | None = None, a: np.ndarray | None = None
) -> Residuals:
    """Closure residuals at ``q`` (..., nq) and, if given, ``v`` and ``a`` (..., nv; ``v`` defaults to 0)."""
    q_f, lead = flatten(q, mech.split.nq, "configurations")
    n = q_f.shape[0]
    zeros = np.zeros((n, mech.split.nv))
    v_f = zeros if v is None else flatten_like(v, mech.split.nv, lead, "velocities")
    a_f = zeros if a is None else flatten_like(a, mech.split.nv, lead, "accelerations")
    out = np.zeros((3, n, mech.split.nc))
    for k in range(n):
        out[:, k] = mech.physics.stack.residuals(q_f[k], v_f[k], a_f[k])
    shape = lead + (mech.split.nc,)
    return Residuals(
        out[0].reshape(shape),
        None if v is None else out[1].reshape(shape),
        None if a is None else out[2].reshape(shape),
    )
