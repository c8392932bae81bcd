r"""``closed-loop compare MODEL``: every engine of a mechanism on the same workspace samples, every pair compared.

Engines: the built-in ones of the registry (:data:`closed_loop.engines.registry.ENGINES`, whose
names, summaries and tests of whether an engine applies this command reads), and user models
``--model FILE.py:NAME`` / ``--model package.module:NAME`` (:mod:`closed_loop.engines.user`). The samples: ``--samples`` draws of
every independent coordinate uniform in its reference value +- ``--span`` (m or rad, clipped to the
joint limits), velocities +- ``--velocity``, accelerations +- ``--acceleration``, seeded by ``--seed``;
samples the loops cannot reach, where they are near-singular, or whose way from the reference nears a
singular closure are rejected and counted.

Exit status 0 when every pair agrees within ``--tolerance`` (relative, forward dynamics in the force its
difference amounts to; the closure residual absolute, m or rad; default 1e-9 for every model), 1 when a
pair does not, 2 on bad input (one line on stderr). ``-o FILE.json`` writes the
result (``-`` standard output: then only the JSON is printed), ``--errors FILE.csv`` one row per sample
with its largest error per pair and quantity; both atomically, an existing file only with ``--force``.

User models run behind a fence (:mod:`closed_loop.engines.fence`): their ``sys.exit``, prints and answers
that are not real numbers are one line naming them, and the comparison runs in a child process whose
result the command waits for, so a model that ends its process (``os._exit``, a crash) never gives exit 0.
"""

from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np

from closed_loop.cli.arguments import add_model_arguments
from closed_loop.engines.registry import ENGINES
from closed_loop.io.atomic import check_output, open_output, write_text
from closed_loop.compare.judged import not_compared_lines
from closed_loop.io.cli import Fraction
from closed_loop.io.roles import input_argument, output_argument

HELP = "every engine on the same workspace samples, every pair compared (exit 1 if a pair disagrees)"
DESCRIPTION = (
    f"Every engine that applies ({'; '.join(f'{n}: {e.summary}' for n, e in ENGINES.items())}) "
    "and your own models (--model FILE.py:NAME) on the same workspace samples: each independent "
    "coordinate uniform in its reference value +- SPAN (m or rad, clipped to the joint limits), velocities "
    "+- V, accelerations +- A (a ball inside a loop moves mostly along its free directions); unreachable or "
    "near-singular samples, samples whose way from the reference nears a singular closure, and samples an "
    "engine cannot assemble are rejected and counted by reason. Every "
    "pair is compared on inverse and forward dynamics, the reduced mass matrix, the dependent positions (where "
    "each body's mass is: centre of mass and inertia, whatever the joint angles' representation) and the "
    "closure residual; forward dynamics is judged by the generalized force its difference amounts to "
    "(M~ times the difference of accelerations, relative to the forces), since accelerations inherit the "
    "condition number of M~. An engine that declares its own accuracy has its pairs judged against it when "
    "it is above the tolerance. "
    "Exit status 0 when every pair is within the tolerance, 1 when one is not, 2 on bad input."
)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


#: the largest --seed (numpy's generators take any non-negative integer; a signed 64-bit range, as elsewhere)
SEED_MAX = 2**63 - 1


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"must be 0..{SEED_MAX}, got {value}")
    return value


def _bounded(name: str, low: float, high: float):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(value) and low <= value <= high):
            raise argparse.ArgumentTypeError(f"{name} must be in [{low:g}, {high:g}], got {text}")
        return value

    return parse


def add_parser(sub) -> None:
    """Register ``compare`` on the sub-command parsers ``sub`` of ``closed-loop``."""
    p = sub.add_parser("compare", help=HELP, description=DESCRIPTION)
    add_model_arguments(p)
    p.add_argument("--engines", metavar="E,E...",
                   help=f"built-in engines, comma-separated: {', '.join(ENGINES)} "
                        "(default: every one that applies to MODEL; 'none' for user models only)")
    input_argument(p, "--model", dest="user_models", path=user_model_file, action="append", default=[], metavar="SPEC",
                   help="a user model FILE.py:NAME or package.module:NAME (repeatable); NAME() or NAME(mech) "
                        "returns an object with inverse_dynamics(q, dq, ddq) and optionally "
                        "forward_dynamics(q, dq, tau), mass_matrix(q)")
    p.add_argument("--samples", type=_positive_int, default=100, metavar="N", help="samples to draw (default 100, at most 1e6)")
    p.add_argument("--seed", type=_seed, default=0, metavar="S", help=f"random seed, 0..{SEED_MAX} (default 0)")
    p.add_argument("--span", type=_bounded("--span", 0.0, 10.0), default=0.3, metavar="M_OR_RAD",
                   help="half-width of the draw around the reference, m or rad (default 0.3)")
    p.add_argument("--velocity", type=_bounded("--velocity", 0.0, 1e3), default=1.0, metavar="PER_S",
                   help="half-width of the velocity draw, m/s or rad/s (default 1)")
    p.add_argument("--acceleration", type=_bounded("--acceleration", 0.0, 1e5), default=5.0, metavar="PER_S2",
                   help="half-width of the acceleration draw, m/s^2 or rad/s^2 (default 5)")
    p.add_argument("--tolerance", type=_bounded("--tolerance", 0.0, 1.0), default=None, metavar="T",
                   help="largest relative error of a pair (the closure residual: absolute, m or rad; default 1e-9, "
                        "for every model)")
    output_argument(p, "-o", "--output", "--out", dest="output", metavar="FILE.json",
                    help="write the result as JSON ('-': only the JSON, to standard output)")
    output_argument(p, "--errors", metavar="FILE.csv",
                    help="per-sample errors: one row per sample, one column per pair and quantity")
    p.add_argument("--jobs", type=_positive_int, default=None, metavar="N",
                   help="processes to split the samples over (default: every core); results do not depend on it")
    p.add_argument("--force", action="store_true", help="overwrite output files that exist")
    p.set_defaults(_run=run)


