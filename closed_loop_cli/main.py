"""Entry point of the ``closed-loop`` command line (also ``python -m closed_loop_cli``).

Bad input (flags, files, models, samples that cannot be assembled) prints exactly one line on
stderr and exits with status 2. Library chatter on stderr (e.g. a parser's warnings written by
C++ code) is silenced while a command runs, so that the one line is the only one.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from collections.abc import Iterator, Sequence

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit with status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def get_argument_parser() -> argparse.ArgumentParser:
    from . import commands

    parser = _Parser(prog="closed-loop", description="Closed-loop mechanisms on Pinocchio (SI units).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    model_help = "a .urdf (sidecar NAME.loops.toml beside it unless --loops) or an MJCF .xml"
    specs = (
        ("info", commands.info, "joints, actuated / independent / free coordinates, closure rows and rank"),
        ("inverse-dynamics", commands.inverse_dynamics,
         "tau_J (N or N m) of every independent coordinate from q_J, dq_J, ddq_J (m or rad, per s, per s^2)"),
        ("forward-dynamics", commands.forward_dynamics,
         "ddq_J of every independent coordinate from q_J, dq_J and tau_J of every actuated one"),
    )  # fmt: skip
    for name, run, text in specs:
        p = sub.add_parser(name, help=text, description=text)
        p.add_argument("model", metavar="MODEL", help=model_help)
        p.add_argument("--loops", metavar="FILE", help="the loop sidecar of a URDF model (TOML)")
        if name == "info":
            p.add_argument("--json", metavar="FILE", help="also write the structure as JSON")
        else:
            p.add_argument("-i", "--input", required=True, metavar="IN.csv", help="input samples (CSV with a header)")
            p.add_argument("-o", "--output", required=True, metavar="OUT.csv", help="output CSV, rows in input order")
        p.add_argument("--force", action="store_true", help="overwrite an existing output")
        p.set_defaults(_run=run)
    return parser


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Send file descriptor 2 (C and C++ writes included) and Python warnings to nowhere."""
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    from closed_loop import ClosedLoopError

    from .files import CliError

    try:
        args = get_argument_parser().parse_args(argv)
    except SystemExit as exc:  # --help, or a bad flag (already reported in one line)
        return int(exc.code or 0)
    error = None
    try:
        with _quiet_stderr():
            status = int(args._run(args) or 0)
    except (ClosedLoopError, CliError) as exc:
        error = str(exc).replace("\n", " ")
    except KeyboardInterrupt:
        print(f"closed-loop {args.command}: interrupted", file=sys.stderr)
        return 130
    if error is not None:
        print(f"closed-loop {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
