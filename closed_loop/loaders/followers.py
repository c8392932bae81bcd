r"""The followers of a model, all at once: a spin follower per rod with a ball at each end (:mod:`.spin_rods`)
and per body on a free joint held at two points (:mod:`.two_point_free`), added to an ``MjSpec`` before
compiling, its keyframes extended with the followers' joints where each key puts the bodies they follow. Every engine compiles the same spec:
the MJCF loader (:func:`add_all`) and ``mujoco-file`` (:func:`file_with_followers`)."""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from closed_loop.loaders import spin_rods, two_point_free

#: the tails of the names of the joints a follower may carry (``NAME_spin``: the spin joint)
FOLLOWER_JOINTS = ("_slide_x", "_slide_y", "_slide_z", "_swing_1", "_swing_2", "_spin")


def with_keyframes(spec: mujoco.MjSpec, before: mujoco.MjModel, spins: list[str]) -> None:
    """Extend the keyframes of ``spec`` (written for ``before``, the model without followers) with the followers'
    joints where the key puts the bodies they follow (:func:`_follow`; velocities zero); the other joints keep
    their values, in their order."""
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
        _follow(after, new_q, spins)
        spec.add_key(name=name, qpos=new_q, qvel=new_v)


def _follow(m: mujoco.MjModel, qpos: np.ndarray, spins: list[str]) -> None:
    r"""Set in ``qpos`` (of ``m``, the model with followers) each follower's joints so that its weld holds: the
    follower's pose in its parent's frame must be :math:`X_0\,J(q) = T_{parent}^{-1} T_B X_{BF}` (:math:`X_0` its
    placement at ``qpos0``, :math:`T` world poses at ``qpos``, :math:`X_{BF}` its constant pose on the followed
    body :math:`B`, from the weld's relative pose). :math:`J(q)` is the slides' shift :math:`s` (free bodies)
    then :math:`R_a(q_1) R_b(q_2) R_u(q_{spin}) = F\,R_x(q_1) R_y(q_2) R_z(q_{spin})\,F^T` with
    :math:`F = [a\; b\; u]` the hinges' axes (right-handed): intrinsic x-y-z angles of :math:`F^T R F`."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)  # the followed bodies' poses (the followers are leaves: their joints move nothing)
    for spin in spins:
        f = m.body(spin).id
        weld = m.equality(f"{spin}_weld")
        b, p = int(weld.obj2id[0]), int(m.body_parentid[f])
        pose = _inverse(_pose(d.xpos[p], d.xmat[p])) @ _pose(d.xpos[b], d.xmat[b]) @ _relative(m, f, b)
        J = _inverse(_pose(m.body_pos[f], _mat(m.body_quat[f]))) @ pose
        name = spin[: -len("_spin")]
        for tail, shift in zip(("_slide_x", "_slide_y", "_slide_z"), J[:3, 3]):
            if tail in _joints(m, name):
                qpos[m.joint(name + tail).qposadr[0]] = shift
        F = np.stack([m.joint(name + tail).axis for tail in ("_swing_1", "_swing_2", "_spin")], axis=1)
        angles = Rotation.from_matrix(F.T @ J[:3, :3] @ F).as_euler("XYZ")
        for tail, angle in zip(("_swing_1", "_swing_2", "_spin"), angles):
            qpos[m.joint(name + tail).qposadr[0]] = angle


def _relative(m: mujoco.MjModel, f: int, b: int) -> np.ndarray:
    """The follower ``f``'s pose in the followed body ``b``'s frame at ``qpos0`` (what its weld holds)."""
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    return _inverse(_pose(d.xpos[b], d.xmat[b])) @ _pose(d.xpos[f], d.xmat[f])


def _joints(m: mujoco.MjModel, name: str) -> set[str]:
    return {m.joint(j).name for j in range(m.njnt) if m.joint(j).name.startswith(name)}


def _mat(quat: np.ndarray) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
    return R


def _pose(pos: np.ndarray, mat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.asarray(mat).reshape(3, 3), pos
    return T


def _inverse(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = T[:3, :3].T, -T[:3, :3].T @ T[:3, 3]
    return out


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
