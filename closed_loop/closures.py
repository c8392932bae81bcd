r"""Loop-closure declarations: which two frames of the kinematic tree must meet.

A closed-loop mechanism is described by a *tree* (a Pinocchio model, e.g. from a
URDF, with every loop cut open) plus closures that glue pairs of frames back
together. Each closure is anchored at the placements of two named frames
relative to their parent joints and becomes one Pinocchio 4 anchor constraint:

* :class:`PointClosure` (3 rows, a ball joint): the origins of the two frames
  coincide. Residual and Jacobian (Pinocchio's ``PointAnchorConstraintModel``)

  .. math::  e = R_a^T (p_b - p_a) \in \mathbb{R}^3, \qquad J = \partial e / \partial q

  (expressed in the axes of ``frame_a``; ``J`` is the exact derivative of ``e``).
* :class:`FrameClosure` (6 rows, a weld): the two frames coincide.
  ``FrameAnchorConstraintModel``: :math:`e = \log_6({}^aM_b)` (linear; angular),
  and ``J`` maps ``v`` to the twist of ``frame_b`` relative to ``frame_a``, in
  ``frame_a``; it is the derivative of ``e`` where ``e = 0``.

A constraint force :math:`\lambda` of a closure acts on the tree as the
generalized force :math:`J^T \lambda`: for a point closure, :math:`\lambda` is
the force (in ``frame_a`` axes) applied at the anchor of ``frame_b`` on its body,
with the opposite force on the body of ``frame_a``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import pinocchio as pin

from .errors import MechanismError

AnchorConstraint = pin.PointAnchorConstraintModel | pin.FrameAnchorConstraintModel


@dataclass(frozen=True)
class _Closure:
    """Two frames of the tree that the closure makes meet."""

    frame_a: str
    frame_b: str

    kind: ClassVar[str] = ""
    size: ClassVar[int] = 0
    _constraint: ClassVar[type] = object

    def anchors(self, model: pin.Model) -> tuple[int, pin.SE3, int, pin.SE3]:
        """(joint_a, placement_a, joint_b, placement_b): the frames relative to their parent joints."""
        out: list = []
        for name in (self.frame_a, self.frame_b):
            frame = find_frame(model, name, f"{self.kind} closure")
            out += [int(frame.parentJoint), pin.SE3(frame.placement)]
        if out[0] == out[2]:
            raise MechanismError(
                f"{self.kind} closure {self.frame_a!r}-{self.frame_b!r}: both frames are on joint "
                f"{model.names[out[0]]!r}, the closure would constrain nothing"
            )
        return out[0], out[1], out[2], out[3]

    def build(self, model: pin.Model) -> AnchorConstraint:
        """The Pinocchio anchor constraint of this closure on ``model``."""
        ja, pa, jb, pb = self.anchors(model)
        cm = self._constraint(model, ja, pa, jb, pb)
        cm.name = f"{self.frame_a}-{self.frame_b}"
        return cm


@dataclass(frozen=True)
class PointClosure(_Closure):
    """3D ball closure: the origins of ``frame_a`` and ``frame_b`` coincide."""

    kind: ClassVar[str] = "point"
    size: ClassVar[int] = 3
    _constraint: ClassVar[type] = pin.PointAnchorConstraintModel


@dataclass(frozen=True)
class FrameClosure(_Closure):
    """6D weld closure: ``frame_a`` and ``frame_b`` coincide (position and orientation)."""

    kind: ClassVar[str] = "frame"
    size: ClassVar[int] = 6
    _constraint: ClassVar[type] = pin.FrameAnchorConstraintModel


#: When several frames share a name (a URDF link and a joint often do), the first type here wins.
FRAME_PREFERENCE = (pin.FrameType.OP_FRAME, pin.FrameType.BODY, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT)


def find_frame(model: pin.Model, name: str, what: str) -> pin.Frame:
    """The frame called ``name`` (a link's body frame before a joint frame of the same name)."""
    found = [f for f in model.frames if f.name == name] if isinstance(name, str) else []
    if not found:
        raise MechanismError(f"{what}: unknown frame {name!r}")
    rank = {t: i for i, t in enumerate(FRAME_PREFERENCE)}
    return min(found, key=lambda f: rank.get(f.type, len(rank)))


#: Closure classes by the ``type`` name used in sidecar files.
CLOSURE_TYPES: dict[str, type[_Closure]] = {"point": PointClosure, "frame": FrameClosure}

Closure = PointClosure | FrameClosure
