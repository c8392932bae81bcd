r"""Coordinate maps between a Pinocchio tree and its MuJoCo model (:mod:`.builder`), batched (..., n).

Per joint (matched by name, an unnamed MuJoCo joint by the name :func:`joint_name` gives it, the name
:mod:`closed_loop.loaders.mjcf` reads it under; the two engines may order joints differently):

* hinge / slide: :math:`q`, :math:`v`, :math:`a` equal;
* ball: quaternion stored (x, y, z, w) in Pinocchio, (w, x, y, z) in MuJoCo; the angular
  velocity is in the joint frame in both;
* free (a child of the world, joint placement :math:`{}^0M_p = (R_p, t_p)`): Pinocchio's
  configuration is the pose :math:`(p, R)` of the body relative to the placement, MuJoCo's
  the world pose :math:`(R_p p + t_p,\ R_p R)`. Pinocchio's velocity :math:`(v, \omega)`
  is the body twist in body axes; MuJoCo's linear velocity is in world axes, its angular one
  in body axes:

  .. math::  v_{mj} = R_w v,\quad \dot v_{mj} = R_w (\dot v + \omega \times v), \qquad R_w = R_p R .

So :math:`v_{mj} = T(q) v` with :math:`T = \mathrm{diag}(\dots, R_w, I_3, \dots)`; forces map
by virtual power, :math:`\tau = T^T \tau_{mj}`, and a mass matrix as :math:`M = T^T M_{mj} T`.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from closed_loop.mujoco.builder import joint_kind
from closed_loop.mujoco.errors import MujocoError


def body_name(m: mujoco.MjModel, b: int) -> str:
    """The name of MuJoCo body ``b`` as :class:`closed_loop.loaders.mjcf.MjcfReader` gives its Pinocchio BODY frame: the
    file's name, else ``body_b``."""
    return m.body(b).name or f"body_{b}"


def joint_name(m: mujoco.MjModel, j: int) -> str:
    """The name of MuJoCo joint ``j`` as :class:`closed_loop.loaders.mjcf.MjcfReader` gives it to the Pinocchio joint:
    the file's name, else that of its body (``body``, or ``body_k`` for the body's k-th joint; an unnamed
    body is ``body_i``)."""
    name = m.joint(j).name
    if name:
        return name
    b = int(m.jnt_bodyid[j])
    body = body_name(m, b)
    return body if m.body_jntnum[b] == 1 else f"{body}_{j - int(m.body_jntadr[b])}"


def _rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    flat = quat_xyzw.reshape(-1, 4)
    return Rotation.from_quat(flat).as_matrix().reshape(quat_xyzw.shape[:-1] + (3, 3))


