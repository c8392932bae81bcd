"""Closed-loop mechanisms on Pinocchio 4: loop closures, assembly, inverse and forward dynamics.

A general package: it knows nothing of any particular mechanism. A mechanism is
a cut-open Pinocchio tree plus :class:`PointClosure` / :class:`FrameClosure` /
:class:`MaskedClosure` declarations (:class:`Coupling` rows in joint space), actuated joints,
:class:`JointSpring` springs, :class:`JointDamper` dampers, :class:`FixedTendon` tendons and gravity (:class:`ClosedLoopMechanism`; or
:func:`load` from a URDF and a TOML sidecar, :func:`load_mjcf` from MJCF,
:func:`load_path` from either file, :func:`from_constraints` from Pinocchio
constraint models). The structure (:mod:`.structure`) splits the coordinates into
independent (actuated, then free) and dependent ones and drops dependent closure rows.
:mod:`closed_loop.engines` holds the one protocol of an engine of such a mechanism (its dynamics in
independent coordinates, :class:`Capabilities` declared by name), the one registry of engines by name
(:data:`ENGINES`) and the user models; :mod:`closed_loop.compare`
cross-checks engines over the workspace (:func:`build_engines`, :func:`cross_check`).

Helpers shared with the back ends (:mod:`closed_loop.mujoco`, an engine of your own), so that every
engine takes batches and names frames alike: :func:`flatten` / :func:`flatten_like` (an array
(..., n) as (N, n) and its leading shape, one :class:`ClosedLoopError` line for a wrong shape or a
non-finite value), :func:`least_squares` (``A x = b`` by LU when ``A`` is square and regular, else the
least-norm least-squares solution) and :func:`find_frame` (a frame by name, a link's body frame first).

Sub-packages: :mod:`closed_loop.mujoco` (the MuJoCo back end), :mod:`closed_loop.cli` (the
``closed-loop`` command line), :mod:`closed_loop.io` (atomic writes and streamed CSV shared by
the command lines), :mod:`closed_loop.viewer` (meshcat pages, server and screenshots).

The public names below are imported on first use (PEP 562), so that the light sub-packages
(:mod:`closed_loop.io`, the command line's ``--help``) do not pay for importing Pinocchio.
"""

from importlib import import_module

_PUBLIC = {
    "Assembled": "closed_loop.assembly",
    "FrameClosure": "closed_loop.closures",
    "MaskedClosure": "closed_loop.closures",
    "PointClosure": "closed_loop.closures",
    "find_frame": "closed_loop.closures",
    "Coupling": "closed_loop.couplings",
    "FixedTendon": "closed_loop.tendons",
    "flatten": "closed_loop.batch",
    "flatten_like": "closed_loop.batch",
    "least_squares": "closed_loop.linalg",
    "from_constraints": "closed_loop.pinocchio_constraints",
    "AssemblyError": "closed_loop.errors",
    "ClosedLoopError": "closed_loop.errors",
    "FreeJointError": "closed_loop.errors",
    "MechanismError": "closed_loop.errors",
    "OverconstrainedError": "closed_loop.errors",
    "shown": "closed_loop.errors",
    "load": "closed_loop.loaders.urdf",
    "load_path": "closed_loop.loaders.urdf",
    "ClosedLoopMechanism": "closed_loop.mechanism",
    "load_mjcf": "closed_loop.loaders.mjcf",
    "PiecewiseLinear": "closed_loop.simulate",
    "Simulation": "closed_loop.simulate",
    "SimulationError": "closed_loop.simulate",
    "rk4_step": "closed_loop.simulate",
    "step_count": "closed_loop.simulate",
    "time_grid": "closed_loop.simulate",
    "Residuals": "closed_loop.residuals",
    "JointDamper": "closed_loop.springs",
    "JointSpring": "closed_loop.springs",
    "Capabilities": "closed_loop.engines.protocol",
    "Engine": "closed_loop.engines.protocol",
    "EngineError": "closed_loop.engines.protocol",
    "UndeclaredOperation": "closed_loop.engines.protocol",
    "UserModelError": "closed_loop.engines.protocol",
    "operation": "closed_loop.engines.protocol",
    "ENGINES": "closed_loop.engines.registry",
    "EngineEntry": "closed_loop.engines.registry",
    "EngineRegistry": "closed_loop.engines.registry",
    "UserEngine": "closed_loop.engines.user",
    "load_user_model": "closed_loop.engines.user",
    "build_engines": "closed_loop.compare",
    "cross_check": "closed_loop.compare",
    "load_for_comparison": "closed_loop.compare",
    "sample_workspace": "closed_loop.compare",
}


def __getattr__(name: str):
    """Import a public name from the module that defines it, on first use."""
    try:
        module = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'closed_loop' has no attribute {name!r}") from None
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))


__all__ = [
    "ENGINES",
    "Assembled",
    "AssemblyError",
    "Capabilities",
    "ClosedLoopError",
    "ClosedLoopMechanism",
    "Coupling",
    "Engine",
    "EngineEntry",
    "EngineError",
    "EngineRegistry",
    "FixedTendon",
    "FrameClosure",
    "FreeJointError",
    "JointDamper",
    "JointSpring",
    "MaskedClosure",
    "MechanismError",
    "OverconstrainedError",
    "PiecewiseLinear",
    "PointClosure",
    "Residuals",
    "Simulation",
    "SimulationError",
    "UndeclaredOperation",
    "UserEngine",
    "UserModelError",
    "build_engines",
    "cross_check",
    "find_frame",
    "flatten",
    "flatten_like",
    "from_constraints",
    "least_squares",
    "load",
    "load_for_comparison",
    "load_mjcf",
    "load_path",
    "load_user_model",
    "operation",
    "rk4_step",
    "sample_workspace",
    "shown",
    "step_count",
    "time_grid",
]
