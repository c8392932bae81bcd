"""``pps3 simulate``: forward simulation under actuator forces read from CSV (RK4, fixed step)."""

from __future__ import annotations

import argparse
import sys

from ..common import add_output_arguments, add_params_arguments, check_output, load_params, parse_floats
from ..csvio import read_columns, stack, write_columns

NAME = "simulate"
HELP = (
    "forward simulation (RK4, fixed step) under actuator forces t,tau1,tau2,tau3 (s, N) read from CSV as "
    "piecewise linear in t, from a start state; writes t, qa1..3 (m), dqa1..3 (m/s), qp1..3 (m), the platform "
    "pose R11..R33 and Px,Py,Pz (m) and, for pinocchio, the closure residuals at every step"
)
FORCE_COLUMNS = ["t", "tau1", "tau2", "tau3"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from pps3_pin.models import MODEL_NAMES

    parser.add_argument("--model", choices=MODEL_NAMES, required=True, help="dynamic model to integrate")
    parser.add_argument(
        "--forces", required=True, metavar="FORCES.csv",
        help="actuator forces, columns t (s), tau1, tau2, tau3 (N), as written by 'pps3 inverse-dynamics'",
    )  # fmt: skip
    parser.add_argument(
        "--start", required=True, metavar="QA1,QA2,QA3,DQA1,DQA2,DQA3",
        help="state at the first time of FORCES.csv: active joints (m) and their velocities (m/s)",
    )  # fmt: skip
    add_output_arguments(parser, "output CSV, one row per step")
    parser.add_argument("--step", type=float, default=1e-3, metavar="S", help="integration step, s (default 0.001)")
    add_params_arguments(parser)


#: the longest run accepted (about 0.5 GB of output state and an hour of closed-form stepping)
MAX_STEPS = 10_000_000


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from tqdm import tqdm

    from pps3_pin.errors import InputError
    from pps3_pin.models import get_model
    from pps3_pin.simulation import PiecewiseLinear, Simulator, simulate, time_grid

    start = parse_floats(args.start, 6, "--start")
    if not (np.isfinite(args.step) and args.step > 0.0):
        raise InputError(f"--step must be a positive number of seconds, got {args.step}")
    params = load_params(args)
    path = check_output(args.output, args.force)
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
    span = float(t[-1]) - float(t[0])
    if not np.isfinite(span) or span / args.step > MAX_STEPS:
        raise InputError(
            f"{span:g} s at --step {args.step:g} s would take more than {MAX_STEPS:.0e} steps; use a larger step"
        )
    forces = PiecewiseLinear(t, stack(cols, FORCE_COLUMNS[1:]))
    n_steps = time_grid(float(t[0]), float(t[-1]), args.step).size - 1
    simulator = Simulator(get_model(args.model, params))
    with tqdm(total=n_steps, unit="step", file=sys.stderr, disable=None, leave=False, desc=NAME) as bar:
        result = simulate(simulator, start[:3], start[3:], forces, float(t[0]), float(t[-1]), args.step, bar.update)
    write_columns(path, result.columns())
    return 0
