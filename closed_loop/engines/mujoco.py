r"""The two MuJoCo engines behind :class:`~closed_loop.engines.protocol.Engine`.

* :class:`MujocoEngine` (``mujoco``): the mechanism rebuilt in MuJoCo by :mod:`closed_loop.mujoco`
  (same tree, site connects/welds, springs, motors), hard closures: assembly with MuJoCo's
  kinematics, MuJoCo's mass matrix, bias and passive forces reduced by the KKT equations.
* :class:`MujocoFileEngine` (``mujoco-file``, MJCF models only): MuJoCo loads the file itself
  (``mujoco.MjModel.from_xml_path``), so the MJCF reading of :mod:`closed_loop.loaders.mjcf` is checked too.
  Nothing of ``closed_loop`` is in its path except the map of coordinates by joint name
  (:class:`closed_loop.mujoco.CoordinateMap`) and which coordinates are independent. With
  :math:`T(q)` the velocity map :math:`v_{mj} = T v` (identity but for free joints) and MuJoCo's
  equality rows ``efc_pos``, ``efc_J`` after ``mj_fwdPosition``:

  .. math::  M = T^T M_{mj} T,\quad h = T^T(c_{mj} - \tau_{pass} + M_{mj}\dot T v),\quad J = J_{mj} T,

  the motion on the manifold from the dominant singular subspace of :math:`J` (SVD, relative
  tolerance ``rtol``: an orthonormal null-space basis :math:`N`, :math:`G = N (S_i N)^{-1}`,
  :math:`a_0` with :math:`J a_0 = -\dot J v`, :math:`S_i a_0 = 0`; :math:`\dot J v` by a
  Richardson-extrapolated central difference of :math:`J v` along :math:`v`), then

  .. math::  \tau_i = G^T(M(G\ddot q_i + a_0) + h),\qquad
             G^T M G\,\ddot q_i = G^T(S_a^T\tau_a - h - M a_0).

  Assembly: the shared Gauss-Newton (:mod:`closed_loop.solve`) on ``efc_pos`` over the dependent dofs
  (least-squares steps, ``mj_integratePos``), continued from MuJoCo's own reference (the file's first
  keyframe, else ``qpos0``, assembled) by the shared continuation.

  Numerically over-constrained closures (a CAD model): Gauss-Newton on the projection :math:`U_r^T e` of the
  rows, so the assembly lands on :math:`F = U_r^T e = 0`, and the motion from the exact rows of :math:`F`,
  :math:`J_F` and :math:`d^2/ds^2 F(q \oplus s v)` by differences of :math:`F` in Pinocchio's coordinates
  (:mod:`closed_loop.projection`): a weld's ``efc_J`` is the derivative of MuJoCo's quaternion error only
  where it vanishes, and in world axes the basis turns with the links.
"""

from __future__ import annotations


import mujoco
import numpy as np
import pinocchio as pin

from closed_loop import projection
from closed_loop.engines.placements import body_placements, positions_layout
from closed_loop.engines.protocol import ALL, QUANTITY_METHODS, Capabilities, EngineError, largest_residual
from closed_loop.mujoco import CoordinateMap, MujocoAssemblyError, build
from closed_loop.mujoco import kinematics
from closed_loop.structure import over_constraint
from closed_loop.mujoco.kinematics import dof_distance
from closed_loop.solve import NotClosed, Singular, follow, gauss_newton, tangent_basis


