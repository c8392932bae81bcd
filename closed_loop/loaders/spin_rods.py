r"""Rods with a ball at each end (S-S, and a ball-jointed rod held at one more point): their spin as a coordinate.

A body on a ball joint that is held at exactly one more point (``connect`` equalities anchored there, or one child
body on a ball joint there) spins freely about the line through the two points, its *axis*: that motion changes no
closure. Where the other joints cannot close the loops with the whole ball held (Pollen Robotics' Reachy
Mini: six rods, a ball at the horn and a connect at the platform), the spin needs a coordinate of its own.
It cannot be one of the ball's: MuJoCo's ball armature, :math:`a\,|\omega|^2` on the ball's angular velocity,
is diagonal only in those velocities, and no three-angle chart of a rotation is (the rotation group is not
flat), so the ball stays as it is, with its armature, damping and inertia.

Instead each such rod gets a *spin follower*, added to the model before compiling (MuJoCo's compile of the
file plus these elements, in every engine: Pinocchio's tree is built from it, the MuJoCo rebuild writes that
tree, ``mujoco-file`` compiles the same spec):

* a body ``BALL_spin`` on the ball's parent body, its frame at the ball's centre with the rod's orientation at
  ``qpos0``, carrying three hinges: ``BALL_swing_1``, ``BALL_swing_2`` about two axes square to the rod's
  axis, then ``BALL_spin`` about the axis (so that :math:`R = R_1(q_1) R_2(q_2) R_{axis}(q_{spin})`, regular
  while the swing :math:`q_2` stays within 90 degrees);
* a ``weld`` of that body to the rod (its relative pose at ``qpos0``; its anchor on the rod's axis 1 m from the
  ball's centre, so that no row of it is identically zero: Pinocchio's ``constraintDynamics`` diverges on such
  rows), so that the rod's orientation is the follower's: the ball becomes a dependent joint, ``BALL_spin`` the independent coordinate of the spin
  (rad; rad/s, its rate), the swings dependent ones.

The follower carries no armature, damping, spring, limit or friction; it takes half of the rod's inertia
(mass, centre of mass and principal moments as MuJoCo compiles them), the rod keeps the other half. Welded,
the two move as one body, so the dynamics are the file's exactly (kinetic and potential energy are sums over
bodies), while the ball and the follower's hinges both carry inertia (no singular mass matrix). Every engine
computes the same model (``mujoco-file``: MuJoCo's compile of the file plus the same elements). The rods'
spins carry kinetic energy through the rods' axial inertia and the balls' armature, as MuJoCo simulates them.

A body on a free joint held at two points gets the same follower with three slides before its hinges
(:mod:`.two_point_free`, which uses the helpers here); :mod:`.followers` adds both kinds and extends the keyframes.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

#: the follower's mass (kg) and principal moments (kg m^2): MuJoCo refuses a moving body below 1e-15 of either
MASS = 2e-15
INERTIA = 2e-15
_BALL = mujoco.mjtJoint.mjJNT_BALL


class Rod(NamedTuple):
    """A ball-jointed body held at one more point: its ball joint and body (ids of the compiled model), the ball's
    centre and the rod's unit axis (to the other point) in the body's frame. (A free body held at two points
    alike: its free joint, its body, the first point and the unit axis to the second, :mod:`.two_point_free`.)"""

    joint: int
    body: int
    centre: np.ndarray
    axis: np.ndarray


def rods(m: mujoco.MjModel) -> list[Rod]:
    """The rods of the compiled model ``m`` (module docstring), at ``qpos0``."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    out = []
    for j in np.flatnonzero(m.jnt_type == _BALL):
        b = int(m.jnt_bodyid[j])
        if m.body_jntnum[b] != 1:
            continue
        points = held_at(m, d, b)
        if points is None or not points or any(np.linalg.norm(x - points[0]) > 1e-9 for x in points[1:]):
            continue  # held by something else, or at two points or more (one point may carry several connects)
        R, p = d.xmat[b].reshape(3, 3), d.xpos[b]
        centre, other = R.T @ (d.xanchor[j] - p), R.T @ (points[0] - p)
        length = float(np.linalg.norm(other - centre))
        if length > 1e-9:
            out.append(Rod(int(j), b, centre, (other - centre) / length))
    return out


