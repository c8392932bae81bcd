r"""A closed-loop mechanism: a Pinocchio tree, loop closures, actuated joints, springs, dampers, gravity.

The tree's configuration ``q`` (nq,) and velocity ``v`` (nv,) are those of
Pinocchio (free-flyer quaternions included). The closures stack into one
residual :math:`e(q)` (nc,) and Jacobian :math:`J(q)` (nc x nv), of which the
:math:`r` independent rows :math:`J_k` are kept (:mod:`.structure`, decided once at the
assembled reference configuration, :mod:`.reference`). The velocities split into *independent*
ones :math:`\dot q_i` (the actuated joints, then the unactuated ones that no closure
determines: free joints, floating bases) and :math:`r` *dependent* ones. The
equations of motion are

.. math::  M(q)\,a + h(q, v) = S_a^T \tau_a + \tau_s(q) + \tau_d(v) + J_k^T \lambda,
           \qquad e_k(q) = 0,\quad J_k v = 0,\quad J_k a + \dot J_k v = 0

with gravity inside :math:`h`, spring forces :math:`\tau_s = -k(q - q_0)` and
viscous damping :math:`\tau_d = -d\,v` per joint. The operations live in
:mod:`.assembly`, :mod:`.tangent`, :mod:`.dynamics` and :mod:`.residuals`; this
class validates the declaration, builds the three frozen records they read (:mod:`.records`:
the tree with its kernels and forces, the split decided at the reference, the numerics)
and exposes the operations as methods: in
*independent* coordinates (``*_independent``, any mechanism) and in *actuated*
coordinates (when every independent coordinate is actuated; otherwise a
:class:`~closed_loop.errors.FreeJointError` names the free joints).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from operator import attrgetter

import numpy as np
import pinocchio as pin

from closed_loop import assembly, coordinates, dynamics, reference, residuals, structure, tangent
from closed_loop.closures import Closure, FrameClosure, MaskedClosure, PointClosure
from closed_loop.constraint_stack import ConstraintStack
from closed_loop.errors import AssemblyError, FreeJointError, MechanismError, shown
from closed_loop.linalg import ClosureLayout
from closed_loop.records import Numerics, Physics, Split
from closed_loop.springs import JointDamper, JointSpring, SpringSet, damping_vector, joint_id
from closed_loop.structure import RANK_RTOL


class ClosedLoopMechanism:
    """A Pinocchio tree closed by ``closures`` and driven through ``actuated_joints``.

    Parameters
    ----------
    model:
        The cut-open tree (copied; the copy's gravity is set from ``gravity``; its ``damping``
        (nv,) is used as viscous damping unless ``dampers`` name the joint).
    closures:
        :class:`PointClosure` / :class:`FrameClosure` / :class:`MaskedClosure` (frame names of ``model``).
    actuated_joints:
        Names of the joints whose coordinates the actuators impose (``nq = nv`` each); may be empty.
    springs, dampers:
        :class:`JointSpring` (N/m or N m/rad) and :class:`JointDamper` (N s/m or N m s/rad) declarations.
    independent_joints:
        Unactuated joints to take as independent coordinates where the closures leave a choice
        (e.g. which revolute of a ball-ended rod carries its free spin); default: chosen by pivoted QR.
    gravity:
        Gravity acceleration vector (3,) in the world frame, m/s^2; ``None`` keeps the model's.
    q_reference:
        Configuration (nq,) defining the assembly branch; default the neutral one. It is
        assembled (its independent coordinates held) when the mechanism is built.
    tolerance:
        Assembly tolerance: the 2-norm of the closure residual, rows scaled by their closure's own
        ``tolerance`` (m) / ``angular_tolerance`` (rad) where given, must be at most this.
    rank_rtol:
        Relative singular-value tolerance of the closure rank (:mod:`.structure`).
    redundant_tolerance:
        Largest residual (m or rad) the dropped (dependent) rows may keep at the reference before
        the closures count as over-constrained.
    max_iterations, rcond_min:
        Gauss-Newton iteration limit; reciprocal condition number below which the closure system
        :math:`[S_i; -J_k]` is singular.

    Attributes
    ----------
    physics, split, numerics:
        What the operations read (:mod:`.records`): the tree, its closure kernels and forces; the
        sizes, index sets and closure layout decided at the reference; the tolerances. Their fields
        are also read-only attributes of the mechanism:
        ``model, data, stack, springs`` (a ``SpringSet``; ``springs.springs`` the declarations), ``damped``;
        ``nq, nv, na, nc, rank, ni`` (tree sizes, actuated velocities, closure rows, rows kept,
        independent velocities); ``act_v, ind_q, ind_v, dep_v, kept_rows`` (indices in ``v`` / ``q`` and
        of the closure rows kept; an unbounded revolute, ``nq = 2``, is one coordinate, its angle: see
        :meth:`independent_positions`); ``tolerance, max_iterations, rcond_min, rank_rtol, redundant_tolerance``.
    damping:
        Viscous damping (nv,) per velocity, N s/m or N m s/rad (settable as a whole vector).
    closures, dampers, actuated_joints, act_q:
        As given; the positions of the actuated joints in ``q``.
    free_joints, independent_joints, independent_coordinates, independent_q_names:
        Joints that move without changing any closure; joints of the independent coordinates
        (actuated first); names of the independent velocities (order of ``ind_v``) and positions (``ind_q``).
    q_reference, residual_at_reference:
        The assembled reference configuration (settable: a new one is assembled at its own independent
        coordinates); the largest residual (m or rad) of every closure row there, dropped rows included.
    """

    def __init__(
        self,
        model: pin.Model,
        closures: Sequence[Closure],
        actuated_joints: Sequence[str],
        springs: Sequence[JointSpring] = (),
        gravity: Sequence[float] | np.ndarray | None = None,
        *,
        dampers: Sequence[JointDamper] = (),
        independent_joints: Sequence[str] = (),
        q_reference: np.ndarray | None = None,
        tolerance: float = 1e-13,
        max_iterations: int = 50,
        rcond_min: float = 1e-10,
        rank_rtol: float = RANK_RTOL,
        redundant_tolerance: float = 1e-5,
    ):
        model = pin.Model(model)
        if gravity is not None:
            g = np.asarray(gravity, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise MechanismError(f"gravity must be 3 finite numbers (m/s^2), got {shown(gravity)}")
            model.gravity = pin.Motion(g, np.zeros(3))
        data = model.createData()
        if not model.check(data):
            raise MechanismError("the Pinocchio model fails model.check(data) (joint ordering?)")
        if model.nv == 0:  # refused before any linear algebra sees an empty system
            raise MechanismError("the tree has no movable joint (every joint is fixed): there is nothing to move")
        for name, value in (("tolerance", tolerance), ("rank_rtol", rank_rtol), ("redundant_tolerance", redundant_tolerance)):
            if not (isinstance(value, (int, float)) and value > 0 and np.isfinite(value)):
                raise MechanismError(f"{name} must be a positive number, got {shown(value)}")
        self.closures: tuple[Closure, ...] = tuple(closures)
        for c in self.closures:
            if not isinstance(c, (PointClosure, FrameClosure, MaskedClosure)):
                raise MechanismError(f"closure {c!r} is not a PointClosure, FrameClosure or MaskedClosure")
        stack = ConstraintStack(model, data, [c.build(model) for c in self.closures])
        spring_set = SpringSet(model, springs)
        self.dampers = tuple(dampers)
        damping = _damping(model, damping_vector(model, self.dampers))
        self.physics = Physics(model, data, stack, spring_set, damping, bool(np.any(damping)))
        act_v = self._build_actuation(actuated_joints)
        self.numerics = Numerics(float(tolerance), int(max_iterations), float(rcond_min), float(rank_rtol),
                                 float(redundant_tolerance), self._row_scale(float(tolerance)), None,
                                 pin.ProximalSettings(1e-14, 1e-14, 1e-10, 100))
        self._build_structure(q_reference, act_v, coordinates.preferred(model, independent_joints, act_v))

    # -------------------------------------------------------------- building
    def _build_actuation(self, names: Sequence[str]) -> np.ndarray:
        """Check the actuated joints; set ``actuated_joints``, ``act_q``; return ``act_v``."""
        model = self.physics.model
        if isinstance(names, str):
            raise MechanismError(f"actuated_joints must be a list of joint names, got {shown(names)}")
        act_q, act_v = [], []
        for name in names:
            joint = model.joints[joint_id(model, name, "actuated joint")]
            if joint.nq != joint.nv and joint.nv != 1:
                raise MechanismError(
                    f"actuated joint {name!r}: only 1-dof joints or joints with nq = nv (no quaternion) can be actuated"
                )
            if joint.idx_v in act_v:
                raise MechanismError(f"actuated joint {name!r} is listed twice")
            act_q += range(joint.idx_q, joint.idx_q + joint.nv)  # an unbounded revolute: its cos slot
            act_v += range(joint.idx_v, joint.idx_v + joint.nv)
        self.actuated_joints = tuple(names)
        self.act_q = np.array(act_q, dtype=int)
        return np.array(act_v, dtype=int)

    def _row_scale(self, tolerance: float) -> np.ndarray | None:
        """Per closure row: its tolerance divided by the mechanism's (None when all are the mechanism's)."""
        scale = []
        for c in self.closures:
            lin = tolerance if c.tolerance is None else c.tolerance
            ang = tolerance if c.angular_tolerance is None else c.angular_tolerance
            scale += [ang if a else lin for a in c.angular_rows]
        scale = np.array(scale) / tolerance
        return None if np.all(scale == 1.0) else scale

    def _build_structure(self, q_reference: np.ndarray | None, act_v: np.ndarray, prefer_v: np.ndarray) -> None:
        """Assemble the reference in least squares, find the structure there (the :class:`Split`), then
        assemble it exactly (:mod:`.reference`)."""
        model, stack = self.physics.model, self.physics.stack
        q0 = reference.configuration(model, q_reference)
        q_ls, s = reference.structure(self, q0, act_v, prefer_v)
        self.singular_values, self.free_joints = s.singular_values, s.free_joints
        stack.keep(s.rows)
        if structure.inconsistent(s) and self.numerics.all_row_scale is None:
            stack.project(s.rows)  # numerically over-constrained: no dependence on the rows dropped
        all_scale = self.numerics.all_row_scale
        self.numerics = replace(self.numerics, row_scale=None if all_scale is None else all_scale[s.rows])
        c = coordinates.independent(model, s.independent_v)
        self._angles = c.angles
        self.independent_coordinates = c.names_v  # velocity coordinates, in the order of ind_v
        self.independent_q_names = c.names_q  # position coordinates, in the order of ind_q
        self.independent_joints = c.joints
        ni = s.independent_v.size
        for index in (act_v, s.independent_v, c.ind_q, s.dependent_v, s.rows):
            index.flags.writeable = False  # decided once, at the reference
        self.split = Split(
            nq=model.nq, nv=model.nv, na=act_v.size, nc=stack.nc, ni=ni, rank=s.rank, act_v=act_v,
            ind_v=s.independent_v, ind_q=c.ind_q, dep_v=s.dependent_v, kept_rows=s.rows,
            layout=ClosureLayout(model.nv, s.independent_v, s.rank),
            # positions and velocities alike (no quaternion, no unbounded revolute): q[ind_q] = qi directly
            euclidean_independent=c.ind_q.size == ni and not c.angles,
            rigid_constraints=reference.rigid_constraints(model, self.physics.data, stack, s.rank),
        )
        try:
            try:  # the reference's own independent coordinates first, from the reference itself
                solved = reference.assemble(self, q0)
            except AssemblyError:
                solved = reference.assemble(self, q_ls)
        except AssemblyError as exc:
            raise AssemblyError(f"the reference configuration cannot be assembled: {exc}", reason=exc.reason,
                                residual=exc.residual) from None
        self._set_reference(solved)

    def _set_reference(self, solved: assembly.Assembled) -> None:
        self.residual_at_reference, self._tangent = reference.state(self, solved)
        self._q_reference = solved.q

    def independent_positions(self, q: np.ndarray) -> np.ndarray:
        """Independent coordinates (ni_q,) of one configuration ``q`` (nq,): q[ind_q], angles of unbounded revolutes."""
        qi = q[self.split.ind_q].copy()
        for slot, iq in self._angles:
            qi[slot] = np.arctan2(q[iq + 1], q[iq])
        return qi

    def set_independent(self, q: np.ndarray, qi: np.ndarray) -> None:
        """Write independent coordinates ``qi`` (ni_q,) into configuration ``q`` (nq,) in place."""
        q[self.split.ind_q] = qi
        for slot, iq in self._angles:
            q[iq], q[iq + 1] = np.cos(qi[slot]), np.sin(qi[slot])

    # ------------------------------------------------------------ the records, read-only
    model = property(attrgetter("physics.model"), doc="The Pinocchio tree (a copy of the one given).")
    data = property(attrgetter("physics.data"), doc="The Pinocchio data every operation re-uses.")
    stack = property(attrgetter("physics.stack"), doc="The closures' kernels (:mod:`.constraint_stack`).")
    springs = property(attrgetter("physics.springs"), doc="The springs (``springs.springs``: the declarations).")
    damped = property(attrgetter("physics.damped"), doc="Whether any viscous damping is non-zero.")
    nq = property(attrgetter("split.nq"), doc="Configuration size of the tree.")
    nv = property(attrgetter("split.nv"), doc="Velocity size of the tree.")
    na = property(attrgetter("split.na"), doc="Actuated velocities.")
    nc = property(attrgetter("split.nc"), doc="Closure rows.")
    ni = property(attrgetter("split.ni"), doc="Independent velocities.")
    rank = property(attrgetter("split.rank"), doc="Closure rows kept (the closure rank).")
    act_v = property(attrgetter("split.act_v"), doc="Indices of the actuated velocities in ``v``.")
    ind_v = property(attrgetter("split.ind_v"), doc="Indices of the independent velocities in ``v`` (actuated first).")
    ind_q = property(attrgetter("split.ind_q"), doc="Indices of the independent positions in ``q``.")
    dep_v = property(attrgetter("split.dep_v"), doc="Indices of the dependent velocities in ``v``.")
    kept_rows = property(attrgetter("split.kept_rows"), doc="Closure rows kept.")
    tolerance = property(attrgetter("numerics.tolerance"), doc="Assembly tolerance (m or rad, scaled rows).")
    max_iterations = property(attrgetter("numerics.max_iterations"), doc="Gauss-Newton iteration limit.")
    rcond_min = property(attrgetter("numerics.rcond_min"), doc="Singular below this reciprocal condition number.")
    rank_rtol = property(attrgetter("numerics.rank_rtol"), doc="Relative singular-value tolerance of the rank.")
    redundant_tolerance = property(attrgetter("numerics.redundant_tolerance"),
                                   doc="Largest residual (m or rad) the dropped rows may keep.")

    @property
    def damping(self) -> np.ndarray:
        """Viscous damping (nv,) per velocity, N s/m or N m s/rad (read-only; set the whole vector)."""
        return self.physics.damping

    @damping.setter
    def damping(self, d: np.ndarray) -> None:
        d = _damping(self.physics.model, d)
        self.physics = replace(self.physics, damping=d, damped=bool(np.any(d)))

    @property
    def q_reference(self) -> np.ndarray:
        return self._q_reference

    @q_reference.setter
    def q_reference(self, q: np.ndarray | None) -> None:
        """Assemble ``q`` (nq,; None: the neutral configuration) at its own independent coordinates, as
        when the mechanism is built, and make it the reference (the branch every assembly keeps); a
        :class:`MechanismError` when it cannot be assembled there."""
        q = reference.configuration(self.physics.model, q)
        try:
            solved = reference.assemble(self, q)
        except AssemblyError as exc:
            raise MechanismError(f"q_reference cannot be assembled at its own independent coordinates: {exc}") from None
        self._set_reference(solved)

    def reference_tangent(self) -> tuple[np.ndarray, np.ndarray, int]:
        """(independent coordinates (ni_q,), tangent basis G (nv, ni), branch sign) of ``q_reference``,
        which is assembled and regular."""
        return self._tangent

    def _actuated_only(self, what: str) -> None:
        if self.split.ni != self.split.na:
            raise FreeJointError(
                f"{what} in actuated coordinates: joint(s) {', '.join(self.free_joints)} move without changing any "
                "closure; give the motion of every independent coordinate "
                f"({', '.join(self.independent_coordinates)}) instead",
                self.free_joints,
            )

    # ------------------------------------------------------------ kernels
    def closure_residual(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual e (nc,) and Jacobian J (nc, nv) of every closure row at one configuration ``q`` (nq,)."""
        return self.physics.stack.position(q)

    def closure_bias(self, q: np.ndarray, v: np.ndarray, head: np.ndarray | None = None) -> np.ndarray:
        r""":math:`\dot J_k v` (rank,) of the kept rows at one ``q`` (nq,), ``v`` (nv,); ``head`` is prepended."""
        return self.physics.stack.bias(q, v, head)

    # ------------------------------------------------------------ operations
    def assemble_from(self, qi: np.ndarray, start: np.ndarray, index: int = 0) -> assembly.Assembled:
        """One assembly: independent coordinates ``qi`` (ni_q,), Gauss-Newton from ``start`` (nq,);
        ``index`` is the sample index reported in an error. Returns q, J and the tangent basis G."""
        return assembly.solve(self, np.asarray(qi, dtype=float), start, index)

    def assemble_independent(self, qi: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Configurations (..., nq) at independent coordinates ``qi`` (..., ni_q). See :mod:`.assembly`."""
        return assembly.assemble(self, qi, guess)

    def assemble(self, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Configurations (..., nq) closing every loop at actuated coordinates ``qa`` (..., na); :mod:`.assembly`."""
        self._actuated_only("assembly")
        return assembly.assemble(self, qa, guess)

    def tangent_basis(self, q: np.ndarray) -> np.ndarray:
        """Tangent basis G (..., nv, ni) of assembled configurations ``q`` (..., nq). See :mod:`.tangent`."""
        return tangent.tangent_basis(self, q)

    def complete_independent(self, qi, dqi, ddqi, guess=None):
        """Consistent (q, v, a) from independent positions (..., ni_q), velocities and accelerations (..., ni)."""
        return tangent.complete(self, qi, dqi, ddqi, guess)

    def complete(
        self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray | None, guess: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Consistent (q, v, a) from actuated positions, velocities, accelerations (``a`` is ``None``
        when ``ddqa`` is). See :mod:`.tangent`."""
        self._actuated_only("completion")
        return tangent.complete(self, qa, dqa, ddqa, guess)

    def inverse_dynamics_independent(self, qi, dqi, ddqi, method: str = "kkt", guess=None):
        """Generalized forces (..., ni) on the independent coordinates and multipliers (..., nc)."""
        return dynamics.inverse_dynamics(self, qi, dqi, ddqi, method, guess)

    def inverse_dynamics(
        self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray, method: str = "kkt", guess: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actuator forces (..., na) and closure multipliers (..., nc). See :mod:`.dynamics`."""
        self._actuated_only("inverse dynamics")
        return dynamics.inverse_dynamics(self, qa, dqa, ddqa, method, guess)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations (..., nv) and closure multipliers (..., nc) under actuator forces (..., na)."""
        return dynamics.forward_dynamics(self, q, v, tau_a)

    def forward_dynamics_independent(self, qi, dqi, tau_a, guess=None):
        """Accelerations (..., nv) and multipliers (..., nc) from independent positions (..., ni_q) and
        velocities (..., ni) under actuator forces (..., na). See :mod:`.dynamics`."""
        return dynamics.independent_forward_dynamics(self, qi, dqi, tau_a, guess)

    def actuated_forward_dynamics(
        self, qa: np.ndarray, dqa: np.ndarray, tau_a: np.ndarray, guess: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations (..., nv) and multipliers (..., nc) from actuated positions, velocities and
        actuator forces (..., na): assembly, v = G dqa, forward dynamics. See :mod:`.dynamics`."""
        self._actuated_only("forward dynamics")
        return dynamics.independent_forward_dynamics(self, qa, dqa, tau_a, guess)

    def mass_matrix(self, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Mass matrix in independent (= actuated, if no joint is free) coordinates, G^T M G (..., ni, ni)."""
        return dynamics.reduced_mass_matrix(self, qa, guess)

    def residuals(
        self, q: np.ndarray, v: np.ndarray | None = None, a: np.ndarray | None = None
    ) -> residuals.Residuals:
        """Closure residuals at position, velocity and acceleration level. See :mod:`.residuals`."""
        return residuals.residuals(self, q, v, a)

    def spring_forces(self, q: np.ndarray) -> np.ndarray:
        """Generalized spring forces (..., nv) at configurations ``q`` (..., nq), N or N m."""
        q = np.asarray(q, dtype=float)
        nq, nv = self.split.nq, self.split.nv
        return np.array([self.physics.springs.force(x, nv) for x in q.reshape(-1, nq)]).reshape(q.shape[:-1] + (nv,))

    def describe(self) -> dict:
        """Plain-data view: joints, actuated / independent / free coordinates, closures, rank, residual."""
        m = self.model
        return {
            "joints": [m.names[j] for j in range(1, m.njoints)],
            "actuated": list(self.actuated_joints),
            "independent": list(self.independent_coordinates),
            "free": list(self.free_joints),
            "closures": [{"type": c.kind, "frame_a": c.frame_a, "frame_b": c.frame_b, "mask": list(c.mask)}
                         for c in self.closures],
            "closure_rows": self.nc,
            "rank": self.rank,
            "redundant_rows": self.nc - self.rank,
            "residual_at_reference": self.residual_at_reference,
            "gravity": m.gravity.linear.tolist(),
            "springs": [{"joint": s.joint, "stiffness": s.stiffness, "rest": s.rest} for s in self.springs.springs],
            "damping": {m.names[j]: self.damping[m.joints[j].idx_v] for j in range(1, m.njoints)
                        if m.joints[j].nv == 1 and self.damping[m.joints[j].idx_v]},
        }

    def __repr__(self) -> str:
        kinds = ", ".join(f"{c.kind} {c.frame_a}-{c.frame_b}" for c in self.closures)
        return (
            f"ClosedLoopMechanism(nq={self.nq}, nv={self.nv}, actuated={list(self.actuated_joints)}, "
            f"free={list(self.free_joints)}, closures=[{kinds}], rank={self.rank}, springs={len(self.springs.springs)})"
        )


def _damping(model: pin.Model, d: np.ndarray) -> np.ndarray:
    """``d`` checked as viscous damping (nv,) >= 0, N s/m or N m s/rad, as a read-only copy."""
    d = np.array(d, dtype=float)
    if d.shape != (model.nv,) or not np.all(np.isfinite(d)) or np.any(d < 0):
        raise MechanismError(f"damping must be {model.nv} finite numbers >= 0 (N s/m or N m s/rad)")
    d.flags.writeable = False  # set the whole vector, so that `damped` stays right
    return d