def user_model_file(spec: str) -> str | None:
    """The file of the user model ``spec``: ``FILE.py`` of ``FILE.py:NAME``, the source of a top-level module
    ``module:NAME`` (found without importing it; a ``package.module`` is left out: finding it would run the
    package's code)."""
    where = spec.rpartition(":")[0]
    if where.endswith(".py") or "/" in where or os.sep in where:
        return where
    if where.isidentifier():
        from importlib.machinery import PathFinder

        found = PathFinder.find_spec(where)
        if found is not None and found.origin and os.path.isfile(found.origin):
            return found.origin
    return None


def _engine_names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    return [] if names == ["none"] else names


def summary(result: dict) -> str:
    """The result as a few lines of text: per pair and quantity the relative (or absolute) error and verdict."""
    lines = [f"{result['samples']['accepted']} samples ({result['rejected']} rejected), engines: "
             f"{', '.join(result['engines'])}; tolerance {result['tolerance']:g}"]
    for name, why in result["skipped_engines"].items():
        lines.append(f"  {name} left out: {why}")
    for note in result.get("notes", []):
        lines.append(f"  note: {note}")
    for pair in result["pairs"]:
        bounds = {f"judged against {st['tolerance']:g}: {st['tolerance_from']}"
                  for st in pair["quantities"].values() if "tolerance" in st}
        lines.append(f"{pair['error']}: {'passes' if pair['passes'] else 'FAILS'}"
                     + "".join(f" ({b})" for b in sorted(bounds)))
        for key, st in pair["quantities"].items():
            measure = st.get("relative") if st["judged"] != "absolute" else st.get("max_abs")  # the judged figure
            text = "not finite" if measure is None else f"{measure:.2e}"
            unit = "relative" if st["judged"] != "absolute" else st["unit"]
            force = st.get("force_equivalent")
            if force is not None:  # judged in force: say so, with the acceleration error beside it
                text += " relative in force"
                acc = st.get("acceleration_relative")
                acc_text = ("accelerations zero to rounding, no relative figure" if st.get("accelerations_zero_to_rounding")
                            else f"accelerations {'not finite' if acc is None else f'{acc:.2e}'} relative")
                unit = f"({acc_text}, cond M~ up to {force['mass_matrix_condition_max']:.1e})"
            worst = st.get("worst")
            where = f" (worst: sample {worst['sample']}, {worst['component']})" if worst else ""
            lines.append(f"  {key.replace('_', ' '):<20} {text} {unit}{where}{'' if st['passes'] else '  <- over'}")
        lines += not_compared_lines(pair)
    odd = result.get("odd_one_out")
    left_out = sorted(result["skipped_engines"])
    without = f" (without {', '.join(left_out)}: left out, see above)" if left_out else ""
    lines.append(("passes" if result["passes"] else
                  f"FAILS: {odd['text'] if odd else 'a pair disagrees beyond the tolerance'}") + without)
    return "\n".join(lines) + "\n"


def run(args) -> int:
    """The ``compare`` command (see the module docstring)."""
    import closed_loop
    from closed_loop.compare import build_engines, default_tolerance, evaluate_pairs, load_for_comparison, sample
    from closed_loop.cli.commands import load, stage

    if args.samples > 1_000_000:
        raise closed_loop.ClosedLoopError(f"--samples must be at most 1e6, got {args.samples}")
    for flag, path in (("--output", args.output), ("--errors", args.errors)):
        if path is not None and path != "-":
            check_output(path, args.force, flag)
    if args.errors == "-" and args.output == "-":
        raise closed_loop.ClosedLoopError("--output and --errors cannot both be standard output")
    mech = load_for_comparison(args.model, args.loops, load(args))  # read as every command reads it, then tightened
    stage(args, f"drawing {args.samples} workspace samples")
    samples = sample(mech, args.samples, args.seed, args.span, args.velocity, args.acceleration)
    bar = Fraction(args.tell, f"{len(samples)} samples on every engine", len(samples))
    jobs = args.jobs or os.cpu_count() or 1
    tolerance = default_tolerance(mech) if args.tolerance is None else args.tolerance

    stage(args, f"{len(samples)} samples on every engine")

    def work(progress):
        engines, skipped = build_engines(mech, args.model, _engine_names(args.engines), args.user_models)
        checked = evaluate_pairs(mech, engines, samples, args.seed, args.span, args.velocity, args.acceleration,
                                 tolerance, jobs, progress, skipped)
        errors = None if args.errors is None else checked.errors_table(mech.independent_q_names,
                                                                        mech.independent_coordinates)
        return dict(checked.result), errors

    if args.user_models:  # their code runs in a child process: only one that finished gives the verdict
        from closed_loop.engines.fence import run_apart

        result, errors = run_apart(work, bar.update, error=closed_loop.UserModelError)
    else:
        result, errors = work(bar.update)
    if errors is not None:
        header, rows = errors
        with open_output(args.errors, args.force, "--errors") as fh:
            fh.write(",".join(f'"{h}"' if "," in h else h for h in header) + "\n")
            np.savetxt(fh, rows, delimiter=",", fmt="%.17g")
    result["model"] = args.model
    if args.output is not None:
        write_text(args.output, json.dumps(result, indent=2) + "\n", args.force, "--output")
    if args.output != "-":
        write_text("-", summary(result))
    return 0 if result["passes"] else 1
