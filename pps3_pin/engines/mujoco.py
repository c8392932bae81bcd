r"""The 3PPS on MuJoCo: a third engine, independent of the closed form and of Pinocchio's dynamics.

Built from the same URDF and sidecar as :mod:`pps3_pin.engines.pinocchio`
(:func:`pps3_pin.engines.urdf.generate_urdf`, :func:`~pps3_pin.engines.urdf.generate_sidecar`,
:func:`closed_loop.load`), then :func:`closed_loop.mujoco.build`: the same tree in
MuJoCo, the three sphere closures as site-based ``connect`` equalities, the flexures
as joint stiffness on ``passive_1..3``, motors on ``active_1..3``, gravity
``params.gravity``. Pinocchio only parses the URDF; kinematics (assembly: Newton on
the closure residuals with :math:`q_a` fixed) and dynamics are MuJoCo's
(:mod:`closed_loop.mujoco.kinematics`, :mod:`closed_loop.mujoco.dynamics`):

* inverse dynamics: :math:`S^T\tau_a + J^T\lambda = M a + c - \tau_{pass}` (KKT least
  squares; in actuated coordinates Eq. (47), :math:`\tau_a = G^T \tau_{tree}`), with the
  flexure force :math:`-k\,q_p` inside MuJoCo's passive force :math:`\tau_{pass}`;
* forward dynamics: the hard-constraint KKT system, :math:`\ddot q_a = S a`;
* mass matrix: :math:`G^T M G` (the paper's :math:`\tilde M`, Eq. 48).

:func:`simulate_mujoco` replays tabulated forces with MuJoCo's *soft* constraints
(:mod:`closed_loop.mujoco.simulate`) at the hardened settings :data:`SIMULATION_SETTINGS`;
:func:`mujoco_costs` times MuJoCo's per-call costs on the 3PPS. Inputs are checked
against the workspace exactly as the other two models do.
"""

from __future__ import annotations

import time
from functools import partial

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

import closed_loop
import closed_loop.mujoco
from closed_loop.mujoco import kinematics
from closed_loop.mujoco import simulate as mj_simulate
from closed_loop.mujoco.costs import costs

from pps3_pin.closed_form import dynamics
from pps3_pin.mechanism import workspace
from pps3_pin.mechanism.trajectory import paper_trajectory
from pps3_pin.errors import WorkspaceError
from pps3_pin.engines.adapter import call
from pps3_pin.engines.registry import OPERATIONS, Energy
from pps3_pin.mechanism.params import Params, resolve
from pps3_pin.engines.simulation import PiecewiseLinear, SimulationResult, check_states, start_state
from pps3_pin.engines.urdf import generate_sidecar, generate_urdf

LEGS = (1, 2, 3)

#: Constraint settings of :func:`simulate_mujoco` (``pps3 simulate --model mujoco``): solref
#: (2e-4 s, 1), solimp (0.9999, 0.9999, 0.001 m, 0.5, 2). The paper trajectory's forces replay to
#: within 1e-7 m at a 1e-4 s step (tested); MuJoCo needs tc >= 2 step (refsafe).
SIMULATION_SETTINGS = closed_loop.mujoco.HARDENED


#: ``fn(*args)`` with closed_loop's errors as the 3PPS's (:func:`pps3_pin.engines.adapter.call`)
_call = partial(call, "MuJoCo", closed_loop.mujoco.MujocoAssemblyError)


