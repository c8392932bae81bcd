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

    Attributes
    ----------
    limit:
        Name of the violated limit (``"active stroke"``, ``"passive range"``,
        ``"tilt |u| < 1"``, ``"finite"``).
    index:
        Flat index of the first offending sample in the batch.
    excess:
        By how much the limit is exceeded, in the limit's unit (m, or unitless
        for the tilt).
    """

    def __init__(self, message: str, *, limit: str = "", index: int = 0, excess: float = 0.0):
        super().__init__(message)
        self.limit = limit
        self.index = index
        self.excess = excess


class InputError(Pps3Error, ValueError):
    """An input file or flag cannot be used (missing column, not a number, ...)."""
