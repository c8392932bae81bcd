"""Entry point of the ``closed-loop`` command line (also ``python -m closed_loop.cli``).

The policy is the one both command lines share, :class:`closed_loop.io.cli.CommandLine`: bad input
(flags, files, models, samples that cannot be assembled: :class:`closed_loop.ClosedLoopError`;
unreadable inputs, unwritable outputs: :class:`closed_loop.io.CliIOError`) prints exactly one line
on stderr and exits with status 2; SIGINT and SIGTERM end a command with one line and status 130 or
143, no temporary file left; library chatter on stderr (a parser's warnings written by C++ code,
numpy floating-point warnings, log records) is silenced while a command runs, so that the one line is
the only one; a reader of standard output that stops early (``| head``) ends the command quietly with
status 141. The sub-commands (:mod:`closed_loop.cli.commands`, numpy and Pinocchio) are imported only
once a command is parsed, after the signal handlers are in place.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from closed_loop.errors import ClosedLoopError
from closed_loop.io import CliIOError
from closed_loop.io.cli import CommandLine, OneLineParser, VersionAction
from closed_loop.cli.arguments import add_model_arguments
from closed_loop.io.roles import input_argument, output_argument

COLUMNS_HELP = """\
CSV columns (header row required, SI units; J = joint name, see 'closed-loop info MODEL'):
  q_J      m or rad            position of an independent coordinate
  dq_J     m/s or rad/s        its velocity
  ddq_J    m/s^2 or rad/s^2    its acceleration
  tau_J    N or N m            the generalized force on it (forward-dynamics reads the actuated ones)
  t        s                   optional, carried through
A floating base J has q_J_0..q_J_6 (x y z, quaternion x y z w) and dq_J_0..dq_J_5 (linear, angular
velocity in its own frame). Extra columns are ignored; rows are written in input order; '-' is
standard input or output."""


#: the longest silence of a long closed-loop command, s (:class:`closed_loop.io.cli.Heartbeat`)
HEARTBEAT_S = 5.0


def get_argument_parser() -> argparse.ArgumentParser:
    from closed_loop.cli import commands, compare

    parser = OneLineParser(prog="closed-loop", description="Closed-loop mechanisms on Pinocchio (SI units).",
                     epilog=COLUMNS_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action=VersionAction, package="closed_loop")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    specs = (
        ("info", commands.info, "joints, actuated / independent / free coordinates, closure rows and rank"),
        ("inverse-dynamics", commands.inverse_dynamics,
         "tau_J (N or N m) of every independent coordinate from q_J, dq_J, ddq_J (m or rad, per s, per s^2)"),
        ("forward-dynamics", commands.forward_dynamics,
         "ddq_J of every independent coordinate from q_J, dq_J and tau_J of every actuated one"),
    )
    for name, run, text in specs:
        p = sub.add_parser(name, help=text, description=text, epilog=None if name == "info" else COLUMNS_HELP,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        add_model_arguments(p)
        if name == "info":
            output_argument(p, "--json", metavar="FILE.json",
                            help="also write the structure as JSON; '-' writes only the JSON, to standard output")
        else:
            input_argument(p, "-i", "--input", required=True, metavar="IN.csv",
                           help="input samples (CSV with a header row, SI units; extra columns are ignored, "
                                "a t column (s) is carried through); '-' reads standard input")
            output_argument(p, "-o", "--output", "--out", dest="output", required=True, metavar="OUT.csv",
                            help="output CSV, rows in input order; '-' writes to standard output")
        p.add_argument("--force", action="store_true", help="overwrite an output file that exists")
        p.set_defaults(_run=run)
    compare.add_parser(sub)
    from closed_loop.cli import simulate, view

    for module in (simulate, view):  # commands that declare their own flags
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        add_model_arguments(p)
        module.add_arguments(p)
        p.add_argument("--force", action="store_true", help="overwrite an output file that exists")
        p.set_defaults(_run=module.run)
    return parser


#: the policy of this command line (:class:`closed_loop.io.cli.CommandLine`): bad input is a
#: :class:`closed_loop.ClosedLoopError` (models, samples) or a :class:`closed_loop.io.CliIOError` (files)
COMMAND_LINE = CommandLine("closed-loop", get_argument_parser, (ClosedLoopError, CliIOError), quiet=True,
                           memory_hint="give fewer rows at a time", heartbeat_s=HEARTBEAT_S)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``closed-loop`` command; its exit status."""
    return COMMAND_LINE.main(argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
