r"""Drawable pieces attached to the joints of a Pinocchio tree, and the inertia box of a body.

A :class:`Piece` moves with one joint ``j`` of ``mech.physics.model``: its world placement is
:math:`{}^0M_j\,{}^jM_{piece}` (``data.oMi[j]`` times :attr:`Piece.placement`). A body's *inertia box*
(:func:`inertia_box`) is the homogeneous box of the same mass and principal moments,
:math:`a_x = \sqrt{6 (I_y + I_z - I_x) / m}` (and cyclically), at the centre of mass in the principal axes
(``numpy.linalg.eigh``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

DEFAULT_RGBA = (0.62, 0.66, 0.72, 1.0)
INERTIA_RGBA = (0.45, 0.62, 0.90, 0.3)  #: translucent: the skeleton stays visible inside
_MIN_MASS = 1e-9  #: kg; lighter bodies (massless links, MuJoCo placeholders) get no inertia box


@dataclass(frozen=True)
class Piece:
    """One drawable shape: ``kind`` in box (``size`` = full lengths x y z, m), sphere (radius), cylinder
    (radius, length along z), ellipsoid (radii) or mesh (``vertices`` (n, 3) m and ``faces`` (k, 3)),
    rigidly attached to joint ``joint`` at ``placement`` (4x4, in the joint frame); ``rgba`` in 0-1."""

    name: str
    joint: int
    placement: np.ndarray
    kind: str
    size: tuple[float, ...] = ()
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    rgba: tuple[float, float, float, float] = DEFAULT_RGBA
    ground: bool = False  #: a plane or height field: drawn, but not framed by the camera

    def outline(self) -> np.ndarray:
        """Points (k, 3), m, in the joint frame, whose bounding box holds the shape."""
        if self.kind == "mesh":
            local = self.vertices
        else:
            if self.kind == "box":
                half = np.array(self.size) / 2
            elif self.kind == "cylinder":
                half = np.array([self.size[0], self.size[0], self.size[1] / 2])
            else:  # sphere, ellipsoid
                half = np.broadcast_to(np.array(self.size, dtype=float), (3,))
            local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
        return local @ self.placement[:3, :3].T + self.placement[:3, 3]


def homogeneous(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def frame_in_joint(model: pin.Model, name: str) -> tuple[int, np.ndarray] | None:
    """(parent joint, placement 4x4) of the BODY frame ``name`` of ``model``, None if there is none."""
    if not model.existFrame(name, pin.FrameType.BODY):
        return None
    f = model.frames[model.getFrameId(name, pin.FrameType.BODY)]
    return int(f.parentJoint), f.placement.homogeneous


def inertia_box(name: str, joint: int, inertia: pin.Inertia, rgba=INERTIA_RGBA) -> Piece | None:
    """The inertia box (module docstring) of ``inertia`` (expressed in the frame of ``joint``); None if massless."""
    m = float(inertia.mass)
    if not m > _MIN_MASS:
        return None
    moments, axes = np.linalg.eigh(np.asarray(inertia.inertia))
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    Ix, Iy, Iz = moments
    sides = [math.sqrt(max(6.0 * (b + c - a) / m, 0.0)) for a, b, c in ((Ix, Iy, Iz), (Iy, Iz, Ix), (Iz, Ix, Iy))]
    floor = 0.05 * max(max(sides), 1e-3)  # a thin rod's box stays visible
    return Piece(name, joint, homogeneous(axes, np.asarray(inertia.lever)), "box", tuple(max(s, floor) for s in sides),
                 rgba=rgba)


def inertia_pieces(mech) -> list[Piece]:
    """The inertia box of every joint's body (fixed links merged, as Pinocchio holds them)."""
    model = mech.physics.model
    out = [inertia_box(model.names[j], j, model.inertias[j]) for j in range(1, model.njoints)]
    return [p for p in out if p is not None]
