r"""Assembly and motion completion on MuJoCo alone (no Pinocchio kinematics), in independent coordinates.

The velocities split as :mod:`closed_loop` splits them (``mechanism.ind_v``, mapped to MuJoCo's
dofs by :mod:`.coordinates`): *independent* dofs ``ind_dof`` (the actuated ones first, then free
spins, floating bases, other unactuated joints no closure determines) and *dependent* dofs
``dep_dof`` that the closures fix. When nothing is free, the independent coordinates are the
actuated ones. Inputs are in Pinocchio's convention (a free flyer: position and quaternion
x, y, z, w relative to its placement, velocity in its own frame): :func:`to_mujoco` maps them.

**Assembly** (given the independent coordinates :math:`q_i`): Gauss-Newton on the closure
residual with the independent coordinates fixed,

.. math::  \delta v_d = -J_d^{+}\, e(q), \qquad q \leftarrow q \oplus \delta v

(``mj_integratePos``; :math:`J_d` the columns of the dependent dofs, :math:`^+` the
least-squares solution, so redundant closure rows are fine; the step halved until the squared
residual decreases, the full step where no halving does), until every residual
component is at most ``tolerance``, then one more step (closed to rounding, whatever the start), or, only when the closures have redundant rows
(``mechanism.rank`` below the MuJoCo rows ``nc``: possibly numerically over-constrained, dependent
at the reference yet not exactly consistent), until the step stalls below ``tolerance`` with a
residual below ``redundant_tolerance`` (the least-squares assembly); otherwise a residual left is
out of reach. The structure (rank, dependent and independent coordinates, tolerances) is the
mechanism's (:mod:`closed_loop.structure`): MuJoCo makes no rank decision of its own.
Every sample starts from the same prediction, the assembled reference configuration moved
along its tangent, :math:`q_{ref} \oplus G_{ref}\,(q_i \ominus q_{i,ref})`, so that results
depend on the sample only, never on the order of a batch; a sample farther than
``CONTINUATION_STEP`` (rad or m) from the reference is reached in equal steps, each predicted along
the tangent of the one before and corrected, so the assembly stays on the reference's branch
(a single Gauss-Newton run from far away can land on another branch, or, near a singular
closure, on a joint angle many turns away).

**Completion** (given :math:`\dot q_i, \ddot q_i`): :math:`J v = 0` and
:math:`J a + \dot J v = 0` with :math:`v_i = \dot q_i`, :math:`a_i = \ddot q_i`:

.. math::  v = G \dot q_i,\quad G = \begin{bmatrix} I \\ -J_d^{+} J_i \end{bmatrix}, \qquad
           a_d = -J_d^{+} (J_i \ddot q_i + \dot J v) .
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np

from closed_loop import flatten, flatten_like, least_squares

from closed_loop.mujoco.errors import MujocoAssemblyError, MujocoError
from closed_loop.mujoco.records import Mechanism


#: Largest predicted move (rad or m) of any dof in one step of the continuation from the reference.
CONTINUATION_STEP = 0.1
#: Shortest step of that continuation, as a fraction of the whole path.
MIN_FRACTION = 1e-4
#: Most steps of that continuation (bounded work).
MAX_CONTINUATION_STEPS = 10_000


def tangent(mm: Mechanism, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(G (nv, ni), J_d^+ (nd, nc)) of closure Jacobian ``J`` (nc, nv). The nd = ``mechanism.rank`` dependent
    columns J_d have full column rank wherever the mechanism is regular: one SVD gives the pseudo-inverse, and
    a smallest singular value at most ``mechanism.rcond_min`` times the largest is refused (singular)."""
    Jd = J[:, mm.dep_dof]
    if Jd.size:
        U, sv, Vt = np.linalg.svd(Jd, full_matrices=False)
        if not sv[-1] > mm.rcond_min * sv[0]:
            raise MujocoError("the closures leave a dependent degree of freedom free at this configuration (singular)")
        pinv = (Vt.T / sv) @ U.T
    else:
        pinv = np.zeros((Jd.shape[1], Jd.shape[0]))
    G = np.zeros((mm.nv, mm.ni))
    G[mm.ind_dof] = np.eye(mm.ni)
    G[mm.dep_dof] = -pinv @ J[:, mm.ind_dof]
    return G, pinv


