"""The engines of the 3PPS by name (``--model``): one table of :class:`closed_loop.EngineRegistry`, imported only
when asked, so that an engine is added with one line and one class:

- ``closed-form``: the paper's model over the fused kernel (:class:`pps3_pin.closed_form.model.ClosedFormModel`);
- ``pinocchio``: the constrained rigid-body tree (:class:`pps3_pin.engines.pinocchio.PinocchioModel`);
- ``mujoco``: the same tree in MuJoCo (:class:`pps3_pin.engines.mujoco.MujocoModel`).

Each is an engine of :mod:`closed_loop`'s one protocol (:class:`closed_loop.Engine`; batches ``(..., 3)``,
SI units: the independent coordinates of the 3PPS are its active joints :math:`q_{a1..3}`), made from a
parameter set (``factory(params)``). Every one declares, by name in its :class:`closed_loop.Capabilities`,
the operations of the 3PPS (:data:`OPERATIONS`: forward dynamics, the mass matrix, the platform pose,
the passive joints, the energies) and what more it offers the simulator (:mod:`pps3_pin.engines.simulation`
and the command line read that record rather than probe the object):

============  ===========================  =======  ==================  ===========
engine        stage dynamics               outputs  native simulation   native only
============  ===========================  =======  ==================  ===========
closed-form   scalar (compiled)            no       compiled RK4 loop   no
pinocchio     assembly from the last call  yes      no                  no
mujoco        no                           no       soft-constraint     yes
============  ===========================  =======  ==================  ===========

The simulator's operations: ``stage_dynamics()`` returning ``(qa (3,), dqa (3,), tau (3,)) -> ddqa (3,)`` for
an integrator stepping one state at a time (it may warm-start from its previous call);
``scalar_stage_dynamics()``, the same in plain floats ``(q1..q3 m, v1..v3 m/s, t1..t3 N) -> (a1, a2, a3)
m/s^2``; ``outputs(qa, dqa) -> (R, P, qp, closure position residual m, velocity residual m/s)`` from one
assembly per state (a model that closes its loops numerically); ``native_simulation(qa0, dqa0, forces, t0,
t1, step)``, its own integrator (a :class:`~pps3_pin.engines.simulation.SimulationResult`, or None where it
cannot take the call); ``native_pieces(qa0, dqa0, forces, t0, t1, step, chunk)``, the same integrator as
consecutive results of at most ``chunk`` steps with the states of one run (memory bounded; None where it
cannot take the call); and ``native_only`` (a flag of the record): simulated by that integrator only, never
by the generic RK4 loop (which would be another simulator).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from closed_loop import EngineEntry, EngineRegistry
from pps3_pin.errors import InputError
from pps3_pin.mechanism.params import Params, resolve

#: what every engine of the 3PPS offers beyond inverse dynamics (inputs (..., 3): qa m, dqa m/s, tau N):
#: ``forward_dynamics`` (..., 3) m/s^2, ``mass_matrix`` (..., 3, 3) kg, ``platform_pose`` (B_R_M (..., 3, 3),
#: B_P_M (..., 3) m), ``passive_joints`` (..., 3) m, ``energies(qa, dqa)`` (:class:`Energy`, J)
OPERATIONS = ("forward_dynamics", "mass_matrix", "platform_pose", "passive_joints", "energies")

#: the engines of the 3PPS (lazy: a module is imported by :func:`get_model` only)
MODELS = EngineRegistry({
    "closed-form": EngineEntry("pps3_pin.closed_form.model:ClosedFormModel", summary="the paper's closed form"),
    "pinocchio": EngineEntry("pps3_pin.engines.pinocchio:PinocchioModel", summary="the tree on Pinocchio"),
    "mujoco": EngineEntry("pps3_pin.engines.mujoco:MujocoModel", summary="the tree in MuJoCo"),
})
MODEL_NAMES = tuple(MODELS)


@dataclass(frozen=True)
class Energy:
    """Energy parts (J), each shaped like the samples' leading shape (Eqs. 22, 25, 26)."""

    kinetic: np.ndarray  #: T = q'^T M q' / 2
    gravity: np.ndarray  #: U_g = -sum m_i g^T r_i, relative to the home pose
    spring: np.ndarray  #: U_s = sum k_i q_pi^2 / 2

    @property
    def total(self) -> np.ndarray:
        return self.kinetic + self.gravity + self.spring


def model_class(name: str) -> type:
    """The class registered as ``name`` in :data:`MODELS` (imported now)."""
    if name not in MODELS:
        raise InputError(f"unknown model '{name}' (choose from {', '.join(MODELS)})")
    return MODELS.factory(name)


def get_model(name: str, params: Params | None = None):
    """The engine called ``name`` (one of :data:`MODELS`) for ``params`` (default: the paper's)."""
    return model_class(name)(resolve(params))