class MujocoEngine:
    """The mechanism rebuilt in MuJoCo (:func:`closed_loop.mujoco.build`), hard closures; its own integrator
    (:meth:`native_simulation`) is MuJoCo's soft-constraint RK4 at hardened settings."""

    name = "mujoco"
    #: simulations are MuJoCo's own (:meth:`native_simulation`), never the generic RK4 on the hard-constraint
    #: forward dynamics, which would be another simulator
    capabilities = Capabilities(*QUANTITY_METHODS, "native_simulation", native_only=True)

    def __init__(self, mech):
        self.mech, self.mm = mech, build(mech, tolerance=min(1e-14, mech.numerics.tolerance))
        self._dep_index = positions_layout(mech)[1]

    def _each(self, n, shape, one):
        out = np.empty((n,) + shape)
        for k in range(n):
            out[k] = one(slice(k, k + 1))
        return out

    def inverse_dynamics(self, q, dq, ddq):
        mm = self.mm
        return self._each(len(q), (mm.split.ni,), lambda s: mm.inverse_dynamics_independent(q[s], dq[s], ddq[s])[0][0])

    def forward_dynamics(self, q, dq, tau):
        mm, ind_v = self.mm, self.mech.split.ind_v
        return self._each(len(q), (mm.split.ni,), lambda s: mm.forward_dynamics_independent(q[s], dq[s], tau[s])[0][0, ind_v])

    def mass_matrix(self, q):
        mm = self.mm
        return self._each(len(q), (mm.split.ni, mm.split.ni), lambda s: mm.mass_matrix_independent(q[s])[0])

    def dependent_positions(self, q):
        mm = self.mm
        q_pin = self._each(len(q), (self.mech.split.nq,), lambda s: mm.assemble_independent(q[s])[0])
        return body_placements(self.mech.physics.model, q_pin, self._dep_index)

    def native_simulation(self, t, tau, grid, qi0, dqi0):
        """MuJoCo's soft-constraint replay (:func:`closed_loop.mujoco.simulate.replay`) at the hardened settings
        :data:`closed_loop.mujoco.HARDENED` (solref 2e-4 s, 1; solimp 0.9999, 0.9999) of forces ``tau`` (n, na)
        (N or N m) tabulated at times ``t`` (n,) s, from independent positions ``qi0`` (ni_q,) and velocities
        ``dqi0`` (ni,) (assembled and completed by MuJoCo's kinematics) over the step times ``grid`` (s): the
        whole run as one :class:`closed_loop.simulate.States` in Pinocchio's coordinates, its closure residual
        MuJoCo's (the largest component of its closure rows). The engine's settings are restored after."""
        from closed_loop.mujoco import HARDENED
        from closed_loop.mujoco import simulate as mjsim
        from closed_loop.simulate import States

        mm, mech = self.mm, self.mech
        before = mm.numerics.settings
        try:
            qpos0, qvel0, _ = kinematics.complete(mm, qi0, dqi0)  # MuJoCo's coordinates
            rep = mjsim.replay(mm, t, tau, qpos0, qvel0, float(np.diff(grid).max()), HARDENED, grid=grid)
        finally:
            mm.set_settings(before)
        cmap = mm.compiled.map
        q = np.array([cmap.q_from_mujoco(x) for x in rep.qpos])
        v = np.array([cmap.v_from_mujoco(qk, vk) for qk, vk in zip(q, rep.qvel)])
        qi = np.array([mech.independent_positions(x) for x in q]).reshape(len(q), -1)
        return States(rep.t, qi, v[:, mech.split.ind_v], q, v, rep.closure_residual)

    def closure_residual(self, q):
        mm, blocks, row = self.mm, [], 0
        for weld in mm.compiled.welds:  # a connect's 3 rows, a weld's 3 linear and 3 angular ones (world axes)
            blocks += [np.arange(row, row + 3)] + ([np.arange(row + 3, row + 6)] if weld else [])
            row += 6 if weld else 3
        return self._each(len(q), (), lambda s: largest_residual(mm.closure_terms(kinematics.assemble(mm, q[s])[0])[0],
                                                                 blocks))


def _load_file(path, spins: bool = False) -> tuple[mujoco.MjModel, str | None]:
    """(MuJoCo's model of the file ``path``, a note or None): the file as MuJoCo loads it (with the spin followers
    of :mod:`closed_loop.loaders.spin_rods` when the mechanism has them, ``spins``, said in the note); when a file
    it names (a mesh, a texture) is missing, MuJoCo's compile of the file without what only draws
    (:func:`closed_loop.loaders.mjcf_compile.compile_mjcf`: mesh geoms of bodies whose inertia is explicit or static),
    said in the note; an :class:`EngineError` when even that fails (an inertia comes from the missing mesh)."""
    from closed_loop.errors import MechanismError
    from closed_loop.loaders.mjcf_compile import compile_mjcf
    from closed_loop.loaders.followers import file_with_followers

    added = (" plus a spin follower per rod with a ball at each end (closed_loop.loaders.spin_rods: three hinges "
             "and a weld each) and per free body held at two points (closed_loop.loaders.two_point_free: three "
             "slides, three hinges and a weld each), half the body's inertia on it") if spins else ""
    try:
        m = file_with_followers(path) if spins else mujoco.MjModel.from_xml_path(str(path))
        return m, (f"mujoco-file: MuJoCo's compile of the file{added}" if spins else None)
    except ValueError as exc:
        first = str(exc).splitlines()[0]
    try:
        m = compile_mjcf(path, spin_rods=spins)
    except MechanismError:
        raise EngineError(f"mujoco-file: MuJoCo cannot load '{path}': {first}") from None
    return m, (f"mujoco-file: MuJoCo cannot load the file as it is ({first}); it runs on MuJoCo's compile of the file "
               f"without the mesh geoms of bodies whose inertia is explicit or static (they only draw and collide){added}")


