r"""Linear joint springs (Pinocchio models have no joint stiffness).

A :class:`JointSpring` on a 1-dof joint (prismatic or revolute, ``nq = nv = 1``)
exerts the generalized force

.. math::  \tau_{s} = -k\,(q - q_0)

(N for a prismatic joint with ``k`` in N/m; N m for a revolute joint with ``k``
in N m/rad). The equations of motion of the tree then read
:math:`M a + h = S^T \tau_a + \tau_s + J^T \lambda`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import MechanismError


@dataclass(frozen=True)
class JointSpring:
    """Spring of stiffness ``stiffness`` (N/m or N m/rad) pulling ``joint`` back to ``rest`` (m or rad)."""

    joint: str
    stiffness: float
    rest: float = 0.0


class SpringSet:
    """The springs of a model, gathered into index and value arrays for a vectorized force."""

    def __init__(self, model: pin.Model, springs: Sequence[JointSpring]):
        idx_q, idx_v, k, rest = [], [], [], []
        for s in springs:
            if not isinstance(s, JointSpring):
                raise MechanismError(f"spring {s!r} is not a JointSpring")
            jid = joint_id(model, s.joint, "spring")
            joint = model.joints[jid]
            if joint.nq != 1 or joint.nv != 1:
                raise MechanismError(f"spring on joint {s.joint!r}: only 1-dof joints (nq = nv = 1) can carry a spring")
            for name, value in (("stiffness", s.stiffness), ("rest", s.rest)):
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                    raise MechanismError(f"spring on joint {s.joint!r}: {name} must be a finite number, got {value!r}")
            if s.stiffness < 0.0:
                raise MechanismError(f"spring on joint {s.joint!r}: stiffness must be >= 0, got {s.stiffness}")
            if joint.idx_v in idx_v:
                raise MechanismError(f"joint {s.joint!r} carries two springs")
            idx_q.append(joint.idx_q)
            idx_v.append(joint.idx_v)
            k.append(float(s.stiffness))
            rest.append(float(s.rest))
        self.springs = tuple(springs)
        self.idx_q = np.array(idx_q, dtype=int)
        self.idx_v = np.array(idx_v, dtype=int)
        self.stiffness = np.array(k)
        self.rest = np.array(rest)
        # tau_s = matrix q + offset, the same force as one product (for the per-sample loops)
        self.matrix = np.zeros((model.nv, model.nq))
        self.matrix[self.idx_v, self.idx_q] = -self.stiffness
        self.offset = np.zeros(model.nv)
        self.offset[self.idx_v] = self.stiffness * self.rest
        self.any_offset = bool(np.any(self.offset))

    def force(self, q: np.ndarray, nv: int) -> np.ndarray:
        r"""Generalized spring force :math:`\tau_s` (nv,) at configuration ``q`` (nq,)."""
        tau = np.zeros(nv)
        if self.idx_v.size:
            tau[self.idx_v] = -self.stiffness * (q[self.idx_q] - self.rest)
        return tau


def joint_id(model: pin.Model, name: str, what: str) -> int:
    """Index of the joint ``name`` of ``model`` (not the universe), or a :class:`MechanismError`."""
    if not isinstance(name, str) or not model.existJointName(name) or model.getJointId(name) == 0:
        raise MechanismError(f"{what}: unknown joint {name!r}")
    return int(model.getJointId(name))
