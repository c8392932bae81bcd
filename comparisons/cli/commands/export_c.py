"""``pps3 export-c``: dependency-free C99 of the closed-form dynamics for a real-time controller.

The two files are written into a folder built aside and swapped in once complete
(:func:`closed_loop.io.folder.build_aside`), so a killed run never leaves one file without the other.
The folder must be new or empty, or hold an earlier export (only those two files), which ``--force``
replaces; a folder holding anything else is never replaced.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from closed_loop.io.atomic import is_stdio
from closed_loop.io.folder import build_aside
from closed_loop.io.roles import output_argument
from comparisons.cli.common import add_params_arguments, load_params
from pps3_pin.codegen import c as c_export
from pps3_pin.errors import InputError


NAME = "export-c"
HELP = (
    "write pps3_dynamics.h and pps3_dynamics.c (C99, parameters baked in, SI units): inverse and forward "
    "dynamics and the mass matrix, returning non-zero outside the workspace"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    output_argument(parser, "--output", "-o", "--out", dest="output", required=True, metavar="DIR", kind="folder",
                        help="a new or an existing empty folder (or an earlier export, with --force)")
    parser.add_argument("--force", action="store_true", help="replace an earlier export in DIR")
    add_params_arguments(parser)


#: the files an export writes
FILES = {"pps3_dynamics.h", "pps3_dynamics.c"}


def _empty(folder: Path) -> bool:
    return not any(folder.iterdir())


def _earlier_export(folder: Path) -> bool:
    """True when ``folder`` holds exactly the files of an export."""
    return {p.name for p in folder.iterdir()} == FILES and all((folder / n).is_file() for n in FILES)


def _replaceable(folder: Path, force: bool) -> bool:
    return _empty(folder) or (force and _earlier_export(folder))


def run(args: argparse.Namespace) -> int:
    out = Path(args.output)
    if is_stdio(args.output):
        raise InputError("--output '-': export-c writes a folder of two files, give its name")
    if out.exists() and not out.is_dir():
        raise InputError(f"output '{out}' exists and is not a folder")
    if not out.exists() and not out.parent.is_dir():
        raise InputError(f"cannot create output folder '{out}': '{out.parent}' is not an existing folder")
    if out.is_dir() and not _replaceable(out, args.force):
        if _earlier_export(out):
            raise InputError(f"output folder '{out}' is not empty: it holds an earlier export; pass --force to "
                             "replace it")
        raise InputError(f"output folder '{out}' is not empty (a new or an empty folder is required, or an "
                         "earlier export with --force)")
    params = load_params(args)
    with build_aside(out, lambda p: _replaceable(p, args.force), "--output folder") as build:
        names = [p.name for p in c_export.write(params, build)]
    print("wrote " + " and ".join(str(out / n) for n in names))
    return 0