class MujocoFileEngine:
    """MuJoCo's own reading of the MJCF file ``path``; see the module docstring."""

    name = "mujoco-file"
    capabilities = ALL

    def __init__(self, mech, path: str, rtol: float | None = None, tolerance: float | None = None, iterations: int = 50):
        self.m, self.note = _load_file(path, bool(getattr(mech, "spin_rods", ())))
        self.d = mujoco.MjData(self.m)
        self.pin_model = mech.physics.model
        self.map = CoordinateMap(mech.physics.model, self.m)
        if any(mech.physics.model.joints[j].nq == 2 for j in range(1, mech.physics.model.njoints)):
            raise EngineError("mujoco-file: unbounded revolute joints have no MJCF counterpart")
        self.ind_v, self.ind_q, self.act_v = mech.split.ind_v, mech.split.ind_q, mech.split.act_v
        self.ni, self.nv = mech.split.ni, mech.physics.model.nv
        self.dep_dof = self.map.dof[np.setdiff1d(np.arange(self.nv), self.ind_v)]
        self.rtol = mech.numerics.rank_rtol if rtol is None else rtol
        self.tolerance = min(1e-14, mech.numerics.tolerance) if tolerance is None else tolerance
        self.iterations, self.redundant_tolerance = iterations, mech.numerics.redundant_tolerance
        self.rank = mech.split.rank
        self.over_constrained = over_constraint(mech.singular_values, mech.split.rank) > 0.0
        self._dep_index = positions_layout(mech)[1]
        self._S = np.zeros((self.ni, self.nv))
        self._S[np.arange(self.ni), self.ind_v] = 1.0
        self._assembled: dict[bytes, np.ndarray] = {}
        self._row_scales: dict[bytes, np.ndarray] = {}
        qpos0 = self.m.key_qpos[0].copy() if self.m.nkey else self.m.qpos0.copy()
        try:
            self.q_reference = self._newton(qpos0, self.map.q_from_mujoco(qpos0)[self.ind_q], "the reference")
        except MujocoAssemblyError as exc:  # no reference: the engine cannot be built for this model
            raise EngineError(str(exc)) from None
        self.qi_reference = self.map.q_from_mujoco(self.q_reference)[self.ind_q]

    # ------------------------------------------------------------ MuJoCo kinematics
    def _equality_rows(self):
        """(e, J) of the equality rows in m and rad: a weld's orientation rows hold MuJoCo's quaternion error,
        about half the angle times ``torquescale``, and are scaled to the angle."""
        d, m = self.d, self.m
        rows = np.flatnonzero(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        ids = d.efc_id[rows]
        layout = ids.tobytes()
        if layout not in self._row_scales:
            scale = np.ones(rows.size)
            for eq in np.unique(ids):
                if int(m.eq_type[eq]) == int(mujoco.mjtEq.mjEQ_WELD):
                    at = np.flatnonzero(ids == eq)
                    scale[at[3:]] = 2.0 / (float(m.eq_data[eq, 10]) or 1.0)  # eq_data[10]: torquescale
            self._row_scales[layout] = scale
        scale = self._row_scales[layout]
        J = d.efc_J[: d.nefc * m.nv].reshape(d.nefc, m.nv)[rows]
        return d.efc_pos[rows] * scale, J * scale[:, None]

    def _position(self, qpos):
        self.d.qpos[:] = qpos
        mujoco.mj_fwdPosition(self.m, self.d)
        return self._equality_rows()

    def _kept(self, qpos):
        """(e, J) of the rows a Gauss-Newton step closes: all of them, or, for numerically over-constrained closures,
        their projection U_r^T e, U_r^T J, so that the assembly lands on U_r^T e = 0 (:mod:`closed_loop.projection`)."""
        e, J = self._position(qpos)
        if not self.over_constrained:
            return e, J
        U = projection.dominant_basis(J, self.rank)
        return U.T @ e, U.T @ J

    def _with_independent(self, qpos, qi):
        q = self.map.q_from_mujoco(qpos)
        q[self.ind_q] = qi
        return self.map.q_to_mujoco(q)

    def _newton(self, qpos, qi, what, polish: bool = False) -> np.ndarray:
        """Gauss-Newton on MuJoCo's equality rows with ``qi`` fixed (:func:`closed_loop.solve.gauss_newton`);
        ``polish``: one more step once within the tolerance."""
        try:
            return self._closed(qpos, qi, polish)
        except NotClosed as exc:
            raise self._failure(what, exc) from None

    def _closed(self, qpos, qi, polish: bool) -> np.ndarray:
        def advance(x, dv):
            out = x.copy()
            mujoco.mj_integratePos(self.m, out, dv, 1.0)
            return out

        return gauss_newton(self._with_independent(qpos, qi), self._kept, advance, self.dep_dof,
                            self.tolerance, self.iterations, polish=polish, stall=self.redundant_tolerance).x

    @staticmethod
    def _failure(what, exc: NotClosed) -> MujocoAssemblyError:
        """The assembly error of a failed assembly (:class:`closed_loop.AssemblyError`, as every engine's)."""
        return MujocoAssemblyError(f"mujoco-file: MuJoCo cannot close the loops at {what} "
                                   f"(residual {exc.residual:.3g} m or rad)", residual=exc.residual)

    def assemble(self, qi: np.ndarray) -> np.ndarray:
        """Assembled qpos at independent coordinates ``qi`` (ni_q,), continued from the reference (the last
        few kept: every quantity of a sample asks for it)."""
        key = np.asarray(qi, dtype=float).tobytes()
        if key not in self._assembled:
            if len(self._assembled) >= 1024:
                self._assembled.pop(next(iter(self._assembled)))
            self._assembled[key] = self._continue(np.asarray(qi, dtype=float))
        return self._assembled[key].copy()

    def _continue(self, qi: np.ndarray) -> np.ndarray:
        r"""Assembled qpos at ``qi``, followed from the reference by predictor-corrector steps
        (:func:`closed_loop.solve.follow`) along the straight line in MuJoCo's independent velocities,
        :math:`t \mapsto q_{ref} \oplus t\,\delta v_i` (``mj_integratePos``; the straight line in the
        coordinates themselves when they are 1-dof)."""
        what = f"independent coordinates {np.round(qi, 6)}"
        ind_dof = self.map.dof[self.ind_v]
        dv = np.zeros(self.m.nv)
        mujoco.mj_differentiatePos(self.m, dv, 1.0, self.q_reference, self._with_independent(self.q_reference, qi))
        delta = dv[ind_dof]

        def independent_at(t):
            if t >= 1.0:
                return qi
            if self.ind_q.size == self.ni:  # 1-dof coordinates: the straight line itself
                return self.qi_reference + t * delta
            x, step = self.q_reference.copy(), np.zeros(self.m.nv)
            step[ind_dof] = t * delta
            mujoco.mj_integratePos(self.m, x, step, 1.0)
            return self.map.q_from_mujoco(x)[self.ind_q]

        def tangent_at(qpos, G=None):
            try:
                return tangent_basis(self._position(qpos)[1], ind_dof, self.dep_dof, 0.0)[0]
            except Singular:
                return G  # singular on the way: keep the last tangent for the prediction

        def predict(qpos, G, h, target):
            start = self._with_independent(qpos, target)
            step = np.zeros(self.m.nv)
            step[self.dep_dof] = G[self.dep_dof] @ (delta * h)
            mujoco.mj_integratePos(self.m, start, step, 1.0)
            return start

        try:
            return follow(self.q_reference, tangent_at(self.q_reference), delta, independent_at, predict,
                          lambda start, target: self._closed(start, target, polish=target is qi), tangent_at,
                          lambda a, b: dof_distance(self.m, a, b))
        except NotClosed as exc:
            raise self._failure(what, exc) from None

    def _terms(self, q, v):
        """(M, h, J, Jdot v) in Pinocchio's coordinates at Pinocchio's (q, v)."""
        qpos, qvel = self.map.q_to_mujoco(q), self.map.v_to_mujoco(q, v)
        T = self.map.velocity_matrix(q)
        self.d.qpos[:], self.d.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.m, self.d)
        M_mj = np.zeros((self.m.nv, self.m.nv))
        mujoco.mj_fullM(self.m, self.d, M_mj)
        Tdv = self.map.a_to_mujoco(q, v, np.zeros(self.nv))  # the velocity-product part of v_mj's derivative
        h = T.T @ (self.d.qfrc_bias - self.d.qfrc_passive + M_mj @ Tdv)
        J = self._equality_rows()[1] @ T

        def Jv(x):
            return self._position(self.map.q_to_mujoco(x))[1] @ self.map.velocity_matrix(x) @ v

        def D(eps):
            return (Jv(pin.integrate(self.pin_model, q, eps * v)) - Jv(pin.integrate(self.pin_model, q, -eps * v))) / (2 * eps)

        eps = 3e-5  # Richardson of central differences: truncation ~ eps^4, rounding ~ 1e-16 / eps (both ~1e-12 here)
        return T.T @ M_mj @ T, h, J, (4.0 * D(eps) - D(2 * eps)) / 3.0

    def _reduction(self, J, Jdv):
        if not J.shape[0]:
            return np.eye(self.nv)[:, self.ind_v], np.zeros(self.nv)
        _, s, Vt = np.linalg.svd(J)
        r = int(np.count_nonzero(s > self.rtol * s[0])) if s[0] > 0 else 0
        N = Vt[r:].T
        G = N @ np.linalg.inv(N[self.ind_v])
        U = np.linalg.svd(J, full_matrices=False)[0][:, :r]
        a0 = np.linalg.lstsq(np.vstack([U.T @ J, self._S]), np.r_[-U.T @ Jdv, np.zeros(self.ni)], rcond=None)[0]
        return G, a0 - G @ a0[self.ind_v]

    def _state(self, qi, dqi):
        q = self.map.q_from_mujoco(self.assemble(qi))
        if self.over_constrained:
            return self._exact_state(q, dqi)
        e, J = self._position(self.map.q_to_mujoco(q))
        G, _ = self._reduction(J @ self.map.velocity_matrix(q), np.zeros(J.shape[0]))
        v = G @ dqi
        M, h, J, Jdv = self._terms(q, v)
        G, a0 = self._reduction(J, Jdv)
        return M, h, G, a0

    def _exact_state(self, q, dqi):
        r"""(M, h, G, a0) of numerically over-constrained closures: on :math:`F = U_r^T e = 0` (MuJoCo's equality rows,
        basis aligned), :math:`J_F` and :math:`d^2/ds^2 F(q \oplus s v)` by differences in Pinocchio's coordinates
        (:func:`closed_loop.projection.rate`, :func:`~closed_loop.projection.curvature`): MuJoCo's weld rows are
        the derivative of its quaternion error only where it vanishes, and the basis turns with the links."""
        e, J = self._position(self.map.q_to_mujoco(q))
        U = projection.dominant_basis(J, self.rank)

        def rows(x):
            return self._position(self.map.q_to_mujoco(x))

        def step(x, dv):
            return pin.integrate(self.pin_model, x, dv)

        F = projection.projected(rows, U)
        JF = projection.rate(F, step, q, self.nv)
        K = np.vstack([self._S, JF])  # G: J_F G = 0, S_i G = I (Pinocchio's velocities)
        G = np.linalg.solve(K, np.eye(self.nv)[:, : self.ni])
        v = G @ dqi
        b = projection.curvature(F, step, q, v)
        M, h, _, _ = self._terms(q, v)
        a0 = np.linalg.lstsq(np.vstack([JF, self._S]), np.r_[-b, np.zeros(self.ni)], rcond=None)[0]
        return M, h, G, a0 - G @ a0[self.ind_v]

    def inverse_dynamics(self, q, dq, ddq):
        out = np.empty((len(q), self.ni))
        for k in range(len(q)):
            M, h, G, a0 = self._state(q[k], dq[k])
            out[k] = G.T @ (M @ (G @ ddq[k] + a0) + h)
        return out

    def forward_dynamics(self, q, dq, tau):
        out = np.empty((len(q), self.ni))
        for k in range(len(q)):
            M, h, G, a0 = self._state(q[k], dq[k])
            f = np.zeros(self.nv)
            f[self.act_v] = tau[k]
            out[k] = np.linalg.solve(G.T @ M @ G, G.T @ (f - h - M @ a0))
        return out

    def mass_matrix(self, q):
        out = np.empty((len(q), self.ni, self.ni))
        for k in range(len(q)):
            M, _, G, _ = self._state(q[k], np.zeros(self.ni))
            out[k] = G.T @ M @ G
        return out

    def dependent_positions(self, q):
        qs = np.array([self.map.q_from_mujoco(self.assemble(x)) for x in q]).reshape(len(q), -1)
        return body_placements(self.pin_model, qs, self._dep_index)

    def closure_residual(self, q):
        out = np.empty(len(q))
        for k, x in enumerate(q):
            e, _ = self._position(self.assemble(x))
            ids = self.d.efc_id[: self.d.nefc][self.d.efc_type[: self.d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY]
            blocks = []  # per equality: its first 3 rows (linear), then a weld's 3 angular ones
            for eq in np.unique(ids):
                at = np.flatnonzero(ids == eq)
                blocks += [at[:3], at[3:]]
            out[k] = largest_residual(e, blocks)
        return out
