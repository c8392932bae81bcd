r"""The 3PPS as a constrained rigid-body tree in Pinocchio: the independent check of the closed form.

The tree and its loop closures come from :func:`pps3_pin.engines.urdf.generate_urdf` and
:func:`pps3_pin.engines.urdf.generate_sidecar` (three point closures sphere_i =
platform_sphere_i, actuated joints active_1..3, flexure springs on passive_1..3,
gravity ``params.gravity``), loaded by the general :func:`closed_loop.load`.
Nothing here uses the closed-form kinematics or dynamics except
:func:`pps3_pin.mechanism.workspace.check_workspace`, so that every engine rejects the same
inputs with the same error. The model is an engine of :class:`closed_loop.Engine` with the operations of
:data:`pps3_pin.engines.registry.OPERATIONS` (plus ``stage_dynamics`` and ``outputs`` for the simulator, declared
in its ``capabilities``, and
``closure_residuals``) and exposes the tree
only through public methods (:attr:`PinocchioModel.tree`, :meth:`~PinocchioModel.tree_pose`,
:meth:`~PinocchioModel.tree_passive`); the assembly (Gauss-Newton on the closures,
:mod:`closed_loop.assembly`) starts from the home configuration, found by
assembling :math:`q_a = 0` from the tree's neutral configuration and moved along
its tangent, and then from the previous sample of a batch (so results depend on
the inputs only, not on earlier calls).

Per sample, with :math:`G` the tangent basis (:math:`v = G\dot q_a`) and
:math:`J` the closure Jacobian (:mod:`closed_loop.tangent`):

* inverse dynamics: :math:`\tau_{tree} = \mathrm{RNEA}(q, v, a) + k\,q_p`, then
  :math:`S^T\tau_a + J^T\lambda = \tau_{tree}` (KKT), cf. Eq. (47) of the paper;
  :meth:`PinocchioModel.inverse_dynamics` solves it with the closure-system inverse
  that the assembly already computed (``"tangent"``: :math:`\tau_a = G^T\tau_{tree}`),
  :meth:`PinocchioModel.inverse_dynamics_with_sphere_forces` by default with its own
  LU solve (``"kkt"``); the two agree to rounding;
* forward dynamics: Pinocchio's ``constraintDynamics`` with
  :math:`\tau = S^T \tau_a - k\,q_p`, then :math:`\ddot q_a = S a`;
* mass matrix: :math:`G^T M(q) G` (the paper's :math:`\tilde M`).

The platform pose is read from the assembled free flyer, whose configuration is
the pose of frame M in B: :math:`q_{ff} = (P, \text{quaternion } x y z w)`.
"""

from __future__ import annotations

from functools import partial

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

import closed_loop

from pps3_pin.mechanism import workspace
from pps3_pin.errors import WorkspaceError
from pps3_pin.engines.adapter import call
from pps3_pin.engines.registry import OPERATIONS, Energy
from pps3_pin.mechanism.params import Params, resolve
from pps3_pin.engines.urdf import generate_sidecar, generate_urdf

LEGS = (1, 2, 3)
#: closure tolerance of the assembly, m: through the 1e4 N/m flexures a 1e-13 m residual would already be ~1e-9 N
CLOSURE_TOLERANCE = 1e-15


