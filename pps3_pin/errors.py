"""Errors raised by pps3-pin.

Every error carries a one-line message that names the offending key, limit or
value, so that the command line can print it as is (``pps3: error: ...``).
"""

from __future__ import annotations


class Pps3Error(Exception):
    """Base class of every error pps3-pin raises on bad input."""


class ParameterError(Pps3Error, ValueError):
    """A parameter is missing, unknown, of the wrong type or physically invalid."""


class WorkspaceError(Pps3Error, ValueError):
    """A pose or joint vector lies outside the mechanism's workspace.

    Every field is set where it applies, so that no caller has to parse the message:

    limit:
        Name of the violated limit (``"active stroke"``, ``"passive range"``,
        ``"tilt |u| < 1"``, ``"finite"``, ``"shape"``, ``"assembly"``).
    index:
        Flat index of the first offending sample in the batch.
    coordinate:
        The offending coordinate (``"qa2"``, ``"qp1"``, ``"tilt"``), or ``""``.
    value, bound:
        Its value and the bound it crosses (m, or unitless for the tilt), or None.
    excess:
        By how much the limit is exceeded, in the limit's unit.
    problem, detail:
        The message without its subject: ``"<subject> <problem>: <detail>"``
        (e.g. ``"is outside the active stroke"``, ``"qa2 = 0.026 m is 0.001 m above [0, 0.025] m"``).
    partial:
        For a simulation that left the workspace: the
        :class:`~pps3_pin.engines.simulation.SimulationResult` of the steps before it did, else None.
    """

    def __init__(
        self, message: str, *, limit: str = "", index: int = 0, excess: float = 0.0, coordinate: str = "",
        value: float | None = None, bound: float | None = None, problem: str = "", detail: str = "",
        partial=None,
    ):
        super().__init__(message)
        self.limit, self.index, self.excess = limit, index, excess
        self.coordinate, self.value, self.bound = coordinate, value, bound
        self.problem, self.detail = problem, detail
        self.partial = partial

    def describe(self, subject: str) -> str:
        """``"<subject> <problem>: <detail>"`` (the message about another subject), or the message if no problem is set."""
        if not self.problem:
            return str(self)
        return f"{subject} {self.problem}" + (f": {self.detail}" if self.detail else "")

    def reworded(self, message: str, **changes) -> "WorkspaceError":
        """A copy with another message (and any field in ``changes``), for re-raising with context."""
        fields = {k: getattr(self, k) for k in ("limit", "index", "excess", "coordinate", "value", "bound",
                                               "problem", "detail", "partial")}
        return WorkspaceError(message, **{**fields, **changes})


class InputError(Pps3Error, ValueError):
    """An input file or flag cannot be used (missing column, not a number, ...)."""


def triples(x, what: str):
    """``x`` as a float array shaped (..., 3), or an :class:`InputError` naming ``what`` and the shape it has."""
    import numpy as np

    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be numbers shaped (..., 3), got {type(x).__name__}") from None
    if a.ndim == 0 or a.shape[-1] != 3:
        raise InputError(f"{what} must be shaped (..., 3), got shape {a.shape}")
    return a
