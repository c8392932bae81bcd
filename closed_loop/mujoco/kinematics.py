r"""Assembly and motion completion on MuJoCo alone (no Pinocchio kinematics), in independent coordinates.

The velocities split as :mod:`closed_loop` splits them (``mechanism.split.ind_v``, mapped to MuJoCo's
dofs by :mod:`.coordinates`): *independent* dofs ``mm.split.ind_dof`` (the actuated ones first, then free
spins, floating bases, other unactuated joints no closure determines) and *dependent* dofs
``mm.split.dep_dof`` that the closures fix. When nothing is free, the independent coordinates are the
actuated ones. Inputs are in Pinocchio's convention (a free flyer: position and quaternion
x, y, z, w relative to its placement, velocity in its own frame): :func:`to_mujoco` maps them.

**Assembly** (given the independent coordinates :math:`q_i`): the shared Gauss-Newton
(:func:`closed_loop.solve.gauss_newton`) on MuJoCo's closure residual with the independent
coordinates fixed, :math:`\delta v_d = -J_d^{+}\, e(q)`, :math:`q \leftarrow q \oplus \delta v`
(``mj_integratePos``; :math:`J_d` the columns of the dependent dofs, :math:`^+` the least-squares
solution, so redundant closure rows are fine), to ``mm.numerics.tolerance``, then one more step
(closed to rounding, whatever the start); when the closures have redundant rows
(``mechanism.split.rank`` below the MuJoCo rows ``mm.split.nc``: possibly numerically over-constrained), an
iterate within ``mm.numerics.redundant_tolerance`` is accepted where the steps stall (the least-squares
assembly). Numerically over-constrained closures are stepped on their projection :math:`U_r^T e`,
:math:`U_r^T J` (:func:`kept_rows`), so that MuJoCo lands on ``closed_loop``'s set :math:`U_r^T e = 0`
(:mod:`closed_loop.projection`). The structure (rank, dependent and independent coordinates, tolerances) is the
mechanism's (:mod:`closed_loop.structure`): MuJoCo makes no rank decision of its own. Every sample
is reached from the assembled reference alone (the batch policy of :mod:`closed_loop.solve`), by the
shared continuation (:func:`closed_loop.solve.follow`) along
:math:`t \mapsto q_{i,ref} \oplus t\,(q_i \ominus q_{i,ref})`, so that results depend on the sample
only, never on the order of a batch, and the assembly stays on the reference's branch.

**Completion** (given :math:`\dot q_i, \ddot q_i`): :math:`J v = 0` and
:math:`J a + \dot J v = 0` with :math:`v_i = \dot q_i`, :math:`a_i = \ddot q_i`:

.. math::  v = G \dot q_i,\quad G = \begin{bmatrix} I \\ -J_d^{+} J_i \end{bmatrix}, \qquad
           a_d = -J_d^{+} (J_i \ddot q_i + \dot J v) .

For numerically over-constrained closures :math:`J` and :math:`\dot J v` are the exact rows of
:math:`F = U_r^T e`, :math:`J_F = U_r^T J + C` and :math:`d^2/ds^2\,F(q \oplus s v)` (:func:`exact_rows`): in
world axes the dropped directions turn with the links, and a frozen basis is 1e-5 off on a 5 cm SPM.
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np

from closed_loop import flatten, flatten_like, projection
from closed_loop.mujoco.errors import MujocoAssemblyError, MujocoError
from closed_loop.mujoco.records import Mechanism
from closed_loop.solve import NotClosed, Singular, follow, gauss_newton, tangent_basis


def tangent(mm: Mechanism, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G (nv, ni), J_d^+ (nd, nc)) of closure Jacobian ``J`` (nc, nv) (:func:`closed_loop.solve.tangent_basis`);
    a :class:`MujocoAssemblyError` (reason ``"singular"``) where the dependent columns are singular (relative to
    ``mechanism.numerics.rcond_min``)."""
    try:
        return tangent_basis(J, mm.split.ind_dof, mm.split.dep_dof, mm.numerics.rcond_min)
    except Singular as exc:
        raise MujocoAssemblyError(str(exc), reason="singular") from None