def newton(mm: Mechanism, qpos: np.ndarray, qi: np.ndarray, index: int, polish: bool = True) -> np.ndarray:
    """Assembled qpos with ``qpos[ind_qpos] = qi`` (MuJoCo's values), Gauss-Newton from ``qpos``; ``polish``:
    one more step once within the tolerance (:func:`_polished`)."""
    qpos = qpos.copy()
    qpos[mm.ind_qpos] = qi
    step = np.zeros(mm.nv)
    e, J, _ = mm.closure_terms(qpos)
    worst = np.inf
    for _ in range(mm.max_iterations + 1):
        worst = float(np.abs(e).max()) if e.size else 0.0
        if worst <= mm.tolerance:
            return _polished(mm, qpos, e, J) if polish and worst else qpos
        if not np.isfinite(worst):
            break
        step[mm.dep_dof] = -least_squares(J[:, mm.dep_dof], e)
        if mm.redundant and worst <= mm.redundant_tolerance and np.abs(step).max() <= mm.tolerance:
            return qpos  # the least-squares assembly of numerically over-constrained closures
        stepped = _line_search(mm, qpos, step, float(e.dot(e)))
        if stepped is None:  # no shorter step decreases the residual (rounding, inconsistent rows): the full one
            mujoco.mj_integratePos(mm.model, qpos, step, 1.0)
            e, J, _ = mm.closure_terms(qpos)
        else:
            qpos, e, J = stepped
    raise MujocoAssemblyError(
        f"sample {index}: the closures cannot be closed (residual {worst:.3g} after "
        f"{mm.max_iterations} Newton steps; out of reach?)", index=index, residual=worst,
    )


def _polished(mm: Mechanism, qpos: np.ndarray, e: np.ndarray, J: np.ndarray) -> np.ndarray:
    """``qpos``, within the tolerance, after one more Gauss-Newton step where it decreases the residual: Newton
    converges quadratically, so the result is closed to rounding rather than merely to the tolerance, whatever
    the start (a residual of 1e-14 m is 1e-10 N through the 3PPS's 1e4 N/m flexures)."""
    step = np.zeros(mm.nv)
    step[mm.dep_dof] = -least_squares(J[:, mm.dep_dof], e)
    trial = qpos.copy()
    mujoco.mj_integratePos(mm.model, trial, step, 1.0)
    et = mm.closure_terms(trial)[0]
    return trial if float(et.dot(et)) < float(e.dot(e)) else qpos


def _line_search(mm: Mechanism, qpos: np.ndarray, step: np.ndarray, cost: float):
    r"""(qpos, e, J) after the longest step :math:`2^{-k}\,\delta v` (k = 0..20) that decreases
    :math:`\|e\|^2` below ``cost``, or None: a full Gauss-Newton step far from the solution can
    overshoot onto a larger residual and never come back."""
    alpha = 1.0
    for _ in range(21):
        trial = qpos.copy()
        mujoco.mj_integratePos(mm.model, trial, step, alpha)
        e, J, _ = mm.closure_terms(trial)
        if float(e.dot(e)) < cost:
            return trial, e, J
        alpha *= 0.5
    return None


def to_mujoco(mm: Mechanism, qi: np.ndarray, dqi: np.ndarray | None = None, ddqi: np.ndarray | None = None):
    """One sample of independent positions (ni_q,), velocities, accelerations (ni,) in Pinocchio's convention
    -> (qpos values at ``ind_qpos``, qvel at ``ind_dof`` or None, qacc at ``ind_dof`` or None) in MuJoCo's,
    and the Pinocchio configuration (nq,) they were mapped at (dependent coordinates those of the reference).
    Only free joints differ (:mod:`.coordinates`); their velocity maps use their own pose only."""
    mech = mm.mechanism
    if mm.euclidean:
        return qi, dqi, ddqi, None
    q = np.array(mech.q_reference, dtype=float)
    mech.set_independent(q, qi)
    qpos = mm.map.q_to_mujoco(q)[mm.ind_qpos]
    v = np.zeros(mech.nv)
    if dqi is not None:
        v[mech.ind_v] = dqi
        dqi = mm.map.v_to_mujoco(q, v)[mm.ind_dof]
    if ddqi is not None:
        a = np.zeros(mech.nv)
        a[mech.ind_v] = ddqi
        ddqi = mm.map.a_to_mujoco(q, v, a)[mm.ind_dof]
    return qpos, dqi, ddqi, q


