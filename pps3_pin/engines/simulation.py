r"""Forward simulation of the 3PPS with any of its engines (fixed-step RK4).

**Integrator** (generic, nothing of the 3PPS): the classical fixed-step
Runge-Kutta method of order 4 for :math:`\dot x = f(t, x)`,

.. math::
    k_1 = f(t, x),\ k_2 = f(t+\tfrac h2, x+\tfrac h2k_1),\ k_3 = f(t+\tfrac h2, x+\tfrac h2k_2),\
    k_4 = f(t+h, x+hk_3),\quad x(t+h) \approx x + \tfrac h6(k_1+2k_2+2k_3+k_4),

global error :math:`O(h^4)` for a smooth :math:`f`. Forces are given as samples
read as a piecewise-linear function of time (:class:`PiecewiseLinear`), which
makes :math:`f` only piecewise smooth: with samples every :math:`\Delta` the
result converges, as :math:`h\to0`, to the motion under the *interpolated*
forces, which differs from the motion under the underlying smooth forces by
:math:`O(\Delta^2)` whatever :math:`h`. Order 4 is seen when every stage time
:math:`t, t+h/2, t+h` is a sample (forces tabulated every :math:`h/2`, or :math:`h=2\Delta`).

**Models.** One :class:`Simulator` integrates the state :math:`x = (q_a, \dot q_a)`
(m, m/s) of any engine of the 3PPS (:mod:`pps3_pin.engines.registry`), with :math:`\ddot q_a` from its
``forward_dynamics`` (or, when its :class:`closed_loop.Capabilities` declare them, its
``scalar_stage_dynamics()`` / ``stage_dynamics()``, one state at a time; its ``native_simulation``, its own
integrator, first):

- ``closed-form``: Eq. (47) solved, :math:`\tilde M\ddot q_a = \tau_a - \tilde C\dot q_a - \tilde N`
  (the kernel's plain-float path);
- ``pinocchio``: at every stage the tree is *re-assembled* (:math:`e(q)=0` by
  Gauss-Newton, warm-started from the previous stage), :math:`v = G\dot q_a`, then
  ``pin.constraintDynamics`` (:meth:`pps3_pin.engines.pinocchio.PinocchioModel.stage_dynamics`).
  Re-assembly removes closure drift: the residuals of every output sample are reported
  (:attr:`SimulationResult.closure_position`) for a model that declares ``outputs``;
- ``mujoco``: its own soft-constraint replay only (``native_only``, :func:`pps3_pin.engines.mujoco.simulate_mujoco`).

The energy whose conservation checks the closed-form and Pinocchio simulators is in :mod:`pps3_pin.closed_form.energy`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from closed_loop import PiecewiseLinear as GenericPiecewiseLinear
from closed_loop import rk4_step
from closed_loop import step_count as generic_step_count
from closed_loop import time_grid as generic_time_grid
from pps3_pin.mechanism import workspace
from pps3_pin.errors import InputError, WorkspaceError
from closed_loop import Engine, operation
from pps3_pin.mechanism.params import Params

Forces = Callable[[float], np.ndarray]


# ------------------------------------------------------------------ generic integrator
# one implementation for every simulator of the project (closed_loop.simulate, which imports no Pinocchio
# at module level); here its errors are pps3's InputError


class PiecewiseLinear(GenericPiecewiseLinear):
    """Samples ``values`` (n, m) at increasing times ``t`` (n,) read as a piecewise-linear function;
    :class:`closed_loop.simulate.PiecewiseLinear` raising :class:`~pps3_pin.errors.InputError`."""

    error = InputError


def step_count(t0: float, t1: float, step: float) -> int:
    """The number of steps of :func:`time_grid` (checked: a positive step, t1 after t0)."""
    return generic_step_count(t0, t1, step, error=InputError)


def time_grid(t0: float, t1: float, step: float) -> np.ndarray:
    """``t0, t0+h, ...`` up to ``t1`` (included); the last step is shorter if ``h`` does not divide the span."""
    return generic_time_grid(t0, t1, step, error=InputError)


def rk4_step_floats(f, t: float, x: np.ndarray, h: float, forces: Forces) -> np.ndarray:
    r""":func:`rk4_step` for :math:`\dot q = v`, :math:`\dot v = f(q_1..q_3, v_1..v_3, \tau_1..\tau_3)`
    in plain floats (the same arithmetic, no array overhead per stage)."""
    q1, q2, q3, v1, v2, v3 = x.tolist()
    t, h = float(t), float(h)  # numpy scalars would slow every float operation below
    hh = 0.5 * h
    tau = forces(t).tolist()
    a1 = f(q1, q2, q3, v1, v2, v3, *tau)
    tau = forces(t + hh).tolist()
    w2 = (v1 + hh * a1[0], v2 + hh * a1[1], v3 + hh * a1[2])
    a2 = f(q1 + hh * v1, q2 + hh * v2, q3 + hh * v3, *w2, *tau)
    w3 = (v1 + hh * a2[0], v2 + hh * a2[1], v3 + hh * a2[2])
    a3 = f(q1 + hh * w2[0], q2 + hh * w2[1], q3 + hh * w2[2], *w3, *tau)
    tau = forces(t + h).tolist()
    w4 = (v1 + h * a3[0], v2 + h * a3[1], v3 + h * a3[2])
    a4 = f(q1 + h * w3[0], q2 + h * w3[1], q3 + h * w3[2], *w4, *tau)
    h6 = h / 6.0
    return np.array(
        [q1 + h6 * (v1 + 2.0 * (w2[0] + w3[0]) + w4[0]), q2 + h6 * (v2 + 2.0 * (w2[1] + w3[1]) + w4[1]),
         q3 + h6 * (v3 + 2.0 * (w2[2] + w3[2]) + w4[2]),
         v1 + h6 * (a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0]), v2 + h6 * (a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1]),
         v3 + h6 * (a1[2] + 2.0 * (a2[2] + a3[2]) + a4[2])]
    )


# ------------------------------------------------------------------ the simulator
@dataclass(frozen=True)
class SimulationResult:
    """A simulated motion, one row per step (SI units)."""

    model: str
    t: np.ndarray  #: s, (n,)
    qa: np.ndarray  #: m, (n, 3)
    dqa: np.ndarray  #: m/s, (n, 3)
    qp: np.ndarray  #: passive joints, m, (n, 3)
    R: np.ndarray  #: platform rotation B_R_M, (n, 3, 3)
    P: np.ndarray  #: origin of frame M in B, m, (n, 3)
    closure_position: np.ndarray | None = None  #: max |e(q)| over the closures, m, (n,)
    closure_velocity: np.ndarray | None = None  #: max |J v|, m/s, (n,)

    def columns(self) -> dict[str, np.ndarray]:
        """The columns of ``pps3 simulate``'s STATE.csv."""
        cols = {"t": self.t}
        for name, arr in (("qa", self.qa), ("dqa", self.dqa), ("qp", self.qp)):
            cols.update({f"{name}{i + 1}": arr[:, i] for i in range(3)})
        cols.update({f"R{i + 1}{j + 1}": self.R[:, i, j] for i in range(3) for j in range(3)})
        cols.update({f"P{a}": self.P[:, i] for i, a in enumerate("xyz")})
        if self.closure_position is not None:
            cols["closure_position"] = self.closure_position  # m
            cols["closure_velocity"] = self.closure_velocity  # m/s
        return cols


