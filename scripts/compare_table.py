"""Print the README's table of ``closed-loop compare`` results (see ``scripts/compare-table``)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: (model, extra arguments): the fixtures (the SPMs, CAD-like with axes 1e-7 m apart, judged at their default
#: 1e-6), the 3PPS with its closed form as a user model, at 1e-12
FIXTURES = [(ROOT / "tests" / "fixtures" / "closed_loop" / f"{name}.xml", ())
            for name in ("delta", "fivebar", "leg", "floating", "spm", "spm_cad")] + [
    (ROOT / "urdf" / "pps3.urdf", ("--model", "pps3_pin.engines.closed_loop_user:model", "--tolerance", "1e-12"))]
QUANTITIES = ("inverse_dynamics", "forward_dynamics", "mass_matrix", "dependent_positions")


def measure(st: dict) -> float:
    """The number a quantity is judged by: its ``"relative"`` (for forward dynamics, in force), or the absolute
    error of a quantity judged absolutely (the closure residual)."""
    return st["max_abs"] if st["judged"] == "absolute" else st["relative"]


def approximate(result: dict, pair: dict) -> bool:
    """Whether an engine of ``pair`` declares an accuracy of its own (lagrange's differences): such pairs get a
    column of their own, so that the exact engines' figures stay visible beside them."""
    return any(result["engine_details"][e]["accuracy"] > 0 for e in pair["engines"])


def row(model: Path, extra: tuple[str, ...], samples: int, seed: int, folder: Path) -> str:
    out = folder / f"{model.stem}-{abs(hash(str(model)))}.json"
    note = f" ({' '.join(extra)})" if extra else ""
    argv = ["closed-loop", "compare", str(model), "--samples", str(samples), "--seed", str(seed), "-o", str(out), *extra]
    done = subprocess.run([str(ROOT / ".venv" / "bin" / argv[0]), *argv[1:]], capture_output=True, text=True)
    if done.returncode == 2 or not out.exists():
        return f"| `{model.name}`{note} | refused: {done.stderr.strip()} | | | | | | | |"
    result = json.loads(out.read_text())

    exact = [p for p in result["pairs"] if not approximate(result, p)]
    worst = {q: max((measure(p["quantities"][q]) for p in exact if q in p["quantities"]), default=None)
             for q in QUANTITIES}
    declared = max((measure(st) for p in result["pairs"] if approximate(result, p)
                    for key, st in p["quantities"].items() if key in QUANTITIES[:3]), default=None)
    cells = " | ".join("-" if v is None else f"{v:.1e}" for v in [*worst.values(), declared])
    verdict = f"{'passes' if result['passes'] else 'FAILS'} at {result['tolerance']:g}"
    odd = result.get("odd_one_out")
    if odd:
        verdict += f" ({odd['text']})"
    return f"| `{model.name}`{note} | {len(result['engines'])} | {result['rejected']} | {cells} | {verdict} (exit {done.returncode}) |"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="scripts/compare-table", description=__doc__)
    parser.add_argument("models", nargs="*", type=Path, help="URDF (+ sidecar) or MJCF files (default: the fixtures)")
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print(f"`closed-loop compare MODEL --samples {args.samples} --seed {args.seed}` (extra arguments after the name); "
          "largest relative error over every pair of exact engines, forward dynamics in force; the last column: "
          "the largest of the pairs of an engine that declares its own accuracy (lagrange, 1e-8), over inverse and "
          "forward dynamics and the mass matrix:\n")
    print("| model | engines | rejected | inverse dynamics | forward dynamics | mass matrix | dependent positions | "
          "lagrange pairs | verdict |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for model, extra in [(m, ()) for m in args.models] or FIXTURES:
            print(row(model, extra, args.samples, args.seed, Path(folder)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
