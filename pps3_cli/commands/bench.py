"""``pps3 bench``: timings of the three engines (warm-up, repeats, medians) against the project's targets."""

from __future__ import annotations

import argparse
import sys

NAME = "bench"
HELP = (
    "benchmark the closed-form (numpy and compiled, exported C), Pinocchio and MuJoCo engines on this machine "
    "(medians of repeats after a warm-up) and print the measurements, ratios and targets; --json also writes "
    "them to a file"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", metavar="FILE", help="also write every measurement as JSON (s, us, bytes)")
    parser.add_argument("--quick", action="store_true", help="small sizes and few repeats (a CI smoke run, seconds)")
    parser.add_argument("--force", action="store_true", help="overwrite the JSON file if it exists")


def run(args: argparse.Namespace) -> int:
    import json

    from comparisons.bench.timings import Settings, format_report, run_bench

    from ..common import check_output

    path = check_output(args.json, args.force) if args.json else None
    results = run_bench(Settings.for_mode(args.quick), progress=lambda msg: print(f"bench: {msg} ...", file=sys.stderr))
    print(format_report(results))
    if path is not None:
        path.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    return 0
