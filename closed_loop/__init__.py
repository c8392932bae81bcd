"""Closed-loop mechanisms on Pinocchio 4: loop closures, assembly, inverse and forward dynamics.

A general package: it knows nothing of any particular mechanism. A mechanism is
a cut-open Pinocchio tree plus :class:`PointClosure` / :class:`FrameClosure` /
:class:`MaskedClosure` declarations, actuated joints, :class:`JointSpring` springs,
:class:`JointDamper` dampers and gravity (:class:`ClosedLoopMechanism`; or
:func:`load` from a URDF and a TOML sidecar, :func:`load_mjcf` from MJCF,
:func:`load_path` from either file, :func:`from_constraints` from Pinocchio
constraint models). The structure (:mod:`.structure`) splits the coordinates into
independent (actuated, then free) and dependent ones and drops dependent closure rows.
"""

from .assembly import Assembled
from .closures import FrameClosure, MaskedClosure, PointClosure
from .constraint_models import from_constraints
from .errors import (
    AssemblyError,
    ClosedLoopError,
    FreeJointError,
    MechanismError,
    OverconstrainedError,
)
from .loader import load, load_path
from .mechanism import ClosedLoopMechanism
from .mjcf import load_mjcf
from .residuals import Residuals
from .springs import JointDamper, JointSpring

__all__ = [
    "Assembled",
    "AssemblyError",
    "ClosedLoopError",
    "ClosedLoopMechanism",
    "FrameClosure",
    "FreeJointError",
    "JointDamper",
    "JointSpring",
    "MaskedClosure",
    "MechanismError",
    "OverconstrainedError",
    "PointClosure",
    "Residuals",
    "from_constraints",
    "load",
    "load_mjcf",
    "load_path",
]
