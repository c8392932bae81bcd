"""A mechanism from a Pinocchio model and Pinocchio's own constraint models (anchor or rigid constraints)."""

from __future__ import annotations

from collections.abc import Sequence

import pinocchio as pin

from closed_loop.closures import Closure, FrameClosure, PointClosure
from closed_loop.errors import MechanismError
from closed_loop.mechanism import ClosedLoopMechanism
from closed_loop.springs import JointSpring


def from_constraints(
    model: pin.Model, constraints, actuated_joints: Sequence[str], springs: Sequence[JointSpring] = (), gravity=None,
    **options,
) -> ClosedLoopMechanism:
    """A mechanism from a Pinocchio model and Pinocchio constraint models.

    ``constraints``: ``PointAnchorConstraintModel`` / ``FrameAnchorConstraintModel`` (e.g. from
    ``pin.buildModelAndConstraintsFromMJCF``) or ``RigidConstraintModel`` (``CONTACT_3D`` as a
    point closure, ``CONTACT_6D`` as a frame closure). Each anchor becomes an operational frame
    ``closure_K_a`` / ``closure_K_b`` of a copy of ``model``; ``options`` as in :class:`ClosedLoopMechanism`.
    """
    model = pin.Model(model)
    closures: list[Closure] = []
    for k, cm in enumerate(constraints):
        if isinstance(cm, pin.RigidConstraintModel):
            kind = {pin.ContactType.CONTACT_3D: PointClosure, pin.ContactType.CONTACT_6D: FrameClosure}.get(cm.type)
        else:
            kind = {pin.PointAnchorConstraintModel: PointClosure, pin.FrameAnchorConstraintModel: FrameClosure}.get(type(cm))
        if kind is None:
            raise MechanismError(f"constraint {k} ({type(cm).__name__}) is not a point or frame anchor constraint")
        names = (f"closure_{k}_a", f"closure_{k}_b")
        for name, joint, placement in zip(names, (cm.joint1_id, cm.joint2_id), (cm.joint1_placement, cm.joint2_placement)):
            model.addFrame(pin.Frame(name, int(joint), pin.SE3(placement), pin.FrameType.OP_FRAME))
        closures.append(kind(*names))
    return ClosedLoopMechanism(model, closures, actuated_joints, springs, gravity, **options)
