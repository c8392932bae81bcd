r"""Assembly: the configuration that closes every loop for given independent coordinates.

For independent coordinates :math:`q_i` (the actuated ones, then those of the joints
no closure determines, see :mod:`.structure`) the dependent coordinates solve
:math:`e_k(q) = 0` (the kept closure rows): Gauss-Newton on the dependent joints only
(:func:`closed_loop.solve.gauss_newton`), in the tangent space of the configuration manifold
(``pin.integrate``, so quaternions stay unit), until the 2-norm of the residual, each row divided
by its closure's tolerance relative to the mechanism's ``tolerance``, is at most ``tolerance``, then
one polishing step for every sample of a batch (closed to rounding, not merely to the tolerance;
:func:`solve` from a given start polishes on request). It fails with an :class:`~closed_loop.errors.AssemblyError` when

* the loops cannot close (``"out of reach"``: the message gives the sample, its independent
  coordinates and the residual left);
* :math:`J_{k,D}` is singular at the solution (``"singular"``), judged by the condition number of
  the closure system :math:`K = [S_i; -J_k]` of :mod:`.linalg`;
* a sample that no continuation reaches closes only on another assembly branch than the reference
  configuration (``"branch"``: the sign of :math:`\det K` differs from the reference's).

**Batch policy** (:mod:`closed_loop.solve`): every sample is reached from the reference
configuration alone, never from another sample, so that its result does not depend on the other
rows of the batch nor on their order. The path :math:`t \mapsto q_{i,ref} \oplus t\,\delta v_i`
(:math:`\delta v_i = q_i \ominus q_{i,ref}`, the straight line when the independent coordinates
are euclidean) is followed from the reference by predictor-corrector steps
(:func:`closed_loop.solve.follow`; the predictor :math:`\delta q = G\,\delta q_i + a/2`, :math:`a` the
path's acceleration from the closures' :math:`\dot J v`, :class:`Origin`; then Gauss-Newton; a sample near
the reference is one step). A sample so
reached is on the reference's branch by continuity, even where the path crosses a point where
:math:`K` is singular and :math:`\det K` changes sign while the mechanism moves on smoothly (e.g.
the in-line pose of a parallelogram four-bar, where its two modes cross). When the path fails
(e.g. it leaves the reachable set on the way), Gauss-Newton runs from the reference moved along
its tangent, then from the reference itself, and its solution is kept on the reference's branch
(the sign of :math:`\det K`) only. One ``guess`` (nq,), assembled at its own independent coordinates,
replaces the reference as every sample's origin (where it does not assemble, every sample is Gauss-Newton
from it); one guess per sample is that sample's Gauss-Newton start, without a branch check.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from closed_loop.batch import flatten, guesses
from closed_loop.errors import AssemblyError
from closed_loop.linalg import ClosureSystem
from closed_loop.records import Mechanism
from closed_loop.solve import NotClosed, follow, gauss_newton, largest

_SECOND_ORDER = 0.1  # the predictor's second-order term is used where it is at most this fraction of the first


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


class Origin(NamedTuple):
    r"""An assembled configuration the samples are reached from: ``solution`` (:class:`Assembled`), its
    independent coordinates ``qi`` (ni_q,), tangent basis ``G`` (nv, ni) and branch sign, and ``curvature``
    (nv, ni, ni): the path's acceleration :math:`a = \sum_{jk} C_{jk}\,\delta_j \delta_k` when the independent
    coordinates move by :math:`\delta` (:math:`J a + \dot J v = 0`, :math:`v = G\delta`, :math:`a_i = 0`)."""

    solution: Assembled
    qi: np.ndarray
    G: np.ndarray
    branch: int
    curvature: np.ndarray


def origin(mech: Mechanism, s: Assembled) -> Origin:
    r"""The :class:`Origin` at the assembled ``s``: its curvature from the closures' :math:`\dot J v` by
    polarization (ni (ni + 1) / 2 evaluations; the bias is quadratic in v)."""
    ni, G, bias = mech.split.ni, s.factor.G, mech.physics.stack.bias
    zeros = np.zeros(ni)

    def a(v: np.ndarray) -> np.ndarray:
        return s.factor.solve(bias(s.q, v, zeros))

    diagonal = [a(G[:, j]) for j in range(ni)]
    C = np.empty((mech.split.nv, ni, ni))
    for j in range(ni):
        C[:, j, j] = diagonal[j]
        for k in range(j):
            C[:, j, k] = C[:, k, j] = 0.5 * (a(G[:, j] + G[:, k]) - diagonal[j] - diagonal[k])
    return Origin(s, mech.independent_positions(s.q), G, s.factor.sign, C)


def assemble(mech: Mechanism, qi: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Assembled configurations (..., nq) for independent coordinates ``qi`` (..., ni_q).

    ``guess`` is one configuration (nq,), every sample's origin, or one per sample (..., nq), its start.
    """
    flat, lead = flatten(qi, mech.split.ind_q.size, "independent coordinates")
    out = np.empty((flat.shape[0], mech.split.nq))
    for k, s in enumerate(iterate(mech, flat, lead, guess, exact=False)):
        out[k] = s.q
    return out.reshape(lead + (mech.split.nq,))


