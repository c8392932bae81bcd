r"""A body on a free joint held at exactly two points: its swing about the line through them as a coordinate.

A body :math:`B` on a ``<freejoint/>`` held at two distinct points :math:`P_1 \ne P_2` (``connect`` equalities
anchored on it, to the world or to other bodies, any number at each point; or a child body on a ball joint at
one of them; more points on the same line hold nothing more, three bearings of one axle) keeps one motion that changes no closure once the rest of the mechanism is held: the rotation
about the line through the two points (MuJoCo's ``island/island_efc.xml``: a box held to the world at two
corners, a pendulum). In the free joint's velocities :math:`(v_o, \omega)` (the origin's velocity and the
angular velocity, world axes) that motion is

.. math::

    \omega = \dot\theta\,u, \qquad v_o = \dot\theta\,u \times (o - P_1), \qquad u = \frac{P_2 - P_1}{|P_2 - P_1|},

one direction of the joint's six. The free joint is one block of coordinates (:math:`n_q = 7 \ne n_v = 6`,
:mod:`closed_loop.coordinates`): it cannot be independent (five of its directions are held) nor dependent
(one is not), so the plain reading refuses the model. As for ball-ended rods (:mod:`.spin_rods`, whose
helpers this module uses), the body gets a *follower*, added to the model before compiling, in every engine:

* a body ``NAME_spin`` on the world (the free body's parent), its frame at :math:`P_1` with :math:`B`'s
  orientation :math:`R_0` at ``qpos0``, carrying six joints: the slides ``NAME_slide_x``, ``_y``, ``_z``
  along its own axes, then the hinges ``NAME_swing_1``, ``NAME_swing_2`` about two axes :math:`a`,
  :math:`u \times a` square to :math:`u` and ``NAME_spin`` about :math:`u` (axes in :math:`B`'s frame), so that
  its pose is

  .. math::

      p = P_1 + R_0\,s, \qquad R = R_0\,R_a(q_1)\,R_{u \times a}(q_2)\,R_u(q_{spin}),

  regular while the swing :math:`q_2` stays within 90 degrees; ``NAME`` is the free joint's name (else its
  body's);
* a ``weld`` of that body to :math:`B` (their relative pose at ``qpos0``; the anchor on :math:`B` 1 m along
  :math:`u` from :math:`P_1`, so that no row of it is identically zero), so that :math:`B`'s pose is the
  follower's times a constant. The two points' closures then hold :math:`s` (the point :math:`P_1`, 3 rows)
  and :math:`q_1, q_2` (the direction of :math:`u`, 2 rows), and :math:`q_{spin}` is the rotation about the
  line through the two points: the independent coordinate (rad; rad/s, its rate), zero at ``qpos0``. The free
  joint and the slides and swings are dependent.

The follower carries no armature, damping, spring, limit or friction and takes half of :math:`B`'s compiled
inertia (mass, centre of mass, principal moments), :math:`B` the other half (:func:`.spin_rods.share_inertia`).
Welded, the two move as one body; kinetic and potential energy are sums over bodies, so the dynamics are the
file's exactly (the free joint keeps whatever armature and damping the file gives it): about a fixed line the
spin's inertia is :math:`I_u = u^T I_c u + m\,d^2` (:math:`I_c` about the centre of mass, :math:`d` its distance
from the line), the pendulum's :math:`I_u \ddot\theta = u \cdot ((c - P_1) \times m g)`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from closed_loop.loaders.spin_rods import Rod, add_hinges, add_joint, held_at, share_inertia, weld_to

_FREE = mujoco.mjtJoint.mjJNT_FREE
#: two held points closer than this (m) are one point
SAME_POINT = 1e-9


def held_bodies(m: mujoco.MjModel) -> list[Rod]:
    """The free bodies of the compiled model ``m`` held at exactly two distinct points (module docstring), at
    ``qpos0``: each as a :class:`.spin_rods.Rod` (its free joint, its body, :math:`P_1` and the unit axis to
    :math:`P_2` in the body's frame)."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    out = []
    for j in np.flatnonzero(m.jnt_type == _FREE):
        b = int(m.jnt_bodyid[j])
        if m.body_jntnum[b] != 1:
            continue
        points = held_at(m, d, b)
        distinct: list[np.ndarray] = []
        for x in points or ():
            if all(np.linalg.norm(x - y) > SAME_POINT for y in distinct):
                distinct.append(x)
        if len(distinct) < 2 or not _on_one_line(distinct):
            continue  # held by something else, at one point (its rotation is free: a block) or at three off a line
        R, p = d.xmat[b].reshape(3, 3), d.xpos[b]
        first, second = R.T @ (distinct[0] - p), R.T @ (distinct[1] - p)
        out.append(Rod(int(j), b, first, (second - first) / np.linalg.norm(second - first)))
    return out


def add_followers(spec: mujoco.MjSpec, m: mujoco.MjModel, found: list[Rod], bodies: list) -> list[str]:
    """Add a follower (module docstring) for each free body of ``found`` to ``spec`` (which compiles to ``m``;
    ``bodies``: the spec's bodies in the compiled order, taken before any body was added); the names of the spin
    joints."""
    spins = []
    for held in found:
        body = bodies[held.body]
        if not body.name:
            body.name = f"body_{held.body}"
        name = m.joint(held.joint).name or body.name
        quat = np.array(m.body_quat[held.body])
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)
        follower = spec.worldbody.add_body(name=f"{name}_spin", pos=m.body_pos[held.body] + R.reshape(3, 3) @ held.centre,
                                           quat=quat)
        share_inertia(spec, body, follower, m, held)
        for tail, axis in zip(("_slide_x", "_slide_y", "_slide_z"), np.eye(3)):
            add_joint(follower, f"{name}{tail}", mujoco.mjtJoint.mjJNT_SLIDE, axis)
        add_hinges(follower, name, held.axis)
        weld_to(spec, follower, body, held)
        spins.append(f"{name}_spin")
    return spins


def _on_one_line(points: list[np.ndarray]) -> bool:
    """Whether every point lies on the line through the first two (to :data:`SAME_POINT`)."""
    u = (points[1] - points[0]) / np.linalg.norm(points[1] - points[0])
    return all(np.linalg.norm(np.cross(x - points[0], u)) <= SAME_POINT for x in points[2:])
