"""The default tolerance of a comparison, and what the reader of a verdict should know about the model itself."""

from __future__ import annotations

#: the default tolerance of a comparison (relative; the closure residual: absolute, m or rad)
DEFAULT_TOLERANCE = 1e-9
#: the default for numerically over-constrained closures (:func:`over_constrained`): their own ambiguity
OVER_CONSTRAINED_TOLERANCE = 1e-6


def over_constrained(mech) -> float:
    """The largest dropped singular value of the closure Jacobian at the reference relative to the largest one when
    the closures are numerically over-constrained (dependent rows not exactly consistent), else 0."""
    from closed_loop.structure import over_constraint

    return over_constraint(mech.singular_values, mech.split.rank)


def default_tolerance(mech) -> float:
    """:data:`DEFAULT_TOLERANCE`, or :data:`OVER_CONSTRAINED_TOLERANCE` for numerically over-constrained closures."""
    return OVER_CONSTRAINED_TOLERANCE if over_constrained(mech) else DEFAULT_TOLERANCE


def notes(mech) -> list[str]:
    """What the reader of a verdict should know about the model itself (one sentence each): closures that are
    numerically over-constrained (dependent rows that are not exactly consistent, as a CAD export makes them),
    where the engines' least-squares treatments agree only to the model's own ambiguity."""
    worst = over_constrained(mech)
    if not worst:
        return []
    return [f"the closures are numerically over-constrained (rows dependent only to {worst:.2g} of the largest "
            "singular value, as a CAD export makes them): no configuration closes every row, each engine takes "
            "a least-squares one, and they agree only to the model's own ambiguity (about 1e-8..1e-6 relative "
            "for axes 1e-7..1e-6 m apart: the default tolerance is 1e-6 for such a model)"]
