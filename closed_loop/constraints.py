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
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .closures import AnchorConstraint


class ConstraintStack:
    """The anchor constraints ``constraints`` of ``model``, evaluated on the shared ``data``.

    Attributes
    ----------
    models, datas:
        The concrete constraint models and data (references into the generic containers).
    sizes:
        Rows of each constraint; ``nc`` their sum.
    """

    def __init__(self, model: pin.Model, data: pin.Data, constraints: Sequence[AnchorConstraint]):
        self.model, self.data = model, data
        self._generic_models = pin.StdVec_ConstraintModel()
        for cm in constraints:
            self._generic_models.append(pin.ConstraintModel(cm))
        self._generic_datas = pin.StdVec_ConstraintData()
        for gm in self._generic_models:
            self._generic_datas.append(gm.createData())
        self.models = tuple(gm.extract() for gm in self._generic_models)
        self.datas = tuple(gd.extract() for gd in self._generic_datas)
        self._calls = tuple((cm.calc, cd) for cm, cd in zip(self.models, self.datas))
        self._position_views = tuple(cd.constraint_position_error for cd in self.datas)
        self._acceleration_views = tuple(cd.constraint_acceleration_error for cd in self.datas)
        self.sizes = tuple(int(v.shape[0]) for v in self._position_views)
        self.nc = sum(self.sizes)
        self._empty_jacobian = np.zeros((0, model.nv))
        self._zero_a = np.zeros(model.nv)

    def _calc(self) -> None:
        model, data = self.model, self.data
        for calc, cd in self._calls:
            calc(model, data, cd)

    def position(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual e (nc,) and Jacobian J (nc, nv) at configuration ``q`` (fresh arrays)."""
        if not self.nc:
            return np.zeros(0), self._empty_jacobian.copy()
        pin.computeJointJacobians(self.model, self.data, q)
        self._calc()
        e = np.concatenate(self._position_views)
        return e, pin.getConstraintsJacobian(self.model, self.data, self._generic_models, self._generic_datas)

    def bias(self, q: np.ndarray, v: np.ndarray, head: np.ndarray | None = None) -> np.ndarray:
        r""":math:`\dot J v` (nc,) at configuration ``q`` (nq,) and velocity ``v`` (nv,) (a fresh array).

        With ``head`` (k,), the stacked vector :math:`[\text{head}; \dot J v]` (k + nc,),
        e.g. the right-hand side :math:`[\ddot q_a; \dot J v]` of :mod:`.linalg`, in the same single copy.
        """
        parts = self._acceleration_views if head is None else (head, *self._acceleration_views)
        if not self.nc:
            return np.zeros(0) if head is None else np.array(head, dtype=float)
        pin.forwardKinematics(self.model, self.data, q, v, self._zero_a)
        self._calc()
        return np.concatenate(parts)
