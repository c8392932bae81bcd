"""Options and checks shared by the sub-commands: parameters, stiffness, outputs, numbers.

The same flag means the same thing in every command: ``--params FILE.toml`` and
``--stiffness K`` (see :mod:`comparisons.cli.units`) on every command that computes,
``-o/--output`` (alias ``--out``) and ``--force`` on every command that writes, ``-i/--input``
on every command that reads a CSV, ``-`` for standard input / output where the help offers
it, ``--model`` defaulting to ``closed-form``. No output may be one of the command's own
input files (:func:`check_output`), and ``--params`` must be a regular file.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from closed_loop.io.atomic import check_input
from closed_loop.io.atomic import check_output as _check_output
from closed_loop.io.roles import input_argument, output_argument
from pps3_pin.engines.registry import MODEL_NAMES
from pps3_pin.errors import InputError
from pps3_pin.mechanism.params import Params

from comparisons.cli import progress
from comparisons.cli.units import STIFFNESS_RANGE_N_PER_M, UnitError, parse_stiffness

STIFFNESS_HELP = (
    "flexure stiffness of the three legs (one value) or of legs 1,2,3 (three comma-separated values), "
    "with a unit: 10N/mm, 1e4N/m, 10kN/m; a bare number is N/m (range "
    f"{STIFFNESS_RANGE_N_PER_M[0]:g}..{STIFFNESS_RANGE_N_PER_M[1]:g} N/m); overrides --params"
)


def add_params_arguments(parser: argparse.ArgumentParser) -> None:
    """``--params FILE.toml`` and ``--stiffness K``."""
    input_argument(
        parser, "--params", metavar="FILE.toml", help="mechanism parameters (TOML, SI units; default: the paper's Table 1)"
    )
    parser.add_argument("--stiffness", metavar="K[N/mm|N/m]", help=STIFFNESS_HELP)


def add_model_argument(parser: argparse.ArgumentParser, help: str = "dynamic model") -> None:
    parser.add_argument("--model", choices=MODEL_NAMES, default="closed-form", help=f"{help} (default closed-form)")


def load_params(args: argparse.Namespace) -> Params:
    """The parameters the flags ask for: ``--params`` file (or Table 1), then ``--stiffness``."""
    path = getattr(args, "params", None)
    params = Params.from_toml(check_input(path, "--params")) if path else Params.paper()
    text = getattr(args, "stiffness", None)
    if text is not None:
        try:
            k = parse_stiffness(text)
        except UnitError as exc:
            raise InputError(str(exc)) from None
        progress.notice(k.notice)
        params = params.with_stiffness(k.per_leg())
    return params


def add_output_arguments(parser: argparse.ArgumentParser, what: str = "output CSV", required: bool = True,
                         metavar: str = "FILE.csv", stdout: bool = True,
                         force: str = "overwrite output files that exist", kind: str = "file") -> None:
    """``-o/--output`` (alias ``--out``; with ``stdout``, ``-`` = standard output; ``kind``: a file or a folder)
    and ``--force``."""
    output_argument(parser, "--output", "-o", "--out", dest="output", required=required, metavar=metavar, kind=kind,
                    help=f"{what}; '-' writes to standard output" if stdout else what)
    parser.add_argument("--force", action="store_true", help=force)


#: the flags of the pps3 commands that name an input file
INPUT_FLAGS = ("params", "input", "forces", "trajectory")


def input_files(args: argparse.Namespace) -> list[tuple[str, str | None]]:
    """(flag, path) of every input file the command was given."""
    return [(f"--{name}", getattr(args, name, None)) for name in INPUT_FLAGS]


def check_output(path: str | Path, force: bool, flag: str = "output", args: argparse.Namespace | None = None) -> Path:
    """Refuse a folder, an existing file without ``--force``, a dangling link, a missing or read-only folder,
    and (given ``args``) one of the command's own input files."""
    return _check_output(path, force, flag, input_files(args) if args is not None else ())


def parse_floats(text: str, n: int, flag: str) -> list[float]:
    """``"a,b,c"`` -> n finite floats, or an :class:`InputError` naming the flag."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != n:
        raise InputError(f"{flag} takes {n} comma-separated numbers, got {text!r}")
    try:
        if any("_" in p for p in parts):
            raise ValueError
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"{flag} takes {n} comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{flag} values must be finite, got {text!r}")
    return values
