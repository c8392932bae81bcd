r"""Assembly: the configuration that closes every loop for given independent coordinates.

For independent coordinates :math:`q_i` (the actuated ones, then those of the joints
no closure determines, see :mod:`.structure`) the dependent coordinates solve
:math:`e_k(q) = 0` (the kept closure rows). Starting from a guess with its independent
coordinates replaced by :math:`q_i`, damped Gauss-Newton steps move the dependent joints
only, in the tangent space of the configuration manifold (so quaternions stay unit):

.. math::  J_{k,D}(q_k)\,\delta_k = -e_k(q_k), \qquad
           q_{k+1} = q_k \oplus \alpha_k \delta_k \quad(\texttt{pin.integrate}),

with :math:`\alpha_k = 1, 1/2, 1/4, \dots` until the residual decreases. It stops when
the 2-norm of the residual, each row divided by its closure's tolerance (m or rad,
relative to the mechanism's ``tolerance``), is at most ``tolerance``, and fails with an
:class:`~closed_loop.errors.AssemblyError` when

* no step decreases the residual any more, or the iteration limit is hit
  (``"out of reach"``: the loops cannot close; the message gives the sample, its
  independent coordinates and the residual left);
* :math:`J_{k,D}` is singular at the solution (``"singular"``), judged by the condition
  number of the closure system :math:`K = [S_i; -J_k]` of :mod:`.linalg`;
* a sample that no continuation reaches (below) closes only on another assembly branch than
  the reference configuration (``"branch"``): the sign of :math:`\det K` differs from the
  reference's, and a second solve from the reference lands there too.

The branch of a sample is the one reached from the reference by *continuity*. Batches are
solved in order, each sample from an assembled *origin*: the previous solution, the first from
the reference configuration (or from ``guess``, which is not assembled: see below). When the
independent coordinates are euclidean (``mech.split.euclidean_independent``: no quaternion, no
unbounded revolute among them, so that the straight line between two of them is defined):

* a short jump (2-norm of :math:`q_i - q_i^{origin}` at most ``_LONG_STEP``, 0.1 m or rad: the
  rows of a trajectory) is one predictor-corrector step: the first-order predictor
  :math:`\delta q = G\,\delta q_i` (:mod:`.tangent`), then Gauss-Newton;
* after a longer jump, or a Gauss-Newton run that moved the configuration more than ``_LONG_STEP``
  from the prediction (it may have jumped to another branch), the sample is also reached by
  continuation: such steps along the straight line in independent coordinates,
  :math:`n = \max(8, \lceil\text{jump} / 0.1\rceil)` of them, then :math:`8n + 1` (a grid that
  misses every point of the first, should one fall on a singularity). Its solution is taken,
  unless the direct one is the same to ``_SAME`` (1e-4 m or rad; then the direct one is kept).

A sample reached so is on the branch by continuity, even where the path crosses a point where
:math:`K` is singular and :math:`\det K` changes sign while the mechanism moves on smoothly
(e.g. the in-line pose of a parallelogram four-bar, where its two modes cross). Otherwise (that
failed, the independent coordinates are not euclidean, or the first sample starts from a
``guess``) Gauss-Newton runs from the predicted origin (or the guess), then from the unmoved
origin, then from the reference, then by continuation from the reference; the first failure is
raised. Such a sample is checked by the sign of :math:`\det K` against the reference's (or the
guess's) branch, and re-solved from the reference on a mismatch: two branches are separated by
a singularity of :math:`K`.

:func:`settle` is the least-squares variant used once, on the reference, before the
structure is known: minimum-norm steps of every joint over every closure row (so that a
neutral configuration whose actuated coordinates cannot close the loops still assembles).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from closed_loop.batch import flatten, guesses
from closed_loop.errors import AssemblyError
from closed_loop.linalg import ClosureSystem, least_squares
from closed_loop.records import Mechanism

_MIN_STEP = 1.0 / 1024.0
_SETTLE_STARTS = 8
_CONTINUATION_STEPS = 8  # continuation steps at least; then 8 times more, plus one
_LONG_STEP = 0.1  # m or rad: a longer jump of the independent coordinates goes by continuation
_LONG_STEP2 = _LONG_STEP**2
_SAME = 1e-4  # m or rad: two solutions this close are the same one, to the assembly's tolerance


class Assembled(NamedTuple):
    """One assembled sample: configuration q (nq,), kept closure rows J (r, nv), closure system ``factor``.

    ``factor`` (:class:`~closed_loop.linalg.ClosureSystem`) holds :math:`K^{-1}` of
    :math:`K = [S_i; -J]`; ``G`` (nv, ni) is the tangent basis and ``Gf = -J_d^{-1} J_i``
    its dependent rows (r, ni).
    """

    q: np.ndarray
    J: np.ndarray
    factor: ClosureSystem

    @property
    def G(self) -> np.ndarray:
        """Tangent basis (nv, ni): v = G dqi."""
        return self.factor.G

    @property
    def Gf(self) -> np.ndarray:
        """Dependent rows of G (r, ni)."""
        return self.factor.Gf


def assemble(mech: Mechanism, qi: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Assembled configurations (..., nq) for independent coordinates ``qi`` (..., ni_q).

    ``guess`` is one configuration (nq,) to start the first sample from, or one
    per sample (..., nq) (then no warm start between samples, and no branch check).
    """
    flat, lead = flatten(qi, mech.split.ind_q.size, "independent coordinates")
    out = np.empty((flat.shape[0], mech.split.nq))
    for k, s in enumerate(iterate(mech, flat, lead, guess)):
        out[k] = s.q
    return out.reshape(lead + (mech.split.nq,))


