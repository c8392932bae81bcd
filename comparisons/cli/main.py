"""Entry point of the ``pps3`` command line.

Each sub-command lives in :mod:`comparisons.cli.commands` as a module with ``NAME``,
``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``; the modules are imported
when the parser is built, after the signal handlers are in place, and import the heavy
optional back ends (Pinocchio, MuJoCo, matplotlib, meshcat) only inside ``run``, so that
``pps3 --help`` stays fast. The policy is the one both command lines share
(:class:`closed_loop.io.cli.CommandLine`): errors of pps3-pin (:class:`pps3_pin.errors.Pps3Error`),
of the general layer (:class:`closed_loop.ClosedLoopError`), of :mod:`closed_loop.io`
(:class:`closed_loop.io.CliIOError`: unreadable input, unwritable output) and bad flags print
one line on stderr and exit with status 2; SIGINT and SIGTERM one line and 130 or 143; no
library warning reaches stderr (the commands check their results for finiteness instead).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from closed_loop import ClosedLoopError
from closed_loop.io import CliIOError
from closed_loop.io.cli import CommandLine, OneLineParser, VersionAction, version
from comparisons.cli import progress
from comparisons.cli.columns import help_table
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

#: commands that read or write CSV: their --help ends with the column table
CSV_COMMANDS = ("trajectory", "inverse_dynamics", "simulate", "view")


class _Version(VersionAction):
    """``--version``: the version, and the closed-form kernel's back end (the kernel is imported only here)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from pps3_pin.closed_form import backends

        print(f"{parser.prog} ({self.distribution}) {version(self.distribution)}\n"
              f"closed-form kernel: {backends.backend_status()}")
        parser.exit()


def get_argument_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="pps3", description="Dynamics of the 3PPS parallel kinematic mechanism (SI units).",
                     epilog=help_table(), formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action=_Version, distribution="pps3-pin",
                        help="show the version and the closed-form kernel in use (compiled or numpy), and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for name in COMMANDS:
        module = importlib.import_module(f"comparisons.cli.commands.{name}")
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP,
                           epilog=help_table() if name in CSV_COMMANDS else None,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser



#: the policy of this command line (:class:`closed_loop.io.cli.CommandLine`)
COMMAND_LINE = CommandLine("pps3", get_argument_parser, (Pps3Error, ClosedLoopError, CliIOError),
                           memory_hint="ask for fewer samples, rows or frames",
                           on_start=progress.begin, on_error=progress.discard, on_end=progress.end)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``pps3`` command; its exit status."""
    return COMMAND_LINE.main(argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
