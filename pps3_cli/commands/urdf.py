"""``pps3 urdf``: write the URDF tree of the 3PPS and its loop sidecar from the parameters."""

from __future__ import annotations

import argparse

from ..common import add_output_arguments, add_params_arguments, check_output, load_params

NAME = "urdf"
HELP = "write the 3PPS URDF tree and its loop sidecar <stem>.loops.toml next to it (SI units)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_arguments(parser)
    add_output_arguments(parser, what="output URDF file; the sidecar <stem>.loops.toml is written next to it")


def run(args: argparse.Namespace) -> int:
    from pps3_pin import urdf

    params = load_params(args)
    out = check_output(args.output, args.force)
    check_output(urdf.sidecar_path(out), args.force)
    urdf_path, side = urdf.write(params, out)
    print(f"wrote {urdf_path} and {side}")
    return 0