def iterate_assembly(mm: Mechanism, qi_f: np.ndarray, guess: np.ndarray | None = None) -> Iterator[np.ndarray]:
    """Assembled qpos of each row of ``qi_f`` (N, n_ind_qpos), MuJoCo's values of the independent joints;
    ``guess`` (nq,) or (N, nq) replaces the prediction."""
    q_ref, qi_ref, G_ref = mm.reference()
    if guess is not None:
        guess = np.asarray(guess, dtype=float)
        if guess.shape not in ((mm.nq,), (qi_f.shape[0], mm.nq)) or not np.isfinite(guess).all():
            raise MujocoError(f"guess must be finite with shape ({mm.nq},) or ({qi_f.shape[0]}, {mm.nq})")
        guess = np.broadcast_to(guess, (qi_f.shape[0], mm.nq))
    dv = np.zeros(mm.nv)
    for k, qi in enumerate(qi_f):
        if guess is not None:
            yield newton(mm, guess[k], qi, k)
            continue
        target = q_ref.copy()
        target[mm.ind_qpos] = qi
        mujoco.mj_differentiatePos(mm.model, dv, 1.0, q_ref, target)  # q_i - q_i,ref on the independent dofs
        yield _continued(mm, q_ref, G_ref, qi, dv[mm.ind_dof].copy(), k)


def _continued(mm: Mechanism, q_ref: np.ndarray, G_ref: np.ndarray, qi: np.ndarray, dvi: np.ndarray,
               index: int) -> np.ndarray:
    r"""Assembled qpos at independent values ``qi`` = :math:`q_{i,ref} \oplus \delta v_i`, followed from the
    reference along :math:`t \mapsto q_{i,ref} \oplus t\,\delta v_i` (:func:`follow`)."""
    model = mm.model

    def independent_at(t: float) -> np.ndarray:
        if t >= 1.0:
            return qi
        ahead, dv = q_ref.copy(), np.zeros(mm.nv)
        dv[mm.ind_dof] = dvi * t
        mujoco.mj_integratePos(model, ahead, dv, 1.0)
        return ahead[mm.ind_qpos]

    def predict(qpos: np.ndarray, G: np.ndarray, h: float, target: np.ndarray) -> np.ndarray:
        step = np.zeros(mm.nv)
        step[mm.dep_dof] = G[mm.dep_dof] @ (dvi * h)
        start = qpos.copy()
        start[mm.ind_qpos] = target
        mujoco.mj_integratePos(model, start, step, 1.0)
        return start

    def tangent_at(qpos: np.ndarray, G: np.ndarray) -> np.ndarray:
        try:
            return tangent(mm, mm.closure_terms(qpos)[1])[0]
        except MujocoError:
            return G  # singular on the way: keep the last tangent for the prediction

    def correct(start: np.ndarray, target: np.ndarray) -> np.ndarray:
        return newton(mm, start, target, index, polish=target is qi)  # polished at the end of the way only

    return follow(q_ref, G_ref, dvi, independent_at, predict, correct, tangent_at,
                  lambda a, b: dof_distance(model, a, b), MujocoAssemblyError, f"sample {index}")


def dof_distance(model: mujoco.MjModel, a: np.ndarray, b: np.ndarray) -> float:
    """The largest move of any dof (m or rad) from configuration ``a`` to ``b`` (``mj_differentiatePos``)."""
    dv = np.zeros(model.nv)
    mujoco.mj_differentiatePos(model, dv, 1.0, a, b)
    return float(np.abs(dv).max(initial=0.0))


def follow(q0, G0, dvi, independent_at, predict, correct, tangent_at, moved, failure: type, what: str):
    r"""The assembled configuration at the end (t = 1) of the path :math:`t \mapsto` ``independent_at(t)`` of the
    independent coordinates, followed from the assembled ``q0`` (t = 0, tangent basis ``G0`` (nv, ni)) by
    predictor-corrector steps, :math:`\delta v_i` = ``dvi`` (ni,) the path's change of the independent
    velocities. From the configuration at :math:`t` with tangent :math:`G`, the step :math:`h` is the largest
    (at most what is left) for which the predicted move of *every* dof, :math:`h\,|G\,\delta v_i|_\infty`, is at
    most :data:`CONTINUATION_STEP` (rad or m), so steps shorten where dependent joints turn fast (near a singular
    closure); ``predict(q, G, h, target)`` moves along the tangent, ``correct(start, target)`` closes the loops
    (raising ``failure``), and a step whose correction moves any dof by more than a quarter of the predicted
    move, or fails, is halved, down to :data:`MIN_FRACTION` of the path. So the assembly follows the branch of
    ``q0`` (one Gauss-Newton run from far away can land on another one). Bounded: at most
    :data:`MAX_CONTINUATION_STEPS` steps, then ``failure`` naming ``what``."""
    t, q, G = 0.0, q0, G0
    for _ in range(MAX_CONTINUATION_STEPS):
        rate = float(np.abs(G @ dvi).max(initial=0.0))  # dof motion per unit of t, predicted
        h = min(1.0 - t, CONTINUATION_STEP / rate if rate > 0 else 1.0)
        while True:
            final = t + h >= 1.0 - 1e-12
            target = independent_at(1.0 if final else t + h)
            start = predict(q, G, h, target)
            try:
                corrected = correct(start, target)
            except failure:
                corrected = None
            if corrected is not None and moved(start, corrected) <= 0.25 * h * rate + 1e-9:
                break
            if h <= MIN_FRACTION:
                if corrected is None:
                    return correct(start, target)  # raises: out of reach on the way
                break  # the best that short steps give
            h *= 0.5
        q, t = corrected, (1.0 if final else t + h)
        if final:
            return q
        G = tangent_at(q, G)
    raise failure(f"{what}: the continuation from the reference takes more than {MAX_CONTINUATION_STEPS} steps "
                  "(a singular closure on the way?)")


