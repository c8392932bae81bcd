r"""What :mod:`.kinematics`, :mod:`.dynamics`, :mod:`.simulate` and :mod:`.costs` read of a MuJoCo mechanism
(:class:`~.mechanism.MujocoMechanism`): three small frozen records, the source mechanism and four methods.

* :class:`Compiled`: MuJoCo's model of the mechanism, the data every operation re-uses, the twin model that
  removes the placeholder masses, the map of coordinates to Pinocchio's, the closure sites;
* :class:`Split`: the coordinates in MuJoCo's terms: sizes, and which qpos / dofs are actuated,
  independent and dependent (the mechanism's split, :class:`closed_loop.records.Split`, mapped to MuJoCo's
  joints by :mod:`.coordinates`);
* :class:`Numerics`: the closure rank's consequences (redundant rows, numerically over-constrained ones), the
  assembly's tolerances and limits, MuJoCo's soft-constraint settings (:mod:`.settings`).

The layout follows :mod:`closed_loop.records` (the Pinocchio side): one way to read each thing,
``mm.split.ni``, ``mm.numerics.tolerance``, ``mm.compiled.model`` (no aliases on the mechanism); the records
are frozen (new settings are a new :class:`Numerics`) and compare by identity; their index arrays are
read-only. Everything is in MuJoCo's coordinates (``qpos`` (nq,), ``qvel`` (nv,): a free joint's world
position and quaternion w, x, y, z; a ball's quaternion w, x, y, z) unless said otherwise; units m or rad,
m/s or rad/s, N or N m. Written as a :class:`typing.Protocol` (:class:`Mechanism`) so that the operation
modules need not import the mechanism module, which imports them (no import circle).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from closed_loop import ClosedLoopMechanism
from closed_loop.mujoco.coordinates import CoordinateMap
from closed_loop.mujoco.couplings import CouplingRows
from closed_loop.mujoco.settings import ConstraintSettings


@dataclass(frozen=True, eq=False)
class Compiled:
    """MuJoCo's model of the mechanism (:mod:`.builder`) and what reads it.

    ``spec``: the ``mujoco.MjSpec`` written from the mechanism (``spec.to_xml()`` is its MJCF); ``model``, ``data``:
    the compiled ``MjModel`` and the ``MjData`` every operation re-uses (its state is scratch: each operation sets
    it); ``placeholders``: names of the massless bodies given a placeholder mass; ``twin``, ``twin_data``: the model
    with doubled placeholder masses that removes them exactly from M and the forces (None: no placeholder);
    ``map``: :class:`~.coordinates.CoordinateMap` between Pinocchio's coordinates (``q`` (nq_pin,), ``v``
    (nv_pin,)) and MuJoCo's; ``site_pairs``: the (``a``, ``b``) site names of each site equality, ``sites`` their
    ids, ``welds`` whether each is a weld (6 rows: 3 linear, 3 angular, world axes) or a connect (3 linear rows);
    ``couplings``: the joint and tendon equalities' rows, after the site ones (:class:`.couplings.CouplingRows`).
    """

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    data: mujoco.MjData
    placeholders: tuple[str, ...]
    twin: mujoco.MjModel | None
    twin_data: mujoco.MjData | None
    map: CoordinateMap
    site_pairs: tuple[tuple[str, str], ...]
    sites: tuple[tuple[int, int], ...]
    welds: tuple[bool, ...]
    couplings: CouplingRows


@dataclass(frozen=True, eq=False)
class Split:
    r"""The mechanism's coordinate split in MuJoCo's coordinates (decided by :mod:`closed_loop.structure`, mapped).

    Sizes: ``nq``, ``nv`` MuJoCo's qpos and qvel (``model.nq``, ``model.nv``; Pinocchio's are ``map.nq``,
    ``map.nv``); ``na`` actuated dofs; ``nc`` closure rows (MuJoCo's: world axes, a revolute closure as two
    connects, so not Pinocchio's ``nc``); ``ni`` independent velocities (the same number as Pinocchio's);
    ``ni_q`` independent positions *in Pinocchio's convention* (what the operations take: ``ind_qpos.size``
    when ``euclidean``, else Pinocchio's ``ind_q.size``); ``rank``: the dependent dofs, Pinocchio's closure rank
    plus ``carried``. Indices, read-only, MuJoCo's: ``act_qpos``, ``act_dof`` (na,) of the actuated joints (order
    of ``mechanism.actuated_joints``); ``ind_dof`` (ni,) the independent dofs in the order of Pinocchio's
    ``ind_v`` (actuated first); ``ind_qpos`` the qpos of their joints (a free joint's 3 or 4 slots, a whole ball);
    ``dep_dof`` (rank,) the other dofs. ``carried``: dofs of the massless slides and hinges that carry the
    ``frame_a`` site of masked closures no equality expresses alone (:func:`.builder.carrier`), dependent dofs
    of MuJoCo's model only. ``euclidean``: no free or ball joint among the independent ones, so that their
    positions and velocities are MuJoCo's as they are Pinocchio's.
    """

    nq: int
    nv: int
    na: int
    nc: int
    ni: int
    ni_q: int
    rank: int
    act_qpos: np.ndarray
    act_dof: np.ndarray
    ind_dof: np.ndarray
    ind_qpos: np.ndarray
    dep_dof: np.ndarray
    carried: int
    euclidean: bool


@dataclass(frozen=True, eq=False)
class Numerics:
    r"""The closure rows' redundancy, the assembly's tolerances and limits, and the soft-constraint settings.

    ``redundant``: MuJoCo's ``nc`` closure rows exceed the rank (a planar loop closed by a connect, a revolute
    closure's six rows of rank 5, rows dependent to within the mechanism's ``rank_rtol``): the rows kept are the
    rank's leading SVD combinations (:func:`.dynamics.independent_combinations`); ``over_constrained``: the
    dropped rows are only numerically dependent (a CAD model): the assembly is on :math:`U_r^T e = 0` and the
    motion and the forces use its exact rows (:func:`.kinematics.exact_rows`). ``rcond_min``: reciprocal
    condition number below which the dependent columns of the closure Jacobian are singular (the mechanism's).
    ``tolerance`` (m or rad): assembly stops when the 2-norm of the closure residual is at most this (the one
    stopping rule of :func:`closed_loop.solve.gauss_newton`), or, only when ``redundant``, where its steps stall
    with a residual below ``redundant_tolerance`` (m or rad; the least-squares assembly of numerically
    over-constrained closures); ``max_iterations`` of Gauss-Newton.
    ``settings``: MuJoCo's soft-constraint parameters of every closure and its solver's tolerance and iterations
    (:class:`.settings.ConstraintSettings`; the model's ``eq_solref``, ``eq_solimp``, ``opt`` hold them).
    """

    redundant: bool
    over_constrained: bool
    rcond_min: float
    tolerance: float
    max_iterations: int
    redundant_tolerance: float
    settings: ConstraintSettings


class Mechanism(Protocol):
    """What an operation uses of a MuJoCo mechanism (see :class:`~.mechanism.MujocoMechanism`)."""

    mechanism: ClosedLoopMechanism  # the source mechanism (Pinocchio's coordinates, its structure)
    compiled: Compiled
    split: Split
    numerics: Numerics

    def reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def closure_position(self) -> tuple[np.ndarray, np.ndarray]: ...

    def closure_bias(self) -> np.ndarray: ...

    def closure_terms(self, qpos: np.ndarray, qvel: np.ndarray | None = None) -> tuple: ...
