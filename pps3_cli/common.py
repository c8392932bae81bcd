"""Options and checks shared by several sub-commands."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from pps3_pin.errors import InputError
from pps3_pin.params import Params


def add_params_arguments(parser: argparse.ArgumentParser, stiffness: bool = True) -> None:
    """``--params FILE.toml`` and (optionally) ``--stiffness N_PER_M``."""
    parser.add_argument(
        "--params", metavar="FILE.toml", help="mechanism parameters (TOML, SI units; default: the paper's Table 1)"
    )
    if stiffness:
        parser.add_argument(
            "--stiffness",
            metavar="N_PER_M",
            type=float,
            help="set all three flexure stiffnesses, N/m (overrides the parameters)",
        )


def load_params(args: argparse.Namespace) -> Params:
    """The parameters the flags ask for: ``--params`` file (or Table 1), then ``--stiffness``."""
    params = Params.from_toml(args.params) if getattr(args, "params", None) else Params.paper()
    k = getattr(args, "stiffness", None)
    if k is not None:
        if not math.isfinite(k) or k < 0.0:
            raise InputError(f"--stiffness must be a finite value >= 0 N/m, got {k}")
        params = params.with_stiffness(k)
    return params


def add_output_arguments(parser: argparse.ArgumentParser, what: str = "output CSV") -> None:
    parser.add_argument("--output", "-o", required=True, metavar="FILE", help=what)
    parser.add_argument("--force", action="store_true", help="overwrite the output file if it exists")


def check_output(path: str | Path, force: bool) -> Path:
    """Refuse to overwrite an existing file without ``--force``; the folder must exist."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"output path '{path}' is a directory")
    if path.exists() and not force:
        raise InputError(f"output file '{path}' exists; pass --force to overwrite it")
    if not path.parent.is_dir():
        what = "is not a folder" if path.parent.exists() else "does not exist"
        raise InputError(f"output folder '{path.parent}' {what}")
    return path


def parse_floats(text: str, n: int, flag: str) -> list[float]:
    """``"a,b,c"`` -> n finite floats, or an :class:`InputError` naming the flag."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != n:
        raise InputError(f"{flag} takes {n} comma-separated numbers, got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"{flag} takes {n} comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{flag} values must be finite, got {text!r}")
    return values