def iterate(
    mech: Mechanism, qi: np.ndarray, lead: tuple[int, ...], guess: np.ndarray | None, exact: bool = True
) -> Iterator[Assembled]:
    """Assemble the samples of ``qi`` (N, ni_q) one after the other, each on its own (the batch policy); ``exact``:
    each with the exact rows of numerically over-constrained closures (:func:`exact_rows`), for its motion."""
    for s in _iterate(mech, qi, lead, guess):
        yield exact_rows(mech, s) if exact else s


def exact_rows(mech: Mechanism, s: Assembled) -> Assembled:
    """``s`` with the exact rows of numerically over-constrained closures, :math:`U_r^T J + C`
    (:meth:`~closed_loop.constraint_stack.ConstraintStack.position_kept`; the Gauss-Newton steps use the
    frozen-basis ones, ``position_step``), or ``s`` itself for other closures."""
    stack = mech.physics.stack
    if not stack.projected:
        return s
    J = stack.position_kept(s.q)[1]
    return Assembled(s.q, J, mech.split.layout.system(J))


def _iterate(mech: Mechanism, qi: np.ndarray, lead: tuple[int, ...], guess: np.ndarray | None) -> Iterator[Assembled]:
    g, per_sample = guesses(guess, mech.split.nq, lead)
    model = mech.physics.model
    start = None
    if g is not None and not per_sample:
        g = pin.normalize(model, g[0])
        try:  # one guess: assembled at its own independent coordinates, it replaces the reference
            start = origin(mech, _closed(mech, mech.independent_positions(g), g.copy(), 0, check=True))
        except (NotClosed, AssemblyError):
            pass
    for k in range(qi.shape[0]):
        if g is None or start is not None:
            yield reach(mech, qi[k], k, start)
        else:
            yield solve(mech, qi[k], pin.normalize(model, g[k]) if per_sample else g, k, polish=True)


