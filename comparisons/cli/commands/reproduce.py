"""``pps3 reproduce``: the paper reproduction report (report.md, PNG and SVG figures, summary.json).

The report is built in a hidden folder beside DIR and swapped in only when complete
(:func:`closed_loop.io.folder.build_aside`): a run killed at any moment leaves the previous
report whole, never a mix of two runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from closed_loop.io.atomic import is_stdio
from closed_loop.io.folder import build_aside
from comparisons.cli import progress
from comparisons.cli.common import add_output_arguments, add_params_arguments, load_params
from comparisons.crosscheck.samplers import uniform
from comparisons.report.summary_text import at_a_glance
from pps3_pin.errors import InputError
from pps3_pin.mechanism.trajectory import paper_trajectory
from pps3_pin.mechanism.workspace import check_workspace


NAME = "reproduce"
HELP = (
    "reproduce the paper's Figures 6-16 and claims with the three engines (closed form, Pinocchio, MuJoCo) and "
    "write report.md, PNG and SVG figures and "
    "summary.json into DIR (default results/; DIR must be new or empty, or hold an earlier report, which "
    "--force replaces as a whole; a folder holding anything else is never replaced)"
)

def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_output_arguments(parser, "output folder (default: results)", required=False, metavar="DIR", stdout=False,
                         force="replace an earlier report in DIR", kind="folder")
    parser.set_defaults(output="results")
    add_params_arguments(parser)


def earlier_report(out: Path) -> bool:
    """True when ``out`` holds a report written by ``pps3 reproduce`` and nothing else: a summary.json whose
    ``files`` list every entry of the folder (it may be replaced with ``--force``)."""
    try:
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not (isinstance(summary, dict) and {"validation", "stiffness_sweep", "files"} <= summary.keys()):
        return False
    listed = summary["files"]
    return isinstance(listed, list) and {p.name for p in out.iterdir()} <= {str(f) for f in listed}


def _replaceable(out: Path, force: bool) -> bool:
    """An empty folder may be filled; an earlier report replaced with ``--force``; nothing else."""
    return not any(out.iterdir()) or (force and earlier_report(out))


def _progress(i: int, n: int, text: str) -> None:
    """``build_report``'s progress (``text``: the section's title in words, then what it does now)."""
    progress.step(f"section {i}/{n}: {text}")


def run(args: argparse.Namespace) -> int:
    if is_stdio(args.output):
        raise InputError("--output '-': reproduce writes a folder, give its name")
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InputError(f"--output '{out}' exists and is not a folder")
    if out.is_dir() and not _replaceable(out, args.force):
        if earlier_report(out):
            raise InputError(f"--output '{out}' holds an earlier pps3 report; pass --force to replace it")
        raise InputError(f"--output '{out}' is not empty and holds no earlier pps3 report (nothing else is "
                         "replaced, even with --force); choose a new or an empty folder")
    params = load_params(args)
    check_workspace(paper_trajectory(params).qa, params, what="paper trajectory sample")

    uniform(1, params)  # a workspace too small to sample: one line now, not a failed section later
    start = time.perf_counter()
    with build_aside(out, lambda p: _replaceable(p, args.force), "--output folder", parents=True) as build:
        progress.step("loading Pinocchio and matplotlib ...")
        from comparisons.report.reproduce import build_report, section_title  # matplotlib, Pinocchio

        result = build_report(build, params, progress=_progress)
    for name, reason in result.skipped:
        progress.step(f"section {section_title(name)} not included: {reason}")
    for name, error in result.failed:
        progress.step(f"error: section {section_title(name)} failed: {error}")

    print(at_a_glance(result.summary))
    progress.step(f"wrote {len(result.files)} files to {out}/ in {time.perf_counter() - start:.1f} s "
                  f"({out / 'report.md'})")
    sys.stdout.flush()
    return 0 if result.ok else 1