class MujocoModel:
    """The 3PPS closed-loop model on MuJoCo for one parameter set (interface of :mod:`pps3_pin.engines.registry`)."""

    name = "mujoco"
    #: simulations are MuJoCo's own (:meth:`native_simulation`), never the generic RK4 loop on the
    #: hard-constraint forward dynamics, which would be another simulator
    capabilities = closed_loop.Capabilities(*OPERATIONS, "native_simulation", native_only=True)

    def __init__(self, params: Params | None = None,
                 settings: closed_loop.mujoco.ConstraintSettings = SIMULATION_SETTINGS) -> None:
        self.params = resolve(params)
        mech = _call(closed_loop.load, generate_urdf(self.params), generate_sidecar(self.params))
        self.engine = _call(closed_loop.mujoco.build, mech, settings)
        m = self.engine.compiled.model
        def jnt(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        self._passive_q = np.array([m.jnt_qposadr[jnt(f"passive_{i}")] for i in LEGS])
        self._platform_q = int(m.jnt_qposadr[jnt("platform")])

    def _check(self, qa: np.ndarray) -> np.ndarray:
        qa = np.asarray(qa, dtype=float)
        workspace.check_workspace(qa, self.params)
        return qa

    def assemble(self, qa: np.ndarray) -> np.ndarray:
        """Assembled MuJoCo qpos (..., 13) for active joints ``qa`` (..., 3), m."""
        return _call(kinematics.assemble, self.engine, self._check(qa))  # qa: every independent coordinate

    def complete(self, qa, dqa, ddqa) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Consistent MuJoCo (qpos (..., 13), qvel (..., 12), qacc (..., 12)) for the active joint motion."""
        return _call(kinematics.complete, self.engine, self._check(qa), dqa, ddqa)

    def inverse_dynamics(self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray) -> np.ndarray:
        """Active forces (..., 3), N along +z, for positions m, velocities m/s, accelerations m/s^2."""
        return _call(self.engine.inverse_dynamics, self._check(qa), dqa, ddqa)[0]

    def forward_dynamics(self, qa: np.ndarray, dqa: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Active joint accelerations (..., 3), m/s^2, under active forces ``tau`` (..., 3), N (hard constraints)."""
        a, _ = _call(self.engine.forward_dynamics, self._check(qa), dqa, tau)
        return a[..., self.engine.mechanism.split.act_v]

    def mass_matrix(self, qa: np.ndarray) -> np.ndarray:
        """Reduced mass matrix G^T M G (..., 3, 3), kg."""
        return _call(self.engine.mass_matrix, self._check(qa))

    def pose_of(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R = B_R_M (..., 3, 3), P = B_P_M (..., 3) m) of MuJoCo configurations ``qpos`` (..., 13)."""
        ff = np.asarray(qpos)[..., self._platform_q : self._platform_q + 7]
        wxyz = ff[..., 3:].reshape(-1, 4)
        R = Rotation.from_quat(wxyz[:, [1, 2, 3, 0]]).as_matrix().reshape(ff.shape[:-1] + (3, 3))
        return R, ff[..., :3].copy()

    def platform_pose(self, qa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R = B_R_M (..., 3, 3), P = B_P_M (..., 3) m) of the assembled platform."""
        return self.pose_of(self.assemble(qa))

    def passive_joints(self, qa: np.ndarray) -> np.ndarray:
        """Passive (flexure) joint displacements q_p (..., 3), m, of the assembled tree."""
        return self.assemble(qa)[..., self._passive_q]

    def energies(self, qa: np.ndarray, dqa: np.ndarray) -> Energy:
        r"""Kinetic, gravity and spring energy (J) from MuJoCo (``mjENBL_ENERGY``: ``data.energy`` =
        (potential, kinetic), the potential holding gravity and the joint springs), gravity relative
        to the home pose (:math:`q_a = 0`) as in the other models (Eqs. 22, 25, 26)."""
        qpos, qvel, _ = self.complete(qa, dqa, np.zeros_like(np.asarray(qa, dtype=float)))
        m, d = self.engine.compiled.model, mujoco.MjData(self.engine.compiled.model)
        flags = m.opt.enableflags
        m.opt.enableflags = flags | mujoco.mjtEnableBit.mjENBL_ENERGY
        k = self.params.stiffness
        lead = qpos.shape[:-1]
        flat_q, flat_v = qpos.reshape(-1, qpos.shape[-1]), qvel.reshape(-1, qvel.shape[-1])

        def energy(qp, qv):
            d.qpos[:], d.qvel[:] = qp, qv
            mujoco.mj_forward(m, d)
            spring = 0.5 * float(np.sum(k * qp[self._passive_q] ** 2))
            return d.energy[1], d.energy[0] - spring, spring

        try:
            home = energy(self.assemble(np.zeros(3)), np.zeros(m.nv))[1]
            out = np.array([energy(qp, qv) for qp, qv in zip(flat_q, flat_v)]).reshape(lead + (3,))
        finally:
            m.opt.enableflags = flags  # the shared engine as it was
        return Energy(out[..., 0], out[..., 1] - home, out[..., 2])

    def native_simulation(self, qa0, dqa0, forces, t0: float, t1: float, step: float) -> SimulationResult | None:
        """The model's own integrator for :func:`pps3_pin.engines.simulation.simulate`: MuJoCo's soft-constraint
        replay (:func:`simulate_mujoco`, this model's settings) of tabulated forces, a
        :class:`~pps3_pin.engines.simulation.PiecewiseLinear` read on [t0, t1] s; None for other force callables."""
        if not isinstance(forces, PiecewiseLinear) or forces.values.shape[1:] != (3,):
            return None
        inside = forces.t[(forces.t > t0) & (forces.t < t1)]
        t = np.concatenate([[t0], inside, [t1]])
        tau = np.stack([forces(s) for s in t])
        start = np.concatenate([np.ravel(qa0), np.ravel(dqa0)]).astype(float)
        return simulate_mujoco(self.params, t, tau, start, step, self.engine.numerics.settings, model=self)


def simulate_mujoco(params: Params | None, t: np.ndarray, tau: np.ndarray, start: np.ndarray,
                    step: float = 1e-4,
                    settings: closed_loop.mujoco.ConstraintSettings = SIMULATION_SETTINGS,
                    model: MujocoModel | None = None) -> SimulationResult:
    """Replay forces ``tau`` (n, 3) N tabulated at times ``t`` (n,) s on MuJoCo from
    ``start = (qa1..3 m, dqa1..3 m/s)`` with RK4 steps of ``step`` s and soft-constraint ``settings``.

    The start state is assembled and completed on MuJoCo (closures exactly closed). Returns
    the states at every step (:class:`pps3_pin.engines.simulation.SimulationResult`, model "mujoco",
    ``closure_position`` / ``closure_velocity``: MuJoCo's closure residuals, m and m/s, which the
    soft constraints let grow).
    Leaving the workspace raises a :class:`WorkspaceError` naming the time.
    """
    mj = MujocoModel(params) if model is None else model
    start = start_state(np.ravel(start)[:3], np.ravel(start)[3:], mj.params)
    qpos0, qvel0, _ = _call(kinematics.complete, mj.engine, start[:3], start[3:], None)
    run = _call(mj_simulate.replay, mj.engine, t, tau, qpos0, qvel0, step, settings)
    qa = run.qpos[:, mj.engine.split.act_qpos]

    def result(n: int) -> SimulationResult:  # the first n steps
        R, P = mj.pose_of(run.qpos[:n])
        return SimulationResult(model="mujoco", t=run.t[:n], qa=qa[:n], dqa=run.qvel[:n, mj.engine.split.act_dof],
                                qp=run.qpos[:n, mj._passive_q], R=R, P=P, closure_position=run.closure_residual[:n],
                                closure_velocity=run.closure_velocity[:n])

    try:
        check_states(qa, run.t, mj.params)
    except WorkspaceError as exc:
        raise exc.reworded(str(exc), partial=result(exc.index)) from None
    return result(run.t.size)


def mujoco_costs(params: Params | None = None, samples: int = 50, repeat: int = 3) -> dict[str, float]:
    """MuJoCo's per-call costs on the 3PPS in µs (:func:`closed_loop.mujoco.costs.costs`), at ``samples``
    points of the paper trajectory (forces of the closed form), plus ``"build_ms"``, the model build."""
    t0 = time.perf_counter()
    mj = MujocoModel(params)
    build_ms = (time.perf_counter() - t0) * 1e3
    tr = paper_trajectory(mj.params)
    idx = np.linspace(0, tr.t.size - 1, samples).astype(int)
    qa, dqa, ddqa = tr.qa[idx], tr.dqa[idx], tr.ddqa[idx]
    tau = dynamics.inverse_dynamics(qa, dqa, ddqa, mj.params)
    return {**costs(mj.engine, qa, dqa, ddqa, tau, repeat=repeat), "build_ms": build_ms}
