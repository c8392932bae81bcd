"""``pps3 compare``: the models (default: all three) side by side across the workspace, every pair."""

from __future__ import annotations

import argparse
import sys

from closed_loop.io.atomic import write_text
from closed_loop.io.roles import output_argument
from comparisons.cli import progress
from comparisons.cli.common import add_params_arguments, check_output, load_params
from comparisons.cli.units import bounded, format_stiffness
from comparisons.crosscheck.harness import FORCES, FORCE_TOLERANCE_N, compare_all, format_table
from comparisons.crosscheck.samplers import RateRanges, standard_set
from pps3_pin.engines.registry import MODEL_NAMES, get_model
from pps3_pin.errors import InputError


NAME = "compare"
HELP = (
    "compare the models (default: all of them, every pair) on random, grid, edge and zero-tilt "
    "workspace samples; print per-joint max/mean/RMS errors, exit 1 if the worst force "
    "disagreement of any pair exceeds --tolerance (N)"
)
#: accepted ranges of the numeric flags
SAMPLES_MAX = 1_000_000
VELOCITY_MAX_M_PER_S = 1e3
ACCELERATION_MAX_M_PER_S2 = 1e5
TOLERANCE_MAX_N = 1e6


def _model_list(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in MODEL_NAMES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown model {', '.join(bad) or repr(text)} "
                                         f"(choose from {', '.join(MODEL_NAMES)})")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--samples", type=bounded(int, 0, SAMPLES_MAX, ""), default=2000, metavar="COUNT",
                        help=f"uniform random workspace samples, 0..{SAMPLES_MAX:.0e} (default 2000), on top of the "
                        "grid, edge and zero-tilt samples")
    parser.add_argument("--seed", type=bounded(int, 0, 2**63 - 1, ""), default=0, metavar="SEED",
                        help="random seed, a whole number >= 0 (default 0)")
    parser.add_argument("--tolerance", type=bounded(float, 0.0, TOLERANCE_MAX_N, "N"), default=FORCE_TOLERANCE_N,
                        metavar="NEWTONS", help=f"largest accepted force disagreement, N, 0..{TOLERANCE_MAX_N:g} "
                        f"(default {FORCE_TOLERANCE_N:g})")
    parser.add_argument("--velocity", type=bounded(float, 0.0, VELOCITY_MAX_M_PER_S, "m/s"), default=0.2,
                        metavar="M_PER_S",
                        help=f"joint velocities drawn uniformly in [-V, V] m/s, V in 0..{VELOCITY_MAX_M_PER_S:g} "
                        "(default 0.2)")
    parser.add_argument("--acceleration", type=bounded(float, 0.0, ACCELERATION_MAX_M_PER_S2, "m/s^2"), default=5.0,
                        metavar="M_PER_S2",
                        help=f"joint accelerations drawn uniformly in [-A, A] m/s^2, A in "
                        f"0..{ACCELERATION_MAX_M_PER_S2:g} (default 5)")
    parser.add_argument("--models", nargs="+", type=_model_list, default=[list(MODEL_NAMES)], metavar="M[,M...]",
                        help=f"two or more models, comma-separated (default: {','.join(MODEL_NAMES)}); every pair "
                        "A, B in that order is compared, error = B - A")
    output_argument(parser, "--json", "-o", "--output", "--out", dest="json", metavar="FILE.json",
                        help="also write the full result as JSON; '-' writes it to standard output")
    parser.add_argument("--force", action="store_true", help="overwrite the JSON file if it exists")
    add_params_arguments(parser)


def run(args: argparse.Namespace) -> int:
    names = [n for group in args.models for n in group]
    if len(names) < 2:
        raise InputError(f"--models needs at least two models, got {','.join(names)}")
    params = load_params(args)
    if args.json:
        check_output(args.json, args.force, args=args)
    samples = standard_set(params, args.samples, args.seed, RateRanges(args.velocity, args.acceleration))
    progress.stage(f"building the models {', '.join(names)}")
    models = [(n, get_model(n, params)) for n in names]
    bar = progress.Fraction(f"comparing {', '.join(names)} on {len(samples)} samples", len(samples))
    result = compare_all(models, samples, progress=bar.update)
    out = sys.stderr if args.json == "-" else sys.stdout  # the JSON on standard output: the table beside it
    families = ", ".join(f"{n} {name}" for name, n in samples.families.items())
    print(f"models {', '.join(names)}: {len(samples)} samples ({families}; seed {args.seed}), "
          f"flexure stiffness {', '.join(f'{k:g}' for k in params.stiffness)} N/m ({format_stiffness(params.stiffness)}); "
          f"forward dynamics fed the {names[0]} forces", file=out)
    for pair in result.pairs:
        print(f"\n{pair.model_b} - {pair.model_a}:", file=out)
        print(format_table(pair), file=out)
        if pair.skipped:
            print(f"not compared (a model lacks it): {', '.join(pair.skipped)}", file=out)
        worst = pair.stats[FORCES]
        w = pair.worst_sample()
        print(f"worst force disagreement: {worst.worst:.3e} N ({worst.worst_component}, sample {w['index']}, "
              f"{w['family']}, qa = ({', '.join(f'{x:.6g}' for x in w['qa'])}) m); "
              f"tolerance {args.tolerance:g} N: {'PASS' if pair.passes(args.tolerance) else 'FAIL'}", file=out)
    ok = result.passes(args.tolerance)
    worst = result.worst_pair()
    print(f"\n{len(result.pairs)} pair(s), worst force disagreement {worst.worst():.3e} N "
          f"({worst.model_b} - {worst.model_a}); tolerance {args.tolerance:g} N: {'PASS' if ok else 'FAIL'}", file=out)
    if args.json:
        write_text(args.json, result.to_json(args.tolerance), args.force)
    return 0 if ok else 1
