"""The default tolerance of a comparison, and what the reader of a verdict should know about the model itself."""

from __future__ import annotations

#: the default tolerance of a comparison (relative; the closure residual: absolute, m or rad), for every model:
#: numerically over-constrained closures included, whose exact treatment every engine shares
#: (:mod:`closed_loop.projection`: the engines agree to ~1e-12 on the CAD SPMs)
DEFAULT_TOLERANCE = 1e-9


def over_constrained(mech) -> float:
    """The largest dropped singular value of the closure Jacobian at the reference relative to the largest one when
    the closures are numerically over-constrained (dependent rows not exactly consistent), else 0."""
    from closed_loop.structure import over_constraint

    return over_constraint(mech.singular_values, mech.split.rank)


def default_tolerance(mech) -> float:
    """:data:`DEFAULT_TOLERANCE`, whatever the model (over-constrained closures are no excuse)."""
    return DEFAULT_TOLERANCE


def notes(mech) -> list[str]:
    """What the reader of a verdict should know about the model itself (one sentence each): closures that are
    numerically over-constrained (dependent rows that are not exactly consistent, as a CAD export makes them),
    which every engine assembles on the same least-squares set, with its exact derivatives."""
    worst = over_constrained(mech)
    if not worst:
        return []
    return [f"the closures are numerically over-constrained (rows dependent only to {worst:.2g} of the largest "
            "singular value, as a CAD export makes them): no configuration closes every row; every engine "
            "assembles on the least-squares set U_r^T e = 0 and moves on it with its exact derivatives, the "
            "basis's motion included (on the CAD SPMs measured, the engines agree to ~1e-12)"]