def mapped_positions(mm: Mechanism, qi_f: np.ndarray) -> np.ndarray:
    """Independent positions ``qi_f`` (N, ni_q), Pinocchio's convention, as MuJoCo's qpos values at ``ind_qpos``
    (N, n_ind_qpos): the same when ``mm.euclidean``, else mapped sample by sample (:func:`to_mujoco`)."""
    return qi_f if mm.euclidean else np.array([to_mujoco(mm, x)[0] for x in qi_f]).reshape(len(qi_f), -1)


def assemble(mm: Mechanism, qi: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Assembled configurations qpos (..., nq) at independent coordinates ``qi`` (..., ni_q)."""
    qi_f, lead = flatten(qi, mm.ni_q, "independent coordinates")
    return np.array(list(iterate_assembly(mm, mapped_positions(mm, qi_f), guess))).reshape(lead + (mm.nq,))


def complete(mm: Mechanism, qi: np.ndarray, dqi: np.ndarray, ddqi: np.ndarray | None = None,
             guess: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Consistent (qpos (..., nq), qvel (..., nv), qacc (..., nv) or None), MuJoCo's coordinates, from the
    independent motion: positions (..., ni_q), velocities and accelerations (..., ni)."""
    qi_f, lead = flatten(qi, mm.ni_q, "independent coordinates")
    dqi_f = flatten_like(dqi, mm.ni, lead, "independent velocities")
    ddqi_f = None if ddqi is None else flatten_like(ddqi, mm.ni, lead, "independent accelerations")
    n = qi_f.shape[0]
    q_out, v_out, a_out = np.empty((n, mm.nq)), np.empty((n, mm.nv)), np.empty((n, mm.nv))
    for k, (q, v, a, _) in enumerate(iterate_states(mm, qi_f, dqi_f, ddqi_f, guess)):
        q_out[k], v_out[k] = q, v
        if a is not None:
            a_out[k] = a
    shape = lead + (mm.nv,)
    return q_out.reshape(lead + (mm.nq,)), v_out.reshape(shape), None if ddqi is None else a_out.reshape(shape)


def iterate_states(mm: Mechanism, qi_f, dqi_f, ddqi_f=None, guess=None) -> Iterator[tuple]:
    """(qpos, qvel, qacc or None, J) of each sample of the independent motion (Pinocchio's convention, (N, ...));
    ``mm.data`` is left at each state (see :func:`state`) while the caller handles it."""
    mapped = [to_mujoco(mm, qi_f[k], dqi_f[k], None if ddqi_f is None else ddqi_f[k]) for k in range(len(qi_f))]
    positions = np.array([m[0] for m in mapped]).reshape(len(qi_f), -1)
    for k, q in enumerate(iterate_assembly(mm, positions, guess)):
        yield state(mm, q, mapped[k][1], mapped[k][2])


def state(mm: Mechanism, qpos: np.ndarray, dqi: np.ndarray, ddqi: np.ndarray | None):
    """(qpos, qvel, qacc or None, closure Jacobian J (nc, nv)) of one assembled sample from MuJoCo's independent
    velocities and accelerations (``ind_dof``); leaves ``mm.data`` at (qpos, qvel) after ``mj_fwdPosition`` +
    ``mj_fwdVelocity`` (so its M, bias and passive forces are current, and J is that of ``mm.closure_position``)."""
    m, d = mm.model, mm.data
    d.qpos[:] = qpos
    mujoco.mj_fwdPosition(m, d)
    J = mm.closure_position()[1]
    G, pinv = tangent(mm, J)
    qvel = G @ dqi
    d.qvel[:] = qvel
    mujoco.mj_fwdVelocity(m, d)
    if ddqi is None:
        return qpos, qvel, None, J
    qacc = np.zeros(mm.nv)
    qacc[mm.ind_dof] = ddqi
    qacc[mm.dep_dof] = -pinv @ (J[:, mm.ind_dof] @ ddqi + mm.closure_bias())
    return qpos, qvel, qacc, J
