r"""The mechanism's energy in both models (Eqs. 22, 25, 26).

Kinetic :math:`T=\tfrac12\dot q^\top M\dot q` (Eq. 22), gravity
:math:`U_g=-\sum_i m_i g^\top r_i` relative to the home pose, springs
:math:`U_s=\tfrac12\sum k_i q_{pi}^2` (Eqs. 25-26). With :math:`\tau_a=0` their
sum is conserved, which checks the simulators of :mod:`pps3_pin.simulation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import dynamics
from .params import Params


@dataclass(frozen=True)
class Energy:
    """Energy parts (J), each shaped like the samples' leading shape."""

    kinetic: np.ndarray
    gravity: np.ndarray
    spring: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.kinetic + self.gravity + self.spring


def closed_form_energy(qa: np.ndarray, dqa: np.ndarray, params: Params | None = None) -> Energy:
    """:math:`T`, :math:`U_g`, :math:`U_s` from the quasi-coordinate model (Eqs. 22, 25, 26)."""
    p = Params.paper() if params is None else params
    qm = dynamics.quasi_model(p)
    q = dynamics.quasi_coordinates(qa, p)
    dq = np.einsum("...ij,...j->...i", dynamics.quasi_jacobian(qa, p), np.asarray(dqa, dtype=float))
    spring = 0.5 * np.sum(p.stiffness * q[..., 3:] ** 2, axis=-1)
    return Energy(qm.kinetic_energy(q, dq), qm.potential_energy(q) - spring, spring)


def pinocchio_energy(model, qa: np.ndarray, dqa: np.ndarray) -> Energy:
    """The same energies from the assembled Pinocchio tree of ``model`` (a :class:`PinocchioModel`):
    ``pin.computeKineticEnergy``, ``pin.computePotentialEnergy`` (less its value at the home
    configuration) and the springs of the mechanism."""
    import pinocchio as pin

    mech = model.mechanism
    qa = np.asarray(qa, dtype=float)
    q, v, _ = mech.complete(qa, dqa, np.zeros_like(qa))
    flat_q, flat_v = q.reshape(-1, mech.nq), v.reshape(-1, mech.nv)
    home = pin.computePotentialEnergy(mech.model, mech.data, mech.assemble(np.zeros(mech.na)))
    sp = mech.springs
    out = np.empty((3, flat_q.shape[0]))
    for k, (qk, vk) in enumerate(zip(flat_q, flat_v)):
        out[0, k] = pin.computeKineticEnergy(mech.model, mech.data, qk, vk)
        out[1, k] = pin.computePotentialEnergy(mech.model, mech.data, qk) - home
        out[2, k] = 0.5 * np.sum(sp.stiffness * (qk[sp.idx_q] - sp.rest) ** 2)
    lead = qa.shape[:-1]
    return Energy(*(x.reshape(lead) for x in out))
