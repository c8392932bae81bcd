r"""What the operation modules (:mod:`.assembly`, :mod:`.tangent`, :mod:`.dynamics`, :mod:`.residuals`) read
of a mechanism: three small frozen records and five methods.

* :class:`Physics`: the cut-open tree, its closure kernel and its forces (the equations of motion
  of :mod:`.mechanism`);
* :class:`Split`: what the mechanism decided once at its reference configuration (:mod:`.reference`,
  :mod:`.structure`): the sizes, which velocities are actuated, independent and dependent, which
  closure rows are kept, the layout of the closure system :math:`K = [S_i; -J_k]` (:mod:`.linalg`);
* :class:`Numerics`: the tolerances and limits of the assembly and of the rank decision;

and, on the mechanism itself, the assembled reference (:attr:`Mechanism.q_reference`, its
tangent, its origin for the assembly) and the map between configurations and independent coordinates.

Written as a :class:`typing.Protocol` so that those modules need not import the mechanism
module, which imports them (no import circle). The records are frozen (a new damping vector is a
new :class:`Physics`) and compare by identity. Units: m or rad, m/s or rad/s, N or N m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from closed_loop.constraint_stack import ConstraintStack
from closed_loop.linalg import ClosureLayout
from closed_loop.springs import SpringSet


@dataclass(frozen=True, eq=False)
class Physics:
    r"""The cut-open tree and its forces: :math:`M(q)\,a + h(q, v) = S_a^T \tau_a + \tau_s(q) + \tau_d(v) + J_k^T \lambda`.

    ``model``, ``data``: the Pinocchio tree (gravity inside :math:`h`) and the data every operation re-uses;
    ``stack``: the closures' residual, Jacobian and bias kernels (:mod:`.constraint_stack`); ``springs``:
    :math:`\tau_s = -k(q - q_0)`; ``damping`` (nv,), N s/m or N m s/rad per velocity, read-only:
    :math:`\tau_d = -d\,v`; ``damped``: whether any of it is non-zero.
    """

    model: pin.Model
    data: pin.Data
    stack: ConstraintStack
    springs: SpringSet
    damping: np.ndarray
    damped: bool


@dataclass(frozen=True, eq=False)
class Split:
    r"""The coordinates and closure rows as decided once at the reference configuration.

    Sizes: ``nq``, ``nv`` of the tree, ``na`` actuated velocities, ``nc`` closure rows, ``rank`` :math:`r`
    of them kept (= the dependent velocities), ``ni = nv - r`` independent velocities.
    Indices: ``act_v`` (na,) actuated velocities; ``ind_v`` (ni,) independent ones (actuated first);
    ``ind_q`` their positions in ``q`` (an unbounded revolute's cos slot, a whole free joint);
    ``dep_v`` (r,) dependent velocities; ``kept_rows`` (r,) closure rows kept.
    ``layout``: the fixed part of :math:`K = [S_i; -J_k]`; ``euclidean_independent``: positions and
    velocities of the independent coordinates alike (no quaternion, no unbounded revolute), so that
    ``q[ind_q] = qi``; ``rigid_constraints``: Pinocchio's ``(RigidConstraintModel, RigidConstraintData)``
    vectors for ``constraintDynamics`` when every closure row is kept unmasked, else None.
    """

    nq: int
    nv: int
    na: int
    nc: int
    ni: int
    rank: int
    act_v: np.ndarray
    ind_v: np.ndarray
    ind_q: np.ndarray
    dep_v: np.ndarray
    kept_rows: np.ndarray
    layout: ClosureLayout
    euclidean_independent: bool
    rigid_constraints: tuple | None


@dataclass(frozen=True, eq=False)
class Numerics:
    """Tolerances and limits (see :class:`~closed_loop.mechanism.ClosedLoopMechanism`'s parameters).

    ``tolerance``: bound on the 2-norm of the scaled closure residual (m or rad); ``all_row_scale``
    (nc,) / ``row_scale`` (rank,): per closure row / per kept row, its closure's tolerance over
    ``tolerance`` (None when all are 1); ``max_iterations`` of Gauss-Newton; ``rcond_min``: reciprocal
    condition number below which :math:`K` is singular; ``rank_rtol``: relative singular-value tolerance
    of the closure rank; ``redundant_tolerance``: largest residual (m or rad) the dropped rows may keep;
    ``proximal``: ``pin.ProximalSettings`` of ``constraintDynamics``.
    """

    tolerance: float
    max_iterations: int
    rcond_min: float
    rank_rtol: float
    redundant_tolerance: float
    all_row_scale: np.ndarray | None
    row_scale: np.ndarray | None
    proximal: pin.ProximalSettings


class Mechanism(Protocol):
    """What an operation uses of a mechanism (see :class:`~closed_loop.mechanism.ClosedLoopMechanism`)."""

    physics: Physics
    split: Split
    numerics: Numerics

    @property
    def q_reference(self) -> np.ndarray: ...

    def independent_positions(self, q: np.ndarray) -> np.ndarray: ...

    def set_independent(self, q: np.ndarray, qi: np.ndarray) -> None: ...

    def reference_tangent(self) -> tuple[np.ndarray, np.ndarray, int]: ...

    def reference(self): ...  # the assembled reference as an origin (:class:`~closed_loop.assembly.Origin`)
