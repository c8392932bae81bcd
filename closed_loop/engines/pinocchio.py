r"""The two Pinocchio engines of a :class:`~closed_loop.ClosedLoopMechanism` behind :class:`~closed_loop.engines.protocol.Engine`.

* :class:`PinocchioEngine` (``pinocchio``): ``closed_loop``'s own path, RNEA plus the KKT solve for
  inverse dynamics and the reduced solve :math:`(G^T M G)\ddot q_i = G^T(\dots)` for forward
  dynamics (:mod:`closed_loop.dynamics`), assembly by Gauss-Newton on the kept closure rows.
* :class:`PinocchioConstraintEngine` (``pinocchio-constraint``): Pinocchio's own C++ constrained
  dynamics, ``pin.constraintDynamics`` (proximal solver, every closure row as a
  ``RigidConstraintModel``, redundant rows handled by its regularisation) on the configuration
  and velocity ``closed_loop`` assembles. Pinocchio 4.1 has no inverse counterpart for loop
  closures, so inverse dynamics and the reduced mass matrix follow from forward dynamics,
  which is affine in the generalized force :math:`x` applied on the independent coordinates:

  .. math::  \ddot q_i(x) = A\,x + \ddot q_i(0), \qquad A = (G^T M G)^{-1},

  :math:`A` from :math:`n_i` unit forces, then :math:`\tau_i = A^{-1}(\ddot q_i - \ddot q_i(0))`
  and :math:`G^T M G = A^{-1}`. Only for closures whose rows are exactly consistent: numerically
  over-constrained ones (a CAD tolerance) lock the proximal solver, see :func:`constraint_applies`.

Every sample is evaluated on its own (assembled from the reference configuration, continued on
its branch), so that a result depends on the sample only, never on the batch it came in.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from closed_loop import dynamics
from closed_loop.engines.placements import body_placements, positions_layout
from closed_loop.engines.protocol import QUANTITY_METHODS, Capabilities, largest_residual
from closed_loop.structure import over_constraint


class PinocchioEngine:
    """``closed_loop`` on Pinocchio: RNEA + KKT inverse dynamics, reduced forward dynamics; its own integrator
    (:meth:`native_pieces`) is :class:`closed_loop.simulate.Simulation`, RK4 with the loops assembled at every
    stage and the forward dynamics of the assembled tree state."""

    name = "pinocchio"
    capabilities = Capabilities(*QUANTITY_METHODS, "native_simulation", "native_pieces")

    def __init__(self, mech):
        self.mech = mech
        self._dep_index = positions_layout(mech)[1]

    def _each(self, n: int, shape: tuple[int, ...], one) -> np.ndarray:
        out = np.empty((n,) + shape)
        for k in range(n):
            out[k] = one(slice(k, k + 1))
        return out

    def inverse_dynamics(self, q, dq, ddq):
        m = self.mech
        return self._each(len(q), (m.split.ni,), lambda s: dynamics.inverse_dynamics_independent(m, q[s], dq[s], ddq[s])[0][0])

    def forward_dynamics(self, q, dq, tau):
        m = self.mech

        def one(s):
            a = dynamics.forward_dynamics_independent(m, q[s], dq[s], tau[s], solver="reduced")[0]
            return a[0, m.split.ind_v]

        return self._each(len(q), (m.split.ni,), one)

    def mass_matrix(self, q):
        m = self.mech
        return self._each(len(q), (m.split.ni, m.split.ni), lambda s: dynamics.mass_matrix_independent(m, q[s])[0])

    def _configurations(self, q) -> np.ndarray:
        m = self.mech
        return self._each(len(q), (m.split.nq,), lambda s: m.assemble_independent(q[s])[0])

    def dependent_positions(self, q):
        return body_placements(self.mech.physics.model, self._configurations(q), self._dep_index)

    def native_pieces(self, t, tau, grid, qi0, dqi0, chunk: int = 500):
        """The run under forces ``tau`` (n, na) (N or N m) tabulated at times ``t`` (n,) s, read piecewise
        linearly, from independent positions ``qi0`` (ni_q,) and velocities ``dqi0`` (ni,) at ``grid[0]`` over the
        step times ``grid`` (s): consecutive :class:`closed_loop.simulate.States` of at most ``chunk`` rows
        (:meth:`closed_loop.simulate.Simulation.blocks`; memory does not grow with the run)."""
        from closed_loop.simulate import PiecewiseLinear, Simulation

        return Simulation(self.mech, PiecewiseLinear(t, tau)).blocks(grid, qi0, dqi0, chunk)

    def native_simulation(self, t, tau, grid, qi0, dqi0):
        """:meth:`native_pieces` as one :class:`closed_loop.simulate.States` (the whole run)."""
        from closed_loop.simulate import States

        pieces = list(self.native_pieces(t, tau, grid, qi0, dqi0))
        return States(*(np.concatenate(parts) for parts in zip(*pieces)))

    def closure_residual(self, q):
        blocks, row = [], 0
        for c in self.mech.closures:  # the rows of each closure, linear then angular (frame_a axes)
            ang = c.angular_rows
            blocks += [row + np.flatnonzero(~ang), row + np.flatnonzero(ang)]
            row += ang.size
        return np.array([largest_residual(self.mech.closure_residual(x)[0], blocks) for x in self._configurations(q)])


def constraint_applies(mech, path=None) -> str | None:
    """None when ``pinocchio-constraint`` applies to ``mech`` (whatever file it was read from), else why not
    (one phrase)."""
    if mech.physics.stack.couplings is not None:
        return ("Pinocchio 4.1's constraintDynamics takes point and frame contacts only (RigidConstraintModel); its "
                "joint constraints (JointLimitConstraintModel, JointFrictionConstraintModel) are inequalities, and "
                "its mimic joints (transformJointIntoMimic) are refused by constraintDynamics and aba, so a joint "
                "coupling (gear, mimic, tendon equality) has no counterpart there")
    if not mech.physics.stack.unmasked:
        return "Pinocchio's rigid constraints cannot express masked closures"
    worst = over_constraint(mech.singular_values, mech.split.rank)
    if worst:
        return (f"the closures are numerically over-constrained (dropped singular values up to {worst:.2g} of the "
                "largest), which locks the proximal solver of constraintDynamics")
    if getattr(mech, "spin_rods", ()):
        return _spin_followers_converge(mech)
    return None


def _spin_followers_converge(mech, iterations: int = 1000) -> str | None:
    """None when constraintDynamics' proximal iterations converge at the reference (at rest, no force) of a
    mechanism whose rods have spin followers (:mod:`closed_loop.loaders.spin_rods`), else why not: the
    followers' hinges carry only the rods' own inertia (Reachy Mini: 1.3e-8 kg m^2 about a rod's axis) beside
    the balls' armature (1e-3 kg m^2), and the solver may then stall."""
    models, datas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    for cm in mech.physics.stack.models:
        models.append(pin.convertToRigidConstraintModel(mech.physics.model, cm))
        datas.append(models[-1].createData())
    data = mech.physics.model.createData()
    pin.initConstraintDynamics(mech.physics.model, data, models, datas)
    prox = pin.ProximalSettings(1e-12, 1e-8, iterations)
    zero = np.zeros(mech.physics.model.nv)
    a = pin.constraintDynamics(mech.physics.model, data, mech.q_reference, zero, zero, models, datas, prox)
    if prox.iter < iterations and np.all(np.isfinite(a)):
        return None
    return (f"constraintDynamics' proximal iterations do not converge on the welds of the spin followers "
            f"(relative residual {prox.relative_residual:.2g} after {prox.iter} iterations at the reference)")


class PinocchioConstraintEngine:
    """Pinocchio's ``constraintDynamics`` (C++ proximal KKT) on every closure row; see the module docstring."""

    name = "pinocchio-constraint"
    #: no accuracy of its own is declared: judged at the comparison's tolerance. The proximal solver converges to
    #: rounding on consistent closures, and the affine map is taken from unit forces at rest (see :meth:`_affine`);
    #: its inversion for inverse dynamics and the mass matrix agrees with closed_loop's to 1e-11 relative or
    #: better on Menagerie's Cassie and 1e-14 on a five-bar of 654 t links (``closed-loop compare``). No dependent
    #: positions nor closure residual: it assembles with closed_loop (see the pinocchio engine)
    capabilities = Capabilities("forward_dynamics", "mass_matrix")

    def __init__(self, mech, accuracy: float = 1e-12, mu: float = 1e-8, iterations: int = 1000):
        self.mech = mech
        self.data = mech.physics.model.createData()
        self.models = pin.StdVec_RigidConstraintModel()
        for cm in mech.physics.stack.models:
            self.models.append(pin.convertToRigidConstraintModel(mech.physics.model, cm))
        self.datas = pin.StdVec_RigidConstraintData()
        for rcm in self.models:
            self.datas.append(rcm.createData())
        pin.initConstraintDynamics(mech.physics.model, self.data, self.models, self.datas)
        self.settings = (accuracy, mu, iterations)

    def _state(self, q, dq, k):
        m = self.mech
        qk, vk, _ = m.complete_independent(q[k : k + 1], dq[k : k + 1], None)
        return qk[0], vk[0]

    def _acceleration(self, q, v, tau) -> np.ndarray:
        m = self.mech
        if not m.split.nc:
            return pin.aba(m.physics.model, self.data, q, v, tau)[m.split.ind_v]
        prox = pin.ProximalSettings(*self.settings)
        return pin.constraintDynamics(m.physics.model, self.data, q, v, tau, self.models, self.datas, prox)[m.split.ind_v]

    def _affine(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        r"""(A (ni, ni), ddq_i(0) (ni,)) of the map x -> ddq_i at (q, v), x the force on the independent coordinates.

        A's columns are the accelerations under a unit force alone, at rest and without gravity (the drift
        :math:`\dot J v` and every other force vanish there), not differences of two accelerations under the
        full load: no digits are lost to cancellation where a unit force moves heavy links little."""
        m = self.mech
        base = dynamics.applied_forces(m, q, v, np.zeros(m.split.na))
        a0 = self._acceleration(q, v, base)
        model = m.physics.model
        gravity = model.gravity.copy()
        zero_v, A = np.zeros(model.nv), np.empty((m.split.ni, m.split.ni))
        model.gravity = pin.Motion.Zero()
        try:
            for j, unit in enumerate(np.eye(model.nv)[m.split.ind_v]):
                A[:, j] = self._acceleration(q, zero_v, unit)
        finally:
            model.gravity = gravity
        return A, a0

    def inverse_dynamics(self, q, dq, ddq):
        out = np.empty((len(q), self.mech.split.ni))
        for k in range(len(q)):
            A, a0 = self._affine(*self._state(q, dq, k))
            out[k] = np.linalg.solve(A, ddq[k] - a0)
        return out

    def forward_dynamics(self, q, dq, tau):
        m = self.mech
        out = np.empty((len(q), m.split.ni))
        for k in range(len(q)):
            qk, vk = self._state(q, dq, k)
            out[k] = self._acceleration(qk, vk, dynamics.applied_forces(m, qk, vk, tau[k]))
        return out

    def mass_matrix(self, q):
        m = self.mech
        out = np.empty((len(q), m.split.ni, m.split.ni))
        zero = np.zeros((len(q), m.split.ni))
        for k in range(len(q)):
            A, _ = self._affine(*self._state(q, zero, k))
            out[k] = np.linalg.inv(A)
        return out
