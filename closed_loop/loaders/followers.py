r"""The followers of a model, all at once: a spin follower per rod with a ball at each end (:mod:`.spin_rods`)
and per body on a free joint held at two points (:mod:`.two_point_free`), added to an ``MjSpec`` before
compiling, its keyframes extended with the followers' joints at zero. Every engine compiles the same spec:
the MJCF loader (:func:`add_all`) and ``mujoco-file`` (:func:`file_with_followers`)."""

from __future__ import annotations

import mujoco
import numpy as np

from closed_loop.loaders import spin_rods, two_point_free

#: the tails of the names of the joints a follower may carry (``NAME_spin``: the spin joint)
FOLLOWER_JOINTS = ("_slide_x", "_slide_y", "_slide_z", "_swing_1", "_swing_2", "_spin")


def with_keyframes(spec: mujoco.MjSpec, before: mujoco.MjModel, spins: list[str]) -> None:
    """Extend the keyframes of ``spec`` (written for ``before``, the model without followers) with the followers'
    joints at zero (positions and velocities); the other joints keep their values, in their order."""
    if not before.nkey:
        return
    keys = [(k.name, np.array(before.key_qpos[i]), np.array(before.key_qvel[i])) for i, k in enumerate(spec.keys)]
    for k in list(spec.keys):
        spec.delete(k)
    after = spec.compile()
    added = {f"{spin[: -len('_spin')]}{tail}" for spin in spins for tail in FOLLOWER_JOINTS}
    added &= {after.joint(j).name for j in range(after.njnt)}
    kept = [j for j in range(after.njnt) if after.joint(j).name not in added]
    for name, qpos, qvel in keys:
        new_q, new_v = after.qpos0.copy(), np.zeros(after.nv)
        for j, k in zip(range(before.njnt), kept):
            a, b, n = int(before.jnt_qposadr[j]), int(after.jnt_qposadr[k]), _width(before.jnt_type[j])
            new_q[b : b + n] = qpos[a : a + n]
            a, b, n = int(before.jnt_dofadr[j]), int(after.jnt_dofadr[k]), _dofs(before.jnt_type[j])
            new_v[b : b + n] = qvel[a : a + n]
        spec.add_key(name=name, qpos=new_q, qvel=new_v)


def _width(kind: int) -> int:
    return {mujoco.mjtJoint.mjJNT_FREE: 7, mujoco.mjtJoint.mjJNT_BALL: 4}.get(int(kind), 1)


def _dofs(kind: int) -> int:
    return {mujoco.mjtJoint.mjJNT_FREE: 6, mujoco.mjtJoint.mjJNT_BALL: 3}.get(int(kind), 1)


def file_with_followers(path) -> mujoco.MjModel:
    """MuJoCo's compile of the MJCF file ``path`` as it is (meshes and all) plus the followers of its rods and of
    its free bodies held at two points (what ``mujoco-file`` loads for a mechanism that has them); MuJoCo's
    ``ValueError`` when it cannot."""
    spec = mujoco.MjSpec.from_file(str(path))
    add_all(spec)
    return spec.compile()


def add_all(spec: mujoco.MjSpec) -> list[str]:
    """Add to ``spec`` a spin follower per rod (:mod:`.spin_rods`) and per free body held at two points
    (:mod:`.two_point_free`), keyframes extended; the names of the spin joints, rods first."""
    before = spec.compile()
    bodies = list(spec.bodies)  # in the compiled order, before any body is added
    spins = spin_rods.add_followers(spec, before, spin_rods.rods(before), bodies)
    spins += two_point_free.add_followers(spec, before, two_point_free.held_bodies(before), bodies)
    with_keyframes(spec, before, spins)
    return spins
