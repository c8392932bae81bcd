"""Errors raised by :mod:`closed_loop.mujoco`: one-line messages, subclasses of :class:`closed_loop.ClosedLoopError`.

Being :class:`closed_loop.ClosedLoopError` (a :class:`ValueError`) lets a caller that
already wraps the Pinocchio engine's errors wrap these the same way.
"""

from __future__ import annotations

from closed_loop import AssemblyError, ClosedLoopError


class MujocoError(ClosedLoopError):
    """A mechanism MuJoCo cannot represent, or bad input to the MuJoCo engine."""


class MujocoAssemblyError(MujocoError, AssemblyError):
    """Newton on MuJoCo's closure residuals did not converge: an :class:`closed_loop.AssemblyError` (``reason``
    ``"out of reach"``, ``index``: flat sample, ``residual``: m or rad)."""

    def __init__(self, message: str, *, index: int = 0, residual: float = float("nan"), reason: str = "out of reach"):
        AssemblyError.__init__(self, message, reason=reason, index=index, residual=residual)