class Simulator:
    r"""Any engine of the 3PPS (:class:`closed_loop.Engine`) integrated in the state :math:`x = (q_a, \dot q_a)` (6,),
    m and m/s; what it offers read from its declared capabilities (:func:`closed_loop.operation`)."""

    def __init__(self, model: Engine):
        self.model = model
        self.name = model.name
        self.params = model.params
        offers = model.capabilities
        self._scalar = operation(model, "scalar_stage_dynamics")() if "scalar_stage_dynamics" in offers else None
        self._acceleration = (operation(model, "stage_dynamics")() if "stage_dynamics" in offers
                              else operation(model, "forward_dynamics"))

    def step(self, t: float, x: np.ndarray, h: float, forces: Forces) -> np.ndarray:
        """State after one RK4 step of ``h`` seconds from ``x`` (6,) at time ``t`` under ``forces(t)`` (N)."""
        if self._scalar is not None:
            return rk4_step_floats(self._scalar, t, x, h, forces)
        acc = self._acceleration
        return rk4_step(lambda s, y: np.concatenate([y[3:], acc(y[:3], y[3:], forces(s))]), t, x, h)

    def result(self, t: np.ndarray, x: np.ndarray) -> SimulationResult:
        """The outputs of the states ``x`` (n, 6) at times ``t`` (n,), through the model's protocol."""
        qa, dqa = x[:, :3], x[:, 3:]
        if "outputs" in self.model.capabilities:  # a model that assembles gives them from one assembly
            R, P, qp, cp, cv = operation(self.model, "outputs")(qa, dqa)
        else:
            R, P = operation(self.model, "platform_pose")(qa)
            qp, cp, cv = operation(self.model, "passive_joints")(qa), None, None
        return SimulationResult(self.name, t, qa, dqa, qp, R, P, cp, cv)


