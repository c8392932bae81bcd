"""Entry point of the ``pps3`` command line.

Each sub-command lives in :mod:`pps3_cli.commands` as a module with ``NAME``,
``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``; heavy imports
(Pinocchio, matplotlib, meshcat) happen inside ``run`` so that ``pps3 --help``
stays fast. Errors of pps3-pin (:class:`pps3_pin.errors.Pps3Error`) and bad flags
print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from pps3_pin.errors import Pps3Error

#: Sub-command modules, in the order ``pps3 --help`` lists them.
COMMANDS = (
    "params",
    "trajectory",
    "inverse_dynamics",
    "urdf",
    "compare",
    "reproduce",
    "simulate",
    "bench",
    "view",
    "export_c",
)

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit with status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def get_argument_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pps3", description="Dynamics of the 3PPS parallel kinematic mechanism (SI units).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        module = importlib.import_module(f"pps3_cli.commands.{name}")
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = get_argument_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except Pps3Error as exc:
        print(f"pps3 {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"pps3 {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
