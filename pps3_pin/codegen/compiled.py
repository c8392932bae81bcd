r"""The compiled closed form beyond the kernel's batched functions: the float entry and the whole RK4 run.

The C extension :mod:`pps3_pin.codegen.native` is the kernel's trace compiled at install
(:mod:`pps3_pin.codegen.extension`: Eq. 47 for :math:`\tau_a` and :math:`\ddot q_a`, :math:`\tilde M` of
Eq. 48, the kernel's operations in the kernel's order, so results are bitwise equal to the numpy kernel
inside the workspace). Whether it is used is chosen in one place, on first use or when asked
(:func:`pps3_pin.closed_form.backends.select_backend`: compiled where the extension is built and
``PPS3_COMPILED`` is not ``0``); :func:`pps3_pin.closed_form.backends.inverse_dynamics`,
``forward_dynamics`` and ``mass_matrix`` (hence :mod:`pps3_pin.closed_form.dynamics`) call it
directly. This module adds, on the same selection:

- :func:`scalar_forward_dynamics`: a function of 9 floats returning 3, for integrators stepping
  one state at a time;
- :func:`try_simulate`: the closed form's RK4 simulation with the whole loop in C, and
  :func:`simulate_pieces`, the same run in pieces of bounded memory;
- :func:`threads`, :func:`set_threads` and :func:`using_threads`: how many threads a large batch
  (``2 * native.MIN_SLICE`` samples or more) is split over; by default the environment variable
  ``PPS3_THREADS`` when it is a positive integer, else the number of CPUs the process may run on. The
  results are the same for every number of threads (each sample is computed alone).

Without the compiled back end both fall back to the numpy kernel (same results, slower).
"""

from __future__ import annotations

from contextlib import contextmanager
from functools import partial

import numpy as np

from pps3_pin.closed_form import backends, kernel
from pps3_pin.engines import simulation
from pps3_pin.errors import WorkspaceError


def available() -> bool:
    """True if the compiled back end is selected (:func:`pps3_pin.closed_form.backends.backend`)."""
    return backends.native_module() is not None


def status() -> str:
    """One line: the back end in use and why (:func:`pps3_pin.closed_form.backends.backend_status`)."""
    return backends.backend_status()


def threads() -> int:
    """The number of threads a batch of ``2 * native.MIN_SLICE`` samples or more is split over (1 without the
    compiled back end)."""
    native = backends.native_module()
    return 1 if native is None else native.threads()


def set_threads(n: int) -> int:
    """Split large batches over ``n`` threads (``n >= 1``, at most 64; a :class:`ValueError` otherwise) and
    return the previous number; nothing to set (1 returned) without the compiled back end."""
    native = backends.native_module()
    if native is None:
        if int(n) < 1:
            raise ValueError("set_threads(): the number of threads must be at least 1")
        return 1
    return native.set_threads(int(n))


@contextmanager
def using_threads(n: int):
    """Inside this block large batches run on ``n`` threads (:func:`set_threads`); the previous number after it."""
    before = set_threads(n)
    try:
        yield
    finally:
        set_threads(before)


def scalar_forward_dynamics(params):
    """A float function ``f(q1, q2, q3, v1, v2, v3, t1, t2, t3) -> (a1, a2, a3)`` (m, m/s, N in; m/s^2
    out), compiled when :func:`available` (a C function bound to the constants), else the numpy
    kernel's float path."""
    native = backends.native_module()
    if native is None:
        return kernel.scalar_forward_dynamics(params)
    return partial(native.forward_dynamics_floats, backends.prepared(params)[1])


def _prepared_run(forces, params):
    """``(native module, constants, run)`` where ``run(t, x)`` integrates the RK4 loop in C along the grid ``t``
    from the state ``x[0]`` into ``x`` and returns the number of rows done; None when the compiled back end is not
    selected or ``forces`` is not a :class:`~pps3_pin.engines.simulation.PiecewiseLinear` of 3 forces."""
    native = backends.native_module()
    if native is None or not isinstance(forces, simulation.PiecewiseLinear) or forces.values.shape[1:] != (3,):
        return None
    constants = backends.prepared(params)[1]
    lo, hi = (float(v) for v in params.active_stroke)
    ft = np.ascontiguousarray(forces.t)
    values, slopes = (np.ascontiguousarray(a, dtype=float) for a in (forces.values, forces.slopes))
    return lambda t, x: native.simulate_rk4(constants, t, x, ft, values, slopes, lo, hi)


