"""``pps3 bench``: timings of the three engines (warm-up, repeats, medians) against the project's targets."""

from __future__ import annotations

import argparse
import json
import sys

from closed_loop.io.atomic import write_text
from closed_loop.io.roles import output_argument
from comparisons.bench.timings import Settings, format_report, run_bench
from comparisons.cli import progress
from comparisons.cli.common import add_params_arguments, check_output, load_params


NAME = "bench"
HELP = (
    "benchmark the closed-form (numpy and compiled, exported C), Pinocchio and MuJoCo engines on this machine "
    "(medians of repeats after a warm-up) and print the measurements, ratios and targets; --json also writes "
    "them to a file"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    output_argument(parser, "--json", "-o", "--output", "--out", dest="json", metavar="FILE.json",
                        help="also write every measurement as JSON (s, us, bytes); '-' = standard output")
    parser.add_argument("--quick", action="store_true", help="small sizes and few repeats (a CI smoke run, seconds)")
    parser.add_argument("--force", action="store_true", help="overwrite the JSON file if it exists")
    add_params_arguments(parser)


def run(args: argparse.Namespace) -> int:
    params = load_params(args)
    if args.json:
        check_output(args.json, args.force, args=args)  # before the run, not after it
    results = run_bench(Settings.for_mode(args.quick), params, progress=lambda msg: progress.step(f"{msg} ..."))
    print(format_report(results), file=sys.stderr if args.json == "-" else sys.stdout)  # JSON on stdout: text beside
    if args.json:
        write_text(args.json, json.dumps(results, indent=2) + "\n", args.force)
    return 0