def _predict(mech: Mechanism, q: np.ndarray, G: np.ndarray, qi_from: np.ndarray, qi: np.ndarray) -> np.ndarray:
    """``q`` (at independent coordinates ``qi_from``) moved to ``qi`` by the first-order predictor."""
    if mech.split.euclidean_independent:
        step = qi - qi_from
        # no move: q itself (pin.integrate by zero would round a quaternion through a rotation matrix)
        return pin.integrate(mech.physics.model, q, G.dot(step)) if step.any() else q.copy()
    target = q.copy()
    mech.set_independent(target, qi)
    dv = G.dot(pin.difference(mech.physics.model, q, target)[mech.split.ind_v])
    dv[mech.split.ind_v] = 0.0
    return pin.integrate(mech.physics.model, target, dv)


def iterate(
    mech: Mechanism, qi: np.ndarray, lead: tuple[int, ...], guess: np.ndarray | None
) -> Iterator[Assembled]:
    """Assemble the samples of ``qi`` (N, ni_q) one after the other, warm-starting each from the last."""
    g, per_sample = guesses(guess, mech.split.nq, lead)
    previous: Assembled | None = None
    first: Assembled | None = None
    # the branch to stay on: the reference configuration's, or that of the first sample solved from a guess
    branch = None if (per_sample or g is not None) else mech.reference_tangent()[2]
    for k in range(qi.shape[0]):
        # the assembled configuration this sample continues from: (q, G, its independent coordinates)
        if per_sample or (previous is None and g is not None):
            origin = None
        elif previous is not None:
            origin = (previous.q, previous.factor.G, qi[k - 1])
        else:
            qi_ref, G_ref, _ = mech.reference_tangent()
            origin = (mech.q_reference, G_ref, qi_ref)
        current = _continue(mech, qi[k], k, origin) if origin is not None else None
        if current is None:
            current = _start_over(mech, qi[k], k, origin, g, per_sample)
            if previous is None and g is not None and not per_sample:
                branch = current.factor.sign
            elif branch is not None and current.factor.sign != branch:
                current = _rebranch(mech, qi[k], k, branch, None if first is None else first.q)
        if previous is None:
            first = current
        previous = current
        yield current


