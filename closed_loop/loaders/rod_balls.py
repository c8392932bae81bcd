r"""Rods with a ball at each end in a URDF + sidecar model: a rod's ball written as swing, swing, spin hinges.

A sidecar's ``joint_types`` (:mod:`.joint_rewrites`) makes balls of URDF revolutes. A body on such a ball that is
held at exactly one more point, a *rod*, spins freely about the line through the two points, its *axis* :math:`k`
(unit, in the body's frame): that motion changes no closure. When the other joints cannot close the loops
with the whole ball held (``FreeJointError`` "... within a multi-dof joint"), the spin needs a coordinate of its own,
and the loader (:func:`closed_loop.loaders.urdf.from_spec`, through :func:`load`) writes each rod's ball as three
hinges instead, saying so in one notice.

**The rule.** The *rigid group* of a ball's body is that body and every body welded to it by a ``frame`` closure
(Gepetto's ``disney_robot`` cuts each rod in the middle with such a weld). The group is a *rod* when nothing holds it
but balls and points: every member sits on a ball (of ``joint_types``), every child joint of a member is a ball,
every other closure on it is a ``point`` closure to a body outside it (no masked closure, no weld to the world), and
the centres of those balls and the anchors of those points make exactly two distinct points :math:`c` (the ball of
the group's first joint, at its frame's origin) and :math:`p`, so :math:`k = p / |p|` in that joint's frame. Points
on the other members are carried into that frame through the welds (frame ``a`` coincides with frame ``b``), so the
rule holds whatever the configuration the file is drawn at. Only that one ball is rewritten; the group's other
balls stay balls (their motion then follows the first one through the weld).

**The chart.** With :math:`a` a unit vector square to :math:`k` (:math:`k \times e_i`, :math:`e_i` the axis along
which :math:`k` is smallest) and :math:`b = k \times a`, so that :math:`R_0 = [a\; b\; k]` is a rotation, the ball
becomes

.. math::  R(q_1, q_2, q_3) = R_0\,R_x(q_1)\,R_y(q_2)\,R_z(q_3)\,R_0^T

(hinges ``BALL_swing_1`` about :math:`a`, ``BALL_swing_2`` about :math:`R_x(q_1)` of :math:`b`, ``BALL_spin`` about
the rod's own axis :math:`k`, in the body), on two massless intermediate bodies, the rod's body and inertia on the
last hinge as they were on the ball (placed by :math:`R_0^T`, so the body's frame is the ball's at
:math:`q = 0`, the ball's neutral orientation). Its angular velocity is
:math:`\omega = R_0 (R_z^T R_y^T e_x \dot q_1 + R_z^T e_y \dot q_2 + e_z \dot q_3)` in the body, which misses one
direction only where :math:`R_y^T e_x` and :math:`e_z` are parallel: the chart is singular at
:math:`q_2 = \pm 90` degrees of the middle swing, and regular everywhere else. It is built at the ball's neutral
orientation, that of the reference as the file is drawn (the loader's reference is the neutral configuration,
assembled; Gepetto's ``disney_robot`` assembles with middle swings of 0.08 rad at most). Where a rod's middle
swing at the assembled reference reaches :data:`SWING_MAX` (45 degrees), its chart is built again there,
:math:`R = R_{ref} R_0 R_x R_y R_z R_0^T` (:func:`hinged`), so that the hinges are zero at the reference and the
singularity 90 degrees of swing away from it.

The spin :math:`q_3` is an angle of the rod about its axis; the closures leave it free, so it is an independent
coordinate (rad; rad/s its rate; preferred as one, :func:`closed_loop.coordinates.preferred`) like any passive
joint, and the swings are dependent ones. No inertia is added or moved: a pure spin rate :math:`\dot q_3` moves the
rod's group about its axis only, so its kinetic energy is :math:`\tfrac12 I_k \dot q_3^2`, :math:`I_k` the group's
inertia about the axis (its own axial inertia, nothing else). The ball carries no armature, damping, friction or
limit (:mod:`.joint_rewrites` refuses a ball made of a revolute that has any of the first three, :func:`load` a
sidecar damper on a rod's ball), so its hinges carry none either: every number is carried exactly, and the
dynamics are the ball's.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from closed_loop.closures import FrameClosure, PointClosure
from closed_loop.errors import FreeJointError, MechanismError

#: two points closer than this (m), relative to the rod's size plus 1 m, are one point
SAME_POINT = 1e-9
#: rad: a rod's middle swing at the reference from which its chart is built again there (90 degrees: singular)
SWING_MAX = math.pi / 4


class Rod(NamedTuple):
    """A rod (module docstring): the ball rewritten (joint name), the rod's unit axis in its joint frame, the rod's
    length (m), and the joints of its rigid group."""

    ball: str
    axis: np.ndarray
    length: float
    group: tuple[str, ...]


def rods(model: pin.Model, closures) -> list[Rod]:
    """The rods of the tree ``model`` (its balls from ``joint_types``) closed by ``closures`` (module docstring)."""
    welds, points, other = _closure_anchors(model, closures)
    groups = _groups(model, welds)
    out, seen = [], set()
    for jid in range(1, model.njoints):
        if jid in seen or not _is_ball(model, jid):
            continue
        group = groups.get(jid, {jid: pin.SE3.Identity()})
        seen.update(group)
        if 0 in group or other & set(group):
            continue
        held = _held_points(model, group, points)
        if held is None:
            continue
        distinct = []
        for x in held:
            if all(np.linalg.norm(x - y) > SAME_POINT * (1.0 + np.linalg.norm(y)) for y in distinct):
                distinct.append(x)
        root = min(group)  # the group's first joint; its ball's centre is the origin of its frame
        if len(distinct) != 2 or not any(np.linalg.norm(x) <= SAME_POINT for x in distinct):
            continue
        far = max(distinct, key=np.linalg.norm)
        length = float(np.linalg.norm(far))
        out.append(Rod(model.names[root], far / length, length, tuple(model.names[j] for j in sorted(group))))
    return out


def load(build, balls: pin.Model, closures, independent_joints, dampers):
    r"""The mechanism ``build(spins, independent_joints, q_reference=None)`` (the tree with the sidecar's rewrites and
    the rods' balls of ``spins`` as hinges, :func:`.joint_rewrites.rewrite`; ``balls``: that tree with none) as
    balls, or, where that is refused for free spins inside balls and the tree has rods (:func:`rods`), with each
    rod's ball as three hinges (:func:`hinged`), the spins independent coordinates, and a notice. The sidecar's
    ``independent_joints`` may name the hinges (``NAME_spin``) that a rewrite would make; a damper on a rod's ball
    is refused in one line (its :math:`d\,\omega` on the ball's angular velocity is no damper of the hinges)."""
    names = set(balls.names)
    hinges = {h for j in range(1, balls.njoints) if _is_ball(balls, j) for h in hinge_names(balls.names[j])}
    later = [j for j in independent_joints if j in hinges and j not in names]
    now = [j for j in independent_joints if j not in later]
    try:
        mech = build({}, now)
    except FreeJointError as exc:
        found = rods(balls, closures) if "within a multi-dof joint" in str(exc) else []
        if not found:
            raise
    else:
        if later:
            raise MechanismError(f"independent joint {later[0]!r}: no such joint (the hinges of a ball, NAME_spin, are "
                                 "made only where the ball ends a rod whose spin the other joints cannot hold)")
        return mech
    for d in dampers:
        if d.joint in {r.ball for r in found}:
            raise MechanismError(f"damper on joint {d.joint!r}: that ball ends a rod and is written as three hinges "
                                 f"({', '.join(hinge_names(d.joint))}), on which a ball's damping of its angular "
                                 "velocity is no damper of each hinge: leave it out")
    spins = [hinge_names(r.ball)[2] for r in found]
    mech = hinged(lambda s, q: build(s, [*now, *later, *(x for x in spins if x not in later)], q), found)
    mech.notices = (notice(found),)
    return mech


def hinged(build, found: list[Rod]):
    """The mechanism ``build(spins, q_reference)`` (the tree rewritten with ``spins``, ``joint_rewrites.rewrite``)
    with each rod of ``found`` written as three hinges: their chart at the ball's neutral orientation, built again
    at the assembled reference (the hinges' zero there, ``q_reference`` the same configuration) for the rods whose
    middle swing reaches :data:`SWING_MAX` at the reference."""
    spins = {r.ball: (r.axis, np.eye(3)) for r in found}
    mech = build(spins, None)
    model, q = mech.physics.model, mech.q_reference.copy()
    again = False
    for r in found:
        first = model.getJointId(hinge_names(r.ball)[0])
        slots = [model.joints[first + k].idx_q for k in range(3)]
        if abs(q[slots[1]]) >= SWING_MAX:
            R0 = chart(r.axis)
            turns = [pin.exp3(e * x) for e, x in zip(np.eye(3), q[slots])]
            spins[r.ball] = (r.axis, R0 @ turns[0] @ turns[1] @ turns[2] @ R0.T)
            q[slots] = 0.0
            again = True
    return build(spins, q) if again else mech


def chart(axis: np.ndarray) -> np.ndarray:
    r"""The rotation :math:`R_0 = [a\; b\; k]` (module docstring) of the unit rod axis ``axis`` (3,)."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    a = np.cross(k, np.eye(3)[int(np.argmin(np.abs(k)))])
    a /= np.linalg.norm(a)
    return np.column_stack([a, np.cross(k, a), k])


def hinge_names(ball: str) -> tuple[str, str, str]:
    """The three hinges a rod's ball becomes (swing, swing, spin)."""
    return f"{ball}_swing_1", f"{ball}_swing_2", f"{ball}_spin"


def notice(found: list[Rod]) -> str:
    """The one line the loader says of the rods it rewrote."""
    balls = ", ".join(r.ball for r in found)
    return (f"joint_types: ball(s) {balls} end rods held at one more point, whose spin about the line through the two "
            "points changes no closure: each written as three hinges NAME_swing_1, NAME_swing_2, NAME_spin (the spin "
            "an independent coordinate, rad; closed_loop.loaders.rod_balls)")


def _is_ball(model: pin.Model, jid: int) -> bool:
    return model.joints[jid].shortname() == "JointModelSpherical"


def _closure_anchors(model: pin.Model, closures):
    """(welds [(joint a, frame a in it, joint b, frame b in it)], points {joint: [anchor in its frame]}, joints held
    by anything else: a masked closure, a point closure within one group is found later)."""
    welds, points, other = [], {}, set()
    for c in closures:
        if isinstance(c, (FrameClosure, PointClosure)) and type(c) in (FrameClosure, PointClosure):
            ja, pa, jb, pb = c.anchors(model)
            if isinstance(c, FrameClosure):
                welds.append((ja, pa, jb, pb))
            else:
                points.setdefault(ja, []).append((jb, pa.translation.copy()))
                points.setdefault(jb, []).append((ja, pb.translation.copy()))
        elif hasattr(c, "frame_a"):  # masked: it holds both bodies in some other way
            ja, _, jb, _ = c.anchors(model)
            other.update((ja, jb))
    return welds, points, other


def _groups(model: pin.Model, welds) -> dict[int, dict[int, pin.SE3]]:
    """{joint: its rigid group {member joint: the member's frame in the group root's frame}} over the welds."""
    links: dict[int, list[tuple[int, pin.SE3]]] = {}
    for ja, pa, jb, pb in welds:  # frame a = frame b: joint b's frame in joint a's is pa pb^-1
        links.setdefault(ja, []).append((jb, pa * pb.inverse()))
        links.setdefault(jb, []).append((ja, pb * pa.inverse()))
    out: dict[int, dict[int, pin.SE3]] = {}
    for start in sorted(links):
        if start in out:
            continue
        group, todo = {start: pin.SE3.Identity()}, [start]
        while todo:
            j = todo.pop()
            for k, placement in links[j]:
                if k not in group:
                    group[k] = group[j] * placement
                    todo.append(k)
        root = min(group)
        back = group[root].inverse()
        group = {j: back * M for j, M in group.items()}  # in the root's frame
        for j in group:
            out[j] = group
    return out


def _held_points(model: pin.Model, group: dict[int, pin.SE3], points) -> list[np.ndarray] | None:
    """The points (in the group root's frame) where the group is held: its members' balls, its child balls, its
    point closures to outside bodies; None when something else holds it."""
    held = []
    for j, M in group.items():
        if not _is_ball(model, j):
            return None
        held.append(M.translation.copy())
        for k, anchor in points.get(j, ()):
            if k in group:
                return None  # a point closure within the group
            held.append(M.act(anchor))
    for k in range(1, model.njoints):
        if model.parents[k] in group and k not in group:
            if not _is_ball(model, k):
                return None
            held.append(group[model.parents[k]].act(model.jointPlacements[k].translation))
    return held


__all__ = ["Rod", "SAME_POINT", "SWING_MAX", "chart", "hinge_names", "hinged", "load", "notice", "rods"]
