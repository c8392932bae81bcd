r"""The joint-space part of an MJCF file: fixed tendons, actuators on them, joint and tendon equalities.

Read from MuJoCo's compiled ``mjModel`` (:mod:`.mjcf` calls these):

* ``<tendon><fixed>`` -> :class:`~closed_loop.tendons.FixedTendon`: :math:`L = \sum_i c_i q_i` (``wrap_prm``
  the coefficients), ``stiffness``, ``damping``, ``springlength`` (MuJoCo's compiled ``tendon_lengthspring``:
  the length at ``qpos0`` when the file gives none; a dead band, two different values, is refused).
  ``range`` (with ``limited``) and ``frictionloss`` are treated as the joints' limits and friction loss
  are: left out of the dynamics, each with a notice (:attr:`TendonReading.notices`). A tendon
  ``armature`` (inertia on the length) and nonlinear tendon stiffness or damping are refused, and a
  spatial tendon (sites, geoms, pulleys) is refused in one line.
* an actuator with ``tendon=`` drives the coordinate of the first joint of its tendon that no earlier
  actuator drives (:func:`tendon_actuator_joint`); it applies :math:`c\,u` (gear included in ``u``), so
  that the generalized force on that coordinate along the mechanism's motion is
  :math:`u\,c^T G_{:,j}` (1 per unit ``u`` when the tendon's joints are coupled 1:1, as in the grippers).
* ``<equality><joint joint1 joint2 polycoef>`` -> :class:`~closed_loop.couplings.Coupling`
  ``joint1 - qpos0 = p(joint2 - qpos0)`` (without ``joint2``: ``joint1`` held at ``qpos0 + c0``);
  ``<equality><tendon tendon1 tendon2 polycoef>`` the same on the tendons' lengths, about their lengths at
  ``qpos0`` (``tendon_length0``), as MuJoCo's ``mj_instantiateEquality`` computes it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from closed_loop.couplings import Coupling
from closed_loop.errors import MechanismError
from closed_loop.tendons import FixedTendon


@dataclass
class TendonReading:
    """The fixed tendons of a compiled model and what is left out of them (one notice each)."""

    tendons: list[FixedTendon] = field(default_factory=list)
    notices: list[str] = field(default_factory=list)


def tendon_name(m: mujoco.MjModel, t: int) -> str:
    return m.tendon(t).name or f"tendon_{t}"


def read_tendons(m: mujoco.MjModel, joint_name: Callable[[int], str], where: str) -> TendonReading:
    """The fixed tendons of ``m`` (module docstring); ``joint_name(j)`` names MuJoCo joint ``j``."""
    out = TendonReading()
    one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    for t in range(m.ntendon):
        name, adr, num = tendon_name(m, t), int(m.tendon_adr[t]), int(m.tendon_num[t])
        what = f"{where}: tendon {name!r}"
        if any(int(w) != int(mujoco.mjtWrap.mjWRAP_JOINT) for w in m.wrap_type[adr : adr + num]):
            raise MechanismError(f"{what}: a spatial tendon (sites, geoms, pulleys) is not supported, only <fixed> tendons")
        length = []
        for w in range(adr, adr + num):
            j = int(m.wrap_objid[w])
            if int(m.jnt_type[j]) not in one_dof:  # MuJoCo's compiler refuses this too
                raise MechanismError(f"{what}: joint {joint_name(j)!r} is not a hinge or a slide")
            length.append((joint_name(j), float(m.wrap_prm[w])))
        if np.any(m.tendon_stiffnesspoly[t]) or np.any(m.tendon_dampingpoly[t]):
            raise MechanismError(f"{what}: nonlinear tendon stiffness or damping is not supported")
        if m.tendon_armature[t]:
            raise MechanismError(f"{what}: tendon armature is not supported (its inertia would be left out)")
        low, high = (float(x) for x in m.tendon_lengthspring[t])
        k = float(m.tendon_stiffness[t])
        if k and low != high:
            raise MechanismError(f"{what}: a spring dead band (springlength {low:g} {high:g}) is not supported")
        out.tendons.append(FixedTendon(name, tuple(length), k, float(m.tendon_damping[t]), low))
        if m.tendon_limited[t]:
            lo, hi = (float(x) for x in m.tendon_range[t])
            out.notices.append(f"tendon {name!r}: its range [{lo:g}, {hi:g}] is recorded, not enforced "
                               "(as joint limits are)")
        if m.tendon_frictionloss[t]:
            out.notices.append(f"tendon {name!r}: its frictionloss {float(m.tendon_frictionloss[t]):g} is left out "
                               "(as the joints' friction loss is)")
    return out


def tendon_actuator_joint(m: mujoco.MjModel, tendon: FixedTendon, taken: list[str], where: str) -> str:
    """The joint whose coordinate an actuator on ``tendon`` drives: its first joint of non-zero coefficient
    that no earlier actuator drives."""
    for joint, coef in tendon.length:
        if coef and joint not in taken:
            return joint
    raise MechanismError(f"{where}: tendon {tendon.name!r}: every joint of it is already driven by another actuator")


def equality_coupling(m: mujoco.MjModel, e: int, label: str, joint_name: Callable[[int], str]) -> Coupling:
    """The :class:`Coupling` of joint or tendon equality ``e`` of ``m`` (module docstring)."""
    a, b = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
    coef = tuple(float(c) for c in m.eq_data[e, :5])
    if int(m.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT):
        def side(j):
            return joint_name(j), float(m.qpos0[m.jnt_qposadr[j]])
    else:
        def side(t):
            adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
            length = tuple((joint_name(int(m.wrap_objid[w])), float(m.wrap_prm[w])) for w in range(adr, adr + num))
            return length, float(m.tendon_length0[t])
    follower, follower_ref = side(a)
    leader, leader_ref = side(b) if b >= 0 else (None, 0.0)
    return Coupling(follower, leader, coef, follower_ref, leader_ref, name=label)
