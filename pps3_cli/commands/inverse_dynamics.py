"""``pps3 inverse-dynamics``: active forces for joint-space samples read from CSV."""

from __future__ import annotations

import argparse

from ..common import add_output_arguments, add_params_arguments, check_output, load_params
from ..csvio import JOINT_COLUMNS, read_columns, stack, write_columns

NAME = "inverse-dynamics"
HELP = (
    "active joint forces tau1..tau3 (N, along +z) for samples qa1..qa3 (m), dqa1..dqa3 (m/s), "
    "ddqa1..ddqa3 (m/s^2) read from CSV; an optional t column (s) is carried through"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from pps3_pin.models import MODEL_NAMES

    parser.add_argument("--input", "-i", required=True, metavar="IN.csv", help="input CSV (header row required)")
    add_output_arguments(parser, "output CSV with t (if given) and tau1,tau2,tau3 in N")
    parser.add_argument("--model", choices=MODEL_NAMES, default="closed-form", help="model (default closed-form)")
    add_params_arguments(parser)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from pps3_pin.errors import InputError, WorkspaceError
    from pps3_pin.workspace import check_workspace
    from pps3_pin.models import get_model

    params = load_params(args)
    path = check_output(args.output, args.force)
    cols, lines = read_columns(args.input, JOINT_COLUMNS, optional=["t"])
    x = stack(cols, JOINT_COLUMNS)
    qa, dqa, ddqa = x[:, 0:3], x[:, 3:6], x[:, 6:9]
    try:
        check_workspace(qa, params, what="sample")
    except WorkspaceError as exc:
        raise exc.reworded(f"'{args.input}' line {lines[exc.index]}: {exc}") from None
    with np.errstate(all="ignore"):
        tau = get_model(args.model, params).inverse_dynamics(qa, dqa, ddqa)
    bad = ~np.isfinite(tau).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(
            f"'{args.input}' line {lines[i]}: the forces overflow (not finite) for these velocities and "
            "accelerations; check their size and units (m/s, m/s^2)"
        )
    out = {"t": cols["t"]} if "t" in cols else {}
    out.update({f"tau{i + 1}": tau[:, i] for i in range(3)})
    write_columns(path, out)
    return 0