def held_at(m: mujoco.MjModel, d: mujoco.MjData, b: int) -> list[np.ndarray] | None:
    """World points (at ``qpos0``) where the rigid group of body ``b`` is held besides its own ball: connect
    anchors and child balls; None when something else holds it (a weld, a child on another joint)."""
    group = set(np.flatnonzero(m.body_weldid == b).tolist())
    points = []
    for c in range(1, m.nbody):
        if int(m.body_parentid[c]) in group and c not in group:
            first = int(m.body_jntadr[c])
            if m.jnt_type[first] != _BALL:
                return None
            points.append(d.xanchor[first].copy())
    for e in range(m.neq):
        if not m.eq_active0[e]:
            continue
        ids = [int(m.eq_obj1id[e]), int(m.eq_obj2id[e])]
        sites = m.eq_objtype[e] == mujoco.mjtObj.mjOBJ_SITE
        bodies = [int(m.site_bodyid[i]) for i in ids] if sites else ids
        mine = [k for k in (0, 1) if bodies[k] in group]
        if not mine:
            continue
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_CONNECT or len(mine) == 2:
            return None
        k = mine[0]
        if sites:
            points.append(d.site_xpos[ids[k]].copy())
        else:
            local = m.eq_data[e, 3 * k : 3 * k + 3]
            points.append(d.xpos[bodies[k]] + d.xmat[bodies[k]].reshape(3, 3) @ local)
    return points


def add_followers(spec: mujoco.MjSpec, m: mujoco.MjModel, found: list[Rod], bodies: list | None = None) -> list[str]:
    """Add a spin follower (module docstring) for each rod of ``found`` to ``spec`` (which compiles to ``m``);
    the names of the spin joints. ``bodies``: the spec's bodies in the compiled order, taken before any body was
    added (default: now)."""
    spins = []
    bodies = list(spec.bodies) if bodies is None else bodies  # in the compiled order, before any body is added
    for rod in found:
        body = bodies[rod.body]
        if not body.name:
            body.name = f"body_{rod.body}"
        ball = m.joint(rod.joint).name or body.name
        parent = bodies[int(m.body_parentid[rod.body])]
        quat = np.array(m.body_quat[rod.body])
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)
        follower = parent.add_body(name=f"{ball}_spin", pos=m.body_pos[rod.body] + R.reshape(3, 3) @ rod.centre,
                                   quat=quat)
        share_inertia(spec, body, follower, m, rod)
        add_hinges(follower, ball, rod.axis)
        weld_to(spec, follower, body, rod)
        spins.append(f"{ball}_spin")
    return spins


def add_joint(follower, name: str, kind: int, axis: np.ndarray) -> None:
    """A hinge or slide of a follower: no armature, damping, spring, limit or friction."""
    joint = follower.add_joint(name=name, type=kind, axis=axis, pos=[0.0, 0.0, 0.0])
    joint.armature = joint.frictionloss = joint.ref = joint.springref = 0.0
    joint.damping, joint.stiffness, joint.springdamper = np.zeros(3), np.zeros(3), np.zeros(2)
    joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE


def add_hinges(follower, name: str, axis: np.ndarray) -> None:
    """The follower's ``NAME_swing_1``, ``NAME_swing_2`` (about two axes square to ``axis``, in the follower's
    frame) and ``NAME_spin`` (about ``axis``) hinges at its origin."""
    a = np.cross(axis, np.eye(3)[int(np.argmin(np.abs(axis)))])
    a /= np.linalg.norm(a)
    for tail, direction in (("_swing_1", a), ("_swing_2", np.cross(axis, a)), ("_spin", axis)):
        add_joint(follower, f"{name}{tail}", mujoco.mjtJoint.mjJNT_HINGE, direction)


def weld_to(spec: mujoco.MjSpec, follower, body, rod: Rod) -> None:
    """Weld the follower to ``body`` (their relative pose at ``qpos0``), the anchor on ``body`` a unit length
    along the axis from the centre (no identically zero row)."""
    weld = spec.add_equality(name=f"{follower.name}_weld", type=mujoco.mjtEq.mjEQ_WELD,
                             objtype=mujoco.mjtObj.mjOBJ_BODY, name1=follower.name, name2=body.name)
    data = np.array(weld.data)
    data[0:3] = rod.centre + rod.axis  # the anchor (on the rod) a unit length along its axis
    weld.data = data


def share_inertia(spec: mujoco.MjSpec, body, follower, m: mujoco.MjModel, rod: Rod) -> None:
    """Half the rod's compiled inertia (mass, centre of mass, principal moments) to the follower, half kept: the
    two move as one body (the weld), so the model's dynamics are the same; the follower's hinges and the ball
    both carry inertia. Where ``inertiafromgeom="true"`` would override an explicit inertia, the follower gets
    the least inertia MuJoCo accepts instead (:data:`MASS`, :data:`INERTIA`)."""
    follower.explicitinertial = True
    if spec.compiler.inertiafromgeom == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE:
        follower.mass, follower.ipos, follower.inertia = MASS, [0.0, 0.0, 0.0], [INERTIA] * 3
        return
    b = rod.body
    mass, ipos, iquat, inertia = (float(m.body_mass[b]), np.array(m.body_ipos[b]), np.array(m.body_iquat[b]),
                                  np.array(m.body_inertia[b]))
    for target, pos in ((body, ipos), (follower, ipos - rod.centre)):
        target.explicitinertial = True
        target.mass, target.ipos, target.iquat, target.inertia = 0.5 * mass, pos, iquat, 0.5 * inertia
        target.fullinertia = [np.nan, 0.0, 0.0, 0.0, 0.0, 0.0]