def _continue(
    mech: Mechanism, qi: np.ndarray, index: int, origin: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> Assembled | None:
    """``qi`` reached from the assembled ``origin`` by continuity; None when that fails or the independent
    coordinates are not euclidean.

    Gauss-Newton from the predicted origin is kept when the jump is short and it moves the configuration
    little from the prediction (both 2-norms at most ``_LONG_STEP``, m or rad), or when :func:`_follow`
    lands on the same solution (within ``_SAME``); otherwise :func:`_follow`'s solution is taken."""
    if not mech.split.euclidean_independent:
        return None
    q0, G0, qi0 = origin
    step = qi - qi0
    # the first-order predictor of _predict, inlined with the step it needs (the hot path of a trajectory)
    start = pin.integrate(mech.physics.model, q0, G0.dot(step)) if step.any() else q0.copy()
    try:
        direct = _solve(mech, qi, start, index)
    except AssemblyError:
        direct = None
    if direct is not None and step.dot(step) <= _LONG_STEP2:
        moved = direct.q - start
        if moved.dot(moved) <= _LONG_STEP2:
            return direct
    followed = _follow(mech, qi, index, origin)
    if followed is not None and direct is not None and np.abs(direct.q - followed.q).max() <= _SAME:
        return direct
    return followed


def _start_over(
    mech: Mechanism,
    qi: np.ndarray,
    index: int,
    origin: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    guess: np.ndarray | None,
    per_sample: bool,
) -> Assembled:
    """A sample that no continuation reaches: Newton from the predicted ``origin`` (or the ``guess``), then from the
    unmoved origin and the reference configuration, then by continuation from the reference."""
    model = mech.physics.model
    if per_sample:
        start = pin.normalize(model, guess[index])
    elif origin is None:
        start = pin.normalize(model, guess[0])
    else:
        start = _predict(mech, *origin, qi)
    try:
        return _solve(mech, qi, start, index)
    except AssemblyError as exc:
        if exc.reason == "singular" or origin is None:
            raise
        # a long jump may throw the predictor off: retry from the origin (the last solution or the
        # reference configuration), then from the reference configuration
        starts = (origin[0],) if origin[0] is mech.q_reference else (origin[0], mech.q_reference)
        try:
            return _retry(mech, qi, starts, index, exc)
        except AssemblyError:
            return _continuation(mech, qi, index, exc)


def _jump(qi_from: np.ndarray, qi: np.ndarray) -> float:
    """Largest independent-coordinate change (m or rad) from ``qi_from`` to ``qi``."""
    return float(np.abs(qi - qi_from).max()) if qi.size else 0.0


def _advance(
    mech: Mechanism, q: np.ndarray, G: np.ndarray, here: np.ndarray, qi: np.ndarray, index: int
) -> Assembled | None:
    """One predictor-corrector step from ``q`` (assembled at ``here``) to ``qi``; None when the Newton run
    moves the configuration more than ``_LONG_STEP`` (2-norm, m or rad) from the prediction (it may have
    left the branch)."""
    start = _predict(mech, q, G, here, qi)
    s = _solve(mech, qi, start, index)
    moved = s.q - start
    return s if moved.dot(moved) <= _LONG_STEP2 else None


def _follow(
    mech: Mechanism, qi: np.ndarray, index: int, origin: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> Assembled | None:
    r"""Continuation from an assembled ``origin`` = (q, G, independent coordinates) to ``qi`` along the straight
    line in (euclidean) independent coordinates: :math:`n` :func:`_advance` steps, each at most ``_LONG_STEP``
    (m or rad) and 1/8 of the jump, then :math:`8n + 1`; None when neither path closes (e.g. out of reach, or a
    step that jumps)."""
    q0, G0, qi0 = origin
    n = max(_CONTINUATION_STEPS, math.ceil(_jump(qi0, qi) / _LONG_STEP))
    for steps in (n, _CONTINUATION_STEPS * n + 1):  # coprime: the finer grid misses every point of the first
        q, G, here = q0, G0, qi0
        try:
            for j in range(1, steps + 1):  # the last target is qi itself, not qi0 + 1.0 * (qi - qi0)
                target = qi0 + (j / steps) * (qi - qi0) if j < steps else qi
                s = _advance(mech, q, G, here, target, index)
                if s is None:
                    break
                q, G, here = s.q, s.factor.G, target
            else:
                return s
        except AssemblyError:
            continue
    return None


def _rebranch(mech: Mechanism, qi: np.ndarray, index: int, branch: int, first: np.ndarray | None) -> Assembled:
    """Re-solve a sample that landed on another branch from ``first`` then the reference configuration, or refuse it."""
    starts = (_reference_start(mech, qi), mech.q_reference)
    for start in starts if first is None else (first, *starts):
        try:
            s = _solve(mech, qi, np.array(start), index)
        except AssemblyError:
            continue
        if s.factor.sign == branch:
            return s
    s = _continuation(mech, qi, index, None)
    if s is not None and s.factor.sign == branch:
        return s
    raise AssemblyError(
        f"sample {index}: at independent coordinates {_fmt(qi)} the loops close only on another assembly branch "
        "than the reference configuration's (det [S; -J] changes sign): give a reference on the branch wanted",
        reason="branch",
        index=index,
    )


def _continuation(mech: Mechanism, qi: np.ndarray, index: int, error: AssemblyError | None) -> Assembled | None:
    """Follow the reference's branch to ``qi`` in small steps of the independent coordinates (:func:`_follow`),
    when they are euclidean (``mech.split.euclidean_independent``; otherwise no path is tried).

    Raises ``error`` (or returns None if ``error`` is None) when no path closes, e.g. across a
    singularity or out of reach, or none is tried."""
    if mech.split.euclidean_independent:
        qi_ref, G_ref, _ = mech.reference_tangent()
        s = _follow(mech, qi, index, (mech.q_reference, G_ref, qi_ref))
        if s is not None:
            return s
    if error is None:
        return None
    raise error


def _reference_start(mech: Mechanism, qi: np.ndarray) -> np.ndarray:
    """``q_reference`` moved to ``qi`` by the first-order predictor."""
    qi_ref, G, _ = mech.reference_tangent()
    return _predict(mech, mech.q_reference, G, qi_ref, qi)


def _retry(
    mech: Mechanism, qi: np.ndarray, starts: tuple[np.ndarray, ...], index: int, error: AssemblyError
) -> Assembled:
    for start in starts:
        try:
            return solve(mech, qi, start, index)
        except AssemblyError as exc:
            if exc.reason == "singular":
                raise
    raise error


def solve(mech: Mechanism, qi: np.ndarray, start: np.ndarray, index: int = 0) -> Assembled:
    """Assemble one sample: independent coordinates ``qi`` (ni_q,), Gauss-Newton from ``start`` (nq,; not modified).

    ``index`` is the sample's index reported in an :class:`AssemblyError`.
    """
    return _solve(mech, qi, np.array(start, dtype=float), index)


def _err2(e: np.ndarray, scale: np.ndarray | None) -> float:
    """Squared 2-norm of the residual, rows divided by their relative tolerance ``scale``."""
    if scale is None:
        return e.dot(e)
    x = e / scale
    return x.dot(x)


def _solve(mech: Mechanism, qi: np.ndarray, q: np.ndarray, index: int) -> Assembled:
    """:func:`solve` from ``q``, a fresh start array (nq,) that it overwrites."""
    split, numerics = mech.split, mech.numerics
    model, dep_v, position, integrate = mech.physics.model, split.dep_v, mech.physics.stack.position_kept, pin.integrate
    scale = numerics.row_scale
    tol2 = numerics.tolerance**2  # on the squared (scaled) 2-norm, which bounds every component
    if split.euclidean_independent:
        q[split.ind_q] = qi
    else:
        mech.set_independent(q, qi)
        q = pin.normalize(model, q)
    e, J = position(q)
    err2 = e.dot(e) if scale is None else _err2(e, scale)
    if not err2 <= tol2:
        dv = np.zeros(split.nv)
        iteration = 0
        while not err2 <= tol2:
            if iteration == numerics.max_iterations or not math.isfinite(err2):
                _fail(mech, qi, index, e, f"no convergence in {numerics.max_iterations} Gauss-Newton iterations")
            iteration += 1
            step = least_squares(J.take(dep_v, 1), e)  # the step is -alpha * this
            alpha = 1.0
            while True:
                dv[dep_v] = step
                dv *= -alpha
                qn = integrate(model, q, dv)
                en, Jn = position(qn)
                errn2 = en.dot(en) if scale is None else _err2(en, scale)
                if errn2 < err2:
                    break
                alpha *= 0.5
                if alpha < _MIN_STEP:
                    _fail(mech, qi, index, e, "no Gauss-Newton step decreases the closure residual")
            q, e, J, err2 = qn, en, Jn, errn2
    system = split.layout.system(J)
    if system.singular(numerics.rcond_min):
        raise AssemblyError(
            f"sample {index}: the closures are singular at independent coordinates {_fmt(qi)} "
            f"(closure system reciprocal condition number {system.rcond:.3g} < {numerics.rcond_min:g}: "
            "the dependent joints are not determined by the independent ones)",
            reason="singular",
            index=index,
            residual=_norm(e),
        )
    return Assembled(q, J, system)


def settle(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """Least-squares assembly of every closure row, moving every joint (minimum-norm steps).

    Used once on the reference configuration ``q`` (nq,) before the structure is known.
    A start where the Gauss-Newton steps stall (e.g. an all-zero neutral configuration with
    every link in line, a saddle of the residual) is retried from a few nearby starts
    (seeded, so the result is reproducible); returns the best iterate.
    """
    rng = np.random.default_rng(0)
    best, best2 = q, math.inf
    for attempt in range(_SETTLE_STARTS):
        start = q if attempt == 0 else pin.integrate(mech.physics.model, q, rng.normal(0.0, 0.1, mech.physics.model.nv))
        qs, err2 = _settle(mech, start)
        if err2 < best2:
            best, best2 = qs, err2
        if best2 <= mech.numerics.tolerance**2:
            break
    return best


def _settle(mech: Mechanism, q: np.ndarray) -> tuple[np.ndarray, float]:
    model, position = mech.physics.model, mech.physics.stack.position
    scale, tol2 = mech.numerics.all_row_scale, mech.numerics.tolerance**2
    e, J = position(q)
    err2 = _err2(e, scale)
    for _ in range(mech.numerics.max_iterations):
        if err2 <= tol2 or not model.nv:
            break
        step = np.linalg.lstsq(J, e, rcond=mech.numerics.rank_rtol)[0]
        alpha = 1.0
        while alpha >= _MIN_STEP:
            qn = pin.integrate(model, q, -alpha * step)
            en, Jn = position(qn)
            errn2 = _err2(en, scale)
            if errn2 < err2:
                break
            alpha *= 0.5
        else:
            break
        q, e, J, err2 = qn, en, Jn, errn2
    return q, err2


def _norm(e: np.ndarray) -> float:
    return float(abs(e).max()) if e.size else 0.0


def _fmt(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in x) + "]"


def _fail(mech: Mechanism, qi: np.ndarray, index: int, e: np.ndarray, why: str) -> None:
    err = _norm(e)
    reason = "not finite" if not math.isfinite(err) else "out of reach"
    raise AssemblyError(
        f"sample {index}: out of reach at independent coordinates {_fmt(qi)}: the loops cannot close there "
        f"({why}; largest closure residual {err:.3g} m or rad, tolerance {mech.numerics.tolerance:g})",
        reason=reason,
        index=index,
        residual=err,
    )
