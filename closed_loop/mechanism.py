r"""A closed-loop mechanism: a Pinocchio tree, loop closures, actuated joints, springs, gravity.

The tree's configuration ``q`` (nq,) and velocity ``v`` (nv,) are those of
Pinocchio (free-flyer quaternions included). The closures stack into one
residual :math:`e(q)` (nc,) and Jacobian :math:`J(q)` (nc x nv); the actuated
joints (1-dof or any joint with ``nq = nv``) select the rows :math:`S` of
``v`` (na x nv) driven by the actuators. The equations of motion are

.. math::  M(q)\,a + h(q, v) = S^T \tau_a + \tau_s(q) + J^T \lambda,
           \qquad e(q) = 0,\quad J v = 0,\quad J a + \dot J v = 0

with gravity inside :math:`h` and the spring forces :math:`\tau_s`. The
operations live in :mod:`.assembly`, :mod:`.tangent`, :mod:`.dynamics` and
:mod:`.residuals`, their per-sample kernels in :mod:`.constraints` (:math:`e`,
:math:`J`, :math:`\dot J v`) and :mod:`.linalg` (the closure system
:math:`[S; -J]`); this class validates the declaration, owns the Pinocchio
data objects (re-used for every sample) and exposes those operations as methods.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from . import assembly, dynamics, residuals, tangent
from .closures import Closure, FrameClosure, PointClosure
from .constraints import ConstraintStack
from .errors import MechanismError
from .linalg import ClosureLayout
from .springs import JointSpring, SpringSet, joint_id

log = logging.getLogger(__name__)


class ClosedLoopMechanism:
    """A Pinocchio tree closed by ``closures`` and driven through ``actuated_joints``.

    Parameters
    ----------
    model:
        The cut-open tree (copied; the copy's gravity is set from ``gravity``).
    closures:
        :class:`PointClosure` / :class:`FrameClosure` declarations (frame names of ``model``).
    actuated_joints:
        Names of the joints whose coordinates the actuators impose (``nq = nv`` each).
    springs:
        :class:`JointSpring` declarations.
    gravity:
        Gravity acceleration vector (3,) in the world frame, m/s^2; ``None`` keeps the model's.
    q_reference:
        Configuration (nq,) where assemblies start when no guess is given; default the neutral one.
    tolerance:
        Assembly succeeds when the 2-norm of the stacked closure residual is at most this (m, or rad).
    max_iterations:
        Gauss-Newton iteration limit of one assembly.
    rcond_min:
        The closure system :math:`[S; -J]` (:mod:`.linalg`; regular exactly when the passive-joint
        Jacobian is) counts as singular below this reciprocal condition number.

    Attributes
    ----------
    model, data:
        The Pinocchio model (a copy, with the gravity set) and the data object every operation re-uses.
    nq, nv, na, nc:
        Configuration and velocity sizes of the tree, number of actuated velocities, closure rows.
    act_q, act_v, free_v:
        Indices of the actuated coordinates in ``q``, of the actuated and the passive ones in ``v``.
    q_reference:
        Start of assemblies without a guess (settable; e.g. an assembled home configuration:
        then the first sample starts from it moved along its tangent, see :mod:`.assembly`).
    proximal:
        ``pin.ProximalSettings`` of the forward dynamics (accuracy, accuracy, mu = 1e-10, 100
        iterations): a small mu makes redundant closure rows solvable.
    """

    def __init__(
        self,
        model: pin.Model,
        closures: Sequence[Closure],
        actuated_joints: Sequence[str],
        springs: Sequence[JointSpring] = (),
        gravity: Sequence[float] | np.ndarray | None = None,
        *,
        q_reference: np.ndarray | None = None,
        tolerance: float = 1e-13,
        max_iterations: int = 50,
        rcond_min: float = 1e-10,
    ):
        self.model = pin.Model(model)
        if gravity is not None:
            g = np.asarray(gravity, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise MechanismError(f"gravity must be 3 finite numbers (m/s^2), got {gravity!r}")
            self.model.gravity = pin.Motion(g, np.zeros(3))
        self.data = self.model.createData()
        if not self.model.check(self.data):
            raise MechanismError("the Pinocchio model fails model.check(data) (joint ordering?)")
        self.closures: tuple[Closure, ...] = tuple(closures)
        self._build_closures()
        self.springs = SpringSet(self.model, springs)
        self._build_actuation(actuated_joints)
        self.tolerance = float(tolerance)
        self.max_iterations = int(max_iterations)
        self.rcond_min = float(rcond_min)
        self.q_reference = q_reference  # normalized and checked by the setter
        self.proximal = pin.ProximalSettings(1e-14, 1e-14, 1e-10, 100)

    # -------------------------------------------------------------- building
    def _build_closures(self) -> None:
        model = self.model
        for c in self.closures:
            if not isinstance(c, (PointClosure, FrameClosure)):
                raise MechanismError(f"closure {c!r} is not a PointClosure or FrameClosure")
        self._stack = ConstraintStack(model, self.data, [c.build(model) for c in self.closures])
        self._cms, self._cds = self._stack.models, self._stack.datas
        self._pairs = tuple(zip(self._cms, self._cds))
        self.nc = self._stack.nc
        self._rcms = pin.StdVec_RigidConstraintModel()
        for cm in self._cms:
            self._rcms.append(pin.convertToRigidConstraintModel(model, cm))
        self._rcds = pin.StdVec_RigidConstraintData()
        for rcm in self._rcms:
            self._rcds.append(rcm.createData())
        if len(self._rcms):
            pin.initConstraintDynamics(model, self.data, self._rcms, self._rcds)
        # the per-sample kernels (bound once: they run several times per sample)
        self._position = self._stack.position
        self._bias = self._stack.bias

    def _build_actuation(self, names: Sequence[str]) -> None:
        model = self.model
        if isinstance(names, str):
            raise MechanismError(f"actuated_joints must be a list of joint names, got {names!r}")
        act_q, act_v = [], []
        for name in names:
            joint = model.joints[joint_id(model, name, "actuated joint")]
            if joint.nq != joint.nv:
                raise MechanismError(f"actuated joint {name!r}: only joints with nq = nv can be actuated")
            if joint.idx_v in act_v:
                raise MechanismError(f"actuated joint {name!r} is listed twice")
            act_q += range(joint.idx_q, joint.idx_q + joint.nq)
            act_v += range(joint.idx_v, joint.idx_v + joint.nv)
        if not act_v:
            raise MechanismError("a mechanism needs at least one actuated joint")
        self.actuated_joints = tuple(names)
        self.nq, self.nv, self.na = model.nq, model.nv, len(act_v)
        self.act_q = np.array(act_q, dtype=int)
        self.act_v = np.array(act_v, dtype=int)
        self._layout = ClosureLayout(self.nv, self.act_v, self.nc)
        self.free_v = self._layout.free_v
        nf = self.free_v.size
        if self.nc and not nf:
            raise MechanismError("every joint is actuated: closures would constrain the actuators themselves")
        if self.nc < nf:
            raise MechanismError(
                f"{self.nc} closure rows cannot determine the {nf} passive degrees of freedom "
                "(declare more closures or more actuated joints)"
            )

    @property
    def q_reference(self) -> np.ndarray:
        return self._q_reference

    @q_reference.setter
    def q_reference(self, q: np.ndarray | None) -> None:
        self._q_reference = self._reference(q)
        self._reference_tangent = None  # (q_a, G) of the reference, computed when first needed; False: none

    def _reference_predictor(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(actuated coordinates, tangent basis G) of ``q_reference`` if it is assembled and regular, else None."""
        if self._reference_tangent is None:
            q = self._q_reference
            e, J = self._position(q)
            system = self._layout.system(J)
            ok = e.dot(e) <= self.tolerance**2 and not system.singular(self.rcond_min)
            self._reference_tangent = (q[self.act_q].copy(), system.G) if ok else False
        return self._reference_tangent or None

    def _reference(self, q: np.ndarray | None) -> np.ndarray:
        if q is None:
            return pin.neutral(self.model)
        q = np.array(q, dtype=float)
        if q.shape != (self.nq,) or not np.all(np.isfinite(q)):
            raise MechanismError(f"q_reference must be {self.nq} finite numbers, got shape {q.shape}")
        return pin.normalize(self.model, q)

    # ---------------------------------------------------- per-sample kernels
    # _position(q) -> (e (nc,), J (nc, nv)) and _bias(q, v) -> Jdot v (nc,) are the bound methods of
    # the mechanism's ConstraintStack (see .constraints), set in _build_closures.

    # ------------------------------------------------------------ operations
    def assemble(self, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Configurations (..., nq) closing every loop at actuated coordinates ``qa`` (..., na); :mod:`.assembly`."""
        return assembly.assemble(self, qa, guess)

    def tangent_basis(self, q: np.ndarray) -> np.ndarray:
        """Tangent basis G (..., nv, na) of assembled configurations ``q`` (..., nq). See :mod:`.tangent`."""
        return tangent.tangent_basis(self, q)

    def complete(
        self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray | None, guess: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Consistent (q, v, a) from actuated positions, velocities, accelerations (``a`` is ``None``
        when ``ddqa`` is). See :mod:`.tangent`."""
        return tangent.complete(self, qa, dqa, ddqa, guess)

    def inverse_dynamics(
        self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray, method: str = "kkt", guess: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actuator forces (..., na) and closure multipliers (..., nc). See :mod:`.dynamics`."""
        return dynamics.inverse_dynamics(self, qa, dqa, ddqa, method, guess)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations (..., nv) and closure multipliers (..., nc). See :mod:`.dynamics`."""
        return dynamics.forward_dynamics(self, q, v, tau_a)

    def actuated_forward_dynamics(
        self, qa: np.ndarray, dqa: np.ndarray, tau_a: np.ndarray, guess: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations (..., nv) and multipliers (..., nc) from actuated positions, velocities and
        actuator forces (..., na): assembly, v = G dqa, forward dynamics. See :mod:`.dynamics`."""
        return dynamics.actuated_forward_dynamics(self, qa, dqa, tau_a, guess)

    def mass_matrix(self, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Mass matrix in actuated coordinates, G^T M G (..., na, na). See :mod:`.dynamics`."""
        return dynamics.reduced_mass_matrix(self, qa, guess)

    def residuals(
        self, q: np.ndarray, v: np.ndarray | None = None, a: np.ndarray | None = None
    ) -> residuals.Residuals:
        """Closure residuals at position, velocity and acceleration level. See :mod:`.residuals`."""
        return residuals.residuals(self, q, v, a)

    def spring_forces(self, q: np.ndarray) -> np.ndarray:
        """Generalized spring forces (..., nv) at configurations ``q`` (..., nq), N or N m."""
        q = np.asarray(q, dtype=float)
        flat = q.reshape(-1, self.nq)
        return np.array([self.springs.force(x, self.nv) for x in flat]).reshape(q.shape[:-1] + (self.nv,))

    def __repr__(self) -> str:
        kinds = ", ".join(f"{c.kind} {c.frame_a}-{c.frame_b}" for c in self.closures)
        return (
            f"ClosedLoopMechanism(nq={self.nq}, nv={self.nv}, actuated={list(self.actuated_joints)}, "
            f"closures=[{kinds}], springs={len(self.springs.springs)})"
        )
