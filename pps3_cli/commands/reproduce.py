"""``pps3 reproduce``: the paper reproduction report (report.md, PNG figures, summary.json)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..common import add_params_arguments, load_params

NAME = "reproduce"
HELP = (
    "reproduce the paper's Figures 6-14 with both models and write report.md, PNG figures and "
    "summary.json into DIR (default results/; DIR must be new, empty or hold an earlier report, "
    "whose files are replaced, unless --force)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="results", metavar="DIR",
                        help="output folder, created if missing (default: results)")
    parser.add_argument("--force", action="store_true",
                        help="write into DIR even if it holds files that are not an earlier pps3 report")
    add_params_arguments(parser, stiffness=False)


def _progress(i: int, n: int, name: str) -> None:
    print(f"pps3 reproduce: [{i}/{n}] {name}", file=sys.stderr, flush=True)


def _earlier_report(out: Path) -> bool:
    """True when ``out`` holds a summary.json written by ``pps3 reproduce`` (its files may be replaced)."""
    import json

    try:
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(summary, dict) and {"validation", "stiffness_sweep", "files"} <= summary.keys()


def run(args: argparse.Namespace) -> int:
    from pps3_pin.errors import InputError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out '{out}' exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not args.force and not _earlier_report(out):
        raise InputError(
            f"--out '{out}' is not empty and holds no earlier pps3 report; pass --force to write into it"
        )
    params = load_params(args)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output folder '{out}': {exc.strerror or exc}") from None
    start = time.perf_counter()
    from comparisons.report.reproduce import build_report  # matplotlib, Pinocchio

    result = build_report(out, params, progress=_progress)
    for name, reason in result.skipped:
        print(f"pps3 reproduce: section {name} not included: {reason}", file=sys.stderr)
    for name, error in result.failed:
        print(f"pps3 reproduce: error: section {name} failed: {error}", file=sys.stderr)
    from comparisons.report.summary_text import at_a_glance

    print(at_a_glance(result.summary))
    print(f"pps3 reproduce: wrote {len(result.files)} files to {out}/ in {time.perf_counter() - start:.1f} s "
          f"({out / 'report.md'})", file=sys.stderr)
    return 0 if result.ok else 1