def _checked(run, t, x, params, result, head: int):
    """Run the C loop along ``t`` from ``x[0]``, check the states, and return ``result`` of rows ``head..``; on
    leaving the workspace raise the :class:`~pps3_pin.errors.WorkspaceError` whose ``partial`` holds the rows
    ``head..`` up to the last valid one."""
    n = run(t, x)
    try:
        simulation.check_states(x[1:n, :3], t[1:n], params)  # the first state outside the workspace, with its time
        if n < t.size:  # pragma: no cover (the check above names any state the loop stopped at)
            raise WorkspaceError(f"the simulation left the workspace at t = {t[n - 1]:.6g} s", limit="finite", index=n - 1)
    except WorkspaceError as exc:
        valid = exc.index + 1  # rows 0 .. valid - 1 are inside
        raise exc.reworded(str(exc), partial=result(t[head:valid], x[head:valid])) from None
    return result(t[head:], x[head:])


def try_simulate(qa0, dqa0, forces, t0: float, t1: float, step: float, params, result):
    r"""The closed-form RK4 run of :func:`pps3_pin.engines.simulation.simulate` with the whole loop in C, or
    None when that path cannot take the call (the compiled back end not selected, or ``forces`` not a
    :class:`~pps3_pin.engines.simulation.PiecewiseLinear` of 3 forces). Same inputs (m, m/s, N, s), the
    same states as the generic loop (the arithmetic of :func:`~pps3_pin.engines.simulation.rk4_step_floats`)
    and the same :class:`~pps3_pin.errors.WorkspaceError`; ``result(t, x)`` makes the
    :class:`~pps3_pin.engines.simulation.SimulationResult` of states ``x`` (n, 6) at times ``t``. Used
    through :meth:`pps3_pin.closed_form.model.ClosedFormModel.native_simulation`."""
    run = _prepared_run(forces, params)
    if run is None:
        return None
    t = simulation.time_grid(t0, t1, step)
    x = np.empty((t.size, 6))
    x[0] = simulation.start_state(qa0, dqa0, params)
    return _checked(run, t, x, params, result, 0)


def simulate_pieces(qa0, dqa0, forces, t0: float, t1: float, step: float, params, result, chunk: int = 2000):
    r""":func:`try_simulate` in consecutive pieces of at most ``chunk`` steps, or None where it cannot run.

    The pieces follow the grid of :func:`~pps3_pin.engines.simulation.time_grid` exactly
    (:math:`t_0 + h k`, the last point :math:`t_1`), each started from the previous piece's last state, so the
    states are bitwise those of one run while memory stays that of one piece. ``forces`` may also be a table
    read piece by piece (an object with ``window(ta, tb)`` giving the rows that span ``[ta, tb]`` as a
    :class:`~pps3_pin.engines.simulation.PiecewiseLinear`, :class:`comparisons.cli.force_table.StreamedForces`),
    so that memory does not grow with the forces either. Yields
    :class:`~pps3_pin.engines.simulation.SimulationResult` pieces (the first one from ``t0``, the next ones
    without the repeated row); on leaving the workspace the last piece's valid rows are the error's ``partial``."""
    windowed = hasattr(forces, "window")  # a table streamed piece by piece: each piece gets the rows it spans
    run = _prepared_run(forces.window(t0, t0) if windowed else forces, params)
    if run is None:
        return None
    x0 = simulation.start_state(qa0, dqa0, params)
    simulation.step_count(t0, t1, step)  # checked before the first piece is asked for

    def pieces():
        x_prev = x0
        for t, first in simulation.grid_pieces(t0, t1, step, chunk):
            x = np.empty((t.size, 6))
            x[0] = x_prev
            piece = _prepared_run(forces.window(float(t[0]), float(t[-1])), params) if windowed else run
            yield _checked(piece, t, x, params, result, 0 if first == 0 else 1)
            x_prev = x[-1].copy()

    return pieces()
