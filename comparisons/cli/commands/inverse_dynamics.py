"""``pps3 inverse-dynamics``: active forces for joint-space samples read from CSV, streamed in chunks."""

from __future__ import annotations

import argparse
import os

import numpy as np

from closed_loop.io.roles import input_argument
from comparisons.cli import progress
from comparisons.cli.columns import FORCE_COLUMNS, JOINT_COLUMNS
from comparisons.cli.common import (
    add_model_argument,
    add_output_arguments,
    add_params_arguments,
    check_output,
    load_params,
)
from comparisons.cli.csvio import CsvReader, CsvWriter, open_output
from pps3_pin.engines.registry import get_model
from pps3_pin.errors import InputError, WorkspaceError
from pps3_pin.mechanism.workspace import check_workspace


NAME = "inverse-dynamics"
HELP = (
    "active joint forces tau1..tau3 (N, along +z) for samples qa1..qa3 (m), dqa1..dqa3 (m/s), "
    "ddqa1..ddqa3 (m/s^2) read from CSV; an optional t column (s) is carried through; "
    "the file is streamed (memory does not grow with its length)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    input_argument(parser, "--input", "-i", required=True, metavar="IN.csv",
                        help="input CSV (header row required); '-' reads standard input")
    add_output_arguments(parser, "output CSV with t (if given) and tau1,tau2,tau3 in N")
    add_model_argument(parser)
    add_params_arguments(parser)


def run(args: argparse.Namespace) -> int:
    params = load_params(args)
    check_output(args.output, args.force, args=args)
    model = get_model(args.model, params)
    with CsvReader(args.input, JOINT_COLUMNS, optional=["t"]) as reader, open_output(args.output, args.force) as fh:
        size = 0 if reader.shown == "standard input" else os.path.getsize(args.input)
        bar = progress.Fraction(f"inverse dynamics ({args.model}) of {reader.shown}", size or 1)
        has_t = "t" in reader.columns
        writer = CsvWriter(fh, (["t"] if has_t else []) + FORCE_COLUMNS)
        for chunk in reader:
            if not len(chunk.lines):
                continue
            x = chunk.data
            qa, dqa, ddqa = x[:, 0:3], x[:, 3:6], x[:, 6:9]
            try:
                check_workspace(qa, params, what="sample")
            except WorkspaceError as exc:
                raise exc.reworded(f"'{reader.shown}' line {chunk.lines[exc.index]}: {exc}") from None
            tau = model.inverse_dynamics(qa, dqa, ddqa)
            bad = ~np.isfinite(tau).all(axis=1)
            if bad.any():
                raise InputError(
                    f"'{reader.shown}' line {chunk.lines[int(np.argmax(bad))]}: the forces overflow (not finite) for "
                    "these velocities and accelerations; check their size and units (m/s, m/s^2)"
                )
            writer.write(np.concatenate([x[:, 9:10], tau], axis=1) if has_t else tau)
            bar.update(reader.chars - bar.done if size else 0)
        if reader.rows == 0:
            raise InputError(f"'{reader.shown}' has a header but no data rows")
    return 0
