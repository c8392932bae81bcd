"""``pps3 compare``: the models (default: all three) side by side across the workspace, every pair."""

from __future__ import annotations

import argparse
import math
import sys

from ..common import add_params_arguments, check_output, load_params

NAME = "compare"
HELP = (
    "compare the models (default: all of them, every pair) on random, grid, edge and zero-tilt "
    "workspace samples; print per-joint max/mean/RMS errors, exit 1 if the worst force "
    "disagreement of any pair exceeds --tolerance (N)"
)
#: On a terminal, the progress bar appears once a run has lasted this long, s.
PROGRESS_DELAY_S = 0.5


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {n}")
    return n


def _nonnegative(unit: str):
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number in {unit}, got {text!r}") from None
        if not (math.isfinite(x) and x >= 0.0):
            raise argparse.ArgumentTypeError(f"must be a finite value >= 0 {unit}, got {text!r}")
        return x

    return parse


def _model_list(text: str) -> list[str]:
    from pps3_pin.models import MODEL_NAMES

    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in MODEL_NAMES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown model {', '.join(bad) or repr(text)} "
                                         f"(choose from {', '.join(MODEL_NAMES)})")  # fmt: skip
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from comparisons.crosscheck.harness import FORCE_TOLERANCE_N
    from pps3_pin.models import MODEL_NAMES

    parser.add_argument("--samples", type=_count, default=2000, metavar="N",
                        help="uniform random workspace samples (default 2000), on top of the grid, edge and "
                        "zero-tilt samples")
    parser.add_argument("--seed", type=_count, default=0, metavar="S", help="random seed (default 0)")
    parser.add_argument("--tolerance", type=_nonnegative("N"), default=FORCE_TOLERANCE_N, metavar="N",
                        help=f"largest accepted force disagreement, N (default {FORCE_TOLERANCE_N:g})")
    parser.add_argument("--velocity", type=_nonnegative("m/s"), default=0.2, metavar="M_PER_S",
                        help="joint velocities drawn uniformly in [-V, V] m/s (default 0.2)")
    parser.add_argument("--acceleration", type=_nonnegative("m/s^2"), default=5.0, metavar="M_PER_S2",
                        help="joint accelerations drawn uniformly in [-A, A] m/s^2 (default 5)")
    parser.add_argument("--models", nargs="+", type=_model_list, default=[list(MODEL_NAMES)], metavar="M[,M...]",
                        help=f"two or more models, comma-separated (default: {','.join(MODEL_NAMES)}); every pair "
                        "A, B in that order is compared, error = B - A")
    parser.add_argument("--json", metavar="FILE", help="also write the full result as JSON")
    parser.add_argument("--force", action="store_true", help="overwrite the JSON file if it exists")
    add_params_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from comparisons.crosscheck.harness import FORCES, compare_all, format_table
    from comparisons.crosscheck.samplers import RateRanges, standard_set
    from pps3_pin.errors import InputError
    from pps3_pin.models import get_model

    names = [n for group in args.models for n in group]
    if len(names) < 2:
        raise InputError(f"--models needs at least two models, got {','.join(names)}")
    params = load_params(args)
    json_path = check_output(args.json, args.force) if args.json else None
    samples = standard_set(params, args.samples, args.seed, RateRanges(args.velocity, args.acceleration))
    models = [(n, get_model(n, params)) for n in names]
    bar = None
    if sys.stderr.isatty():  # long runs only: tqdm shows nothing before PROGRESS_DELAY_S
        from tqdm import tqdm

        bar = tqdm(total=len(samples), unit="sample", desc="pps3 compare", file=sys.stderr, leave=False,
                   delay=PROGRESS_DELAY_S)
    try:
        result = compare_all(models, samples, progress=bar.update if bar else None)
    finally:
        if bar is not None:
            bar.close()
    families = ", ".join(f"{n} {name}" for name, n in samples.families.items())
    print(f"models {', '.join(names)}: {len(samples)} samples ({families}; seed {args.seed}), "
          f"flexure stiffness {', '.join(f'{k:g}' for k in params.stiffness)} N/m; forward dynamics fed the "
          f"{names[0]} forces")
    for pair in result.pairs:
        print(f"\n{pair.model_b} - {pair.model_a}:")
        print(format_table(pair))
        if pair.skipped:
            print(f"not compared (a model lacks it): {', '.join(pair.skipped)}")
        worst = pair.stats[FORCES]
        w = pair.worst_sample()
        print(f"worst force disagreement: {worst.worst:.3e} N ({worst.worst_component}, sample {w['index']}, "
              f"{w['family']}, qa = ({', '.join(f'{x:.6g}' for x in w['qa'])}) m); "
              f"tolerance {args.tolerance:g} N: {'PASS' if pair.passes(args.tolerance) else 'FAIL'}")
    ok = result.passes(args.tolerance)
    worst = result.worst_pair()
    print(f"\n{len(result.pairs)} pair(s), worst force disagreement {worst.worst():.3e} N "
          f"({worst.model_b} - {worst.model_a}); tolerance {args.tolerance:g} N: {'PASS' if ok else 'FAIL'}")
    if json_path is not None:
        result.to_json(json_path, tolerance=args.tolerance)
    return 0 if ok else 1
