"""The two dynamic models behind one interface, chosen by name (``--model``).

Both models take batches ``(..., 3)`` in SI units and offer
``inverse_dynamics(qa, dqa, ddqa) -> tau``, ``forward_dynamics(qa, dqa, tau) -> ddqa``,
``platform_pose(qa) -> (R, P)``, ``passive_joints(qa) -> qp`` and
``mass_matrix(qa) -> (..., 3, 3)``:

- ``closed-form``: the paper's model (:mod:`pps3_pin.dynamics`), Eqs. 1-51;
- ``pinocchio``: the constrained rigid-body tree (:mod:`pps3_pin.pinocchio_model`).
"""

from __future__ import annotations

import numpy as np

from . import dynamics, kinematics, passive
from .errors import InputError
from .params import Params

MODEL_NAMES = ("closed-form", "pinocchio")


class ClosedFormModel:
    """The closed-form model of Zhu et al. 2023 for one parameter set."""

    name = "closed-form"

    def __init__(self, params: Params | None = None) -> None:
        self.params = Params.paper() if params is None else params

    def inverse_dynamics(self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray) -> np.ndarray:
        return dynamics.inverse_dynamics(qa, dqa, ddqa, self.params)

    def force_terms(self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray) -> dynamics.ForceTerms:
        return dynamics.force_terms(qa, dqa, ddqa, self.params)

    def forward_dynamics(self, qa: np.ndarray, dqa: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return dynamics.forward_dynamics(qa, dqa, tau, self.params)

    def platform_pose(self, qa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return kinematics.platform_pose(qa, self.params)

    def passive_joints(self, qa: np.ndarray) -> np.ndarray:
        return passive.passive_joints(qa, self.params)

    def mass_matrix(self, qa: np.ndarray) -> np.ndarray:
        return dynamics.reduced_mass_matrix(qa, self.params)


def get_model(name: str, params: Params | None = None):
    """The model called ``name`` (one of :data:`MODEL_NAMES`) for ``params``."""
    if name == "closed-form":
        return ClosedFormModel(params)
    if name == "pinocchio":
        from .pinocchio_model import PinocchioModel  # imports Pinocchio only when asked

        return PinocchioModel(Params.paper() if params is None else params)
    raise InputError(f"unknown model '{name}' (choose from {', '.join(MODEL_NAMES)})")