def simulate(
    simulator: Simulator,
    qa0: np.ndarray,
    dqa0: np.ndarray,
    forces: Forces,
    t0: float,
    t1: float,
    step: float = 1e-3,
    progress: Callable[[int], None] | None = None,
    check_every: int = 50,
) -> SimulationResult:
    """Integrate from ``(qa0, dqa0)`` (m, m/s) at ``t0`` to ``t1`` (s) with RK4 steps of ``step`` seconds.

    ``forces(t)`` gives the actuator forces (3,) in N. Every step is checked
    against the workspace (:func:`~pps3_pin.mechanism.workspace.check_workspace`: the
    stroke at once, all limits in batches of ``check_every`` steps); leaving it
    stops the run with a :class:`WorkspaceError` naming the time of the first
    offending step and the limit. ``progress(n)`` is told each batch of ``n`` steps done.
    """
    if "native_simulation" in simulator.model.capabilities:  # the model's own integrator
        res = operation(simulator.model, "native_simulation")(qa0, dqa0, forces, t0, t1, step)
        if res is not None:
            if progress is not None:
                progress(res.t.size - 1)
            return res
    pieces: list[tuple[np.ndarray, np.ndarray]] = []
    try:
        for piece in steps(simulator, start_state(qa0, dqa0, simulator.params), forces, t0, t1, step, check_every):
            pieces.append(piece)
            if progress is not None:
                progress(piece[0].size - (len(pieces) == 1))
    except WorkspaceError as exc:
        partial = simulator.result(*(np.concatenate(a) for a in zip(*pieces))) if pieces else None
        raise exc.reworded(str(exc), partial=partial) from None
    return simulator.result(*(np.concatenate(a) for a in zip(*pieces)))


def grid_pieces(t0: float, t1: float, step: float, chunk: int):
    """The grid of :func:`time_grid` (:math:`t_0 + h k`, the last point :math:`t_1`) in consecutive pieces of at
    most ``chunk`` steps, built one at a time: ``(t, first)`` with ``t`` the previous piece's last time (none for
    the first piece, ``first == 0``), then this piece's times, so that each piece starts from the state before
    it; the floats are those of one whole grid."""
    n = step_count(t0, t1, step)
    first = 0
    while first <= n:
        last = min(first + chunk, n + 1)
        t = t0 + step * np.arange(max(first - 1, 0), last, dtype=float)
        if last == n + 1:
            t[-1] = t1
        yield t, first
        first = last


def steps(simulator: Simulator, x0: np.ndarray, forces: Forces, t0: float, t1: float, step: float,
          check_every: int = 50, chunk: int = 2000):
    """The RK4 run of :func:`simulate` from the state ``x0`` (6,) as consecutive pieces ``(t (n,), x (n, 6))``
    of at most ``chunk`` steps, on the grid of :func:`time_grid` (built piece by piece: memory does not grow
    with the run). The stroke is checked at every step, every limit every ``check_every`` steps; on leaving
    the workspace the rows before it are yielded, then a :class:`WorkspaceError` naming the time is raised."""
    p = simulator.params
    lo, hi = p.active_stroke
    x_prev = np.asarray(x0, dtype=float)
    for t, first in grid_pieces(t0, t1, step, chunk):
        x = np.empty((t.size, 6))
        x[0] = x_prev
        checked, error = 0, None
        for k in range(1, t.size):
            try:
                with np.errstate(all="ignore"):
                    x[k] = simulator.step(t[k - 1], x[k - 1], t[k] - t[k - 1], forces)
            except WorkspaceError as exc:
                error = exc.reworded(f"the simulation left the workspace at t = {t[k - 1]:.6g} s: {exc}")
            except (ValueError, OverflowError, ZeroDivisionError):  # math domain: the state ran out of reach
                error = WorkspaceError(f"the simulation left the workspace at t = {t[k - 1]:.6g} s: the state "
                                       "is out of reach or not finite (forces or start velocity too large?)",
                                       limit="finite")
            if error is None:
                qa = x[k, :3]
                if k - checked < check_every and k < t.size - 1 and lo <= qa.min() and qa.max() <= hi:
                    continue
                try:
                    check_states(x[checked + 1 : k + 1, :3], t[checked + 1 : k + 1], p)
                except WorkspaceError as exc:
                    error, k = exc, checked + 1 + exc.index
                else:
                    checked = k
                    continue
            head = 0 if first == 0 else 1  # the previous piece's last row is not repeated
            if k > head:
                yield t[head:k], x[head:k]
            raise error
        head = 0 if first == 0 else 1
        yield t[head:], x[head:]
        x_prev = x[-1]


def start_state(qa0: np.ndarray, dqa0: np.ndarray, p: Params) -> np.ndarray:
    """The start state ``(qa0, dqa0)`` (6,) checked: finite, inside the workspace (one-line errors)."""
    x0 = np.concatenate([np.asarray(qa0, dtype=float).ravel(), np.asarray(dqa0, dtype=float).ravel()])
    if x0.shape != (6,) or not np.all(np.isfinite(x0)):
        raise InputError(f"the start state must be 6 finite numbers (qa in m, dqa in m/s), got {x0.tolist()}")
    try:
        workspace.check_workspace(x0[:3], p, what="start state")
    except WorkspaceError as exc:
        raise exc.reworded(f"the start state is outside the workspace: {exc.detail}") from None
    return x0


def check_states(qa: np.ndarray, t: np.ndarray, p: Params) -> None:
    """Raise a :class:`WorkspaceError` naming the time (s) of the first state ``qa`` (n, 3) outside the workspace."""
    try:
        workspace.check_workspace(qa, p, what="state")
    except WorkspaceError as exc:
        raise exc.reworded(f"the simulation left the workspace at t = {t[exc.index]:.6g} s ({exc.limit}): {exc.detail}") from None
