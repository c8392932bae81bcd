r"""Forward simulation in MuJoCo under tabulated actuator forces, and the constraint-hardness study.

**Integrator**: MuJoCo's classical RK4 (the scheme of ``mj_RungeKutta`` with
``opt.integrator = RK4``: stage velocities combined and integrated on the
configuration manifold with ``mj_integratePos``), written out here so that the
actuator forces (``ctrl`` of the motors) are set at every stage time
:math:`t, t + h/2, t + h/2, t + h`: ``mj_step`` holds ``ctrl`` over the whole step.
With constant forces one step equals ``mj_step`` exactly on hinge and slide joints and
to O(h^3) with free or ball joints (tested). The forces are the
tabulated samples read piecewise-linearly in time (:class:`closed_loop.simulate.PiecewiseLinear`).

**Constraints** are MuJoCo's soft equalities (:mod:`.settings`): each stage's
acceleration is MuJoCo's ``mj_forward``, whose constraint solver pulls the closure
residual :math:`r` back as a damped spring of time constant ``tc``. Its solution
leaves out :math:`\dot J v` and admits an impedance-weighted violation, so an
open-loop replay of forces computed for a motion drifts from it. In scratch work
the drift scaled as :math:`C\,(1 - d_{max})\,(t_c \zeta)^2`, the time step mattering
little; :func:`hardness_study` measures it for a list of settings. ``opt.timestep`` is set
to the step: MuJoCo raises ``tc`` to twice ``opt.timestep`` (its ``refsafe`` rule), which
at the default 2 ms would silently soften a hardened setting a hundredfold.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from closed_loop.mujoco.errors import MujocoError
from closed_loop.simulate import PiecewiseLinear, time_grid
from closed_loop.mujoco.settings import ConstraintSettings

if TYPE_CHECKING:
    from closed_loop.mujoco.mechanism import MujocoMechanism

_A = (0.5, 0.5, 1.0)  # RK4 stage offsets (Butcher c_2..c_4, one nonzero a per row)
_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


@dataclass(frozen=True)
class Replay:
    """A simulated motion on MuJoCo: one row per time step (SI units)."""

    t: np.ndarray  #: s, (n,)
    qpos: np.ndarray  #: (n, nq)
    qvel: np.ndarray  #: (n, nv)
    qacc: np.ndarray  #: MuJoCo's (soft-constraint) acceleration at each state, (n, nv)
    closure_residual: np.ndarray  #: max |e(q)| over the closures, m (or rad), (n,)
    closure_velocity: np.ndarray  #: max |J(q) v| over the closures, m/s (or rad/s), (n,)


def _stage(mm: MujocoMechanism, qpos, qvel, ctrl) -> np.ndarray:
    d = mm.compiled.data
    d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
    mujoco.mj_forward(mm.compiled.model, d)
    return d.qacc.copy()


def rk4_step(mm: MujocoMechanism, qpos: np.ndarray, qvel: np.ndarray, h: float, ctrl: np.ndarray):
    """(qpos, qvel, qacc at the start) after one RK4 step of ``h`` s with actuator forces ``ctrl`` (4, na)
    at the four stages."""
    m = mm.compiled.model
    vs, accs = [qvel], [_stage(mm, qpos, qvel, ctrl[0])]
    for i, c in enumerate(_A):
        q = qpos.copy()
        mujoco.mj_integratePos(m, q, vs[-1], c * h)
        v = qvel + c * h * accs[-1]
        vs.append(v)
        accs.append(_stage(mm, q, v, ctrl[i + 1]))
    q = qpos.copy()
    mujoco.mj_integratePos(m, q, sum(b * v for b, v in zip(_B, vs)), h)
    return q, qvel + h * sum(b * a for b, a in zip(_B, accs)), accs[0]


def replay(mm: MujocoMechanism, t: np.ndarray, tau: np.ndarray, qpos0: np.ndarray, qvel0: np.ndarray,
           step: float, settings: ConstraintSettings | None = None, grid: np.ndarray | None = None) -> Replay:
    """Integrate from (``qpos0``, ``qvel0``) at ``t[0]`` to ``t[-1]`` (s) with RK4 steps of ``step`` s under
    the actuator forces ``tau`` (n, na) (N or N m) tabulated at times ``t`` (n,); ``settings`` default to
    the mechanism's current ones. ``grid``: the step times (s, from ``t[0]`` to ``t[-1]``; default
    :func:`closed_loop.simulate.time_grid` of ``step``, ``opt.timestep`` being ``step`` either way)."""
    if mm.split.carried:
        raise MujocoError("masked closures with free linear axes are written through massless carrier joints, exact "
                          "for the hard-constraint dynamics but not for MuJoCo's soft constraints (their impedance "
                          "scales with the inverse mass): simulate this mechanism with the pinocchio model")
    t = np.asarray(t, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if t.ndim != 1 or t.size < 2 or tau.shape != (t.size, mm.split.na) or not np.all(np.diff(t) > 0.0):
        raise MujocoError(f"need increasing times (n,) and forces (n, {mm.split.na}), got {t.shape}, {tau.shape}")
    if not (np.isfinite(tau).all() and np.isfinite(qpos0).all() and np.isfinite(qvel0).all()):
        raise MujocoError("forces and start state must be finite")
    if settings is not None:
        mm.set_settings(settings)
    if grid is None:
        grid = time_grid(float(t[0]), float(t[-1]), step, error=MujocoError)
    mm.compiled.model.opt.timestep = step  # MuJoCo raises solref's tc to 2 opt.timestep (refsafe): use the real step
    h = np.diff(grid)
    stages = np.stack([grid[:-1], grid[:-1] + h / 2, grid[:-1] + h / 2, grid[1:]], axis=-1)
    ctrl = PiecewiseLinear(t, tau)(stages.ravel()).reshape(stages.shape + (mm.split.na,))
    qpos, qvel, qacc = np.empty((grid.size, mm.split.nq)), np.empty((grid.size, mm.split.nv)), np.empty((grid.size, mm.split.nv))
    qpos[0], qvel[0] = qpos0, qvel0
    mm.compiled.data.qacc_warmstart[:] = 0.0
    for k in range(h.size):
        qpos[k + 1], qvel[k + 1], qacc[k] = rk4_step(mm, qpos[k], qvel[k], h[k], ctrl[k])
        if not np.isfinite(qvel[k + 1]).all():
            raise MujocoError(f"the MuJoCo simulation diverged at t = {grid[k]:.6g} s")
    qacc[-1] = _stage(mm, qpos[-1], qvel[-1], ctrl[-1, -1])
    residual, velocity = np.zeros(grid.size), np.zeros(grid.size)
    for k, (q, v) in enumerate(zip(qpos, qvel)):
        e, J, _ = mm.closure_terms(q)
        if e.size:
            residual[k], velocity[k] = np.abs(e).max(), np.abs(J @ v).max()
    return Replay(grid, qpos, qvel, qacc, residual, velocity)


def hardness_study(mm: MujocoMechanism, t: np.ndarray, tau: np.ndarray, qpos0: np.ndarray, qvel0: np.ndarray,
                   reference: np.ndarray, step: float,
                   settings: Sequence[ConstraintSettings]) -> list[dict[str, float]]:
    """Replay once per ``settings`` entry; per entry the settings' numbers and the largest and mean
    absolute errors of the actuated coordinates against ``reference`` (n, na) at the times ``t``
    (the replay sampled there by ``numpy.interp``). The mechanism's settings are restored after."""
    reference = np.asarray(reference, dtype=float)
    before, rows = mm.numerics.settings, []
    try:
        for s in settings:
            run = replay(mm, t, tau, qpos0, qvel0, step, s)
            qa = run.qpos[:, mm.split.act_qpos]
            err = np.abs(np.stack([np.interp(t, run.t, qa[:, i]) for i in range(mm.split.na)], axis=-1) - reference)
            rows.append({"timeconst_s": s.timeconst, "dampratio": s.dampratio, "dmin": s.dmin, "dmax": s.dmax,
                         "width_m": s.width, "max_error": float(err.max()), "mean_error": float(err.mean()),
                         "max_closure_residual": float(run.closure_residual.max())})
    finally:
        mm.set_settings(before)
    return rows
