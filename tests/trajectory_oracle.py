r"""An oracle for the closed-loop tests that shares nothing with the engines it checks: MuJoCo's kinematics and
``mj_inverse``, differentiated by finite differences of assembled trajectories.

MuJoCo (``mujoco.MjModel.from_xml_path``) loads the MJCF fixture. For a state of the independent
coordinates :math:`(q_i, \dot q_i, \ddot q_i)` (Pinocchio's convention, the engines' inputs), the path

.. math::  q_i(t) = q_i \oplus (t\,\dot q_i + \tfrac{t^2}{2}\,\ddot q_i)

(``pin.integrate`` of the independent joints only: its velocity at :math:`t = 0` is :math:`\dot q_i`, its
acceleration :math:`\ddot q_i`, the term :math:`\mathrm{ad}_{\dot q_i}\dot q_i` of a Lie group vanishing) is
assembled at :math:`t_k = k h`, :math:`k = -4..4`, with MuJoCo's kinematics only: Gauss-Newton on the
equality rows' ``efc_pos`` over the dependent dofs (``efc_J`` after ``mj_fwdPosition``, steps by
``mj_integratePos``), each point started from its neighbour towards :math:`t = 0` (the branch of the
configuration given). The velocity and the acceleration of the whole mechanism are then the central
differences of order 8 of :math:`d_k` = ``mj_differentiatePos`` :math:`(q(0), q(t_k))` (MuJoCo's ``qvel``
coordinates; for a free joint the world position's and the body rotation's, whose second derivatives are
MuJoCo's ``qacc``):

.. math::  \dot q = \frac1h \sum_k c_k d_k, \qquad \ddot q = \frac1{h^2} \sum_k c''_k d_k.

The generalized forces on the independent coordinates follow by virtual work from MuJoCo's own inverse
dynamics with its constraint solver off (``mj_inverse``: :math:`M\ddot q + c - \tau_{passive}`, springs,
dampers, armature and gravity included) and the velocity map :math:`G` (``qvel`` per unit independent
velocity, the first derivative along each independent coordinate's own path):

.. math::  \tau_i = G^T\,\mathrm{inverse}(q, \dot q, \ddot q_0 + G\ddot q_i), \qquad
           G^T\,\mathrm{inverse}(q, \dot q, \ddot q_0 + G x) = S_a^T\tau_a \ \text{(forward dynamics, affine in } x),

:math:`\ddot q_0` the second difference along the path at :math:`\ddot q_i = 0` (the acceleration
:math:`\ddot q_i` enters the second derivative through :math:`G` only: so the path stays short when an
acceleration is large).

Its accuracy is that of the differences: about 1e-12..1e-9 relative on the fixtures' states near their
reference (``scripts/oracle_table.py``), less near a singular configuration, where the path's higher
derivatives grow (and the assembly may fail a few steps away). No null space, no SVD, no
:math:`\dot J v`, no reduction by the KKT equations: the ideas of the engines
under test (``pinocchio``, ``mujoco``, ``mujoco-file``) appear nowhere here. Nothing of ``closed_loop`` is
used but the mechanism's joint names and index sets (which coordinates are independent or actuated).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin

def central_differences(m: int) -> tuple[np.ndarray, np.ndarray]:
    """The weights of the central differences of order 2m on the points -m..m: first and second derivative
    (exact for polynomials of degree 2m)."""
    k = np.arange(-m, m + 1, dtype=float)
    V = np.vander(k, 2 * m + 1, increasing=True).T / np.array([math.factorial(p) for p in range(2 * m + 1)])[:, None]
    return tuple(np.linalg.solve(V, np.eye(2 * m + 1)[d]) for d in (1, 2))


#: central differences of order 8 (points -4..4): first and second derivative
FIRST, SECOND = central_differences(4)


class TrajectoryOracle:
    """MuJoCo's model of the MJCF file ``path`` (or an ``mujoco.MjModel``) at the states of ``mech`` (matched by
    joint name); ``step``: the time step h of the differences, s, shortened so that no independent coordinate moves
    more than ``speed`` h in a step (m or rad: the differences' accuracy is that of the path's length)."""

    def __init__(self, path, mech, step: float = 2e-3, speed: float = 1.0, points: int = 4, iterations: int = 60):
        self.m = path if isinstance(path, mujoco.MjModel) else mujoco.MjModel.from_xml_path(str(path))
        self.d = mujoco.MjData(self.m)
        self.mech, self.model, self.h, self.speed, self.iterations = mech, mech.physics.model, step, speed, iterations
        self.joints = []  # (Pinocchio joint, MuJoCo qposadr, dofadr, type)
        qmap, vmap = np.empty(self.model.nq, dtype=int), np.empty(self.model.nv, dtype=int)
        for jid in range(1, self.model.njoints):
            try:
                mj = self.m.joint(self.model.names[jid])
            except KeyError:  # an unnamed MuJoCo joint, named after its body (the body's only joint)
                mj = self.m.joint(int(self.m.body(self.model.names[jid]).jntadr[0]))
            j, qa, da, kind = self.model.joints[jid], int(mj.qposadr[0]), int(mj.dofadr[0]), int(mj.type[0])
            self.joints.append((j, qa, da, kind))
            order = {mujoco.mjtJoint.mjJNT_FREE: [0, 1, 2, 4, 5, 6, 3], mujoco.mjtJoint.mjJNT_BALL: [1, 2, 3, 0]}
            qmap[j.idx_q : j.idx_q + j.nq] = qa + np.array(order.get(kind, range(j.nq)))
            vmap[j.idx_v : j.idx_v + j.nv] = da + np.arange(j.nv)  # blocks of the same span (a free joint's
            # linear velocity: body axes in Pinocchio, world axes in MuJoCo)
        self.qmap = qmap
        self.first, self.second = central_differences(points)
        self.ind_qpos = qmap[mech.split.ind_q]
        self.dep_dof = vmap[np.setdiff1d(np.arange(self.model.nv), mech.split.ind_v)]
        self._equality = lambda: np.flatnonzero(self.d.efc_type[: self.d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)

    # ------------------------------------------------------------ MuJoCo's kinematics
    def qpos(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration ``q`` as MuJoCo's ``qpos``."""
        out = self.m.qpos0.copy()
        out[self.qmap] = q
        return out

    def _rows(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.d.qpos[:] = qpos
        mujoco.mj_fwdPosition(self.m, self.d)
        rows = self._equality()
        J = self.d.efc_J[: self.d.nefc * self.m.nv].reshape(self.d.nefc, self.m.nv)[rows]
        return self.d.efc_pos[rows].copy(), J

    def closure_error(self, q: np.ndarray) -> float:
        """Largest MuJoCo equality-constraint violation at Pinocchio's configuration ``q`` (m or rad)."""
        return float(np.abs(self._rows(self.qpos(q))[0]).max())

    def close(self, qpos: np.ndarray) -> np.ndarray:
        """``qpos`` with its dependent dofs moved by Gauss-Newton until MuJoCo's equality rows are closed (or, for
        rows that cannot all close, until the least-squares steps stop shrinking)."""
        qpos = qpos.copy()
        last = np.inf
        for _ in range(self.iterations):
            e, J = self._rows(qpos)
            if not e.size or not self.dep_dof.size:
                return qpos
            step = np.linalg.lstsq(J[:, self.dep_dof], -e, rcond=None)[0]
            size = float(np.abs(step).max())
            if size >= last and size < 1e-12:
                return qpos  # at rounding: the step no longer shrinks
            dq = np.zeros(self.m.nv)
            dq[self.dep_dof] = step
            mujoco.mj_integratePos(self.m, qpos, dq, 1.0)
            last = size
        raise AssertionError(f"the oracle cannot close the loops (residual {np.abs(e).max():.3g})")

    def _path(self, q0: np.ndarray, dqi: np.ndarray, ddqi: np.ndarray, h: float) -> list[np.ndarray]:
        """The assembled ``qpos`` at t = -4h..4h along the path of the independent coordinates from ``q0``."""
        out: list[np.ndarray | None] = [None] * len(self.first)
        centre = len(self.first) // 2
        out[centre] = self.close(self.qpos(q0))
        for side in (1, -1):
            start = out[centre]
            for k in range(1, centre + 1):
                t = side * k * h
                dv = np.zeros(self.model.nv)
                dv[self.mech.split.ind_v] = t * dqi + 0.5 * t * t * ddqi
                moved = self.qpos(pin.integrate(self.model, q0, dv))
                trial = start.copy()
                trial[self.ind_qpos] = moved[self.ind_qpos]
                start = out[centre + side * k] = self.close(trial)
        return out

    def _derivatives(self, path: list[np.ndarray], h: float) -> tuple[np.ndarray, np.ndarray]:
        centre = path[len(path) // 2]
        d = np.empty((len(path), self.m.nv))
        for k, x in enumerate(path):
            mujoco.mj_differentiatePos(self.m, d[k], 1.0, centre, x)
        return self.first @ d / h, self.second @ d / h**2

    def _differences(self, q0: np.ndarray, dqi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(qpos, qvel, qacc at ddqi = 0) along the path at velocity ``dqi``, with the step shortened where a
        velocity is above ``speed`` so that a step moves no coordinate more than ``speed`` h."""
        h = self.h * min(1.0, self.speed / max(float(np.abs(dqi).max(initial=0.0)), 1e-300))
        path = self._path(q0, dqi, np.zeros(self.mech.split.ni), h)
        return (path[len(path) // 2], *self._derivatives(path, h))

    def velocity_map(self, q0: np.ndarray, speed: float = 0.25) -> np.ndarray:
        """G (nv_mj, ni): MuJoCo's ``qvel`` per unit independent velocity at ``q0``, from the paths at ``speed``
        along each independent coordinate (m/s or rad/s: a first derivative needs a shorter path than a second)."""
        return np.column_stack([self._differences(q0, speed * unit)[1] / speed for unit in np.eye(self.mech.split.ni)])

    def motion(self, q0: np.ndarray, dqi: np.ndarray, ddqi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""(qpos, qvel, qacc) in MuJoCo's coordinates of the motion through Pinocchio's configuration ``q0`` (its
        independent coordinates and branch) with independent velocities ``dqi`` and accelerations ``ddqi``.

        The acceleration is the second difference along the path at ``ddqi = 0`` plus :math:`G\,\ddot q_i`:
        the same second derivative (:math:`\ddot q_i` enters it through the velocity map only), from a path
        that does not run far when an acceleration is large (a light link's, under a force)."""
        qpos, qvel, qacc = self._differences(q0, dqi)
        return qpos, qvel, qacc + self.velocity_map(q0) @ ddqi

    def to_mujoco(self, q, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """An engine's (q, v, a) in Pinocchio's coordinates as MuJoCo's (qpos, qvel, qacc): a free joint's linear
        velocity rotated to the world, its acceleration with the term :math:`R(\\omega \\times v)`."""
        qvel, qacc = np.empty(self.m.nv), np.empty(self.m.nv)
        for j, _, da, kind in self.joints:
            x, w, dw = q[j.idx_q : j.idx_q + j.nq], v[j.idx_v : j.idx_v + j.nv], a[j.idx_v : j.idx_v + j.nv]
            if kind == mujoco.mjtJoint.mjJNT_FREE:
                R = pin.Quaternion(x[6], x[3], x[4], x[5]).toRotationMatrix()
                qvel[da : da + 6] = np.r_[R @ w[:3], w[3:]]
                qacc[da : da + 6] = np.r_[R @ (dw[:3] + np.cross(w[3:], w[:3])), dw[3:]]
            else:
                qvel[da : da + j.nv], qacc[da : da + j.nv] = w, dw
        return self.qpos(q), qvel, qacc

    # ------------------------------------------------------------ MuJoCo's inverse dynamics
    def _inverse(self, qpos, qvel, qacc) -> np.ndarray:
        """MuJoCo's ``mj_inverse`` with its constraint solver off: :math:`M\\ddot q + c - \\tau_{passive}` (nv_mj,)."""
        flags = self.m.opt.disableflags
        self.m.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        try:
            self.d.qpos[:], self.d.qvel[:], self.d.qacc[:] = qpos, qvel, qacc
            mujoco.mj_inverse(self.m, self.d)
            return self.d.qfrc_inverse.copy()
        finally:
            self.m.opt.disableflags = flags

    def inverse_dynamics(self, q0, dqi, ddqi) -> np.ndarray:
        """Generalized forces (ni,) on the independent coordinates for the motion through ``q0`` (see
        :meth:`motion`)."""
        qpos, qvel, qacc0 = self._differences(q0, dqi)
        G = self.velocity_map(q0)
        return G.T @ self._inverse(qpos, qvel, qacc0 + G @ ddqi)

    def forward_dynamics(self, q0, dqi, tau_a) -> np.ndarray:
        """Accelerations (ni,) of the independent coordinates under actuator forces ``tau_a`` (na,) at ``q0`` with
        independent velocities ``dqi``: the solution of the affine inverse dynamics for the actuator forces on
        the actuated coordinates and none on the others."""
        qpos, qvel, qacc0 = self._differences(q0, dqi)
        G = self.velocity_map(q0)
        base = self._inverse(qpos, qvel, qacc0)
        A = np.column_stack([G.T @ (self._inverse(qpos, qvel, qacc0 + g) - base) for g in G.T])
        return np.linalg.solve(A, self.actuator_forces(tau_a) - G.T @ base)

    def actuator_forces(self, tau_a) -> np.ndarray:
        """The generalized forces (ni,) on the independent coordinates of actuator forces ``tau_a`` (na,)."""
        force = np.zeros(self.mech.split.ni)
        position = {int(v): k for k, v in enumerate(self.mech.split.ind_v)}
        for k, av in enumerate(self.mech.split.act_v):
            force[position[int(av)]] = tau_a[k]
        return force
