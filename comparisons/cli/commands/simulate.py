"""``pps3 simulate``: forward simulation under actuator forces read from CSV (RK4, fixed step).

The rows are computed and written in chunks of :data:`CHUNK_STEPS` steps, and the forces table is
read once and then streamed (:class:`comparisons.cli.force_table.StreamedForces`): memory does not
grow with the run. When the motion leaves the workspace, the rows up to the last
valid step are kept (the file is complete up to there) and the one-line error says so.
"""

from __future__ import annotations

import argparse

import numpy as np

from closed_loop.io.roles import input_argument
from comparisons.cli import progress
from comparisons.cli.columns import FORCE_COLUMNS
from comparisons.cli.common import (
    add_model_argument,
    add_output_arguments,
    add_params_arguments,
    check_output,
    load_params,
    parse_floats,
)
from comparisons.cli.csvio import CsvWriter, open_output
from comparisons.cli.force_table import WINDOW_ROWS, StreamedForces
from comparisons.cli.units import bounded
from closed_loop import operation
from pps3_pin.engines.registry import get_model
from pps3_pin.engines.simulation import Simulator, simulate, start_state, step_count, steps
from pps3_pin.errors import InputError, WorkspaceError


NAME = "simulate"
HELP = (
    "forward simulation (RK4, fixed step) under actuator forces t,tau1,tau2,tau3 (s, N) read from CSV as "
    "piecewise linear in t, from a start state; writes t, qa1..3 (m), dqa1..3 (m/s), qp1..3 (m), the platform "
    "pose R11..R33 and Px,Py,Pz (m) and, for pinocchio, closure_position (m) and closure_velocity (m/s)"
)
STEP_RANGE_S = (1e-7, 1.0)
#: the longest run accepted
MAX_STEPS = 10_000_000
CHUNK_STEPS = 2000
#: runs up to this many steps use the model's own integrator in one piece when it has no piecewise run (MuJoCo's
#: soft-constraint replay; the closed form runs its C loop in pieces of CHUNK_STEPS): at most ~60 MB of states
NATIVE_MAX_STEPS = 200_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_model_argument(parser, "dynamic model to integrate")
    input_argument(
        parser, "--forces", "-i", "--input", dest="forces", required=True, metavar="FORCES.csv",
        help="actuator forces, columns t (s), tau1, tau2, tau3 (N), as written by 'pps3 inverse-dynamics'; "
        "'-' reads standard input",
    )
    parser.add_argument(
        "--start", required=True, metavar="QA1,QA2,QA3,DQA1,DQA2,DQA3",
        help="state at the first time of FORCES.csv: active joints (m) and their velocities (m/s)",
    )
    add_output_arguments(parser, "output CSV, one row per step")
    parser.add_argument("--step", type=bounded(float, *STEP_RANGE_S, "s"), default=1e-3, metavar="SECONDS",
                        help=f"integration step, s, {STEP_RANGE_S[0]:g}..{STEP_RANGE_S[1]:g} (default 0.001); "
                        f"at most {MAX_STEPS:.0e} steps")
    add_params_arguments(parser)


def _native(simulator, x0, forces, t0: float, t1: float, h: float, chunk: int = CHUNK_STEPS):
    """The model's own integrator (:func:`pps3_pin.engines.simulation.simulate`), yielded in pieces of
    :data:`CHUNK_STEPS` steps where the model runs it so (memory bounded), else as one result; on leaving the
    workspace the steps before it are yielded, then the error is raised."""
    try:
        pieces = None
        if "native_pieces" in simulator.model.capabilities:
            pieces = operation(simulator.model, "native_pieces")(x0[:3], x0[3:], forces, t0, t1, h, chunk)
        if pieces is None:
            yield simulate(simulator, x0[:3], x0[3:], forces, t0, t1, h)
        else:
            yield from pieces
    except WorkspaceError as exc:
        if exc.partial is not None and exc.partial.t.size:
            yield exc.partial
        raise


def run(args: argparse.Namespace) -> int:
    start = parse_floats(args.start, 6, "--start")
    params = load_params(args)
    check_output(args.output, args.force, args=args)
    with StreamedForces(args.forces, FORCE_COLUMNS) as table:  # read once, then streamed: memory flat in its rows
        return _run(args, params, start, table)


def _run(args: argparse.Namespace, params, start, table: StreamedForces) -> int:
    t0, t1 = table.t0, table.t1
    span = t1 - t0
    if not np.isfinite(span) or span / args.step > MAX_STEPS:
        raise InputError(
            f"{span:g} s at --step {args.step:g} s would take more than {MAX_STEPS:.0e} steps; use a larger step"
        )
    x0 = start_state(np.array(start[:3]), np.array(start[3:]), params)
    n = step_count(t0, t1, args.step)
    simulator = Simulator(get_model(args.model, params))
    offers = simulator.model.capabilities
    native = "native_pieces" in offers or ("native_simulation" in offers and n <= NATIVE_MAX_STEPS)
    if offers.native_only and not native:
        raise InputError(f"--model {args.model} runs at most {NATIVE_MAX_STEPS:.0e} steps (its simulator's state "
                         f"is not carried across chunks); {span:g} s at --step {args.step:g} s is {n} steps")
    # the closed form's C loop and the Python loop take the table piece by piece; a one-piece native run whole
    forces = table if "native_pieces" in offers or not native else table.whole()
    # a piece of the C loop holds the force rows its time spans: fewer steps a piece where a step spans many rows
    chunk = max(1, min(CHUNK_STEPS, WINDOW_ROWS * n // table.rows))
    if native and "native_pieces" not in offers:  # one piece, no fraction before its end: say what runs
        progress.stage(f"forward simulation, {args.model} model: {n} steps in one run")
    bar = progress.Fraction(f"forward simulation, {args.model} model", n)
    failure = None
    with open_output(args.output, args.force) as fh:
        writer = None
        try:
            for result in _native(simulator, x0, forces, t0, t1, args.step, chunk) if native else (
                simulator.result(tc, xc) for tc, xc in steps(simulator, x0, forces, t0, t1, args.step, chunk=CHUNK_STEPS)
            ):
                columns = result.columns()
                if writer is None:
                    writer = CsvWriter(fh, list(columns))
                writer.write_columns(columns)
                bar.update(result.t.size)
        except WorkspaceError as exc:
            failure = exc
        rows = 0 if writer is None else writer.rows
    if failure is not None:
        raise failure.reworded(f"{failure}; {args.output} holds the {rows} rows up to the last valid step")
    return 0
