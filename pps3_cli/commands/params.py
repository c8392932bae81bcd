"""``pps3 params``: print (or write) the parameters as TOML."""

from __future__ import annotations

import argparse
import sys

from ..common import add_params_arguments, check_output, load_params

NAME = "params"
HELP = "print the mechanism parameters as TOML (default: the paper's Table 1, SI units)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_params_arguments(parser)
    parser.add_argument("--output", "-o", metavar="FILE.toml", help="write to FILE instead of stdout")
    parser.add_argument("--force", action="store_true", help="overwrite the output file if it exists")


def run(args: argparse.Namespace) -> int:
    text = load_params(args).to_toml()
    if args.output:
        check_output(args.output, args.force).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0
