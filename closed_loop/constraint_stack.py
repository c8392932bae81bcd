r"""The stacked closure constraints of a mechanism, evaluated with as few Python calls as possible.

Every closure of :mod:`.closures` becomes a Pinocchio 4 anchor constraint. Per
configuration the mechanism needs their stacked residual and Jacobian

.. math::  e(q) = \begin{bmatrix} e_1(q) \\ \vdots \\ e_K(q) \end{bmatrix} \in \mathbb{R}^{n_c},
           \qquad J(q) = \partial e / \partial q \in \mathbb{R}^{n_c \times n_v}

(for frame closures the derivative where :math:`e = 0`, see :mod:`.closures`;
``computeJointJacobians``, then each constraint's ``calc``), and, along a
velocity :math:`v`, the acceleration bias :math:`\dot J v` (``forwardKinematics``
with :math:`a = 0`, then ``calc``: the constraint acceleration residual
:math:`J a + \dot J v` at :math:`a = 0`).

These run several times per sample, so the Python overhead matters more than
Pinocchio's arithmetic. :class:`ConstraintStack` therefore

* keeps the constraints in Pinocchio's generic ``StdVec_ConstraintModel`` /
  ``StdVec_ConstraintData`` and works on the concrete objects they hold
  (``extract()``: references, not copies), so that one
  ``getConstraintsJacobian`` call fills the whole :math:`J` after the fast
  concrete ``calc`` calls (the generic wrapper's own ``calc`` is slower);
* reads the residuals through NumPy views of the constraint data
  (``constraint_position_error`` and ``constraint_acceleration_error`` are
  exposed as references to the data's storage, updated in place by ``calc``),
  so that stacking them is one ``np.concatenate``.

The containers are filled once and never appended to afterwards (appending could
move the objects the references point into).

**Couplings** (:mod:`.couplings`, rows in joint space) are no Pinocchio constraint: their rows come
after the anchor constraints' stacked rows, from one vectorized :class:`~.couplings.CouplingSet`, and the
selection puts every row back in the order of the closures.

**Numerically over-constrained closures** (rows dependent at the reference only to within the rank
tolerance, e.g. CAD axes that meet to 1e-7 m; :meth:`project`): a fixed subset of rows, chosen at the
reference, can become ill-conditioned elsewhere, and the answer would depend on which rows were
dropped. Instead the kept rows are, at every configuration, the projection on the dominant
:math:`r`-dimensional left singular subspace of the full Jacobian,

.. math::  J = U \Sigma V^T,\qquad e_k = U_r^T e,\quad J_k = U_r^T J,\quad (\dot J v)_k = U_r^T \dot J v,

which depends on no choice of rows. The basis of that subspace is made continuous by aligning it
with the reference's kept rows :math:`E_k` (orthogonal Procrustes: :math:`U_r \leftarrow U_r A B^T` with
:math:`U_r^T E_k = A S B^T`), so that the sign of :math:`\det[S_i; -J_k]` (the assembly branch) is
continuous too; the multipliers of every row are :math:`U_r \lambda_k`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from closed_loop import projection
from closed_loop.couplings import Coupling, CouplingSet


class ConstraintStack:
    """The anchor constraints and couplings of ``built`` on ``model``, evaluated on the shared ``data``.

    ``built`` holds, per closure, its anchor constraints and the indices of its rows
    among their stacked rows (:meth:`~closed_loop.closures._Closure.build`), or a
    :class:`~closed_loop.couplings.Coupling` (one row). The stack
    exposes the closures' rows (``nc`` of them, all closures in order) and, after
    :meth:`keep`, the subset of independent rows the mechanism works with.

    Attributes
    ----------
    models, datas:
        The concrete constraint models and data (references into the generic containers).
    nc:
        Closure rows (after the masks).
    """

    def __init__(self, model: pin.Model, data: pin.Data, built: Sequence):
        self.model, self.data = model, data
        self._generic_models = pin.StdVec_ConstraintModel()
        select, offset, coupling_at = [], 0, []
        self._frame_rows: list[int] = []  # first stacked row of each frame anchor (6 rows: log6)
        for item in built:
            if isinstance(item, Coupling):  # a joint-space row, evaluated by the CouplingSet (after the anchors)
                coupling_at.append(len(select))
                select.append(-1)
                continue
            cms, rows = item
            size = 0
            for cm in cms:
                self._generic_models.append(pin.ConstraintModel(cm))
                if isinstance(cm, pin.FrameAnchorConstraintModel):
                    self._frame_rows.append(offset + size)
                size += 6 if isinstance(cm, pin.FrameAnchorConstraintModel) else 3
            select += list(offset + np.asarray(rows, dtype=int))
            offset += size
        couplings = [item for item in built if isinstance(item, Coupling)]
        self.couplings = CouplingSet(model, couplings) if couplings else None
        for k, at in enumerate(coupling_at):
            select[at] = offset + k
        self.n_anchor_rows = offset  # stacked rows of the anchor constraints (before their masks)
        self._generic_datas = pin.StdVec_ConstraintData()
        for gm in self._generic_models:
            self._generic_datas.append(gm.createData())
        self.models = tuple(gm.extract() for gm in self._generic_models)
        self.datas = tuple(gd.extract() for gd in self._generic_datas)
        self._calls = tuple((cm.calc, cd) for cm, cd in zip(self.models, self.datas))
        self._position_views = tuple(cd.constraint_position_error for cd in self.datas)
        self._velocity_views = tuple(cd.constraint_velocity_error for cd in self.datas)
        self._acceleration_views = tuple(cd.constraint_acceleration_error for cd in self.datas)
        self._select = np.array(select, dtype=int)
        self.nc = len(select)
        raw = offset + len(couplings)
        identity = self.nc == raw and np.array_equal(self._select, np.arange(raw))
        self._all = None if identity else self._select  # None: every stacked row is a closure row, in order
        self._kept = self._all
        self.position_step = self.position_kept  # the rows of a Gauss-Newton step (see project)
        self.unmasked = self._all is None and self.couplings is None  # only unmasked anchor constraints
        self._empty_jacobian = np.zeros((0, model.nv))
        self._zero_a = np.zeros(model.nv)
        self._reference_rows: np.ndarray | None = None  # E_k (nc, r) when projecting (see project)
        self._basis_cache: tuple[bytes, np.ndarray] | None = None

    def keep(self, rows: np.ndarray) -> None:
        """Work with the closure rows ``rows`` only in :meth:`position_kept` and :meth:`bias` (a fixed subset:
        undoes :meth:`project`)."""
        rows = np.asarray(rows, dtype=int)
        self._reference_rows, self._basis_cache = None, None
        self.__dict__.pop("position_kept", None)
        self.__dict__.pop("position_step", None)
        if rows.size == self.nc and np.array_equal(rows, np.arange(self.nc)):
            self._kept = self._all
        else:
            self._kept = self._select[rows]
        if self._kept is None and self.nc:  # the hot path of a mechanism without dropped rows: no selection
            self.position_kept = self._position_unselected
        self.position_step = self.position_kept

    def project(self, rows: np.ndarray) -> None:
        """Keep, at every configuration, the dominant singular subspace of the closure rows (module docstring),
        of dimension ``rows.size``, aligned with the rows ``rows`` kept at the reference."""
        rows = np.asarray(rows, dtype=int)
        E = np.zeros((self.nc, rows.size))
        E[rows, np.arange(rows.size)] = 1.0
        self._reference_rows = E
        self.position_kept = self._position_projected
        self.position_step = self._position_projected_step

    def _position_projected_step(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(U_r^T e, U_r^T J): the projected residual with the frozen-basis Jacobian, for Gauss-Newton steps (they
        converge to the same U_r^T e = 0, at a rate of the basis's motion, ~1e-5 per step); 2 nv evaluations
        cheaper than :meth:`position_kept`'s exact one."""
        e, J = self._evaluate(q, self._all)
        U = projection.dominant_basis(J, self._reference_rows.shape[1], self._reference_rows)
        return U.T.dot(e), U.T.dot(J)

    @property
    def projected(self) -> bool:
        """Whether the kept rows are the projection of :meth:`project`."""
        return self._reference_rows is not None

    def row_basis(self, q: np.ndarray) -> np.ndarray | None:
        """:math:`U_r` (nc, r) at configuration ``q`` when :attr:`projected`, else None."""
        if self._reference_rows is None:
            return None
        key = q.tobytes()
        if self._basis_cache is None or self._basis_cache[0] != key:
            self._position_projected(q)
        return self._basis_cache[1]

    def _position_projected(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""(U_r^T e, U_r^T J + C): the projected residual and its exact Jacobian (:mod:`.projection`; U_r that of
        the rows' Jacobian :meth:`_basis_rows`, J the exact :math:`\partial e / \partial q`, :meth:`_exact_jacobian`);
        leaves ``data`` at ``q``."""
        e, J = self._basis_rows(q)
        U = projection.dominant_basis(J, self._reference_rows.shape[1], self._reference_rows)
        C = projection.basis_rate(self._basis_rows, self._step, q, U, e, self.model.nv)
        e, J = self._basis_rows(q)  # the data back at q
        self._basis_cache = (q.tobytes(), U)
        return U.T.dot(e), U.T.dot(self._exact_jacobian(e, J)) + C

    def _basis_rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(e, J) of every closure row at ``q``: the residual and Pinocchio's Jacobian, whose dominant subspace is
        the basis U_r of the projection (the set U_r^T e = 0 is the same as with the exact Jacobian's to O(|e|^2),
        ~1e-14 of the rows)."""
        return self._evaluate(q, self._all)

    def _exact_jacobian(self, e: np.ndarray, J: np.ndarray) -> np.ndarray:
        r""":math:`\partial e / \partial q` of every closure row from Pinocchio's Jacobian ``J`` and residual ``e``: a
        frame anchor's rows :math:`e = \log_6({}^aM_b)` have the Jacobian :math:`J_6` that is the derivative where
        :math:`e = 0` only, and :math:`\partial e / \partial q = J_{\log_6}(\exp_6 e)^{-1} J_6` (measured against
        differences of :math:`e` to 8e-14; over-constrained welds keep :math:`|e|` ~ 1e-7, where :math:`J_6` is
        1.5e-7 off)."""
        if not self._frame_rows:
            return J
        if self._all is None:
            full_e, full_J = e, J.copy()
        else:  # masked rows: every row of the anchors, as the data holds them (at the q of e and J)
            full_e, full_J = np.concatenate(self._position_views), self._jacobian()
            if self.couplings is not None:  # the couplings' rows after them (their Jacobian is exact already)
                at = self._select >= self.n_anchor_rows
                k = self._select[at] - self.n_anchor_rows
                full_e = np.concatenate((full_e, np.zeros(self.couplings.n)))
                full_J = np.vstack((full_J, np.zeros((self.couplings.n, full_J.shape[1]))))
                full_e[self.n_anchor_rows + k], full_J[self.n_anchor_rows + k] = e[at], J[at]
        for k in self._frame_rows:
            full_J[k : k + 6] = np.linalg.solve(pin.Jlog6(pin.exp6(full_e[k : k + 6])), full_J[k : k + 6])
        return full_J if self._all is None else full_J[self._all]

    def _step(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        return pin.integrate(self.model, q, dv)

    def _calc(self) -> None:
        model, data = self.model, self.data
        for calc, cd in self._calls:
            calc(model, data, cd)

    def _evaluate(self, q: np.ndarray, select: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        if not self.nc:
            return np.zeros(0), self._empty_jacobian.copy()
        e, J = self._raw_position(q)
        if select is not None:
            return e[select], J[select]
        return e, J

    def _position_unselected(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.couplings is not None:
            return self._raw_position(q)
        pin.computeJointJacobians(self.model, self.data, q)
        for calc, cd in self._calls:
            calc(self.model, self.data, cd)
        e = np.concatenate(self._position_views)
        return e, self._jacobian()

    def _raw_position(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(e, J) of every stacked row: the anchor constraints' (before their masks), then the couplings'."""
        if self.couplings is None:  # the usual case, without building lists
            pin.computeJointJacobians(self.model, self.data, q)
            self._calc()
            return np.concatenate(self._position_views), self._jacobian()
        parts = []
        if self._calls:
            pin.computeJointJacobians(self.model, self.data, q)
            self._calc()
            parts.append((np.concatenate(self._position_views), self._jacobian()))
        if self.couplings is not None:
            parts.append(self.couplings.position(q))
        if len(parts) == 1:
            return parts[0]
        return np.concatenate([p[0] for p in parts]), np.vstack([p[1] for p in parts])

    def _raw_bias(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        """The acceleration residuals at a = 0 of every stacked row, as parts to concatenate."""
        parts: tuple[np.ndarray, ...] = ()
        if self._calls:
            pin.forwardKinematics(self.model, self.data, q, v, self._zero_a)
            self._calc()
            parts = self._acceleration_views
        if self.couplings is not None:
            parts = (*parts, self.couplings.bias(q, v))
        return parts

    def _jacobian(self) -> np.ndarray:
        """The closure Jacobian (nc, nv) (eigenpy returns a vector for a single row or a single velocity)."""
        J = pin.getConstraintsJacobian(self.model, self.data, self._generic_models, self._generic_datas)
        return np.reshape(J, (-1, self.model.nv))

    def position(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual e (nc,) and Jacobian J (nc, nv) of every closure row at configuration ``q`` (fresh arrays)."""
        return self._evaluate(q, self._all)

    def position_kept(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`position` restricted to the kept rows (see :meth:`keep`)."""
        return self._evaluate(q, self._kept)

    def bias(self, q: np.ndarray, v: np.ndarray, head: np.ndarray | None = None) -> np.ndarray:
        r""":math:`\dot J v` (kept rows) at configuration ``q`` (nq,) and velocity ``v`` (nv,) (a fresh array).

        With ``head`` (k,), the stacked vector :math:`[\text{head}; \dot J v]`, e.g. the
        right-hand side :math:`[\ddot q_i; \dot J v]` of :mod:`.linalg`.
        """
        if not self.nc:
            return np.zeros(0) if head is None else np.array(head, dtype=float)
        U = self.row_basis(q)  # before the kinematics of (q, v): it evaluates the positions at q
        if U is not None:  # d2/ds2 U_r^T e along v, the basis's motion included (:mod:`.projection`)
            b = projection.curvature(projection.projected(self._basis_rows, U), self._step, q, v)
            return b if head is None else np.concatenate((head, b))
        parts = self._raw_bias(q, v)
        if self._kept is None:
            return np.concatenate(parts if head is None else (head, *parts))
        b = np.concatenate(parts)[self._kept]
        return b if head is None else np.concatenate((head, b))

    def bias_step(self, q: np.ndarray, v: np.ndarray, head: np.ndarray | None = None) -> np.ndarray:
        """:meth:`bias`, or, for projected rows, the frozen-basis :math:`U_r^T \\dot J v` (a prediction's: cheaper
        than the exact term by the basis's motion, ~1e-5 of it)."""
        if self._reference_rows is None or not self.nc:
            return self.bias(q, v, head)
        J = self._evaluate(q, self._all)[1]
        U = projection.dominant_basis(J, self._reference_rows.shape[1], self._reference_rows)
        full = np.concatenate(self._raw_bias(q, v))  # every stacked row, the couplings' included
        b = U.T.dot(full if self._all is None else full[self._all])
        return b if head is None else np.concatenate((head, b))

    def residuals(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """(3, nc): position, velocity and acceleration residuals of every closure row at (q, v, a)."""
        out = np.zeros((3, self.nc))
        if not self.nc:
            return out
        levels = []
        if self._calls:
            pin.forwardKinematics(self.model, self.data, q, v, a)
            pin.computeJointJacobians(self.model, self.data, q)
            self._calc()
            levels.append(np.array([np.concatenate(views) for views in
                                    (self._position_views, self._velocity_views, self._acceleration_views)]))
        if self.couplings is not None:
            levels.append(self.couplings.residuals(q, v, a))
        x = np.concatenate(levels, axis=1)
        out[:] = x if self._all is None else x[:, self._all]
        return out
