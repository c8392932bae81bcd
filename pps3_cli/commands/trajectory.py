"""``pps3 trajectory``: write the paper's validation trajectory (Eqs. 52-54) as joint-space CSV."""

from __future__ import annotations

import argparse

from ..common import add_output_arguments, add_params_arguments, check_output, load_params
from ..csvio import JOINT_COLUMNS, write_columns

NAME = "trajectory"
HELP = (
    "write the paper's validation trajectory (Eqs. 52-54, 4 s at 1 ms) as CSV with columns "
    "t (s), qa1..qa3 (m), dqa1..dqa3 (m/s), ddqa1..ddqa3 (m/s^2), the input of inverse-dynamics"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_output_arguments(parser, "output CSV file")
    add_params_arguments(parser, stiffness=False)
    parser.add_argument("--step", type=float, default=1e-3, metavar="S", help="sample step, s (default 0.001)")
    parser.add_argument("--duration", type=float, default=4.0, metavar="S", help="duration, s (default 4)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from pps3_pin.errors import InputError
    from pps3_pin.workspace import check_workspace
    from pps3_pin.trajectory import paper_trajectory

    if not (args.step > 0.0 and args.duration > 0.0) or args.step > args.duration:
        raise InputError(f"--step and --duration must be positive with step <= duration, got {args.step}, {args.duration}")
    path = check_output(args.output, args.force)
    params = load_params(args)
    tr = paper_trajectory(params, duration=args.duration, step=args.step)
    check_workspace(tr.qa, params, what="trajectory sample")
    motion = np.concatenate([tr.qa, tr.dqa, tr.ddqa], axis=1)
    write_columns(path, {"t": tr.t, **{name: motion[:, j] for j, name in enumerate(JOINT_COLUMNS)}})
    return 0
