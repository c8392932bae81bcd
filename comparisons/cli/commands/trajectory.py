"""``pps3 trajectory``: write the paper's validation trajectory (Eqs. 52-54) as joint-space CSV."""

from __future__ import annotations

import argparse
import math

import numpy as np

from comparisons.cli import progress
from comparisons.cli.common import add_output_arguments, add_params_arguments, check_output, load_params
from comparisons.cli.csvio import CsvWriter, JOINT_COLUMNS, open_output
from comparisons.cli.units import bounded
from pps3_pin.errors import InputError, WorkspaceError
from pps3_pin.mechanism.trajectory import paper_trajectory
from pps3_pin.mechanism.workspace import check_workspace


NAME = "trajectory"
HELP = (
    "write the paper's validation trajectory (Eqs. 52-54, 4 s at 1 ms) as CSV with columns "
    "t (s), qa1..qa3 (m), dqa1..dqa3 (m/s), ddqa1..ddqa3 (m/s^2), the input of inverse-dynamics; "
    "samples at 0, step, 2 step, ... up to the duration (past it by rounding at most)"
)
#: accepted ranges (s) and the largest number of rows
STEP_RANGE_S = (1e-6, 10.0)
DURATION_RANGE_S = (0.0, 3600.0)
MAX_ROWS = 10_000_000
CHUNK_ROWS = 65536  #: rows computed and written at a time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_output_arguments(parser, "output CSV file")
    add_params_arguments(parser)
    parser.add_argument("--step", type=bounded(float, *STEP_RANGE_S, "s"), default=1e-3, metavar="SECONDS",
                        help=f"sample step, s, {STEP_RANGE_S[0]:g}..{STEP_RANGE_S[1]:g} (default 0.001)")
    parser.add_argument("--duration", type=bounded(float, *DURATION_RANGE_S, "s", lo_open=True), default=4.0,
                        metavar="SECONDS",
                        help=f"duration, s, up to {DURATION_RANGE_S[1]:g} (default 4); at most {MAX_ROWS:.0e} rows")


def run(args: argparse.Namespace) -> int:
    if args.step > args.duration:
        raise InputError(f"--step {args.step:g} s is longer than --duration {args.duration:g} s")
    intervals = math.floor(args.duration / args.step * (1.0 + 1e-12))  # the last sample is not after the duration
    if intervals + 1 > MAX_ROWS:
        raise InputError(f"--duration {args.duration:g} s at --step {args.step:g} s gives {intervals + 1:.3g} rows, "
                         f"more than {MAX_ROWS:.0e}; use a larger step or a shorter duration")
    check_output(args.output, args.force, args=args)
    params = load_params(args)
    n = intervals + 1
    bar = progress.Fraction("paper trajectory", n)
    with open_output(args.output, args.force) as fh:  # written piece by piece: memory does not grow with n
        writer = CsvWriter(fh, ["t", *JOINT_COLUMNS])
        for lo in range(0, n, CHUNK_ROWS):
            tr = paper_trajectory(params, duration=intervals * args.step, step=args.step, first=lo,
                                  count=min(CHUNK_ROWS, n - lo))
            try:
                check_workspace(tr.qa, params, what="trajectory sample")
            except WorkspaceError as exc:
                raise exc.reworded(exc.describe(f"trajectory sample {lo + exc.index}"), index=lo + exc.index) from None
            writer.write(np.column_stack([tr.t, tr.qa, tr.dqa, tr.ddqa]))
            bar.update(tr.t.size)
    return 0
