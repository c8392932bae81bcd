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
and exposes the operations as methods on one grid: ``<op>`` in *actuated* coordinates
(when every independent coordinate is actuated; otherwise a
:class:`~closed_loop.errors.FreeJointError` names the free joints), ``<op>_independent`` in
*independent* coordinates (any mechanism), ``<op>_tree`` from the tree state ``(q, v)``, for
``<op>`` in ``assemble``, ``complete``, ``inverse_dynamics``, ``forward_dynamics``, ``mass_matrix``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pinocchio as pin

from closed_loop import assembly, coordinates, declaration, dynamics, reference, residuals, tangent
from closed_loop.closures import Closure
from closed_loop.errors import AssemblyError, FreeJointError, MechanismError, OveractuatedError
from closed_loop.springs import JointDamper, JointSpring
from closed_loop.couplings import Coupling
from closed_loop.structure import RANK_RTOL


class ClosedLoopMechanism:
    """A Pinocchio tree closed by ``closures`` and driven through ``actuated_joints``.

    Parameters
    ----------
    model:
        The cut-open tree (copied; the copy's gravity is set from ``gravity``; its ``damping``
        (nv,) is used as viscous damping unless ``dampers`` name the joint).
    closures:
        :class:`PointClosure` / :class:`FrameClosure` / :class:`MaskedClosure` (frame names of ``model``),
        :class:`~closed_loop.couplings.Coupling` (joint-space rows: gears, mimic joints, tendon equalities).
    actuated_joints:
        Names of the joints whose coordinates the actuators impose (``nq = nv`` each); may be empty. A coupling
        follower whose leader is actuated too is left out, with a notice (:func:`.declaration.coupled_motors`).
    springs, dampers:
        :class:`JointSpring` (N/m or N m/rad) and :class:`JointDamper` (N s/m or N m s/rad) declarations.
    tendons:
        :class:`~closed_loop.tendons.FixedTendon` (lengths of 1-dof joints with a spring and a damper on them).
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
        sizes, index sets and closure layout decided at the reference; the tolerances. The one way to
        read them: ``mech.physics.model``, ``mech.split.ni``, ``mech.numerics.tolerance`` (no aliases).
    damping:
        Viscous damping (nv,) per velocity, N s/m or N m s/rad (settable as a whole vector).
    closures, dampers, actuated_joints, act_q:
        As given (the actuated joints without the followers of actuated leaders); the positions of the
        actuated joints in ``q``.
    notices:
        What was read and left out, one line each (the loader's, then the declaration's own).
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
        tendons: Sequence = (),
        independent_joints: Sequence[str] = (),
        q_reference: np.ndarray | None = None,
        tolerance: float = 1e-13,
        max_iterations: int = 50,
        rcond_min: float = 1e-10,
        rank_rtol: float = RANK_RTOL,
        redundant_tolerance: float = 1e-5,
    ):
        model, data = declaration.tree(model, gravity)
        declaration.check_positive(tolerance=tolerance, rank_rtol=rank_rtol, redundant_tolerance=redundant_tolerance)
        self.closures: tuple[Closure, ...] = tuple(closures)
        actuated_joints, notice = declaration.coupled_motors(self.closures, actuated_joints)
        self._own_notices = () if notice is None else (notice,)  # what the declaration itself leaves out
        self.notices = ()  # what the loader read and left out (one line each; the CLI prints them)
        self.dampers = tuple(dampers)
        self.physics = declaration.physics(model, data, self.closures, springs, self.dampers, tendons)
        self.tendons = self.physics.springs.tendons
        self.actuated_joints, self.act_q, act_v = declaration.actuation(model, actuated_joints)
        self.numerics = declaration.numerics(self.closures, tolerance, max_iterations, rcond_min, rank_rtol,
                                             redundant_tolerance)
        try:
            d = declaration.decide(self, q_reference, act_v, coordinates.preferred(model, independent_joints, act_v))
        except OveractuatedError as exc:
            hint = declaration.follower_hint(self.closures, self.actuated_joints)
            if hint is None:
                raise
            raise OveractuatedError(f"{exc} ({hint})") from None
        self.split, self.numerics = d.split, d.numerics
        self.singular_values, self.free_joints = d.structure.singular_values, d.structure.free_joints
        self._angles = d.coordinates.angles
        self.independent_coordinates = d.coordinates.names_v  # velocity coordinates, in the order of ind_v
        self.independent_q_names = d.coordinates.names_q  # position coordinates, in the order of ind_q
        self.independent_joints = d.coordinates.joints
        self._set_reference(declaration.assemble_reference(self, d))

    def _set_reference(self, solved: assembly.Assembled) -> None:
        self.residual_at_reference, self._tangent = reference.state(self, solved)
        self._q_reference, self._origin = solved.q, assembly.origin(self, solved)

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

    @property
    def notices(self) -> tuple[str, ...]:
        """What was read and left out, one line each (the CLI prints them): the loader's (set by it), then the
        declaration's own (actuated coupling followers of an actuated leader, :func:`.declaration.coupled_motors`)."""
        return self._loader_notices + self._own_notices

    @notices.setter
    def notices(self, notices) -> None:
        self._loader_notices = tuple(notices)

    def set_damping(self, d: np.ndarray) -> None:
        """Replace the viscous damping (nv,) per velocity, N s/m or N m s/rad (read it as ``physics.damping``):
        checked, then a new frozen :attr:`physics` record."""
        d = declaration.checked_damping(self.physics.model, d)
        self.physics = replace(self.physics, damping=d, damped=bool(np.any(d)) or self.physics.springs.damping_matrix is not None)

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

    def reference(self) -> assembly.Origin:
        """The assembled ``q_reference`` as the origin every sample is reached from (:class:`.assembly.Origin`:
        solution, independent coordinates, tangent basis, branch sign, curvature)."""
        return self._origin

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
        return dynamics.inverse_dynamics_independent(self, qi, dqi, ddqi, method, guess)

    def inverse_dynamics(
        self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray, method: str = "kkt", guess: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actuator forces (..., na) and closure multipliers (..., nc). See :mod:`.dynamics`."""
        self._actuated_only("inverse dynamics")
        return dynamics.inverse_dynamics_independent(self, qa, dqa, ddqa, method, guess)

    def forward_dynamics_independent(self, qi, dqi, tau_a, guess=None):
        """Accelerations (..., nv) and multipliers (..., nc) from independent positions (..., ni_q) and
        velocities (..., ni) under actuator forces (..., na). See :mod:`.dynamics`."""
        return dynamics.forward_dynamics_independent(self, qi, dqi, tau_a, guess)

    def forward_dynamics(
        self, qa: np.ndarray, dqa: np.ndarray, tau_a: np.ndarray, guess: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations (..., nv) and multipliers (..., nc) from actuated positions, velocities and
        actuator forces (..., na): assembly, v = G dqa, forward dynamics. See :mod:`.dynamics`."""
        self._actuated_only("forward dynamics")
        return dynamics.forward_dynamics_independent(self, qa, dqa, tau_a, guess)

    def forward_dynamics_tree(self, q: np.ndarray, v: np.ndarray, tau_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Accelerations (..., nv) and closure multipliers (..., nc) at an assembled tree state ``q`` (..., nq),
        tangent ``v`` (..., nv), under actuator forces (..., na)."""
        return dynamics.forward_dynamics_tree(self, q, v, tau_a)

    def mass_matrix_independent(self, qi: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Mass matrix in independent coordinates, G^T M G (..., ni, ni), at independent positions (..., ni_q)."""
        return dynamics.mass_matrix_independent(self, qi, guess)

    def mass_matrix(self, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Mass matrix in actuated coordinates, G^T M G (..., na, na), at actuated positions (..., na)."""
        self._actuated_only("mass matrix")
        return dynamics.mass_matrix_independent(self, qa, guess)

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
        m = self.physics.model
        return {
            "joints": [m.names[j] for j in range(1, m.njoints)],
            "actuated": list(self.actuated_joints),
            "independent": list(self.independent_coordinates),
            "free": list(self.free_joints),
            "closures": [c.describe() if isinstance(c, Coupling) else
                         {"type": c.kind, "frame_a": c.frame_a, "frame_b": c.frame_b, "mask": list(c.mask)}
                         for c in self.closures],
            "closure_rows": self.split.nc,
            "rank": self.split.rank,
            "redundant_rows": self.split.nc - self.split.rank,
            "residual_at_reference": self.residual_at_reference,
            "gravity": m.gravity.linear.tolist(),
            "tendons": [{"name": t.name, "length": [list(x) for x in t.length], "stiffness": t.stiffness,
                         "damping": t.damping, "springlength": t.springlength} for t in self.tendons],
            "notices": list(self.notices),
            "springs": [{"joint": s.joint, "stiffness": s.stiffness, "rest": s.rest} for s in self.physics.springs.springs],
            "damping": {m.names[j]: self.physics.damping[m.joints[j].idx_v] for j in range(1, m.njoints)
                        if m.joints[j].nv == 1 and self.physics.damping[m.joints[j].idx_v]},
        }

    def __repr__(self) -> str:
        kinds = ", ".join(f"coupling {c.name}" if isinstance(c, Coupling) else f"{c.kind} {c.frame_a}-{c.frame_b}"
                          for c in self.closures)
        return (
            f"ClosedLoopMechanism(nq={self.split.nq}, nv={self.split.nv}, actuated={list(self.actuated_joints)}, "
            f"free={list(self.free_joints)}, closures=[{kinds}], rank={self.split.rank}, springs={len(self.physics.springs.springs)})"
        )

