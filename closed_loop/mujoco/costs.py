"""Per-call costs of MuJoCo on a mechanism, in microseconds (for benchmarks beside the other engines).

Each figure is the best over ``repeat`` rounds of the mean time of one call (``time.perf_counter``):
MuJoCo's own ``mj_forward`` (with the closures' soft constraints), ``mj_inverse``, one ``mj_step``
(RK4, ``opt.timestep`` = ``step``), one step of :func:`.simulate.rk4_step` (forces at every stage),
and per sample of a batch: :func:`.dynamics.inverse_dynamics_independent` (assembly + KKT) and the
hard-constraint :func:`.dynamics.forward_dynamics_independent` (through ``forward_dynamics``).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from closed_loop.mujoco import kinematics
from closed_loop.mujoco.simulate import rk4_step

if TYPE_CHECKING:
    from closed_loop.mujoco.mechanism import MujocoMechanism


def _best(fn, calls: int, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def costs(mm: MujocoMechanism, qa: np.ndarray, dqa: np.ndarray, ddqa: np.ndarray, tau: np.ndarray,
          step: float = 1e-4, calls: int = 200, repeat: int = 3) -> dict[str, float]:
    """Costs in µs at the actuated motion ``qa, dqa, ddqa`` (N, na) with forces ``tau`` (N, na)."""
    m, d = mm.compiled.model, mm.compiled.data
    qpos, qvel, qacc = kinematics.complete(mm, qa[0], dqa[0], ddqa[0])  # MuJoCo's coordinates
    m.opt.timestep = step
    d.qpos[:], d.qvel[:], d.ctrl[:], d.qacc[:] = qpos, qvel, tau[0], qacc
    out = {"mj_forward_us": _best(lambda: mujoco.mj_forward(m, d), calls, repeat),
           "mj_inverse_us": _best(lambda: mujoco.mj_inverse(m, d), calls, repeat)}

    def step_once():
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_step(m, d)

    out["mj_step_rk4_us"] = _best(step_once, calls, repeat)
    ctrl = np.broadcast_to(tau[0], (4, mm.split.na))
    out["rk4_step_us"] = _best(lambda: rk4_step(mm, qpos, qvel, step, ctrl), max(calls // 4, 1), repeat)
    n = qa.shape[0]
    out["inverse_dynamics_us"] = _best(lambda: mm.inverse_dynamics(qa, dqa, ddqa), 1, repeat) / n
    out["forward_dynamics_us"] = _best(lambda: mm.forward_dynamics(qa, dqa, tau), 1, repeat) / n
    return out
