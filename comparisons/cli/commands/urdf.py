"""``pps3 urdf``: write the URDF tree of the 3PPS and its loop sidecar from the parameters."""

from __future__ import annotations

import argparse

from closed_loop.io.atomic import is_stdio, write_texts
from closed_loop.io.roles import derived_files
from comparisons.cli.common import add_output_arguments, add_params_arguments, check_output, load_params
from pps3_pin.engines import urdf
from pps3_pin.errors import InputError


NAME = "urdf"
HELP = ("write the 3PPS URDF tree and its loop sidecar <stem>.loops.toml next to it (SI units); the two files "
        "appear together or not at all")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_arguments(parser)
    add_output_arguments(parser, what="output URDF file; the sidecar <stem>.loops.toml is written next to it",
                         metavar="FILE.urdf", stdout=False, force="overwrite the URDF and its sidecar if they exist")
    derived_files(parser, lambda args: ([], [("sidecar", urdf.sidecar_path(args.output))] if args.output != "-" else []))


def run(args: argparse.Namespace) -> int:
    if is_stdio(args.output):
        raise InputError("--output '-': the URDF comes with a sidecar file, give a file name")
    params = load_params(args)
    out = check_output(args.output, args.force, args=args)
    side = check_output(urdf.sidecar_path(out), args.force, "sidecar", args)
    urdf_text, side_text = urdf.generate_urdf(params), urdf.generate_sidecar(params)
    write_texts([(out, urdf_text, "output"), (side, side_text, "sidecar")], args.force)  # both or neither
    print(f"wrote {out} and {side}")
    return 0
