"""What :mod:`.kinematics` and :mod:`.dynamics` read of a MuJoCo mechanism (:class:`~.mechanism.MujocoMechanism`).

Written as a :class:`typing.Protocol` so that those modules need not import the mechanism
module, which imports them (no import circle). Everything is in MuJoCo's coordinates (qpos,
qvel) unless said otherwise; units m or rad, m/s or rad/s, N or N m.
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np

from closed_loop import ClosedLoopMechanism
from closed_loop.mujoco.coordinates import CoordinateMap


class Mechanism(Protocol):
    """The attributes and closure kernels an operation uses (see :class:`~.mechanism.MujocoMechanism`)."""

    mechanism: ClosedLoopMechanism  # the source mechanism (Pinocchio's coordinates, its structure)
    model: mujoco.MjModel
    data: mujoco.MjData
    twin: mujoco.MjModel | None  # the model with doubled placeholder masses (None: no placeholder)
    twin_data: mujoco.MjData | None
    map: CoordinateMap
    nq: int
    nv: int
    na: int
    nc: int
    ni: int
    ni_q: int
    act_dof: np.ndarray
    ind_dof: np.ndarray
    ind_qpos: np.ndarray
    dep_dof: np.ndarray
    euclidean: bool
    rank: int
    redundant: bool
    rcond_min: float
    tolerance: float
    max_iterations: int
    redundant_tolerance: float

    def reference(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def closure_position(self) -> tuple[np.ndarray, np.ndarray]: ...

    def closure_bias(self) -> np.ndarray: ...

    def closure_terms(self, qpos: np.ndarray, qvel: np.ndarray | None = None) -> tuple: ...
