"""``pps3 simulate``: forward simulation under actuator forces read from CSV (RK4, fixed step).

The rows are computed and written in chunks of :data:`CHUNK_STEPS` steps (memory does
not grow with the run). When the motion leaves the workspace, the rows up to the last
valid step are kept (the file is complete up to there) and the one-line error says so.
"""

from __future__ import annotations

import argparse

from .. import progress
from ..columns import RENAMED
from ..common import (
    add_model_argument,
    add_output_arguments,
    add_params_arguments,
    check_output,
    load_params,
    parse_floats,
)
from ..units import bounded

NAME = "simulate"
HELP = (
    "forward simulation (RK4, fixed step) under actuator forces t,tau1,tau2,tau3 (s, N) read from CSV as "
    "piecewise linear in t, from a start state; writes t, qa1..3 (m), dqa1..3 (m/s), qp1..3 (m), the platform "
    "pose R11..R33 and Px,Py,Pz (m) and, for pinocchio, closure_position (m) and closure_velocity (m/s)"
)
FORCE_COLUMNS = ["t", "tau1", "tau2", "tau3"]
STEP_RANGE_S = (1e-7, 1.0)
#: the longest run accepted
MAX_STEPS = 10_000_000
CHUNK_STEPS = 2000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_model_argument(parser, "dynamic model to integrate")
    parser.add_argument(
        "--forces", required=True, metavar="FORCES.csv",
        help="actuator forces, columns t (s), tau1, tau2, tau3 (N), as written by 'pps3 inverse-dynamics'; "
        "'-' reads standard input",
    )  # fmt: skip
    parser.add_argument(
        "--start", required=True, metavar="QA1,QA2,QA3,DQA1,DQA2,DQA3",
        help="state at the first time of FORCES.csv: active joints (m) and their velocities (m/s)",
    )  # fmt: skip
    add_output_arguments(parser, "output CSV, one row per step")
    parser.add_argument("--step", type=bounded(float, *STEP_RANGE_S, "s"), default=1e-3, metavar="SECONDS",
                        help=f"integration step, s, {STEP_RANGE_S[0]:g}..{STEP_RANGE_S[1]:g} (default 0.001); "
                        f"at most {MAX_STEPS:.0e} steps")
    add_params_arguments(parser)


def _steps(simulator, x0, forces, t0: float, t1: float, h: float, n: int):
    """Chunks ``(t, x)`` of the RK4 run on the grid of :func:`pps3_pin.simulation.time_grid` (built chunk by
    chunk, the same numbers); the stroke is checked at every step and every limit once per chunk
    (:func:`pps3_pin.simulation.check_states`). On leaving the workspace the valid rows of the chunk are
    yielded, then the :class:`WorkspaceError` is raised."""
    import numpy as np

    from pps3_pin.errors import WorkspaceError
    from pps3_pin.simulation import check_states

    lo, hi = simulator.params.active_stroke
    x_prev, t_prev, first = x0, t0, 0
    while first <= n:
        last = min(first + CHUNK_STEPS, n + 1)
        t = t0 + h * np.arange(first, last, dtype=float)
        if last == n + 1:
            t[-1] = t1
        x = np.empty((t.size, 6))
        error, valid = None, t.size
        for k in range(t.size):
            if first + k == 0:
                x[0] = x0
                continue
            tk, xk = (t_prev, x_prev) if k == 0 else (t[k - 1], x[k - 1])
            try:
                x[k] = simulator.step(tk, xk, t[k] - tk, forces)
            except WorkspaceError as exc:
                error, valid = exc.reworded(f"the simulation left the workspace at t = {tk:.6g} s: {exc}"), k
                break
            except (ValueError, OverflowError, ZeroDivisionError):  # math domain: the state ran out of reach
                error = WorkspaceError(f"the simulation left the workspace at t = {tk:.6g} s: the state is out of "
                                       "reach or not finite (forces or start velocity too large?)", limit="finite")
                valid = k
                break
            if not (np.isfinite(x[k]).all() and lo <= x[k, :3].min() and x[k, :3].max() <= hi):
                valid = k + 1  # the check below names the limit
                break
        try:
            check_states(x[:valid, :3], t[:valid], simulator.params)
        except WorkspaceError as exc:
            error, valid = exc, exc.index
        if valid:
            yield t[:valid], x[:valid]
        if error is not None:
            raise error
        x_prev, t_prev, first = x[-1], t[-1], last


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from pps3_pin.errors import InputError, WorkspaceError
    from pps3_pin.models import get_model
    from pps3_pin.simulation import PiecewiseLinear, Simulator, start_state

    from ..csvio import CsvWriter, open_output, read_columns, stack

    start = parse_floats(args.start, 6, "--start")
    params = load_params(args)
    check_output(args.output, args.force)
    cols, lines = read_columns(args.forces, FORCE_COLUMNS)
    t = cols["t"]
    if t.size < 2:
        raise InputError(f"'{args.forces}' needs at least 2 rows (a start and an end time), got {t.size}")
    bad = np.flatnonzero(~(np.diff(t) > 0.0))
    if bad.size:
        i = int(bad[0]) + 1
        raise InputError(
            f"'{args.forces}' line {lines[i]}: t = {float(t[i])!r} s does not increase (previous {float(t[i - 1])!r})"
        )
    t0, t1 = float(t[0]), float(t[-1])
    span = t1 - t0
    if not np.isfinite(span) or span / args.step > MAX_STEPS:
        raise InputError(
            f"{span:g} s at --step {args.step:g} s would take more than {MAX_STEPS:.0e} steps; use a larger step"
        )
    x0 = start_state(np.array(start[:3]), np.array(start[3:]), params)
    forces = PiecewiseLinear(t, stack(cols, FORCE_COLUMNS[1:]))
    n = max(1, int(np.ceil(span / args.step - 1e-9)))  # as pps3_pin.simulation.time_grid
    simulator = Simulator(get_model(args.model, params))
    bar = progress.Fraction(f"forward simulation, {args.model} model", n)
    failure = None
    with open_output(args.output, args.force) as fh:
        writer = None
        try:
            for tc, xc in _steps(simulator, x0, forces, t0, t1, args.step, n):
                columns = {RENAMED.get(k, k): v for k, v in simulator.result(tc, xc).columns().items()}
                if writer is None:
                    writer = CsvWriter(fh, list(columns))
                writer.write_columns(columns)
                bar.update(len(tc))
        except WorkspaceError as exc:
            failure = exc
        rows = 0 if writer is None else writer.rows
    if failure is not None:
        raise failure.reworded(f"{failure}; {args.output} holds the {rows} rows up to the last valid step")
    return 0
