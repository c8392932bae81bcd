r"""A closed-loop mechanism on MuJoCo: the compiled model, its data, coordinate maps and closure kernels.

Everything here is in MuJoCo's coordinates (``qpos`` (nq_mj,), ``qvel`` (nv_mj,);
:mod:`.coordinates` maps to Pinocchio's). The closures stack into one residual
:math:`e(q)` (nc,), Jacobian :math:`J` (nc x nv) and bias :math:`\dot J v` (nc,),
computed from MuJoCo's own kinematics (no Pinocchio): for closure sites ``a``, ``b``
with world positions :math:`p_a, p_b` and rotations :math:`R_a, R_b`,

* connect (point closure): :math:`e = p_b - p_a`, :math:`J = J^p_b - J^p_a`
  (``mj_jacSite``; equal to MuJoCo's own equality rows ``efc_J`` up to their sign);
* weld (frame closure): additionally :math:`e_\omega = R_a \log(R_a^T R_b)` (world axes) and
  :math:`J_\omega = J^r_b - J^r_a`, the derivative of :math:`e_\omega` where it vanishes;

and :math:`\dot J v = (\dot J_b - \dot J_a)\,v` with ``mj_jacDot`` at the site positions:
the exact velocity-product term of :math:`\ddot e = J a + \dot J v`, which MuJoCo's
own soft-constraint solver leaves out. Multipliers :math:`\lambda` of these rows are
the force (and torque) the closure applies on the body of site ``b``, in world axes.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from . import dynamics, kinematics
from .builder import build_spec
from .coordinates import CoordinateMap
from .errors import MujocoError
from .settings import DEFAULT, ConstraintSettings


class MujocoMechanism:
    """The MuJoCo model of a :class:`closed_loop.ClosedLoopMechanism` (build it with :func:`build`).

    Attributes
    ----------
    mechanism:
        The source closed-loop mechanism (Pinocchio).
    spec, model, data:
        ``mujoco.MjSpec``, compiled ``MjModel`` and the ``MjData`` every operation re-uses.
    map:
        :class:`~.coordinates.CoordinateMap` between the Pinocchio and MuJoCo coordinates.
    nq, nv, na, nc:
        MuJoCo's qpos and qvel sizes, actuated velocities, closure rows.
    act_qpos, act_dof, free_dof:
        qpos / dof indices of the actuated joints (order of ``mechanism.actuated_joints``),
        dof indices of the others.
    placeholders:
        Names of the massless bodies given a placeholder mass (:mod:`.builder`).
    tolerance, max_iterations:
        Assembly stops when every closure residual component is at most ``tolerance`` (m, rad).
    """

    def __init__(self, mechanism, settings: ConstraintSettings = DEFAULT, *, tolerance: float = 1e-14,
                 max_iterations: int = 30):  # fmt: skip
        self.mechanism = mechanism
        self.spec, self.placeholders, self.site_pairs = build_spec(mechanism, settings)
        try:
            self.model = self.spec.compile()
        except ValueError as exc:
            text = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
            raise MujocoError(f"MuJoCo cannot compile the mechanism: {text}") from None
        self.data = mujoco.MjData(self.model)
        self.map = CoordinateMap(mechanism.model, self.model)
        self.settings = settings
        self.set_settings(settings)
        m = self.model
        self.nq, self.nv, self.na = m.nq, m.nv, len(mechanism.actuated_joints)
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in mechanism.actuated_joints]
        if any(int(m.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)) for j in jids):
            raise MujocoError("only hinge and slide joints can be actuated on MuJoCo")
        self.act_qpos = np.array([m.jnt_qposadr[j] for j in jids], dtype=int)
        self.act_dof = np.array([m.jnt_dofadr[j] for j in jids], dtype=int)
        self.free_dof = np.setdiff1d(np.arange(self.nv), self.act_dof)
        def sid(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
        self._sites = [(sid(a), sid(b)) for a, b in self.site_pairs]
        self._weld = [int(m.eq_type[i]) == int(mujoco.mjtEq.mjEQ_WELD) for i in range(m.neq)]
        self.nc = sum(6 if w else 3 for w in self._weld)
        self.tolerance, self.max_iterations = float(tolerance), int(max_iterations)
        self._jp, self._jr = np.zeros((2, 3, self.nv)), np.zeros((2, 3, self.nv))
        self.qpos_reference = self.map.q_to_mujoco(mechanism.q_reference)

    def set_settings(self, settings: ConstraintSettings) -> None:
        """Use ``settings`` (solref, solimp of every closure, solver tolerance/iterations) from now on."""
        if not isinstance(settings, ConstraintSettings):
            raise MujocoError(f"settings must be a ConstraintSettings, got {settings!r}")
        m = self.model
        m.eq_solref[:] = settings.solref
        m.eq_solimp[:] = settings.solimp
        m.opt.tolerance, m.opt.iterations = settings.solver_tolerance, settings.solver_iterations
        self.settings = settings

    # ------------------------------------------------------------ kernels on self.data
    def closure_position(self) -> tuple[np.ndarray, np.ndarray]:
        """(e (nc,), J (nc, nv)) at the configuration of ``data`` (after ``mj_kinematics`` + ``mj_comPos``)."""
        m, d = self.model, self.data
        e, J, row = np.empty(self.nc), np.empty((self.nc, self.nv)), 0
        jp, jr = self._jp, self._jr
        for (sa, sb), weld in zip(self._sites, self._weld):
            for k, s in enumerate((sa, sb)):
                mujoco.mj_jacSite(m, d, jp[k], jr[k], s)
            e[row : row + 3] = d.site_xpos[sb] - d.site_xpos[sa]
            J[row : row + 3] = jp[1] - jp[0]
            row += 3
            if weld:
                Ra, Rb = d.site_xmat[sa].reshape(3, 3), d.site_xmat[sb].reshape(3, 3)
                e[row : row + 3] = Ra @ Rotation.from_matrix(Ra.T @ Rb).as_rotvec()
                J[row : row + 3] = jr[1] - jr[0]
                row += 3
        return e, J

    def closure_bias(self) -> np.ndarray:
        """:math:`\\dot J v` (nc,) at the state of ``data`` (after ``mj_comVel``, i.e. ``mj_fwdVelocity``)."""
        m, d = self.model, self.data
        out, row = np.empty(self.nc), 0
        jp, jr = self._jp, self._jr
        for (sa, sb), weld in zip(self._sites, self._weld):
            for k, s in enumerate((sa, sb)):
                mujoco.mj_jacDot(m, d, jp[k], jr[k], d.site_xpos[s], m.site_bodyid[s])
            out[row : row + 3] = (jp[1] - jp[0]) @ d.qvel
            row += 3
            if weld:
                out[row : row + 3] = (jr[1] - jr[0]) @ d.qvel
                row += 3
        return out

    def closure_terms(self, qpos: np.ndarray, qvel: np.ndarray | None = None):
        """(e, J, Jdot v or None) at ``qpos`` (nq,) and optionally ``qvel`` (nv,): one sample."""
        d = self.data
        d.qpos[:] = qpos
        if qvel is None:
            mujoco.mj_kinematics(self.model, d)
            mujoco.mj_comPos(self.model, d)
            return (*self.closure_position(), None)
        d.qvel[:] = qvel
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)
        return (*self.closure_position(), self.closure_bias())

    # ------------------------------------------------------------ operations (batched, (..., n))
    def assemble(self, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Assembled qpos (..., nq) at actuated coordinates ``qa`` (..., na); see :mod:`.kinematics`."""
        return kinematics.assemble(self, qa, guess)

    def complete(self, qa, dqa, ddqa=None, guess=None):
        """Consistent (qpos, qvel, qacc) from the actuated motion; see :mod:`.kinematics`."""
        return kinematics.complete(self, qa, dqa, ddqa, guess)

    def inverse_dynamics(self, qa, dqa, ddqa, guess=None) -> tuple[np.ndarray, np.ndarray]:
        """(actuator forces (..., na), multipliers (..., nc)); see :mod:`.dynamics`."""
        return dynamics.inverse_dynamics(self, qa, dqa, ddqa, guess)

    def forward_dynamics(self, qpos, qvel, tau_a) -> tuple[np.ndarray, np.ndarray]:
        """Hard-constraint (qacc (..., nv), multipliers (..., nc)); see :mod:`.dynamics`."""
        return dynamics.forward_dynamics(self, qpos, qvel, tau_a)

    def actuated_forward_dynamics(self, qa, dqa, tau_a, guess=None) -> tuple[np.ndarray, np.ndarray]:
        """Hard-constraint (qacc, multipliers) from the actuated state; see :mod:`.dynamics`."""
        return dynamics.actuated_forward_dynamics(self, qa, dqa, tau_a, guess)

    def mass_matrix(self, qa, guess=None) -> np.ndarray:
        """Reduced mass matrix G^T M G (..., na, na); see :mod:`.dynamics`."""
        return dynamics.reduced_mass_matrix(self, qa, guess)

    def __repr__(self) -> str:
        return f"MujocoMechanism(nq={self.nq}, nv={self.nv}, na={self.na}, nc={self.nc}, settings={self.settings})"


def build(mech, settings: ConstraintSettings = DEFAULT, **options) -> MujocoMechanism:
    """The MuJoCo model of closed-loop mechanism ``mech`` with closure ``settings`` (see :mod:`.builder`)."""
    return MujocoMechanism(mech, settings, **options)
