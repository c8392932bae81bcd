r"""The reference configuration of a mechanism: the structure decided there, and its exact assembly.

A mechanism is built around one configuration, the *reference* (default the neutral one):

1. :func:`structure`: the reference is assembled in least squares over every closure row
   and every joint (:func:`settle`) and the closure structure is decided there,
   once (:func:`.structure.analyse`: rank :math:`r`, kept rows, independent and dependent
   coordinates). Refused with a :class:`~closed_loop.errors.MechanismError`: independent joints
   the closures determine; closures that restrict the actuated joints themselves (closure rank
   above that of the passive columns), or, if the least-squares residual stays above
   ``redundant_tolerance``, over-constrained closures (:func:`overconstrained`).
2. :func:`assemble`: the reference assembled exactly at its own independent coordinates
   (:func:`.assembly.solve`: Gauss-Newton on the kept rows, from the reference itself), then
   :func:`state`: what the operations read of it, the largest residual on *every* closure row
   (dropped rows included; above ``redundant_tolerance`` the closures are over-constrained) and
   the tangent: independent coordinates, tangent basis :math:`G` and the sign of
   :math:`\det K` (the assembly branch every later assembly keeps, :mod:`.assembly`).
3. :func:`rigid_constraints`: Pinocchio's ``RigidConstraintModel`` / ``RigidConstraintData``
   vectors for ``constraintDynamics``, when every closure row is kept unmasked (:mod:`.dynamics`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from closed_loop import assembly
from closed_loop.constraint_stack import ConstraintStack
from closed_loop.errors import MechanismError, OveractuatedError, OverconstrainedError
from closed_loop.records import Mechanism
from closed_loop.solve import NotClosed, gauss_newton
from closed_loop.structure import Structure, analyse, joint_of

_SETTLE_STARTS = 8


def configuration(model: pin.Model, q: np.ndarray | None) -> np.ndarray:
    """``q`` (nq,) checked and normalized (quaternions made unit); ``None``: the neutral configuration."""
    if q is None:
        return pin.neutral(model)
    q = np.array(q, dtype=float)
    if q.shape != (model.nq,) or not np.all(np.isfinite(q)):
        raise MechanismError(f"q_reference must be {model.nq} finite numbers, got shape {q.shape}")
    return pin.normalize(model, q)


def structure(
    mech: Mechanism, q0: np.ndarray, act_v: np.ndarray, prefer_v: np.ndarray
) -> tuple[np.ndarray, Structure]:
    """(least-squares assembly of ``q0`` (nq,), the closure structure there) for actuated velocities ``act_v``;
    ``prefer_v`` as in :func:`analyse`. Reads only ``mech.physics`` and ``mech.numerics``: it runs before
    ``mech.split`` is decided (from its result)."""
    model = mech.physics.model
    q_ls = settle(mech, q0)
    e, J = mech.physics.stack.position(q_ls)
    s = analyse(model, J, act_v, mech.numerics.rank_rtol, prefer_v)
    taken = sorted({model.names[joint_of(model, v)] for v in np.intersect1d(prefer_v, s.dependent_v)})
    if taken:
        raise MechanismError(
            f"independent joint(s) {', '.join(taken)}: the closures determine them at the reference configuration"
        )
    if s.passive_rank < s.rank:
        residual = float(abs(e).max())
        if residual > mech.numerics.redundant_tolerance:
            raise overconstrained(residual, mech.numerics.redundant_tolerance)
        raise OveractuatedError(
            f"the closures constrain the actuated joints themselves (closure rank {s.rank}, of which the "
            f"passive joints carry {s.passive_rank}): declare fewer actuated joints"
        )
    return q_ls, s


def assemble(mech: Mechanism, q: np.ndarray) -> assembly.Assembled:
    """``q`` (nq,) assembled at its own independent coordinates (Gauss-Newton from ``q``), or an
    :class:`~closed_loop.errors.AssemblyError` (also when the closures are singular there)."""
    return assembly.solve(mech, mech.independent_positions(q), q)


def state(mech: Mechanism, solved: assembly.Assembled) -> tuple[float, tuple[np.ndarray, np.ndarray, int]]:
    """(largest residual of every closure row, m or rad; (independent coordinates, G, branch sign)) of the
    assembled reference ``solved``; an :class:`OverconstrainedError` when the residual exceeds
    ``redundant_tolerance``."""
    e = mech.physics.stack.position(solved.q)[0]
    residual = float(abs(e).max()) if e.size else 0.0
    if residual > mech.numerics.redundant_tolerance:
        raise overconstrained(residual, mech.numerics.redundant_tolerance)
    return residual, (mech.independent_positions(solved.q), solved.factor.G, solved.factor.sign)


def overconstrained(residual: float, redundant_tolerance: float) -> OverconstrainedError:
    """The error of closures that keep a least-squares ``residual`` (m or rad) at the reference."""
    return OverconstrainedError(
        f"over-constrained: the closures cannot all hold, a least-squares residual of {residual:.3g} m or rad "
        f"stays at the reference configuration (> redundant_tolerance {redundant_tolerance:g})",
        residual=residual,
    )


def rigid_constraints(model: pin.Model, data: pin.Data, stack: ConstraintStack, rank: int) -> tuple | None:
    """(models, datas) for ``constraintDynamics`` when every closure row is kept (``rank == stack.nc``) unmasked."""
    if not (rank == stack.nc and stack.nc and stack.unmasked):
        return None
    models = pin.StdVec_RigidConstraintModel()
    for cm in stack.models:
        models.append(pin.convertToRigidConstraintModel(model, cm))
    datas = pin.StdVec_RigidConstraintData()
    for rcm in models:
        datas.append(rcm.createData())
    pin.initConstraintDynamics(model, data, models, datas)
    return models, datas


def settle(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """Least-squares assembly of every closure row, moving every joint (minimum-norm steps).

    Used once on the reference configuration ``q`` (nq,) before the structure is known.
    A start where the Gauss-Newton steps stall (e.g. an all-zero neutral configuration with
    every link in line, a saddle of the residual) is retried from a few nearby starts
    (seeded, so the result is reproducible); returns the best iterate.
    """
    model, numerics = mech.physics.model, mech.numerics
    if not model.nv:
        return q
    rng = np.random.default_rng(0)
    every = np.arange(model.nv)
    best, best2 = q, math.inf
    for attempt in range(_SETTLE_STARTS):
        start = q if attempt == 0 else pin.integrate(model, q, rng.normal(0.0, 0.1, model.nv))
        try:
            qs, e, _ = gauss_newton(start, mech.physics.stack.position, lambda x, dv: pin.integrate(model, x, dv),
                                    every, numerics.tolerance, numerics.max_iterations, numerics.all_row_scale,
                                    rcond=numerics.rank_rtol)
        except NotClosed as exc:
            qs, e = exc.x, exc.e
        scaled = e if numerics.all_row_scale is None else e / numerics.all_row_scale
        err2 = float(scaled.dot(scaled))
        if err2 < best2:
            best, best2 = qs, err2
        if best2 <= numerics.tolerance**2:
            break
    return best