class PinocchioModel:
    """The 3PPS closed-loop Pinocchio model for one parameter set (interface of :mod:`pps3_pin.engines.registry`).

    ``check_workspace=False`` skips the closed-form workspace check (stroke,
    flexure range, tilt), so that the assembly alone decides; it then raises
    :class:`WorkspaceError` with ``limit="assembly"`` where the loops cannot close.
    """

    name = "pinocchio"
    capabilities = closed_loop.Capabilities(*OPERATIONS, "stage_dynamics", "outputs")

    def __init__(
        self, params: Params | None = None, *, check_workspace: bool = True, tolerance: float = CLOSURE_TOLERANCE
    ) -> None:
        self.params = resolve(params)
        self.check_workspace = check_workspace
        self.mechanism = closed_loop.load(
            generate_urdf(self.params), generate_sidecar(self.params), tolerance=tolerance
        )
        mech, model = self.mechanism, self.mechanism.physics.model
        self.mechanism.q_reference = self._call(mech.assemble, np.zeros(3))
        self._passive_q = np.array([model.joints[model.getJointId(f"passive_{i}")].idx_q for i in LEGS])
        self._platform_q = model.joints[model.getJointId("platform")].idx_q
        data = model.createData()
        pin.framesForwardKinematics(model, data, mech.q_reference)
        self._sphere_axes = np.array([data.oMf[model.getFrameId(f"sphere_{i}", pin.FrameType.BODY)].rotation for i in LEGS])

    # ------------------------------------------------------------- plumbing
    def _check(self, qa: np.ndarray) -> np.ndarray:
        qa = np.asarray(qa, dtype=float)
        if self.check_workspace:
            workspace.check_workspace(qa, self.params)
        elif qa.shape[-1:] != (3,):
            problem = f"must have 3 components, got shape {qa.shape}"
            raise WorkspaceError(f"joint vector {problem}", limit="shape", problem=problem)
        return qa

    #: ``fn(*args)`` with closed_loop's errors as the 3PPS's (:func:`pps3_pin.engines.adapter.call`)
    _call = staticmethod(partial(call, "Pinocchio", closed_loop.AssemblyError))

    # ------------------------------------------------------------ interface
    def assemble(self, qa: np.ndarray) -> np.ndarray:
        """Assembled tree configurations (..., 13) for active joints ``qa`` (..., 3), m."""
        return self._call(self.mechanism.assemble, self._check(qa))

    def complete(
        self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Consistent tree (q (..., 13), v (..., 12), a (..., 12)) for active joint motion (..., 3)."""
        return self._call(self.mechanism.complete, self._check(qa), dqa, ddqa)

    def inverse_dynamics(self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray) -> np.ndarray:
        """Active forces (..., 3), N along +z, for positions m, velocities m/s, accelerations m/s^2."""
        return self._call(self.mechanism.inverse_dynamics, self._check(qa), dqa, ddqa, "tangent")[0]

    def inverse_dynamics_with_sphere_forces(
        self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray, method: str = "kkt"
    ) -> tuple[np.ndarray, np.ndarray]:
        """(active forces (..., 3) N, sphere forces (..., 3, 3) N).

        Sphere force ``[..., i, :]``: the force leg i exerts on the platform at sphere
        centre i, in base axes (the closure multiplier, rotated from the axes of frame
        sphere_i, which only translate). ``method`` is ``"kkt"`` or ``"tangent"``
        (:mod:`closed_loop.dynamics`).
        """
        tau, lam = self._call(self.mechanism.inverse_dynamics, self._check(qa), dqa, ddqa, method)
        lam = lam.reshape(lam.shape[:-1] + (3, 3))
        return tau, np.einsum("ijk,...ik->...ij", self._sphere_axes, lam)

    def forward_dynamics(self, qa: np.ndarray, dqa: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Active joint accelerations (..., 3), m/s^2, under active forces ``tau`` (..., 3), N."""
        a, _ = self._call(self.mechanism.forward_dynamics, self._check(qa), dqa, tau)
        return a[..., self.mechanism.split.act_v]

    def platform_pose(self, qa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R = B_R_M (..., 3, 3), P = B_P_M (..., 3) m) of the assembled platform."""
        return self.tree_pose(self.assemble(qa))

    def passive_joints(self, qa: np.ndarray) -> np.ndarray:
        """Passive (flexure) joint displacements q_p (..., 3), m, of the assembled tree."""
        return self.tree_passive(self.assemble(qa))

    def energies(self, qa: np.ndarray, dqa: np.ndarray) -> Energy:
        r"""Kinetic, gravity and spring energy (J) of the assembled tree: ``pin.computeKineticEnergy``,
        ``pin.computePotentialEnergy`` (less its value at the home configuration) and the flexure springs
        :math:`\tfrac12\sum k_i q_{pi}^2` (Eqs. 22, 25, 26)."""
        mech, model = self.mechanism, self.mechanism.physics.model
        qa = np.asarray(qa, dtype=float)
        q, v, _ = self.complete(qa, dqa, np.zeros_like(qa))
        flat_q, flat_v = q.reshape(-1, mech.split.nq), v.reshape(-1, mech.split.nv)
        data = model.createData()
        home = pin.computePotentialEnergy(model, data, mech.q_reference)
        out = np.empty((3, flat_q.shape[0]))
        for k, (qk, vk) in enumerate(zip(flat_q, flat_v)):
            out[0, k] = pin.computeKineticEnergy(model, data, qk, vk)
            out[1, k] = pin.computePotentialEnergy(model, data, qk) - home
        out[2] = 0.5 * np.sum(self.params.stiffness * flat_q[:, self._passive_q] ** 2, axis=-1)
        return Energy(*(x.reshape(qa.shape[:-1]) for x in out))

    def stage_dynamics(self):
        """Forward dynamics of one state at a time for an integrator, ``(qa, dqa, tau) (3,) -> ddqa (3,)``:
        each call re-assembles the tree warm-started from the previous call's configuration
        (closure drift is removed at every stage), then ``constraintDynamics``."""
        mech, last = self.mechanism, [None]

        def f(qa: np.ndarray, dqa: np.ndarray, tau: np.ndarray) -> np.ndarray:
            q, v, _ = self._call(mech.complete, qa, dqa, None, last[0])
            last[0] = q
            return self._call(mech.forward_dynamics_tree, q, v, tau)[0][mech.split.act_v]

        return f

    def closure_residuals(self, qa: np.ndarray, dqa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Largest closure residual of the re-assembled states, position (...,) m and velocity (...,) m/s."""
        return self.outputs(qa, dqa)[3:]

    def outputs(self, qa: np.ndarray, dqa: np.ndarray):
        """(R (..., 3, 3), P (..., 3) m, q_p (..., 3) m, closure position residual (...,) m, velocity residual
        (...,) m/s) of states, from one assembly each: the rows of a simulation
        (:meth:`pps3_pin.engines.simulation.Simulator.result`)."""
        qa = np.asarray(qa, dtype=float)
        q, v, _ = self.complete(qa, dqa, np.zeros_like(qa))
        res = self.residuals(q, v)
        R, P = self.tree_pose(q)
        return R, P, self.tree_passive(q), np.abs(res.position).max(axis=-1), np.abs(res.velocity).max(axis=-1)

    # --------------------------------------------------- the tree itself
    @property
    def tree(self) -> pin.Model:
        """The cut-open Pinocchio tree (for viewers: joint placements, frames, URDF geometry)."""
        return self.mechanism.physics.model

    @property
    def tolerance(self) -> float:
        """Closure tolerance of the assembly, m."""
        return self.mechanism.numerics.tolerance

    def tree_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B_R_M (..., 3, 3), B_P_M (..., 3) m) read from tree configurations ``q`` (..., 13)."""
        ff = np.asarray(q)[..., self._platform_q : self._platform_q + 7]
        return quaternion_matrix(ff[..., 3:]), ff[..., :3].copy()

    def tree_passive(self, q: np.ndarray) -> np.ndarray:
        """Passive joint displacements (..., 3), m, read from tree configurations ``q`` (..., 13)."""
        return np.asarray(q)[..., self._passive_q]

    def mass_matrix(self, qa: np.ndarray) -> np.ndarray:
        """Reduced mass matrix G^T M G (..., 3, 3), kg."""
        return self._call(self.mechanism.mass_matrix, self._check(qa))

    def residuals(
        self, q: np.ndarray, v: np.ndarray | None = None, a: np.ndarray | None = None
    ) -> closed_loop.Residuals:
        """Closure residuals (..., 9) (m, m/s, m/s^2) of tree states, see :mod:`closed_loop.residuals`."""
        return self._call(self.mechanism.residuals, q, v, a)


def quaternion_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) stored (x, y, z, w) as Pinocchio does."""
    quat = np.asarray(quat, dtype=float)
    return Rotation.from_quat(quat.reshape(-1, 4)).as_matrix().reshape(quat.shape[:-1] + (3, 3))
