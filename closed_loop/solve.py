r"""The numerical core every back end shares: one Gauss-Newton, one continuation, one tangent basis.

Each back end brings its own physics as callables (its closure residual and Jacobian, its way of
moving a configuration on its manifold); only the solver is here, so that two engines compared
with each other differ in their physics, never in their solver policy.

**Gauss-Newton** (:func:`gauss_newton`) closes :math:`e(x) = 0` over chosen velocity components
(the unknowns, e.g. the dependent joints) with the others fixed:

.. math::  A_k\,\delta_k = -e(x_k) \ \text{(least squares)}, \qquad
           x_{k+1} = x_k \oplus \alpha_k \delta_k,

:math:`A_k` the columns of the unknowns of :math:`J(x_k) = \partial e / \partial v`,
:math:`\alpha_k = 1, 1/2, \dots, 1/1024` the longest step that decreases the measure
:math:`\|e / s\|_2^2` (rows divided by their scale :math:`s`, 1 unless given). **The one stopping
rule**: converged when :math:`\|e / s\|_2 \le` ``tolerance``; ``polish``: then, unless the residual
is already below :data:`POLISHED` times the tolerance, one more step, kept where it decreases the
measure (closed to rounding rather than merely to the tolerance, whatever the start: the result no
longer depends on how close to the tolerance the last step happened to land). It fails (:class:`NotClosed`) when no step decreases the residual, the residual is not
finite, or ``max_iterations`` pass; with a ``stall`` tolerance (over-constrained closures, whose
least-squares residual need not vanish), an iterate within it is accepted where the steps stall
(a step of at most ``tolerance`` in every component, no decrease, or the iteration limit).

**Continuation** (:func:`follow`): the solution at the end of a path of the fixed coordinates,
followed from a solved start by predictor-corrector steps whose predicted move of every
coordinate is at most :data:`CONTINUATION_STEP` (m or rad), halved where the correction fails or
moves the configuration by more than a quarter of the predicted move (it may have jumped to
another branch), down to :data:`MIN_FRACTION` of the path. Steps shorten where the dependent
joints turn fast (near a singular closure) and lengthen elsewhere.

**Tangent basis** (:func:`tangent_basis`): :math:`G` with :math:`J G = 0` and identity rows on
the independent velocities, :math:`G_d = -J_d^{+} J_i`, from one SVD of :math:`J_d`.

**Batch policy** (every back end): a row of a batch is solved from the reference configuration
only (its own continuation from the reference, or its own guess), never from another row, so a
row's result does not depend on the other rows nor on their order: the same rows reversed give
the same numbers, to rounding.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from closed_loop.linalg import least_squares

#: A residual this fraction of the tolerance is closed to rounding already: it is not polished.
POLISHED = 1e-3
#: Shortest line-search step of Gauss-Newton, as a fraction of the full step.
MIN_STEP = 1.0 / 1024.0
#: Largest predicted move (m or rad) of any coordinate in one continuation step.
CONTINUATION_STEP = 0.25
#: Shortest continuation step, as a fraction of the whole path.
MIN_FRACTION = 1e-4
#: Most continuation steps (bounded work).
MAX_CONTINUATION_STEPS = 10_000


class NotClosed(Exception):
    """Gauss-Newton or a continuation could not close the loops: ``why`` (a phrase), ``residual`` (the
    largest residual component left, m or rad), ``reason`` (``"out of reach"`` or ``"not finite"``), and
    Gauss-Newton's last iterate ``x`` with its residual ``e`` (None from a continuation). Each back end
    turns it into its own error."""

    def __init__(self, why: str, residual: float, x: np.ndarray | None = None, e: np.ndarray | None = None) -> None:
        super().__init__(why)
        self.why, self.residual, self.x, self.e = why, residual, x, e
        self.reason = "out of reach" if math.isfinite(residual) else "not finite"


class Closed(NamedTuple):
    """A solution of :func:`gauss_newton`: the configuration ``x``, its residual ``e`` and Jacobian ``J``."""

    x: np.ndarray
    e: np.ndarray
    J: np.ndarray


def largest(e: np.ndarray) -> float:
    """Largest absolute component of ``e`` (0 for an empty residual)."""
    return float(np.abs(e).max()) if e.size else 0.0


def gauss_newton(
    x: np.ndarray,
    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    advance: Callable[[np.ndarray, np.ndarray], np.ndarray],
    unknowns: np.ndarray,
    tolerance: float,
    max_iterations: int,
    scale: np.ndarray | None = None,
    polish: bool = False,
    stall: float | None = None,
    rcond: float | None = None,
) -> Closed:
    r"""Close ``evaluate(x) = (e, J)`` (residual (m,), Jacobian (m, nv)) over the velocity components
    ``unknowns`` by Gauss-Newton from ``x`` (see the module docstring); ``advance(x, dv)`` is
    :math:`x \oplus dv` (a new array; ``dv`` (nv,) is re-used by the caller). Steps solve
    :math:`A \delta = -e` by :func:`closed_loop.linalg.least_squares`, or, with ``rcond``, as the
    minimum-norm least-squares solution with singular values below ``rcond`` times the largest dropped
    (``numpy.linalg.lstsq``). Raises :class:`NotClosed`."""
    e, J = evaluate(x)
    tol2 = tolerance * tolerance
    err2 = _measure(e, scale)
    stall2 = -1.0 if stall is None else stall * stall  # no iterate is accepted short of the tolerance
    dv = np.zeros(J.shape[1])
    solve_step = least_squares if rcond is None else (lambda A, b: np.linalg.lstsq(A, b, rcond=rcond)[0])
    iteration = 0
    while not err2 <= tol2:
        if not math.isfinite(err2):
            raise NotClosed("the closure residual is not finite", largest(e), x, e)
        if iteration == max_iterations:
            if err2 <= stall2:
                return Closed(x, e, J)
            raise NotClosed(f"no convergence in {max_iterations} Gauss-Newton iterations", largest(e), x, e)
        iteration += 1
        step = solve_step(J.take(unknowns, 1), e)  # the step is -alpha * this
        if err2 <= stall2 and largest(step) <= tolerance:
            return Closed(x, e, J)  # the least-squares solution of over-constrained closures
        alpha = 1.0
        while True:
            dv[unknowns] = step
            dv *= -alpha
            xn = advance(x, dv)
            en, Jn = evaluate(xn)
            errn2 = _measure(en, scale)
            if errn2 < err2:
                break
            alpha *= 0.5
            if alpha < MIN_STEP:
                if err2 <= stall2:
                    return Closed(x, e, J)
                raise NotClosed("no Gauss-Newton step decreases the closure residual", largest(e), x, e)
        x, e, J, err2 = xn, en, Jn, errn2
    if polish and err2 > (POLISHED * tolerance) ** 2 and unknowns.size:
        dv[:] = 0.0
        dv[unknowns] = -solve_step(J.take(unknowns, 1), e)
        xn = advance(x, dv)
        en, Jn = evaluate(xn)
        if _measure(en, scale) < err2:
            return Closed(xn, en, Jn)
    return Closed(x, e, J)


def _measure(e: np.ndarray, scale: np.ndarray | None) -> float:
    """Squared 2-norm of the residual, rows divided by ``scale``."""
    if scale is not None:
        e = e / scale
    return float(e.dot(e))


def follow(q0, G0, dvi: np.ndarray, independent_at, predict, correct, tangent_at, moved):
    r"""The solution at the end (t = 1) of the path :math:`t \mapsto` ``independent_at(t)`` of the independent
    coordinates, followed from the solved ``q0`` (t = 0, tangent basis ``G0`` (nv, ni)) by predictor-corrector
    steps; ``dvi`` (ni,) is the path's change of the independent velocities. From the solution at :math:`t`
    with tangent :math:`G`, the step :math:`h` is the largest (at most what is left) whose predicted move of
    every coordinate, :math:`h\,|G\,\delta v_i|_\infty`, is at most :data:`CONTINUATION_STEP`.
    ``predict(q, G, h, target)`` moves along the tangent to the independent values ``target``;
    ``correct(start, target)`` closes the loops (raising :class:`NotClosed`) and returns the solution as the
    caller keeps it; ``tangent_at(solution, G)`` is its tangent basis (``G`` where that is singular);
    ``moved(start, solution)`` the largest coordinate change (m or rad) the correction made. A step whose
    correction fails or moves more than a quarter of the predicted move is halved, down to
    :data:`MIN_FRACTION` of the path (then the correction's failure is raised). At most
    :data:`MAX_CONTINUATION_STEPS` steps."""
    t, q, G = 0.0, q0, G0
    for _ in range(MAX_CONTINUATION_STEPS):
        rate = largest(G @ dvi)  # coordinate motion per unit of t, predicted
        h = min(1.0 - t, CONTINUATION_STEP / rate if rate > 0 else 1.0)
        while True:
            final = t + h >= 1.0 - 1e-12
            target = independent_at(1.0 if final else t + h)
            start = predict(q, G, h, target)
            try:
                corrected = correct(start, target)
            except NotClosed:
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
    raise NotClosed(f"the continuation from the reference takes more than {MAX_CONTINUATION_STEPS} steps "
                    "(a singular closure on the way?)", math.inf)


class Singular(Exception):
    """The dependent columns of the closure Jacobian are rank-deficient (a dependent joint left free)."""


def tangent_basis(J: np.ndarray, ind: np.ndarray, dep: np.ndarray, rcond_min: float) -> tuple[np.ndarray, np.ndarray]:
    r"""(G (nv, ni), :math:`J_d^{+}` (nd, m)) of a closure Jacobian ``J`` (m, nv), ``ind`` / ``dep`` the
    independent / dependent velocity components: :math:`G_i = I`, :math:`G_d = -J_d^{+} J_i`, so
    :math:`J G = 0`. :math:`J_d` has full column rank wherever the mechanism is regular (redundant rows are
    fine): one SVD gives the pseudo-inverse, and a smallest singular value at most ``rcond_min`` times the
    largest raises :class:`Singular`."""
    Jd = J.take(dep, 1)
    if Jd.size:
        U, sv, Vt = np.linalg.svd(Jd, full_matrices=False)
        if not sv[-1] > rcond_min * sv[0]:
            raise Singular("the closures leave a dependent degree of freedom free at this configuration (singular)")
        pinv = (Vt.T / sv) @ U.T
    else:
        pinv = np.zeros((Jd.shape[1], Jd.shape[0]))
    G = np.zeros((J.shape[1], ind.size))
    G[ind, np.arange(ind.size)] = 1.0
    G[dep] = -pinv @ J.take(ind, 1)
    return G, pinv
