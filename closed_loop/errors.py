"""Errors raised by :mod:`closed_loop`.

Every error is a :class:`ValueError` (bad input, not a bug) with a one-line
message naming the offending item, so that callers can re-raise it as their own
error type without losing information.
"""

from __future__ import annotations


class ClosedLoopError(ValueError):
    """Base class of every error :mod:`closed_loop` raises."""


class MechanismError(ClosedLoopError):
    """A mechanism declaration is invalid: unknown frame or joint, bad sidecar entry, ..."""


class AssemblyError(ClosedLoopError):
    """No configuration satisfies the loop closures for the given independent coordinates.

    Attributes
    ----------
    reason:
        ``"out of reach"`` (the Gauss-Newton iteration stalled at a non-zero
        closure residual), ``"singular"`` (the closure Jacobian of the dependent
        joints is rank deficient at the assembled configuration: the closure system
        is ill-conditioned), ``"branch"`` (the loops close only on another assembly
        branch than the reference configuration's) or ``"not finite"`` (non-finite
        input or iterate).
    index:
        Flat index of the offending sample in the batch.
    residual:
        Largest closure residual component at the last iterate (m for point
        closures; m or rad for frame closures).
    """

    def __init__(self, message: str, *, reason: str, index: int = 0, residual: float = float("nan")):
        super().__init__(message)
        self.reason = reason
        self.index = index
        self.residual = residual


class FreeJointError(MechanismError):
    """Joints move without changing any closure, and the operation asked needs them determined.

    ``joints`` names them.
    """

    def __init__(self, message: str, joints: tuple[str, ...] = ()):
        super().__init__(message)
        self.joints = joints


class OverconstrainedError(MechanismError):
    """The closures cannot all hold at once: dependent rows keep a residual (``residual``, m or rad)."""

    def __init__(self, message: str, residual: float = float("nan")):
        super().__init__(message)
        self.residual = residual
