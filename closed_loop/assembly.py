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
  are not determined by the actuated ones, velocities are not defined).

Batches are solved in order; each sample starts from the previous solution
moved by the first-order predictor :math:`\delta q_f = G_f\,\delta q_a` (see
:mod:`.tangent`), the first from ``guess`` or the mechanism's ``q_reference``;
should that fail, from the previous solution itself, then from ``q_reference``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from ._batch import flatten, guesses
from .errors import AssemblyError
from .linalg import FreeJacobian

if TYPE_CHECKING:
    from .mechanism import ClosedLoopMechanism

_MIN_STEP = 1.0 / 1024.0


class Assembled(NamedTuple):
    """One assembled sample: configuration, closure Jacobian, factored J_f and G_f = -J_f^+ J_a."""

    q: np.ndarray
    J: np.ndarray
    factor: FreeJacobian
    Gf: np.ndarray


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
    model, act_v, free_v = mech.model, mech.act_v, mech.free_v
    start = mech.q_reference if g is None else pin.normalize(model, g[0])
    dv = np.zeros(mech.nv)
    previous: Assembled | None = None
    for k in range(qa.shape[0]):
        if per_sample:
            start = pin.normalize(model, g[k])
        elif previous is not None:
            step = qa[k] - qa[k - 1]
            dv[act_v] = step
            dv[free_v] = previous.Gf @ step
            start = pin.integrate(model, previous.q, dv)
        try:
            current = solve(mech, qa[k], start, k)
        except AssemblyError as exc:
            if exc.reason == "singular" or per_sample or previous is None:
                raise
            # a long jump may throw the predictor off: retry from the last solution, then the reference
            current = _retry(mech, qa[k], (previous.q, mech.q_reference), k, exc)
        previous = current
        yield current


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
    """Assemble one sample: actuated coordinates ``qa`` (na,), Gauss-Newton from ``start`` (nq,)."""
    model, free_v = mech.model, mech.free_v
    tol2 = mech.tolerance**2  # on the squared 2-norm, which bounds every component
    q = start.copy()
    q[mech.act_q] = qa
    e, J = mech._position(q)
    err2 = float(e @ e)
    dv = np.zeros(mech.nv)
    iteration = 0
    while not err2 <= tol2:
        if iteration == mech.max_iterations or not math.isfinite(err2):
            _fail(mech, qa, index, e, f"no convergence in {mech.max_iterations} Gauss-Newton iterations")
        iteration += 1
        step = -FreeJacobian.newton_step(J[:, free_v], e)
        alpha = 1.0
        while True:
            dv[free_v] = alpha * step
            qn = pin.integrate(model, q, dv)
            en, Jn = mech._position(qn)
            errn2 = float(en @ en)
            if errn2 < err2:
                break
            alpha *= 0.5
            if alpha < _MIN_STEP:
                _fail(mech, qa, index, e, "no Gauss-Newton step decreases the closure residual")
        q, e, J, err2 = qn, en, Jn, errn2
    factor = FreeJacobian(J[:, free_v])
    if factor.singular(mech.rcond_min):
        raise AssemblyError(
            f"sample {index}: the closures are singular at actuated coordinates {_fmt(qa)} "
            f"(passive-joint Jacobian reciprocal condition number {factor.rcond:.3g} < {mech.rcond_min:g})",
            reason="singular",
            index=index,
            residual=_norm(e),
        )
    Gf = -factor.solve(J[:, mech.act_v])
    return Assembled(q, J, factor, Gf)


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
