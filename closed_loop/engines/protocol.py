r"""One protocol for every engine of a closed-loop mechanism, in its independent coordinates.

An *engine* computes the dynamics of one mechanism in the coordinates that
``closed-loop info MODEL`` lists: the independent positions :math:`q_i` (n, ni_q) (m or
rad; a floating base as x y z and quaternion x y z w relative to its placement), their
velocities :math:`\dot q_i` and accelerations :math:`\ddot q_i` (n, ni), the actuator
forces :math:`\tau_a` (n, na) in the order of the actuated joints, which come first
among the independent coordinates. Every engine answers in the same coordinates:

* ``inverse_dynamics(q, dq, ddq)`` -> :math:`\tau_i` (n, ni), N or N m: the generalized
  force on each independent coordinate (virtual work, :math:`\tau_i = G^T \tau_{tree}`);
* ``forward_dynamics(q, dq, tau)`` -> :math:`\ddot q_i` (n, ni) under :math:`\tau_a` (n, na);
* ``mass_matrix(q)`` -> :math:`G^T M G` (n, ni, ni), kg, kg m or kg m^2;
* ``dependent_positions(q)`` -> where the engine assembles the loops, as where the mass of
  each body that hangs on a dependent joint is (n, 9 nb): its centre of mass (m) and its
  inertia in world axes per unit mass (m^2) (:func:`~closed_loop.engines.placements.body_placements`;
  the joint angles themselves are not unique: whole turns, the two solutions of a three-hinge
  ball, a massless link's flip all give the same mass distribution);
* ``closure_residual(q)`` -> (n,) the largest closure residual there, m or rad: the largest length of a
  closure's linear or angular residual vector (:func:`largest_residual`; a length depends on no axes, where a
  component of an over-constrained closure's residual depends on the axes the rows are written in).

Only ``inverse_dynamics`` is required. Which operations an engine has it *declares*, by name, in
its :class:`Capabilities` record (its ``capabilities`` attribute): the ones above, and any
mechanism-specific one it offers under that method name (a platform pose, a stage function for an
integrator, its own simulator). Whoever calls an operation asks :func:`operation` for it: an
operation an engine does not declare is an :class:`UndeclaredOperation` (one error, one message),
whatever the engine. The engines are made by name from a registry (:mod:`.registry`); a user's
object is wrapped by :mod:`.user`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from closed_loop.errors import ClosedLoopError

#: the operations of the protocol, in the order they are compared
QUANTITY_METHODS = ("inverse_dynamics", "forward_dynamics", "mass_matrix", "dependent_positions", "closure_residual")


@dataclass(frozen=True, init=False)
class Capabilities:
    """What an engine offers, declared by name: ``Capabilities("forward_dynamics", "mass_matrix")``.

    ``operations``: the names of the methods it provides (``inverse_dynamics`` always; those of
    :data:`QUANTITY_METHODS`, or mechanism-specific ones such as ``platform_pose``, ``stage_dynamics``,
    ``native_simulation``); ``accuracy``: the relative accuracy the engine itself guarantees (0: exact up to
    rounding), against which its pairs are judged when it is above the tolerance asked for;
    ``native_only``: simulated by its own integrator (``native_simulation``) only, never by a generic one
    (which would be another simulator). ``native_pieces`` (that integrator in pieces) and ``native_only`` need
    ``native_simulation``. Frozen; two records compare equal when they declare the same."""

    operations: frozenset[str]
    accuracy: float
    native_only: bool

    def __init__(self, *operations: str, accuracy: float = 0.0, native_only: bool = False):
        bad = [o for o in operations if not (isinstance(o, str) and o.isidentifier())]
        if bad:
            raise TypeError(f"capabilities are declared by operation name, got {bad!r}")
        ops = frozenset(("inverse_dynamics", *operations))
        if native_only and "native_simulation" not in ops:
            raise ValueError("an engine simulated natively only must offer native_simulation")
        if "native_pieces" in ops and "native_simulation" not in ops:
            raise ValueError("an engine whose integrator runs in pieces must offer native_simulation")
        object.__setattr__(self, "operations", ops)
        object.__setattr__(self, "accuracy", float(accuracy))
        object.__setattr__(self, "native_only", bool(native_only))

    def __contains__(self, name: object) -> bool:
        """Whether the operation ``name`` is declared."""
        return name in self.operations

    def names(self) -> tuple[str, ...]:
        """The operations provided, in :data:`QUANTITY_METHODS` order, then the others (sorted)."""
        return (tuple(m for m in QUANTITY_METHODS if m in self.operations)
                + tuple(sorted(self.operations - set(QUANTITY_METHODS))))


#: every operation of the protocol
ALL = Capabilities(*QUANTITY_METHODS)


@runtime_checkable
class Engine(Protocol):
    """The dynamics of one mechanism in its independent coordinates (see the module docstring): a ``name``, the
    declared :class:`Capabilities` and ``inverse_dynamics``; the other operations as declared."""

    name: str
    capabilities: Capabilities

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray: ...


class EngineError(ClosedLoopError):
    """An engine that cannot be built or used for a mechanism (bad name, does not apply)."""


class UndeclaredOperation(EngineError):
    """An operation asked of an engine that does not declare it in its :class:`Capabilities`."""


class UserModelError(EngineError):
    """A user model that cannot be loaded, raises, or answers with a wrong shape or a non-finite value."""


def operation(engine: Engine, name: str):
    """The method ``name`` of ``engine`` when its capabilities declare it, else an :class:`UndeclaredOperation`
    (the one rule for every engine: a method an engine has but does not declare is not called either)."""
    if name not in engine.capabilities:
        raise UndeclaredOperation(f"engine {engine.name} does not declare {name} "
                                  f"(it declares {', '.join(engine.capabilities.names())})")
    return getattr(engine, name)


def largest_residual(e: np.ndarray, blocks) -> float:
    """The largest Euclidean length (m or rad) of the residual ``e`` (nc,) over its ``blocks`` (index arrays: the
    linear rows of a closure, its angular rows), 0 without rows."""
    return max((float(np.linalg.norm(e[b])) for b in blocks if len(b)), default=0.0)
