"""Print the README's table of ``closed-loop compare`` results (see ``scripts/compare-table``)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: (model, extra arguments): the fixtures (the SPMs, CAD-like with axes 1e-7 m apart, judged at the default 1e-9
#: like every model), the 3PPS with its closed form as a user model, at 1e-12
FIXTURES = [(ROOT / "tests" / "fixtures" / "closed_loop" / f"{name}.xml", ())
            for name in ("delta", "fivebar", "leg", "floating", "spm", "spm_cad")] + [
    (ROOT / "urdf" / "pps3.urdf", ("--model", "pps3_pin.engines.closed_loop_user:model", "--tolerance", "1e-12"))]
QUANTITIES = ("inverse_dynamics", "forward_dynamics", "mass_matrix", "dependent_positions")


def measure(st: dict) -> float:
    """The number a quantity is judged by: relative error, or relative error in force for forward dynamics."""
    if st["judged"] == "force_equivalent":
        return st["force_equivalent"]["relative"]
    return st["relative"] if st["judged"] == "relative" else st["max_abs"]


def row(model: Path, extra: tuple[str, ...], samples: int, seed: int, folder: Path) -> str:
    out = folder / f"{model.stem}-{abs(hash(str(model)))}.json"
    note = f" ({' '.join(extra)})" if extra else ""
    name = f"{model.parent.name}/{model.name}" if model.stem == "robot" else model.name  # placo's robot.urdf
    argv = ["closed-loop", "compare", str(model), "--samples", str(samples), "--seed", str(seed), "-o", str(out), *extra]
    done = subprocess.run([str(ROOT / ".venv" / "bin" / argv[0]), *argv[1:]], capture_output=True, text=True)
    if done.returncode == 2 or not out.exists():
        return f"| `{name}`{note} | refused: {done.stderr.strip()} | | | | | | |"
    result = json.loads(out.read_text())

    worst = {q: max((measure(p["quantities"][q]) for p in result["pairs"] if q in p["quantities"]), default=None)
             for q in QUANTITIES}
    cells = " | ".join("-" if v is None else f"{v:.1e}" for v in worst.values())
    verdict = f"{'passes' if result['passes'] else 'FAILS'} at {result['tolerance']:g}"
    return f"| `{name}`{note} | {len(result['engines'])} | {result['rejected']} | {cells} | {verdict} (exit {done.returncode}) |"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="scripts/compare-table", description=__doc__)
    parser.add_argument("models", nargs="*", type=Path, help="URDF (+ sidecar) or MJCF files (default: the fixtures)")
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print(f"`closed-loop compare MODEL --samples {args.samples} --seed {args.seed}` (extra arguments after the name); "
          "largest relative error over every pair, forward dynamics in force:\n")
    print("| model | engines | rejected | inverse dynamics | forward dynamics | mass matrix | dependent positions | "
          "verdict |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for model, extra in [(m, ()) for m in args.models] or FIXTURES:
            print(row(model, extra, args.samples, args.seed, Path(folder)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
