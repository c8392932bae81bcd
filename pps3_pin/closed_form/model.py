"""The closed-form model of Zhu et al. 2023, an engine of :mod:`closed_loop`'s protocol (:mod:`pps3_pin.engines.registry`).

Dynamics from the fused kernel (:mod:`pps3_pin.closed_form.kernel`, Eq. 47, on the back end of
:mod:`pps3_pin.closed_form.backends`), pose and passive joints from
Eqs. (5)-(17) (:mod:`pps3_pin.mechanism.kinematics`, :mod:`pps3_pin.mechanism.passive`), energies from Eqs. (22), (25),
(26) (:mod:`pps3_pin.closed_form.energy`).
"""

from __future__ import annotations

import numpy as np

from pps3_pin.codegen import compiled
from pps3_pin.closed_form import backends, energy, kernel
from pps3_pin.mechanism import kinematics, passive
from closed_loop import Capabilities
from pps3_pin.engines.registry import OPERATIONS, Energy
from pps3_pin.mechanism.params import Params, resolve
from pps3_pin.engines.simulation import Simulator


class ClosedFormModel:
    """The closed-form model for one parameter set (SI units, batches (..., 3))."""

    name = "closed-form"
    capabilities = Capabilities(*OPERATIONS, "scalar_stage_dynamics", "native_simulation", "native_pieces")

    def __init__(self, params: Params | None = None) -> None:
        self.params = resolve(params)

    def inverse_dynamics(self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray) -> np.ndarray:
        return backends.inverse_dynamics(qa, dqa, ddqa, self.params)

    def force_terms(self, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray) -> kernel.ForceTerms:
        return backends.force_terms(qa, dqa, ddqa, self.params)

    def forward_dynamics(self, qa: np.ndarray, dqa: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return backends.forward_dynamics(qa, dqa, tau, self.params)

    def mass_matrix(self, qa: np.ndarray) -> np.ndarray:
        return backends.mass_matrix(qa, self.params)

    def platform_pose(self, qa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return kinematics.platform_pose(qa, self.params)

    def passive_joints(self, qa: np.ndarray) -> np.ndarray:
        return passive.passive_joints(qa, self.params)

    def energies(self, qa: np.ndarray, dqa: np.ndarray) -> Energy:
        return energy.closed_form_energy(qa, dqa, self.params)

    def scalar_stage_dynamics(self):
        """Plain-float forward dynamics ``(q1, q2, q3, v1, v2, v3, t1, t2, t3) -> (a1, a2, a3)`` for an
        integrator: compiled when the C extension is in use (:func:`pps3_pin.codegen.compiled.scalar_forward_dynamics`),
        else :func:`pps3_pin.closed_form.kernel.scalar_forward_dynamics`."""
        return compiled.scalar_forward_dynamics(self.params)

    def native_simulation(self, qa0, dqa0, forces, t0: float, t1: float, step: float):
        """The model's own integrator for :func:`pps3_pin.engines.simulation.simulate`: the whole RK4 run compiled (:func:`pps3_pin.codegen.compiled.try_simulate`), or None where it cannot run."""
        return compiled.try_simulate(qa0, dqa0, forces, t0, t1, step, self.params, Simulator(self).result)

    def native_pieces(self, qa0, dqa0, forces, t0: float, t1: float, step: float, chunk: int = 2000):
        """:meth:`native_simulation` in pieces of at most ``chunk`` steps, the states bitwise those of one run
        (:func:`pps3_pin.codegen.compiled.simulate_pieces`), or None where it cannot run."""
        return compiled.simulate_pieces(qa0, dqa0, forces, t0, t1, step, self.params, Simulator(self).result, chunk)
