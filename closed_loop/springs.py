r"""Linear joint springs (Pinocchio models have no joint stiffness) and viscous joint dampers.

A :class:`JointSpring` on a 1-dof joint (prismatic or revolute, ``nq = nv = 1``)
exerts the generalized force

.. math::  \tau_{s} = -k\,(q - q_0)

(N for a prismatic joint with ``k`` in N/m; N m for a revolute joint with ``k``
in N m/rad). A :class:`JointDamper` on any joint exerts :math:`\tau_d = -d\,v` on each of
its velocities (``d`` in N s/m or N m s/rad); without one, a joint keeps the damping of the
Pinocchio model (``model.damping``, e.g. from an MJCF ``damping`` attribute). The equations of
motion of the tree then read :math:`M a + h = S^T \tau_a + \tau_s + \tau_d + J^T \lambda`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from closed_loop.errors import MechanismError, nearest_names, shown


@dataclass(frozen=True)
class JointSpring:
    """Spring of stiffness ``stiffness`` (N/m or N m/rad) pulling ``joint`` back to ``rest`` (m or rad)."""

    joint: str
    stiffness: float
    rest: float = 0.0


@dataclass(frozen=True)
class JointDamper:
    """Viscous damper of coefficient ``coefficient`` (N s/m or N m s/rad) on every velocity of ``joint``."""

    joint: str
    coefficient: float


def damping_vector(model: pin.Model, dampers: Sequence[JointDamper]) -> np.ndarray:
    """Damping coefficient per velocity (nv,): ``model.damping``, replaced on the joints of ``dampers``."""
    d = np.array(model.damping, dtype=float).reshape(-1) if len(model.damping) == model.nv else np.zeros(model.nv)
    seen = set()
    for damper in dampers:
        if not isinstance(damper, JointDamper):
            raise MechanismError(f"damper {damper!r} is not a JointDamper")
        c = number(damper.coefficient, f"damper on joint {damper.joint!r}: coefficient")
        if c < 0.0:
            raise MechanismError(f"damper on joint {damper.joint!r}: coefficient must be >= 0, got {c:g}")
        jid = joint_id(model, damper.joint, "damper")
        if jid in seen:
            raise MechanismError(f"joint {damper.joint!r} carries two dampers")
        seen.add(jid)
        j = model.joints[jid]
        d[j.idx_v : j.idx_v + j.nv] = c
    if not np.all(np.isfinite(d)) or np.any(d < 0):
        raise MechanismError("the model's joint damping must be finite and >= 0")
    return d


def number(value, what: str) -> float:
    """``value`` as a finite float, or a one-line :class:`MechanismError` naming ``what``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MechanismError(f"{what} must be a finite number, got {shown(value)}")
    try:
        x = float(value)
    except OverflowError:
        raise MechanismError(f"{what} must be a finite number, got an integer of {len(str(abs(value)))} digits") from None
    if not math.isfinite(x):
        raise MechanismError(f"{what} must be a finite number, got {shown(value)}")
    return x


class SpringSet:
    """The springs of a model, gathered into index and value arrays for a vectorized force; with the fixed
    tendons' springs (in ``matrix``, ``offset``) and dampers (``damping_matrix`` (nv, nv) or None,
    :math:`\tau = -D v`) of :mod:`.tendons`."""

    def __init__(self, model: pin.Model, springs: Sequence[JointSpring], tendons: Sequence = ()):
        idx_q, idx_v, k, rests = [], [], [], []
        for s in springs:
            if not isinstance(s, JointSpring):
                raise MechanismError(f"spring {s!r} is not a JointSpring")
            jid = joint_id(model, s.joint, "spring")
            joint = model.joints[jid]
            if joint.nq != 1 or joint.nv != 1:
                raise MechanismError(f"spring on joint {s.joint!r}: only 1-dof joints with nq = nv = 1 (not an unbounded revolute) can carry a spring")
            stiffness = number(s.stiffness, f"spring on joint {s.joint!r}: stiffness")
            rest_value = number(s.rest, f"spring on joint {s.joint!r}: rest")
            if stiffness < 0.0:
                raise MechanismError(f"spring on joint {s.joint!r}: stiffness must be >= 0, got {s.stiffness}")
            if joint.idx_v in idx_v:
                raise MechanismError(f"joint {s.joint!r} carries two springs")
            idx_q.append(joint.idx_q)
            idx_v.append(joint.idx_v)
            k.append(stiffness)
            rests.append(rest_value)
        self.springs = tuple(springs)
        self.idx_q = np.array(idx_q, dtype=int)
        self.idx_v = np.array(idx_v, dtype=int)
        self.stiffness = np.array(k)
        self.rest = np.array(rests)
        # tau_s = matrix q + offset, the same force as one product (for the per-sample loops)
        self.matrix = np.zeros((model.nv, model.nq))
        self.matrix[self.idx_v, self.idx_q] = -self.stiffness
        self.offset = np.zeros(model.nv)
        self.offset[self.idx_v] = self.stiffness * self.rest
        # fixed tendons (closed_loop.tendons): their springs join the matrix and offset, their dampers make a matrix
        from closed_loop.tendons import tendon_terms

        self.tendons = tuple(tendons)
        K, o, self.damping_matrix = tendon_terms(model, self.tendons)
        self.matrix += K
        self.offset += o
        self.tendon_springs = bool(np.any(K))
        self.any_offset = bool(np.any(self.offset))

    def force(self, q: np.ndarray, nv: int) -> np.ndarray:
        r"""Generalized spring force :math:`\tau_s` (nv,) at configuration ``q`` (nq,)."""
        if self.tendon_springs:  # the matrix holds the joints' springs and the tendons'
            return self.matrix.dot(q) + self.offset
        tau = np.zeros(nv)
        if self.idx_v.size:
            tau[self.idx_v] = -self.stiffness * (q[self.idx_q] - self.rest)
        return tau


def joint_id(model: pin.Model, name: str, what: str) -> int:
    """Index of the joint ``name`` of ``model`` (not the universe), or a :class:`MechanismError`."""
    if not isinstance(name, str) or not model.existJointName(name) or model.getJointId(name) == 0:
        raise MechanismError(f"{what}: unknown joint {name!r}"
                             + nearest_names(name, list(model.names)[1:], "joints"))
    return int(model.getJointId(name))
