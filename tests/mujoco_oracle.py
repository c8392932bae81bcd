r"""An independent engine for the closed-loop tests: MuJoCo's terms, reduced by the KKT equations.

MuJoCo (``mujoco.MjModel.from_xml_path``, version 4) loads the MJCF fixture and gives, after
``mj_forward`` at a state, the mass matrix (``mj_fullM``), the bias forces ``qfrc_bias``
(gravity, Coriolis, centrifugal), the passive forces ``qfrc_passive`` (joint springs and
dampers) and the Jacobian ``efc_J`` of the equality constraints. Nothing of ``closed_loop``
is used except the joint names and index sets (which coordinates are independent or
actuated), to compare the same quantities. The equations, in Pinocchio's velocity
coordinates :math:`v` (for a free joint MuJoCo's linear velocity is in the world frame,
Pinocchio's in the body frame: :math:`v_{mj} = T(q) v`):

.. math::  M = T^T M_{mj} T,\quad h = T^T (b_{mj} - f_{passive} + M_{mj} \dot T v),\quad J = J_{mj} T

and the motion on the manifold :math:`J v = 0`: an orthonormal null-space basis :math:`N` of
:math:`J` (SVD, relative tolerance ``rtol``), the tangent basis in the independent velocities
:math:`G = N (S_i N)^{-1}`, and :math:`a_0` solving :math:`J a_0 = -\dot J v`, :math:`S_i a_0 = 0`
(:math:`\dot J v` by a Richardson-extrapolated central difference of :math:`J` along :math:`v`). Then

.. math::  \tau_i = G^T (M a + h), \quad a = G \ddot q_i + a_0 \qquad \text{(inverse dynamics)}

.. math::  G^T M G\,\ddot q_i = G^T (S_a^T \tau_a - h - M a_0) \qquad \text{(forward dynamics)}.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin


class MujocoOracle:
    """MuJoCo's model of the MJCF file ``path`` (or an ``mujoco.MjModel``), evaluated at the states of ``mech``
    (matched by joint name)."""

    def __init__(self, path, mech, rtol: float = 1e-5):
        self.m = path if isinstance(path, mujoco.MjModel) else mujoco.MjModel.from_xml_path(str(path))
        self.d = mujoco.MjData(self.m)
        self.mech, self.model, self.rtol = mech, mech.physics.model, rtol
        self.joints = []  # (Pinocchio joint, MuJoCo qposadr, dofadr, type)
        for jid in range(1, self.model.njoints):
            try:
                mj = self.m.joint(self.model.names[jid])
            except KeyError:  # an unnamed MuJoCo joint, named after its body (the body's only joint)
                mj = self.m.joint(int(self.m.body(self.model.names[jid]).jntadr[0]))
            self.joints.append((self.model.joints[jid], int(mj.qposadr[0]), int(mj.dofadr[0]), int(mj.type[0])))
        eq = mujoco.mjtConstraint.mjCNSTR_EQUALITY

        self._equality = lambda: np.flatnonzero(self.d.efc_type[: self.d.nefc] == eq)

    def _set(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Write (q, v) into MuJoCo; returns T (nv_mj, nv)."""
        T = np.zeros((self.m.nv, self.model.nv))
        for j, qa, da, kind in self.joints:
            x, w = q[j.idx_q : j.idx_q + j.nq], v[j.idx_v : j.idx_v + j.nv]
            if kind == mujoco.mjtJoint.mjJNT_FREE:
                R = pin.Quaternion(x[6], x[3], x[4], x[5]).toRotationMatrix()
                self.d.qpos[qa : qa + 7] = np.r_[x[:3], x[6], x[3:6]]
                self.d.qvel[da : da + 6] = np.r_[R @ w[:3], w[3:]]
                T[da : da + 3, j.idx_v : j.idx_v + 3] = R
                T[da + 3 : da + 6, j.idx_v + 3 : j.idx_v + 6] = np.eye(3)
            elif kind == mujoco.mjtJoint.mjJNT_BALL:
                self.d.qpos[qa : qa + 4] = np.r_[x[3], x[:3]]
                self.d.qvel[da : da + 3] = w
                T[da : da + 3, j.idx_v : j.idx_v + 3] = np.eye(3)
            else:
                self.d.qpos[qa], self.d.qvel[da] = x[0], w[0]
                T[da, j.idx_v] = 1.0
        mujoco.mj_forward(self.m, self.d)
        return T

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Equality-constraint Jacobian in Pinocchio's velocities, J_mj T (rows, nv)."""
        T = self._set(q, np.zeros(self.model.nv))
        rows = self._equality()
        J = self.d.efc_J[: self.d.nefc * self.m.nv].reshape(self.d.nefc, self.m.nv)[rows]
        return J @ T

    def closure_error(self, q: np.ndarray) -> float:
        """Largest MuJoCo equality-constraint violation at ``q`` (m or rad)."""
        self._set(q, np.zeros(self.model.nv))
        return float(np.abs(self.d.efc_pos[self._equality()]).max())

    def terms(self, q: np.ndarray, v: np.ndarray):
        """(M, h, J, Jdot v) in Pinocchio's coordinates at (q, v)."""
        T = self._set(q, v)
        M_mj = np.zeros((self.m.nv, self.m.nv))
        mujoco.mj_fullM(self.m, self.d, M_mj)
        b = self.d.qfrc_bias - self.d.qfrc_passive
        Tdv = np.zeros(self.m.nv)
        for j, _, da, kind in self.joints:
            if kind == mujoco.mjtJoint.mjJNT_FREE:
                w = v[j.idx_v : j.idx_v + 6]
                Tdv[da : da + 3] = T[da : da + 3, j.idx_v : j.idx_v + 3] @ np.cross(w[3:], w[:3])
        M, h = T.T @ M_mj @ T, T.T @ (b + M_mj @ Tdv)
        J = self.jacobian(q)

        def D(eps):
            return (self.jacobian(pin.integrate(self.model, q, eps * v)) - self.jacobian(pin.integrate(self.model, q, -eps * v))) @ v / (2 * eps)

        eps = 1e-4
        Jdv = (4.0 * D(eps) - D(2 * eps)) / 3.0
        return M, h, J, Jdv

    def _reduction(self, J, Jdv):
        ind = self.mech.split.ind_v
        _, s, Vt = np.linalg.svd(J)
        r = int(np.count_nonzero(s > self.rtol * s[0]))
        N = Vt[r:].T
        G = N @ np.linalg.inv(N[ind])
        S = np.zeros((ind.size, self.model.nv))
        S[np.arange(ind.size), ind] = 1.0
        a0 = np.linalg.lstsq(np.vstack([J, S]), np.r_[-Jdv, np.zeros(ind.size)], rcond=None)[0]
        a0 -= G @ a0[ind]  # exactly zero on the independent velocities
        return G, a0

    def inverse_dynamics(self, q, v, ddqi) -> np.ndarray:
        """Generalized forces (ni,) on the independent coordinates for the motion (q, v, ddq_i)."""
        M, h, J, Jdv = self.terms(q, v)
        G, a0 = self._reduction(J, Jdv)
        return G.T @ (M @ (G @ ddqi + a0) + h)

    def forward_dynamics(self, q, v, tau_a) -> np.ndarray:
        """Accelerations (ni,) of the independent coordinates under actuator forces ``tau_a`` (na,)."""
        M, h, J, Jdv = self.terms(q, v)
        G, a0 = self._reduction(J, Jdv)
        tau = np.zeros(self.model.nv)
        tau[self.mech.split.act_v] = tau_a
        return np.linalg.solve(G.T @ M @ G, G.T @ (tau - h - M @ a0))
