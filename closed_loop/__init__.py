"""Closed-loop mechanisms on Pinocchio 4: loop closures, assembly, inverse and forward dynamics.

A general package: it knows nothing of any particular mechanism. A mechanism is
a cut-open Pinocchio tree plus :class:`PointClosure` / :class:`FrameClosure`
declarations, actuated joints, :class:`JointSpring` springs and gravity
(:class:`ClosedLoopMechanism`, or :func:`load` from a URDF and a TOML sidecar).
"""

from .closures import FrameClosure, PointClosure
from .errors import AssemblyError, ClosedLoopError, MechanismError
from .loader import load
from .mechanism import ClosedLoopMechanism
from .residuals import Residuals
from .springs import JointSpring

__all__ = [
    "AssemblyError",
    "ClosedLoopError",
    "ClosedLoopMechanism",
    "FrameClosure",
    "JointSpring",
    "MechanismError",
    "PointClosure",
    "Residuals",
    "load",
]
