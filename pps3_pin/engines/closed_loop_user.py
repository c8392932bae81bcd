"""The 3PPS closed form as a user model of the general cross-check: ``closed-loop compare urdf/pps3.urdf``.

::

    closed-loop compare urdf/pps3.urdf --model pps3_pin.engines.closed_loop_user:model

``closed-loop info urdf/pps3.urdf`` lists the independent coordinates ``active_1``, ``active_2``,
``active_3``: the prismatic active joints along +z from the bottom of the stroke, which are the paper's
:math:`q_{a1..3}` (m) exactly (:mod:`pps3_pin.engines.urdf` writes the tree so). The columns are mapped
by name, from the mechanism the factory :func:`model` is given, so another order in ``info`` would still be
read right. Forces in N, accelerations in m/s^2,
the mass matrix :math:`\\tilde M` of Eq. (48) in kg; the dynamics are the kernel's (Eq. 47) for the
parameters the URDF was written from (default: the paper's Table 1).
"""

from __future__ import annotations

import numpy as np

from pps3_pin.closed_form.model import ClosedFormModel
from pps3_pin.mechanism.params import Params

#: the independent coordinates of ``urdf/pps3.urdf`` in the paper's order q_a1, q_a2, q_a3
COORDINATES = ("active_1", "active_2", "active_3")


class ClosedLoopUserModel:
    """:class:`~pps3_pin.closed_form.model.ClosedFormModel` in the columns of ``closed-loop info``'s ``independent`` list."""

    def __init__(self, params: Params | None = None, independent: tuple[str, ...] = COORDINATES):
        missing = sorted(set(COORDINATES) - set(independent))
        if missing or len(independent) != 3:
            raise ValueError(f"the 3PPS has the independent coordinates {', '.join(COORDINATES)}, got {independent}")
        self.model = ClosedFormModel(params)
        self.order = np.array([independent.index(c) for c in COORDINATES])  # paper index -> column

    def _paper(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float)[:, self.order]

    def _columns(self, y: np.ndarray) -> np.ndarray:
        out = np.empty_like(y)
        out[:, self.order] = y
        return out

    def inverse_dynamics(self, q, dq, ddq):
        return self._columns(self.model.inverse_dynamics(self._paper(q), self._paper(dq), self._paper(ddq)))

    def forward_dynamics(self, q, dq, tau):
        return self._columns(self.model.forward_dynamics(self._paper(q), self._paper(dq), self._paper(tau)))

    def mass_matrix(self, q):
        M = self.model.mass_matrix(self._paper(q))
        out = np.empty_like(M)
        out[:, self.order[:, None], self.order[None, :]] = M
        return out


def model(mech) -> ClosedLoopUserModel:
    """The paper's 3PPS (Table 1) for ``urdf/pps3.urdf`` loaded as the mechanism ``mech``: its columns in the
    order of the mechanism's independent coordinates (a factory that takes the mechanism,
    :func:`closed_loop.engines.user.make`)."""
    return ClosedLoopUserModel(independent=tuple(mech.independent_coordinates))