class CoordinateMap:
    """Index maps of one (pin.Model, mujoco.MjModel) pair built by :mod:`.builder`."""

    def __init__(self, pin_model: pin.Model, mj_model: mujoco.MjModel):
        self.nq, self.nv = pin_model.nq, pin_model.nv
        self.nq_mj, self.nv_mj = mj_model.nq, mj_model.nv
        pq, pv, mq, mv = [], [], [], []  # 1-dof joints
        self._balls: list[tuple[int, int, int, int]] = []  # (pin idx_q, pin idx_v, mj qpos, mj dof)
        self._frees: list[tuple[int, int, int, int, np.ndarray, np.ndarray]] = []  # ... + R_p, t_p
        mj_joints = {joint_name(mj_model, j): j for j in range(mj_model.njnt)}
        for j in range(1, pin_model.njoints):
            joint, name = pin_model.joints[j], pin_model.names[j]
            jid = mj_joints.get(name)
            if jid is None:
                raise MujocoError(f"joint {name!r} has no MuJoCo counterpart (MuJoCo joints: {', '.join(mj_joints)})")
            qadr, dadr = int(mj_model.jnt_qposadr[jid]), int(mj_model.jnt_dofadr[jid])
            kind, _ = joint_kind(joint)
            if kind in ("hinge", "slide"):
                pq.append(joint.idx_q), pv.append(joint.idx_v), mq.append(qadr), mv.append(dadr)
            elif kind == "ball":
                self._balls.append((joint.idx_q, joint.idx_v, qadr, dadr))
            else:
                M = pin_model.jointPlacements[j]
                self._frees.append((joint.idx_q, joint.idx_v, qadr, dadr, M.rotation.copy(), M.translation.copy()))
        self._pq, self._pv, self._mq, self._mv = (np.array(x, dtype=int) for x in (pq, pv, mq, mv))
        #: MuJoCo dof index of every Pinocchio velocity index (the rows T permutes)
        self.dof = np.empty(self.nv, dtype=int)
        self.dof[self._pv] = self._mv
        for n, joints in ((3, self._balls), (6, self._frees)):
            for _, iv, _, dadr, *_ in joints:
                self.dof[iv : iv + n] = np.arange(dadr, dadr + n)

    # ------------------------------------------------------------ configuration
    def q_to_mujoco(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo qpos (..., nq_mj) of Pinocchio configurations ``q`` (..., nq)."""
        q = np.asarray(q, dtype=float)
        out = np.zeros(q.shape[:-1] + (self.nq_mj,))  # MuJoCo joints of no Pinocchio joint (carriers) at 0
        out[..., self._mq] = q[..., self._pq]
        for iq, _, qadr, _ in self._balls:
            out[..., qadr] = q[..., iq + 3]
            out[..., qadr + 1 : qadr + 4] = q[..., iq : iq + 3]
        for iq, _, qadr, _, Rp, tp in self._frees:
            out[..., qadr : qadr + 3] = q[..., iq : iq + 3] @ Rp.T + tp
            quat = (Rotation.from_matrix(Rp) * Rotation.from_quat(q[..., iq + 3 : iq + 7].reshape(-1, 4))).as_quat()
            quat = quat.reshape(q.shape[:-1] + (4,))
            out[..., qadr + 3] = quat[..., 3]
            out[..., qadr + 4 : qadr + 7] = quat[..., :3]
        return out

    def q_from_mujoco(self, qpos: np.ndarray) -> np.ndarray:
        """Pinocchio configurations (..., nq) of MuJoCo ``qpos`` (..., nq_mj)."""
        qpos = np.asarray(qpos, dtype=float)
        out = np.empty(qpos.shape[:-1] + (self.nq,))
        out[..., self._pq] = qpos[..., self._mq]
        for iq, _, qadr, _ in self._balls:
            out[..., iq + 3] = qpos[..., qadr]
            out[..., iq : iq + 3] = qpos[..., qadr + 1 : qadr + 4]
        for iq, _, qadr, _, Rp, tp in self._frees:
            out[..., iq : iq + 3] = (qpos[..., qadr : qadr + 3] - tp) @ Rp
            wxyz = qpos[..., qadr + 3 : qadr + 7].reshape(-1, 4)
            rel = Rotation.from_matrix(Rp).inv() * Rotation.from_quat(wxyz[:, [1, 2, 3, 0]])
            quat = rel.as_quat().reshape(qpos.shape[:-1] + (4,))
            # keep the sign of the scalar part MuJoCo had (both are the same rotation)
            quat *= np.where(np.sum(quat * _xyzw(qpos[..., qadr + 3 : qadr + 7]), axis=-1) < 0.0, -1.0, 1.0)[..., None]
            out[..., iq + 3 : iq + 7] = quat
        return out

    # ------------------------------------------------------------ velocity, acceleration, force
    def _world_rotations(self, q: np.ndarray) -> list[np.ndarray]:
        return [Rp @ _rotation(q[..., iq + 3 : iq + 7]) for iq, _, _, _, Rp, _ in self._frees]

    def v_to_mujoco(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """MuJoCo qvel (..., nv_mj) of Pinocchio velocities ``v`` (..., nv) at configurations ``q``."""
        v = np.asarray(v, dtype=float)
        out = np.zeros(v.shape[:-1] + (self.nv_mj,))
        out[..., self.dof] = v
        for (_, iv, _, dadr, *_), Rw in zip(self._frees, self._world_rotations(np.asarray(q, dtype=float))):
            out[..., dadr : dadr + 3] = np.einsum("...ij,...j->...i", Rw, v[..., iv : iv + 3])
        return out

    def v_from_mujoco(self, q: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Pinocchio velocities (..., nv) of MuJoCo ``qvel`` at Pinocchio configurations ``q``."""
        qvel = np.asarray(qvel, dtype=float)
        out = qvel[..., self.dof].copy()
        for (_, iv, _, dadr, *_), Rw in zip(self._frees, self._world_rotations(np.asarray(q, dtype=float))):
            out[..., iv : iv + 3] = np.einsum("...ji,...j->...i", Rw, qvel[..., dadr : dadr + 3])
        return out

    def a_to_mujoco(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """MuJoCo qacc (..., nv_mj) of Pinocchio accelerations ``a`` (..., nv) at (``q``, ``v``)."""
        v, a = np.asarray(v, dtype=float), np.asarray(a, dtype=float)
        shifted = a.copy()
        for iq, iv, *_ in self._frees:
            shifted[..., iv : iv + 3] += np.cross(v[..., iv + 3 : iv + 6], v[..., iv : iv + 3])
        return self.v_to_mujoco(q, shifted)

    def a_from_mujoco(self, q: np.ndarray, v: np.ndarray, qacc: np.ndarray) -> np.ndarray:
        """Pinocchio accelerations (..., nv) of MuJoCo ``qacc`` at Pinocchio (``q``, ``v``)."""
        out = self.v_from_mujoco(q, qacc)
        v = np.asarray(v, dtype=float)
        for iq, iv, *_ in self._frees:
            out[..., iv : iv + 3] -= np.cross(v[..., iv + 3 : iv + 6], v[..., iv : iv + 3])
        return out

    def force_from_mujoco(self, q: np.ndarray, tau_mj: np.ndarray) -> np.ndarray:
        """Pinocchio generalized forces (..., nv), :math:`T^T \\tau_{mj}`, of MuJoCo ones (..., nv_mj)."""
        return self.v_from_mujoco(q, tau_mj)  # T is orthogonal per block: T^T = T^{-1}

    def velocity_matrix(self, q: np.ndarray) -> np.ndarray:
        """:math:`T(q)` (nv_mj, nv) of one configuration ``q`` (nq,): ``v_mj = T v``."""
        return self.v_to_mujoco(q, np.eye(self.nv)).T


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    return wxyz[..., [1, 2, 3, 0]]
