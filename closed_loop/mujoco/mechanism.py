r"""A closed-loop mechanism on MuJoCo: the compiled model, its data, coordinate maps and closure kernels.

The closure kernels here work in MuJoCo's coordinates (``qpos`` (nq_mj,), ``qvel`` (nv_mj,)), as do the
functions of :mod:`.kinematics` and :mod:`.dynamics`; the operations of :class:`MujocoMechanism` take and
answer Pinocchio's, those of the source mechanism (:mod:`.coordinates` maps them at the boundary), on the
grid of :class:`closed_loop.ClosedLoopMechanism`: ``<op>`` in actuated coordinates, ``<op>_independent``
in independent ones, ``forward_dynamics_tree`` from the tree state. The closures stack into one residual
:math:`e(q)` (nc,), Jacobian :math:`J` (nc x nv) and bias :math:`\dot J v` (nc,),
computed from MuJoCo's own kinematics (no Pinocchio): for closure sites ``a``, ``b``
with world positions :math:`p_a, p_b` and rotations :math:`R_a, R_b`,

* connect (point closure): :math:`e = p_b - p_a`, :math:`J = J^p_b - J^p_a`
  (``mj_jacSite``; equal to MuJoCo's own equality rows ``efc_J`` up to their sign);
* weld (frame closure): additionally :math:`e_\omega = R_a \theta`, :math:`\theta = \log(R_a^T R_b)` (world axes) and
  its exact derivative :math:`J_\omega = -[e_\omega]_\times J^r_a + R_a J_r^{-1}(\theta) R_b^T (J^r_b - J^r_a)`
  (:math:`J_r^{-1}` that of :math:`\log`; :math:`J^r_b - J^r_a` where :math:`\theta = 0`), so that the rows of
  numerically over-constrained welds, where :math:`\theta` stays ~1e-8 rad, have their exact Jacobian;

and :math:`\dot J v = (\dot J_b - \dot J_a)\,v` with ``mj_jacDot`` at the site positions:
the exact velocity-product term of :math:`\ddot e = J a + \dot J v`, which MuJoCo's
own soft-constraint solver leaves out. Joint and tendon equalities (couplings) add their rows
(:class:`.couplings.CouplingRows`). Multipliers :math:`\lambda` of these rows are
the force (and torque) the closure applies on the body of site ``b``, in world axes.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from closed_loop.mujoco import dynamics, kinematics
from closed_loop.mujoco.builder import build_spec, doubled_placeholders
from closed_loop.mujoco.coordinates import CoordinateMap
from closed_loop.mujoco.couplings import CouplingRows
from closed_loop.mujoco.errors import MujocoError
from closed_loop.mujoco.records import Compiled, Numerics, Split
from closed_loop.mujoco.settings import DEFAULT, ConstraintSettings
from closed_loop.structure import over_constraint

_ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
_QPOS = {int(mujoco.mjtJoint.mjJNT_FREE): 7, int(mujoco.mjtJoint.mjJNT_BALL): 4, **dict.fromkeys(_ONE_DOF, 1)}


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _jlog3_inverse(theta: np.ndarray) -> np.ndarray:
    r""":math:`J_r^{-1}(\theta)`, :math:`\frac{d}{dt}\log(R) = J_r^{-1}(\theta)\,\omega` for :math:`\dot R = R[\omega]_\times`:
    :math:`I + \tfrac12[\theta]_\times + (1/t^2 - (1 + \cos t)/(2 t \sin t))[\theta]_\times^2`, :math:`t = |\theta|`
    (the last coefficient 1/12 + t^2/720 for small t)."""
    t = float(np.linalg.norm(theta))
    c = 1.0 / 12.0 + t * t / 720.0 if t < 1e-3 else 1.0 / t**2 - (1.0 + np.cos(t)) / (2.0 * t * np.sin(t))
    K = _skew(theta)
    return np.eye(3) + 0.5 * K + c * K @ K


def _readonly(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False  # decided once, at the build


def _split(m: mujoco.MjModel, cmap: CoordinateMap, mech, nc: int, carried: int) -> Split:
    """The mechanism's split (:class:`closed_loop.records.Split`) in MuJoCo's coordinates (:class:`.records.Split`)."""
    jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in mech.actuated_joints]
    if any(int(m.jnt_type[j]) not in _ONE_DOF for j in jids):
        raise MujocoError("only hinge and slide joints can be actuated on MuJoCo")
    act_qpos = np.array([m.jnt_qposadr[j] for j in jids], dtype=int)
    act_dof = np.array([m.jnt_dofadr[j] for j in jids], dtype=int)
    ind_dof = cmap.dof[mech.split.ind_v].astype(int)
    dep_dof = np.setdiff1d(np.arange(m.nv), ind_dof)
    owners = dict.fromkeys(int(m.dof_jntid[d]) for d in ind_dof)
    slots = []  # a free joint may be independent in part: its translation (qpos 0-2) or rotation (3-6)
    for j in owners:
        a, dofs = int(m.jnt_qposadr[j]), {int(d - m.jnt_dofadr[j]) for d in ind_dof if m.dof_jntid[d] == j}
        if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
            slots += ([a, a + 1, a + 2] if 0 in dofs else []) + ([a + 3, a + 4, a + 5, a + 6] if 3 in dofs else [])
        else:
            slots += range(a, a + _QPOS[int(m.jnt_type[j])])
    ind_qpos = np.array(slots, dtype=int)
    euclidean = all(int(m.jnt_type[j]) in _ONE_DOF for j in owners)
    _readonly(act_qpos, act_dof, ind_dof, ind_qpos, dep_dof)
    # the massless carriers of masked closures (:mod:`.builder`) add as many dependent dofs as closure rows
    return Split(nq=m.nq, nv=m.nv, na=len(jids), nc=nc, ni=ind_dof.size,
                 ni_q=ind_qpos.size if euclidean else mech.split.ind_q.size, rank=mech.split.rank + carried,
                 act_qpos=act_qpos, act_dof=act_dof, ind_dof=ind_dof, ind_qpos=ind_qpos, dep_dof=dep_dof,
                 carried=carried, euclidean=euclidean)


class MujocoMechanism:
    """The MuJoCo model of a :class:`closed_loop.ClosedLoopMechanism` (build it with :func:`build`).

    Attributes
    ----------
    mechanism:
        The source closed-loop mechanism (Pinocchio's coordinates; its structure decides MuJoCo's).
    compiled, split, numerics:
        What the operations read (:mod:`.records`): MuJoCo's model, data, twin model and coordinate map;
        the coordinate split in MuJoCo's coordinates (sizes, qpos / dof indices); the redundancy, tolerances and
        soft-constraint settings. The one way to read them: ``mm.compiled.model``, ``mm.split.ni``,
        ``mm.numerics.tolerance`` (no aliases). The structure is the mechanism's, decided once by
        :mod:`closed_loop.structure`: MuJoCo makes no rank decision of its own. MuJoCo's rows are not
        Pinocchio's (world axes, a revolute closure as two connects), so the rows kept are the rank's leading
        SVD combinations (:func:`.dynamics.independent_combinations`), not ``mechanism.split.kept_rows``.

    Parameters ``tolerance``, ``max_iterations``, ``redundant_tolerance`` (default: the mechanism's) are the
    assembly's (:class:`.records.Numerics`); ``settings`` the closures' soft constraints (:meth:`set_settings`).
    """

    def __init__(self, mechanism, settings: ConstraintSettings = DEFAULT, *, tolerance: float = 1e-14,
                 max_iterations: int = 30, redundant_tolerance: float | None = None):
        if not isinstance(settings, ConstraintSettings):
            raise MujocoError(f"settings must be a ConstraintSettings, got {settings!r}")
        self.mechanism = mechanism
        spec, placeholders, site_pairs, carried = build_spec(mechanism, settings)
        try:
            m = spec.compile()
        except ValueError as exc:
            text = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
            raise MujocoError(f"MuJoCo cannot compile the mechanism: {text}") from None
        twin = doubled_placeholders(m, placeholders)  # the placeholders' exact removal

        def sid(name):
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)

        welds = tuple(int(m.eq_type[i]) == int(mujoco.mjtEq.mjEQ_WELD) for i in range(len(site_pairs)))
        couplings = CouplingRows(m)  # joint and tendon equalities, after the site ones
        self.compiled = Compiled(
            spec=spec, model=m, data=mujoco.MjData(m), placeholders=tuple(placeholders), twin=twin,
            twin_data=None if twin is None else mujoco.MjData(twin), map=CoordinateMap(mechanism.physics.model, m),
            site_pairs=tuple(tuple(p) for p in site_pairs), sites=tuple((sid(a), sid(b)) for a, b in site_pairs),
            welds=welds, couplings=couplings)
        self.split = _split(m, self.compiled.map, mechanism, sum(6 if w else 3 for w in welds) + couplings.n, carried)
        if redundant_tolerance is None:
            redundant_tolerance = mechanism.numerics.redundant_tolerance
        redundant = self.split.rank < self.split.nc
        self.numerics = Numerics(
            redundant=redundant,
            over_constrained=redundant and over_constraint(mechanism.singular_values, mechanism.split.rank) > 0.0,
            rcond_min=mechanism.numerics.rcond_min, tolerance=float(tolerance), max_iterations=int(max_iterations),
            redundant_tolerance=float(redundant_tolerance), settings=settings)
        self.set_settings(settings)
        self._jp, self._jr = np.zeros((2, 3, m.nv)), np.zeros((2, 3, m.nv))
        self._reference_cache: tuple | None = None

    @property
    def qpos_reference(self) -> np.ndarray:
        """``mechanism.q_reference`` (nq,) mapped to MuJoCo's coordinates (not assembled by MuJoCo: :meth:`reference`)."""
        return self.compiled.map.q_to_mujoco(self.mechanism.q_reference)

    def reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(assembled reference qpos (nq,), its independent qpos values, its tangent basis G (nv, ni)) of
        ``mechanism.q_reference``, MuJoCo's; cached, recomputed when the mechanism's reference changes."""
        q_ref = self.mechanism.q_reference
        key = q_ref.tobytes()
        if self._reference_cache is None or self._reference_cache[0] != key:
            q0 = self.compiled.map.q_to_mujoco(q_ref)
            q = kinematics.newton(self, q0, q0[self.split.ind_qpos], 0)
            G = kinematics.tangent(self, self.closure_terms(q)[1])[0]
            self._reference_cache = (key, q, q[self.split.ind_qpos].copy(), G)
        return self._reference_cache[1:]

    def set_settings(self, settings: ConstraintSettings) -> None:
        """Use ``settings`` (solref, solimp of every closure, solver tolerance/iterations) from now on: written into
        the model, and a new :class:`.records.Numerics` that holds them."""
        if not isinstance(settings, ConstraintSettings):
            raise MujocoError(f"settings must be a ConstraintSettings, got {settings!r}")
        m = self.compiled.model
        m.eq_solref[:] = settings.solref
        m.eq_solimp[:] = settings.solimp
        m.opt.tolerance, m.opt.iterations = settings.solver_tolerance, settings.solver_iterations
        self.numerics = replace(self.numerics, settings=settings)

    # ------------------------------------------------------------ kernels on self.compiled.data
    def closure_position(self) -> tuple[np.ndarray, np.ndarray]:
        """(e (nc,), J (nc, nv)) at the configuration of ``compiled.data`` (after ``mj_kinematics`` + ``mj_comPos``)."""
        m, d = self.compiled.model, self.compiled.data
        e, J, row = np.empty(self.split.nc), np.empty((self.split.nc, self.split.nv)), 0
        jp, jr = self._jp, self._jr
        for (sa, sb), weld in zip(self.compiled.sites, self.compiled.welds):
            for k, s in enumerate((sa, sb)):
                mujoco.mj_jacSite(m, d, jp[k], jr[k], s)
            e[row : row + 3] = d.site_xpos[sb] - d.site_xpos[sa]
            J[row : row + 3] = jp[1] - jp[0]
            row += 3
            if weld:
                Ra, Rb = d.site_xmat[sa].reshape(3, 3), d.site_xmat[sb].reshape(3, 3)
                theta = Rotation.from_matrix(Ra.T @ Rb).as_rotvec()
                e[row : row + 3] = Ra @ theta
                J[row : row + 3] = -_skew(e[row : row + 3]) @ jr[0] + Ra @ _jlog3_inverse(theta) @ Rb.T @ (jr[1] - jr[0])
                row += 3
        if self.compiled.couplings.n:
            e[row:], J[row:] = self.compiled.couplings.position(d.qpos)
        return e, J

    def closure_bias(self) -> np.ndarray:
        """:math:`\\dot J v` (nc,) at the state of ``compiled.data`` (after ``mj_comVel``, i.e. ``mj_fwdVelocity``)."""
        m, d = self.compiled.model, self.compiled.data
        out, row = np.empty(self.split.nc), 0
        jp, jr = self._jp, self._jr
        for (sa, sb), weld in zip(self.compiled.sites, self.compiled.welds):
            for k, s in enumerate((sa, sb)):
                mujoco.mj_jacDot(m, d, jp[k], jr[k], d.site_xpos[s], m.site_bodyid[s])
            out[row : row + 3] = (jp[1] - jp[0]) @ d.qvel
            row += 3
            if weld:
                out[row : row + 3] = (jr[1] - jr[0]) @ d.qvel
                row += 3
        if self.compiled.couplings.n:
            out[row:] = self.compiled.couplings.bias(d.qpos, d.qvel)
        return out

    def closure_terms(self, qpos: np.ndarray, qvel: np.ndarray | None = None):
        """(e, J, Jdot v or None) at ``qpos`` (nq,) and optionally ``qvel`` (nv,): one sample."""
        d = self.compiled.data
        d.qpos[:] = qpos
        if qvel is None:
            mujoco.mj_kinematics(self.compiled.model, d)
            mujoco.mj_comPos(self.compiled.model, d)
            return (*self.closure_position(), None)
        d.qvel[:] = qvel
        mujoco.mj_fwdPosition(self.compiled.model, d)
        mujoco.mj_fwdVelocity(self.compiled.model, d)
        return (*self.closure_position(), self.closure_bias())

    # ------------------------------------------------------------ operations (batched, (..., n))
    # Every method answers in Pinocchio's coordinates (the mechanism's); the module functions of
    # :mod:`.kinematics` and :mod:`.dynamics` are MuJoCo's (qpos, qvel, qacc), for MuJoCo's own use.
    def _actuated_only(self, what: str) -> None:
        if self.split.ni != self.split.na:
            free = sorted(set(self.mechanism.independent_joints) - set(self.mechanism.actuated_joints))
            raise MujocoError(f"{what} in actuated coordinates: joint(s) {', '.join(free)} move without changing "
                              "any closure; use the *_independent operations")

    def _pinocchio(self, qpos, qvel=None, qacc=None):
        """(q, v, a) in Pinocchio's coordinates of MuJoCo's (qpos, qvel, qacc); None stays None."""
        q = self.compiled.map.q_from_mujoco(qpos)
        v = None if qvel is None else self.compiled.map.v_from_mujoco(q, qvel)
        a = None if qacc is None else self.compiled.map.a_from_mujoco(q, v, qacc)
        return q, v, a

    def _guess(self, guess):
        """MuJoCo's qpos of a guess given as Pinocchio configurations (nq_pin,) or (N, nq_pin); None stays None."""
        if guess is None:
            return None
        g, nq = np.asarray(guess, dtype=float), self.compiled.map.nq
        if g.ndim not in (1, 2) or g.shape[-1] != nq or not np.isfinite(g).all():
            raise MujocoError(f"guess must be finite Pinocchio configurations with shape ({nq},) or (N, {nq})")
        return self.compiled.map.q_to_mujoco(g)

    def assemble_independent(self, qi: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Assembled configurations q (..., nq_pin) at independent coordinates ``qi`` (..., ni_q), both
        Pinocchio's, as ``guess`` (nq_pin,) or (N, nq_pin) (MuJoCo's qpos: :func:`.kinematics.assemble`)."""
        return self.compiled.map.q_from_mujoco(kinematics.assemble(self, qi, self._guess(guess)))

    def complete_independent(self, qi, dqi, ddqi=None, guess=None):
        """Consistent (q, v, a or None) in Pinocchio's coordinates from the independent motion (MuJoCo's
        qpos, qvel, qacc: :func:`.kinematics.complete`)."""
        return self._pinocchio(*kinematics.complete(self, qi, dqi, ddqi, self._guess(guess)))

    def inverse_dynamics_independent(self, qi, dqi, ddqi, guess=None) -> tuple[np.ndarray, np.ndarray]:
        """(generalized forces (..., ni) on the independent coordinates, Pinocchio's axes, multipliers (..., nc))."""
        return dynamics.inverse_dynamics_independent(self, qi, dqi, ddqi, self._guess(guess))

    def forward_dynamics_independent(self, qi, dqi, tau_a, guess=None) -> tuple[np.ndarray, np.ndarray]:
        """Hard-constraint (accelerations (..., nv_pin) in Pinocchio's coordinates, multipliers (..., nc)) from the
        independent state under actuator forces ``tau_a`` (..., na); see :mod:`.dynamics`."""
        return dynamics.forward_dynamics_independent(self, qi, dqi, tau_a, self._guess(guess))

    def mass_matrix_independent(self, qi, guess=None) -> np.ndarray:
        """Reduced mass matrix G^T M G (..., ni, ni) in Pinocchio's independent velocities; see :mod:`.dynamics`."""
        return dynamics.mass_matrix_independent(self, qi, self._guess(guess))

    def assemble(self, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Assembled configurations q (..., nq_pin), Pinocchio's, at actuated coordinates ``qa`` (..., na)."""
        self._actuated_only("assembly")
        return self.assemble_independent(qa, guess)

    def complete(self, qa, dqa, ddqa=None, guess=None):
        """Consistent (q, v, a or None) in Pinocchio's coordinates from the actuated motion."""
        self._actuated_only("completion")
        return self.complete_independent(qa, dqa, ddqa, guess)

    def inverse_dynamics(self, qa, dqa, ddqa, guess=None) -> tuple[np.ndarray, np.ndarray]:
        """(actuator forces (..., na), multipliers (..., nc)); see :mod:`.dynamics`."""
        self._actuated_only("inverse dynamics")
        return dynamics.inverse_dynamics_independent(self, qa, dqa, ddqa, self._guess(guess))

    def forward_dynamics(self, qa, dqa, tau_a, guess=None) -> tuple[np.ndarray, np.ndarray]:
        """Hard-constraint (accelerations (..., nv_pin) in Pinocchio's coordinates, multipliers (..., nc)) from
        the actuated state; see :mod:`.dynamics`."""
        self._actuated_only("forward dynamics")
        return dynamics.forward_dynamics_independent(self, qa, dqa, tau_a, self._guess(guess))

    def mass_matrix(self, qa, guess=None) -> np.ndarray:
        """Reduced mass matrix (..., na, na) in the actuated velocities at actuated coordinates ``qa`` (..., na)."""
        self._actuated_only("mass matrix")
        return dynamics.mass_matrix_independent(self, qa, self._guess(guess))

    def forward_dynamics_tree(self, q, v, tau_a) -> tuple[np.ndarray, np.ndarray]:
        """Hard-constraint (accelerations a (..., nv_pin), multipliers (..., nc)) at an assembled tree state
        (``q`` (..., nq_pin), tangent ``v`` (..., nv_pin)), all Pinocchio's (MuJoCo's: :func:`.dynamics.forward_dynamics_tree`)."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        qacc, lam = dynamics.forward_dynamics_tree(self, self.compiled.map.q_to_mujoco(q), self.compiled.map.v_to_mujoco(q, v), tau_a)
        return self.compiled.map.a_from_mujoco(q, v, qacc), lam

    def __repr__(self) -> str:
        return f"MujocoMechanism(nq={self.split.nq}, nv={self.split.nv}, na={self.split.na}, nc={self.split.nc}, settings={self.numerics.settings})"


def build(mech, settings: ConstraintSettings = DEFAULT, **options) -> MujocoMechanism:
    """The MuJoCo model of closed-loop mechanism ``mech`` with closure ``settings`` (see :mod:`.builder`)."""
    return MujocoMechanism(mech, settings, **options)
