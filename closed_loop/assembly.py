r"""Assembly: the configuration that closes every loop for given actuated coordinates.

For actuated coordinates :math:`q_a` the passive coordinates solve
:math:`e(q) = 0` (the stacked closure residuals of :mod:`.closures`). Starting
from a guess with its actuated coordinates replaced by :math:`q_a`, damped
Gauss-Newton steps move the passive joints only, in the tangent space of the
configuration manifold (so free-flyer quaternions stay unit):

.. math::  J_f(q_k)\,\delta_k = -e(q_k), \qquad
           q_{k+1} = q_k \oplus \alpha_k \delta_k \quad(\texttt{pin.integrate}),

with :math:`\alpha_k = 1, 1/2, 1/4, \dots` until :math:`\|e\|_2` decreases
(least-squares steps where :math:`J_f` is near singular). It stops when
:math:`\|e\|_2 \le` ``tolerance`` (so every component is within it) and fails with an
:class:`~closed_loop.errors.AssemblyError` when

* no step decreases the residual any more, or the iteration limit is hit
  (``"out of reach"``: the loops cannot close, the Gauss-Newton iterate has
  reached a least-squares minimum with :math:`e \ne 0`);
* :math:`J_f` is singular at the solution (``"singular"``: the passive joints
  are not determined by the actuated ones, velocities are not defined), judged
  by the condition number of the closure system :math:`K = [S; -J]` of
  :mod:`.linalg`, whose inverse the solution carries for every later solve.

Each iterate is evaluated once (residual and Jacobian together,
:mod:`.constraints`), so a warm start that needs one Gauss-Newton step costs two
evaluations, and :math:`K^{-1}` is computed once, at the solution.

Batches are solved in order; each sample starts from the previous solution
moved by the first-order predictor :math:`\delta q = G\,\delta q_a` (see
:mod:`.tangent`), the first from ``guess`` or the mechanism's ``q_reference``
(moved the same way when ``q_reference`` is itself assembled); should that
fail, from the previous solution (or the unmoved ``q_reference``), then from
``q_reference``. A start depends on the inputs only, never on earlier calls.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from ._batch import flatten, guesses
from .errors import AssemblyError
from .linalg import ClosureSystem, newton_step

if TYPE_CHECKING:
    from .mechanism import ClosedLoopMechanism

_MIN_STEP = 1.0 / 1024.0


class Assembled(NamedTuple):
    """One assembled sample: configuration q (nq,), closure Jacobian J (nc, nv), closure system ``factor``.

    ``factor`` (:class:`~closed_loop.linalg.ClosureSystem`) holds :math:`K^{-1}`;
    ``G`` (nv, na) is the tangent basis and ``Gf = -J_f^{-1} J_a`` its passive rows.
    """

    q: np.ndarray
    J: np.ndarray
    factor: ClosureSystem

    @property
    def G(self) -> np.ndarray:
        """Tangent basis (nv, na): v = G dqa."""
        return self.factor.G

    @property
    def Gf(self) -> np.ndarray:
        """Passive rows of G (nf, na)."""
        return self.factor.Gf


def assemble(mech: ClosedLoopMechanism, qa: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
    """Assembled configurations (..., nq) for actuated coordinates ``qa`` (..., na).

    ``guess`` is one configuration (nq,) to start the first sample from, or one
    per sample (..., nq) (then no warm start between samples).
    """
    flat, lead = flatten(qa, mech.na, "actuated coordinates")
    out = np.empty((flat.shape[0], mech.nq))
    for k, s in enumerate(iterate(mech, flat, lead, guess)):
        out[k] = s.q
    return out.reshape(lead + (mech.nq,))


def iterate(
    mech: ClosedLoopMechanism, qa: np.ndarray, lead: tuple[int, ...], guess: np.ndarray | None
) -> Iterator[Assembled]:
    """Assemble the samples of ``qa`` (N, na) one after the other, warm-starting each from the last."""
    g, per_sample = guesses(guess, mech.nq, lead)
    model, integrate = mech.model, pin.integrate
    steps = qa[1:] - qa[:-1]
    previous: Assembled | None = None
    for k in range(qa.shape[0]):
        predicted = False
        if per_sample:
            start = pin.normalize(model, g[k])
        elif previous is not None:
            start = integrate(model, previous.q, previous.factor.G.dot(steps[k - 1]))
        elif g is not None:
            start = pin.normalize(model, g[0])
        else:
            start, predicted = _reference_start(mech, qa[k])
        try:
            current = _solve(mech, qa[k], start, k)
        except AssemblyError as exc:
            if exc.reason == "singular" or per_sample or (previous is None and not predicted):
                raise
            # a long jump may throw the predictor off: retry from the last solution (or the
            # unmoved reference configuration), then from the reference configuration
            starts = (mech.q_reference,) if previous is None else (previous.q, mech.q_reference)
            current = _retry(mech, qa[k], starts, k, exc)
        previous = current
        yield current


def _reference_start(mech: ClosedLoopMechanism, qa: np.ndarray) -> tuple[np.ndarray, bool]:
    """(start, moved): ``q_reference``, moved by the first-order predictor when it is itself assembled."""
    tangent = mech._reference_predictor()
    if tangent is None:
        return mech.q_reference.copy(), False
    qa_ref, G = tangent
    return pin.integrate(mech.model, mech.q_reference, G.dot(qa - qa_ref)), True


def _retry(
    mech: ClosedLoopMechanism, qa: np.ndarray, starts: tuple[np.ndarray, ...], index: int, error: AssemblyError
) -> Assembled:
    for start in starts:
        try:
            return solve(mech, qa, start, index)
        except AssemblyError as exc:
            if exc.reason == "singular":
                raise
    raise error


def solve(mech: ClosedLoopMechanism, qa: np.ndarray, start: np.ndarray, index: int = 0) -> Assembled:
    """Assemble one sample: actuated coordinates ``qa`` (na,), Gauss-Newton from ``start`` (nq,; not modified).

    ``index`` is the sample's index reported in an :class:`AssemblyError`.
    """
    return _solve(mech, qa, np.array(start, dtype=float), index)


def _solve(mech: ClosedLoopMechanism, qa: np.ndarray, q: np.ndarray, index: int) -> Assembled:
    """:func:`solve` from ``q``, a fresh start array (nq,) that it overwrites."""
    model, free_v, position, integrate = mech.model, mech.free_v, mech._position, pin.integrate
    tol2 = mech.tolerance**2  # on the squared 2-norm, which bounds every component
    q[mech.act_q] = qa
    e, J = position(q)
    err2 = e.dot(e)
    if not err2 <= tol2:
        dv = np.zeros(mech.nv)
        iteration = 0
        while not err2 <= tol2:
            if iteration == mech.max_iterations or not math.isfinite(err2):
                _fail(mech, qa, index, e, f"no convergence in {mech.max_iterations} Gauss-Newton iterations")
            iteration += 1
            step = newton_step(J.take(free_v, 1), e)  # the step is -alpha * this
            alpha = 1.0
            while True:
                dv[free_v] = step
                dv *= -alpha
                qn = integrate(model, q, dv)
                en, Jn = position(qn)
                errn2 = en.dot(en)
                if errn2 < err2:
                    break
                alpha *= 0.5
                if alpha < _MIN_STEP:
                    _fail(mech, qa, index, e, "no Gauss-Newton step decreases the closure residual")
            q, e, J, err2 = qn, en, Jn, errn2
    system = mech._layout.system(J)
    if system.singular(mech.rcond_min):
        raise AssemblyError(
            f"sample {index}: the closures are singular at actuated coordinates {_fmt(qa)} "
            f"(closure system reciprocal condition number {system.rcond:.3g} < {mech.rcond_min:g}: "
            "the passive joints are not determined by the actuated ones)",
            reason="singular",
            index=index,
            residual=_norm(e),
        )
    return Assembled(q, J, system)


def _norm(e: np.ndarray) -> float:
    return float(abs(e).max()) if e.size else 0.0


def _fmt(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in x) + "]"


def _fail(mech: ClosedLoopMechanism, qa: np.ndarray, index: int, e: np.ndarray, why: str) -> None:
    err = _norm(e)
    reason = "not finite" if not math.isfinite(err) else "out of reach"
    raise AssemblyError(
        f"sample {index}: no assembly at actuated coordinates {_fmt(qa)} ({why}; closure residual "
        f"{err:.3g} m or rad > tolerance {mech.tolerance:g}): the loops cannot close there (out of reach?)",
        reason=reason,
        index=index,
        residual=err,
    )