def exact_rows(mm: Mechanism, qpos: np.ndarray, qvel: np.ndarray | None = None):
    r"""(J_F (r, nv), b_F (r,) or None, U_r (nc, r)) of numerically over-constrained closures at ``qpos`` (and
    ``qvel``): the exact velocity rows :math:`U_r^T J + C` of :math:`F = U_r^T e` and their velocity-product
    term :math:`d^2/ds^2\,F(q \oplus s v)` (:mod:`closed_loop.projection`; MuJoCo's rows
    are in world axes, where the dropped directions turn with the links). Leaves ``mm.compiled.data`` at ``qpos``
    (after ``mj_kinematics`` + ``mj_comPos``), or at (``qpos``, ``qvel``) after ``mj_fwdPosition`` +
    ``mj_fwdVelocity`` when ``qvel`` is given."""
    e, J, _ = mm.closure_terms(qpos)
    U = projection.dominant_basis(J, mm.split.rank)

    def rows(x):
        return mm.closure_terms(x)[:2]

    def step(x, dv):
        return _integrated(mm.compiled.model, x, dv)

    JF = U.T @ J + projection.basis_rate(rows, step, qpos, U, e, mm.split.nv)
    if qvel is None:
        mm.closure_terms(qpos)
        return JF, None, U
    bias = projection.curvature(projection.projected(rows, U), step, qpos, qvel)
    mm.closure_terms(qpos, qvel)
    return JF, bias, U


