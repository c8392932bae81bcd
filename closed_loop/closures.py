r"""Loop-closure declarations: which two frames of the kinematic tree must meet, along which axes.

A closed-loop mechanism is described by a *tree* (a Pinocchio model, e.g. from a
URDF, with every loop cut open) plus closures that glue pairs of frames back
together. Each closure is anchored at the placements of two named frames
relative to their parent joints and becomes Pinocchio 4 anchor constraints:

* :class:`PointClosure` (3 rows, a ball joint): the origins of the two frames
  coincide. Residual and Jacobian (Pinocchio's ``PointAnchorConstraintModel``)

  .. math::  e = R_a^T (p_b - p_a) \in \mathbb{R}^3, \qquad J = \partial e / \partial q

  (expressed in the axes of ``frame_a``; ``J`` is the exact derivative of ``e``).
* :class:`FrameClosure` (6 rows, a weld): the two frames coincide.
  ``FrameAnchorConstraintModel``: :math:`e = \log_6({}^aM_b)` (linear; angular),
  and ``J`` maps ``v`` to the twist of ``frame_b`` relative to ``frame_a``, in
  ``frame_a``; it is the derivative of ``e`` where ``e = 0``.
* :class:`MaskedClosure` (1 to 6 rows): a chosen subset of the six axes,
  ``mask`` = (x, y, z linear; x, y, z angular) in ``frame_a`` axes. Its linear rows
  are those of the point closure (:math:`e_l = R_a^T(p_b - p_a)`), its angular
  rows the angular ones of the frame closure (:math:`e_\omega = \log_3(R_a^T R_b)`,
  relative angular velocity in ``frame_a``). Examples: a planar point
  ``(1, 1, 0, 0, 0, 0)``; a revolute joint about the common z axis
  ``(1, 1, 1, 1, 1, 0)``. The angular rows describe a joint exactly when the free
  rotations form a subgroup (one free axis, or none).

A constraint force :math:`\lambda` of a closure acts on the tree as the
generalized force :math:`J^T \lambda`: for a point closure, :math:`\lambda` is
the force (in ``frame_a`` axes) applied at the anchor of ``frame_b`` on its body,
with the opposite force on the body of ``frame_a``.

Each closure may carry its own assembly tolerances, ``tolerance`` (m, linear rows)
and ``angular_tolerance`` (rad, angular rows); ``None`` takes the mechanism's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pinocchio as pin

from closed_loop.errors import MechanismError, nearest_names, shown

AnchorConstraint = pin.PointAnchorConstraintModel | pin.FrameAnchorConstraintModel


@dataclass(frozen=True)
class _Closure:
    """Two frames of the tree that the closure makes meet."""

    frame_a: str
    frame_b: str
    tolerance: float | None = None
    angular_tolerance: float | None = None

    kind: ClassVar[str] = ""

    # ``mask``: which of the six axes (linear x, y, z; angular x, y, z) the closure constrains

    @property
    def size(self) -> int:
        """Number of closure rows."""
        return sum(self.mask)

    @property
    def angular_rows(self) -> np.ndarray:
        """Per row: True for an angular row (rad), False for a linear one (m)."""
        return np.array([i >= 3 for i in range(6) if self.mask[i]], dtype=bool)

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

    def build(self, model: pin.Model) -> tuple[list[AnchorConstraint], np.ndarray]:
        """(Pinocchio anchor constraints, indices of this closure's rows in their stacked rows)."""
        ja, pa, jb, pb = self.anchors(model)
        lin, ang = self.mask[:3], self.mask[3:]
        models, rows = [], []
        if any(lin) and not any(ang):
            models.append(pin.PointAnchorConstraintModel(model, ja, pa, jb, pb))
            rows = [i for i in range(3) if lin[i]]
        elif all(self.mask):
            models.append(pin.FrameAnchorConstraintModel(model, ja, pa, jb, pb))
            rows = list(range(6))
        else:
            if any(lin):
                models.append(pin.PointAnchorConstraintModel(model, ja, pa, jb, pb))
                rows = [i for i in range(3) if lin[i]]
            offset = 3 if any(lin) else 0
            models.append(pin.FrameAnchorConstraintModel(model, ja, pa, jb, pb))
            rows += [offset + 3 + i for i in range(3) if ang[i]]
        for cm in models:
            cm.name = f"{self.frame_a}-{self.frame_b}"
        return models, np.array(rows, dtype=int)

    def _check_tolerances(self) -> None:
        for name in ("tolerance", "angular_tolerance"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0):
                raise MechanismError(f"{self.kind} closure {self.frame_a!r}-{self.frame_b!r}: {name} must be > 0, got {shown(value)}")

    def __post_init__(self) -> None:
        self._check_tolerances()


@dataclass(frozen=True)
class PointClosure(_Closure):
    """3D ball closure: the origins of ``frame_a`` and ``frame_b`` coincide."""

    kind: ClassVar[str] = "point"

    @property
    def mask(self) -> tuple[bool, ...]:
        return (True, True, True, False, False, False)


@dataclass(frozen=True)
class FrameClosure(_Closure):
    """6D weld closure: ``frame_a`` and ``frame_b`` coincide (position and orientation)."""

    kind: ClassVar[str] = "frame"

    @property
    def mask(self) -> tuple[bool, ...]:
        return (True,) * 6


@dataclass(frozen=True, init=False)
class MaskedClosure(_Closure):
    """Closure of the axes ``mask`` (6 booleans: linear x, y, z, then angular x, y, z, in ``frame_a`` axes)."""

    mask: tuple[bool, ...] = (True,) * 6
    kind: ClassVar[str] = "masked"

    def __init__(self, frame_a: str, frame_b: str, mask, tolerance=None, angular_tolerance=None):
        try:
            m = tuple(bool(x) for x in mask) if all(isinstance(x, (bool, int, np.bool_)) for x in mask) else None
        except TypeError:
            m = None
        if m is None or len(m) != 6 or not any(m):
            raise MechanismError(f"masked closure {frame_a!r}-{frame_b!r}: mask must be 6 booleans, not all false, got {shown(mask)}")
        object.__setattr__(self, "frame_a", frame_a)
        object.__setattr__(self, "frame_b", frame_b)
        object.__setattr__(self, "mask", m)
        object.__setattr__(self, "tolerance", tolerance)
        object.__setattr__(self, "angular_tolerance", angular_tolerance)
        self._check_tolerances()


#: When several frames share a name (a URDF link and a joint often do), the first type here wins.
FRAME_PREFERENCE = (pin.FrameType.OP_FRAME, pin.FrameType.BODY, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT)


def frame_id(model: pin.Model, name: str, what: str) -> int:
    """Index of the frame called ``name``: of several frames of that name (a body, a joint and a site may share
    one), the first type of :data:`FRAME_PREFERENCE` (a site or a link's body frame before a joint frame)."""
    found = [i for i, f in enumerate(model.frames) if f.name == name] if isinstance(name, str) else []
    if not found:
        raise MechanismError(f"{what}: unknown frame {name!r}"
                             + nearest_names(name, (f.name for f in model.frames if f.name != "universe"), "frames"))
    rank = {t: i for i, t in enumerate(FRAME_PREFERENCE)}
    return min(found, key=lambda i: rank.get(model.frames[i].type, len(rank)))


def find_frame(model: pin.Model, name: str, what: str) -> pin.Frame:
    """The frame called ``name``, chosen by type as in :func:`frame_id`."""
    return model.frames[frame_id(model, name, what)]


#: Closure classes by the ``type`` name used in sidecar files.
CLOSURE_TYPES: dict[str, type[_Closure]] = {"point": PointClosure, "frame": FrameClosure, "masked": MaskedClosure}

Closure = PointClosure | FrameClosure | MaskedClosure