def reach(mech: Mechanism, qi: np.ndarray, index: int = 0, source: Origin | None = None) -> Assembled:
    """The sample ``qi`` (ni_q,) reached from the reference configuration, or from ``source`` (see the module
    docstring)."""
    model, split = mech.physics.model, mech.split
    source = mech.reference() if source is None else source
    first, qi_ref, G_ref, branch = source.solution, source.qi, source.G, source.branch
    q_ref = first.q
    # a prediction's bias: the frozen-basis one of over-constrained closures will do (bias_step)
    bias, zeros, rcond_min = mech.physics.stack.bias_step, np.zeros(split.ni), mech.numerics.rcond_min
    if split.euclidean_independent:
        dvi = qi - qi_ref

        def independent_at(t: float) -> np.ndarray:
            return qi if t >= 1.0 else qi_ref + t * dvi
    else:
        target = q_ref.copy()
        mech.set_independent(target, qi)
        dvi = pin.difference(model, q_ref, target)[split.ind_v]

        def independent_at(t: float) -> np.ndarray:
            if t >= 1.0:
                return qi
            dv = np.zeros(split.nv)
            dv[split.ind_v] = t * dvi
            return pin.integrate(model, q_ref, dv)[split.ind_q]

    def predict(s: Assembled, G: np.ndarray, h: float, target: np.ndarray) -> np.ndarray:
        v = G.dot(h * dvi)
        if not v.any():  # no move: q itself (pin.integrate by zero would round a quaternion through a matrix)
            start = s.q.copy()
            mech.set_independent(start, target)
            return start
        # second order where the closures are regular and the term is small beside the first (a converging
        # series): the path's acceleration a (a_i = 0) keeps them closed, J a + Jdot v = 0
        step = v
        if s is first:
            d = h * dvi
            half_a = 0.5 * source.curvature.dot(d).dot(d)
        elif not s.factor.singular(rcond_min):
            half_a = 0.5 * s.factor.solve(bias(s.q, v, zeros))
        else:
            half_a = None
        if half_a is not None and largest(half_a) <= _SECOND_ORDER * largest(v):
                step = v + half_a
        if split.euclidean_independent:  # q's independent coordinates move by h dvi to the target itself
            return pin.integrate(model, s.q, step)
        start = s.q.copy()
        mech.set_independent(start, target)
        step[split.ind_v] = 0.0
        return pin.integrate(model, start, step)

    def correct(start: np.ndarray, target: np.ndarray) -> Assembled:
        return _closed(mech, target, start, index, check=target is qi, polish=target is qi)  # polished at the end

    def tangent_at(s: Assembled, G: np.ndarray) -> np.ndarray:
        return G if s.factor.singular(rcond_min) else s.factor.G

    def moved(start: np.ndarray, s: Assembled) -> float:
        return largest(pin.difference(model, start, s.q))

    try:
        return follow(first, G_ref, dvi, independent_at, predict, correct, tangent_at, moved)
    except NotClosed:
        pass  # the path is blocked (it may leave the reachable set on the way): the target itself
    failure, elsewhere = None, False
    for q in (predict(first, G_ref, 1.0, qi), q_ref.copy()):
        try:
            s = _closed(mech, qi, q, index, check=True, polish=True)
        except NotClosed as exc:
            failure = failure or exc  # the failure reported: Gauss-Newton's from the prediction
            continue
        if s.factor.sign == branch:
            return s
        elsewhere = True
    if elsewhere:
        raise AssemblyError(
            f"sample {index}: at independent coordinates {_fmt(qi)} the loops close only on another assembly "
            "branch than the reference configuration's (det [S; -J] changes sign): give a reference on the "
            "branch wanted",
            reason="branch",
            index=index,
        )
    raise _out_of_reach(mech, qi, index, failure)


def solve(mech: Mechanism, qi: np.ndarray, start: np.ndarray, index: int = 0, polish: bool = False) -> Assembled:
    """Assemble one sample: independent coordinates ``qi`` (ni_q,), Gauss-Newton from ``start`` (nq,; not modified).

    ``index`` is the sample's index reported in an :class:`AssemblyError`.
    """
    try:
        return _closed(mech, qi, np.array(start, dtype=float), index, check=True, polish=polish)
    except NotClosed as exc:
        raise _out_of_reach(mech, qi, index, exc) from None


def _closed(mech: Mechanism, qi: np.ndarray, q: np.ndarray, index: int, check: bool, polish: bool = False) -> Assembled:
    """Gauss-Newton from ``q`` (nq,; overwritten) with the independent coordinates ``qi``; raises
    :class:`~closed_loop.solve.NotClosed`, and, when ``check``, an :class:`AssemblyError` where the closures
    are singular at the solution."""
    split, numerics, model = mech.split, mech.numerics, mech.physics.model
    if split.euclidean_independent:
        q[split.ind_q] = qi
    else:
        mech.set_independent(q, qi)
        q = pin.normalize(model, q)
    # the steps of over-constrained closures on their frozen-basis rows (position_step); exact rows: exact_rows
    q, e, J = gauss_newton(q, mech.physics.stack.position_step, lambda x, dv: pin.integrate(model, x, dv),
                           split.dep_v, numerics.tolerance, numerics.max_iterations, numerics.row_scale, polish=polish)
    system = split.layout.system(J)
    if check and system.singular(numerics.rcond_min):
        raise AssemblyError(
            f"sample {index}: the closures are singular at independent coordinates {_fmt(qi)} "
            f"(closure system reciprocal condition number {system.rcond:.3g} < {numerics.rcond_min:g}: "
            "the dependent joints are not determined by the independent ones)",
            reason="singular",
            index=index,
            residual=largest(e),
        )
    return Assembled(q, J, system)


def _fmt(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in x) + "]"


def _out_of_reach(mech: Mechanism, qi: np.ndarray, index: int, exc: NotClosed) -> AssemblyError:
    return AssemblyError(
        f"sample {index}: out of reach at independent coordinates {_fmt(qi)}: the loops cannot close there "
        f"({exc.why}; largest closure residual {exc.residual:.3g} m or rad, tolerance {mech.numerics.tolerance:g})",
        reason=exc.reason,
        index=index,
        residual=exc.residual,
    )