def kept_rows(mm: Mechanism, e: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e, J) of the rows a Gauss-Newton step closes: all of them, or, for numerically over-constrained closures,
    their projection :math:`U_r^T e`, :math:`U_r^T J` on the dominant left singular subspace (so that the
    assembly lands on :math:`U_r^T e = 0`, the set of ``closed_loop``, not on the least squares of the rows)."""
    if not mm.numerics.over_constrained:
        return e, J
    U = projection.dominant_basis(J, mm.split.rank)
    return U.T @ e, U.T @ J


def newton(mm: Mechanism, qpos: np.ndarray, qi: np.ndarray, index: int, polish: bool = True) -> np.ndarray:
    """Assembled qpos with ``qpos[ind_qpos] = qi`` (MuJoCo's values), Gauss-Newton from ``qpos``
    (:func:`closed_loop.solve.gauss_newton`); ``polish``: one more step once within the tolerance."""
    try:
        return _closed(mm, qpos, qi, polish)
    except NotClosed as exc:
        raise _failure(index, exc) from None


def _closed(mm: Mechanism, qpos: np.ndarray, qi: np.ndarray, polish: bool) -> np.ndarray:
    qpos = qpos.copy()
    qpos[mm.split.ind_qpos] = qi
    n = mm.numerics
    return gauss_newton(qpos, lambda x: kept_rows(mm, *mm.closure_terms(x)[:2]),
                        lambda x, dv: _integrated(mm.compiled.model, x, dv), mm.split.dep_dof, n.tolerance,
                        n.max_iterations, polish=polish, stall=n.redundant_tolerance if n.redundant else None).x


def _integrated(model: mujoco.MjModel, qpos: np.ndarray, dv: np.ndarray) -> np.ndarray:
    out = qpos.copy()
    mujoco.mj_integratePos(model, out, dv, 1.0)
    return out


def _failure(index: int, exc: NotClosed) -> MujocoAssemblyError:
    return MujocoAssemblyError(f"sample {index}: the closures cannot be closed ({exc.why}; residual "
                               f"{exc.residual:.3g}; out of reach?)", index=index, residual=exc.residual)


def to_mujoco(mm: Mechanism, qi: np.ndarray, dqi: np.ndarray | None = None, ddqi: np.ndarray | None = None):
    """One sample of independent positions (ni_q,), velocities, accelerations (ni,) in Pinocchio's convention
    -> (qpos values at ``ind_qpos``, qvel at ``ind_dof`` or None, qacc at ``ind_dof`` or None) in MuJoCo's,
    and the Pinocchio configuration (nq,) they were mapped at (dependent coordinates those of the reference).
    Only free joints differ (:mod:`.coordinates`); their velocity maps use their own pose only."""
    mech = mm.mechanism
    if mm.split.euclidean:
        return qi, dqi, ddqi, None
    q = np.array(mech.q_reference, dtype=float)
    mech.set_independent(q, qi)
    qpos = mm.compiled.map.q_to_mujoco(q)[mm.split.ind_qpos]
    v = np.zeros(mech.split.nv)
    if dqi is not None:
        v[mech.split.ind_v] = dqi
        dqi = mm.compiled.map.v_to_mujoco(q, v)[mm.split.ind_dof]
    if ddqi is not None:
        a = np.zeros(mech.split.nv)
        a[mech.split.ind_v] = ddqi
        ddqi = mm.compiled.map.a_to_mujoco(q, v, a)[mm.split.ind_dof]
    return qpos, dqi, ddqi, q


def iterate_assembly(mm: Mechanism, qi_f: np.ndarray, guess: np.ndarray | None = None) -> Iterator[np.ndarray]:
    """Assembled qpos of each row of ``qi_f`` (N, n_ind_qpos), MuJoCo's values of the independent joints;
    ``guess`` (nq,) or (N, nq) replaces the prediction."""
    q_ref, qi_ref, G_ref = mm.reference()
    if guess is not None:
        guess = np.asarray(guess, dtype=float)
        if guess.shape not in ((mm.split.nq,), (qi_f.shape[0], mm.split.nq)) or not np.isfinite(guess).all():
            raise MujocoError(f"guess must be finite with shape ({mm.split.nq},) or ({qi_f.shape[0]}, {mm.split.nq})")
        guess = np.broadcast_to(guess, (qi_f.shape[0], mm.split.nq))
    dv = np.zeros(mm.split.nv)
    for k, qi in enumerate(qi_f):
        if guess is not None:
            yield newton(mm, guess[k], qi, k)
            continue
        target = q_ref.copy()
        target[mm.split.ind_qpos] = qi
        mujoco.mj_differentiatePos(mm.compiled.model, dv, 1.0, q_ref, target)  # q_i - q_i,ref on the independent dofs
        yield _continued(mm, q_ref, G_ref, qi, dv[mm.split.ind_dof].copy(), k)


def _continued(mm: Mechanism, q_ref: np.ndarray, G_ref: np.ndarray, qi: np.ndarray, dvi: np.ndarray,
               index: int) -> np.ndarray:
    r"""Assembled qpos at independent values ``qi`` = :math:`q_{i,ref} \oplus \delta v_i`, followed from the
    reference along :math:`t \mapsto q_{i,ref} \oplus t\,\delta v_i` (:func:`follow`)."""
    model = mm.compiled.model

    def independent_at(t: float) -> np.ndarray:
        if t >= 1.0:
            return qi
        ahead, dv = q_ref.copy(), np.zeros(mm.split.nv)
        dv[mm.split.ind_dof] = dvi * t
        mujoco.mj_integratePos(model, ahead, dv, 1.0)
        return ahead[mm.split.ind_qpos]

    def predict(qpos: np.ndarray, G: np.ndarray, h: float, target: np.ndarray) -> np.ndarray:
        step = np.zeros(mm.split.nv)
        step[mm.split.dep_dof] = G[mm.split.dep_dof] @ (dvi * h)
        start = qpos.copy()
        start[mm.split.ind_qpos] = target
        mujoco.mj_integratePos(model, start, step, 1.0)
        return start

    def tangent_at(qpos: np.ndarray, G: np.ndarray) -> np.ndarray:
        try:
            return tangent(mm, mm.closure_terms(qpos)[1])[0]
        except MujocoError:
            return G  # singular on the way: keep the last tangent for the prediction

    def correct(start: np.ndarray, target: np.ndarray) -> np.ndarray:
        return _closed(mm, start, target, polish=target is qi)  # polished at the end of the way only

    try:
        return follow(q_ref, G_ref, dvi, independent_at, predict, correct, tangent_at,
                      lambda a, b: dof_distance(model, a, b))
    except NotClosed as exc:
        raise _failure(index, exc) from None


def dof_distance(model: mujoco.MjModel, a: np.ndarray, b: np.ndarray) -> float:
    """The largest move of any dof (m or rad) from configuration ``a`` to ``b`` (``mj_differentiatePos``)."""
    dv = np.zeros(model.nv)
    mujoco.mj_differentiatePos(model, dv, 1.0, a, b)
    return float(np.abs(dv).max(initial=0.0))


def mapped_positions(mm: Mechanism, qi_f: np.ndarray) -> np.ndarray:
    """Independent positions ``qi_f`` (N, ni_q), Pinocchio's convention, as MuJoCo's qpos values at ``ind_qpos``
    (N, n_ind_qpos): the same when ``mm.split.euclidean``, else mapped sample by sample (:func:`to_mujoco`)."""
    return qi_f if mm.split.euclidean else np.array([to_mujoco(mm, x)[0] for x in qi_f]).reshape(len(qi_f), -1)


def assemble(mm: Mechanism, qi: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Assembled configurations qpos (..., nq) at independent coordinates ``qi`` (..., ni_q)."""
    qi_f, lead = flatten(qi, mm.split.ni_q, "independent coordinates")
    return np.array(list(iterate_assembly(mm, mapped_positions(mm, qi_f), guess))).reshape(lead + (mm.split.nq,))


def complete(mm: Mechanism, qi: np.ndarray, dqi: np.ndarray, ddqi: np.ndarray | None = None,
             guess: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Consistent (qpos (..., nq), qvel (..., nv), qacc (..., nv) or None), MuJoCo's coordinates, from the
    independent motion: positions (..., ni_q), velocities and accelerations (..., ni)."""
    qi_f, lead = flatten(qi, mm.split.ni_q, "independent coordinates")
    dqi_f = flatten_like(dqi, mm.split.ni, lead, "independent velocities")
    ddqi_f = None if ddqi is None else flatten_like(ddqi, mm.split.ni, lead, "independent accelerations")
    n = qi_f.shape[0]
    q_out, v_out, a_out = np.empty((n, mm.split.nq)), np.empty((n, mm.split.nv)), np.empty((n, mm.split.nv))
    for k, (q, v, a, _) in enumerate(iterate_states(mm, qi_f, dqi_f, ddqi_f, guess)):
        q_out[k], v_out[k] = q, v
        if a is not None:
            a_out[k] = a
    shape = lead + (mm.split.nv,)
    return q_out.reshape(lead + (mm.split.nq,)), v_out.reshape(shape), None if ddqi is None else a_out.reshape(shape)


def iterate_states(mm: Mechanism, qi_f, dqi_f, ddqi_f=None, guess=None) -> Iterator[tuple]:
    """(qpos, qvel, qacc or None, J) of each sample of the independent motion (Pinocchio's convention, (N, ...));
    ``mm.compiled.data`` is left at each state (see :func:`state`) while the caller handles it."""
    mapped = [to_mujoco(mm, qi_f[k], dqi_f[k], None if ddqi_f is None else ddqi_f[k]) for k in range(len(qi_f))]
    positions = np.array([m[0] for m in mapped]).reshape(len(qi_f), -1)
    for k, q in enumerate(iterate_assembly(mm, positions, guess)):
        yield state(mm, q, mapped[k][1], mapped[k][2])


def state(mm: Mechanism, qpos: np.ndarray, dqi: np.ndarray, ddqi: np.ndarray | None):
    """(qpos, qvel, qacc or None, closure rows J (nc, nv)) of one assembled sample from MuJoCo's independent
    velocities and accelerations (``ind_dof``); leaves ``mm.compiled.data`` at (qpos, qvel) after ``mj_fwdPosition`` +
    ``mj_fwdVelocity`` (so its M, bias and passive forces are current). J is that of ``mm.closure_position``, or,
    for numerically over-constrained closures, the exact rows J_F (r, nv) of :func:`exact_rows`."""
    m, d = mm.compiled.model, mm.compiled.data
    if mm.numerics.over_constrained:
        J = exact_rows(mm, qpos)[0]
    d.qpos[:] = qpos
    mujoco.mj_fwdPosition(m, d)
    if not mm.numerics.over_constrained:
        J = mm.closure_position()[1]
    G, pinv = tangent(mm, J)
    qvel = G @ dqi
    if mm.numerics.over_constrained and ddqi is not None:
        bias = exact_rows(mm, qpos, qvel)[1]  # leaves data at (qpos, qvel)
    else:
        d.qvel[:] = qvel
        mujoco.mj_fwdVelocity(m, d)
        bias = None if ddqi is None else mm.closure_bias()
    if ddqi is None:
        return qpos, qvel, None, J
    qacc = np.zeros(mm.split.nv)
    qacc[mm.split.ind_dof] = ddqi
    qacc[mm.split.dep_dof] = -pinv @ (J[:, mm.split.ind_dof] @ ddqi + bias)
    return qpos, qvel, qacc, J
