"""``pps3 export-c``: dependency-free C99 of the closed-form dynamics for a real-time controller."""

from __future__ import annotations

import argparse

from ..common import add_params_arguments, load_params

NAME = "export-c"
HELP = (
    "write pps3_dynamics.h and pps3_dynamics.c (C99, parameters baked in, SI units): inverse and forward "
    "dynamics and the mass matrix, returning non-zero outside the workspace"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--output", "-o", required=True, metavar="DIR", help="a new or an existing empty folder")
    add_params_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from pps3_pin import c_export

    paths = c_export.write(load_params(args), args.output)
    print("wrote " + " and ".join(str(p) for p in paths))
    return 0
