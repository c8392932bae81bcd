"""Print the README's table of ``closed-loop compare`` results (see ``scripts/compare-table``)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: (model, extra arguments): the fixtures (the SPMs, CAD-like with axes 1e-7 m apart, judged at the default 1e-9
#: like every model), the 3PPS with its closed form as a user model, at 1e-12
FIXTURES = [(ROOT / "tests" / "fixtures" / "closed_loop" / f"{name}.xml", ())
            for name in ("delta", "fivebar", "leg", "floating", "spm", "spm_cad")] + [
    (ROOT / "tests" / "fixtures" / "mjcf" / name, ())  # what published models need: S-S rods, a free body held at two points, static welds ...
    for name in ("ss_hexapod.xml", "two_point_pendulum.xml", "static_weld.xml", "missing_mesh.xml", "rewrites.urdf")] + [
    (ROOT / "urdf" / "pps3.urdf", ("--model", "pps3_pin.engines.closed_loop_user:model", "--tolerance", "1e-12"))] + [
    # couplings and fixed tendons (docs/notes/couplings-and-tendons.md)
    (ROOT / "tests" / "fixtures" / "mjcf" / f"{name}.xml", ()) for name in ("gear_coupling", "tendon_actuator",
                                                                          "tendon_equality")] + [
    (ROOT / "tests" / "fixtures" / "closed_loop" / "mimic_gripper.urdf", ())] + [
    # rods with a ball at each end written in URDF (balls as sidecar rewrites, and the same by hand as revolutes)
    (ROOT / "tests" / "fixtures" / "closed_loop" / f"{name}.urdf", ()) for name in ("ss_rods", "ss_rods_hinges")]
QUANTITIES = ("inverse_dynamics", "forward_dynamics", "mass_matrix", "dependent_positions")


def measure(st: dict) -> float:
    """The number a quantity is judged by: its ``"relative"`` (for forward dynamics, in force), or the absolute
    error of a quantity judged absolutely (the closure residual)."""
    return st["max_abs"] if st["judged"] == "absolute" else st["relative"]


def approximate(result: dict, pair: dict) -> bool:
    """Whether an engine of ``pair`` declares an accuracy of its own (lagrange's differences): such pairs get a
    column of their own, so that the exact engines' figures stay visible beside them."""
    return any(result["engine_details"][e]["accuracy"] > 0 for e in pair["engines"])


def read_list(path: Path) -> list[tuple[Path, tuple[str, ...], str | None]]:
    """The models of a TOML list (kept outside the repository, e.g. for models other projects publish)::

        [[models]]
        path = "example-parallel-robots/robots/robot_delta/robot.urdf"   # relative to the list's folder
        args = ["--loops", "robot_delta.loops.toml", "--span", "0.2"]     # optional, extra compare arguments
        label = "g_robot_delta.urdf"                                     # optional, the name in the table

    Relative paths in ``path`` and in the arguments that follow ``--loops`` are taken from the list's folder."""
    try:
        spec = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SystemExit(f"scripts/compare-table: cannot read the model list '{path}': {exc}") from None
    out = []
    for i, entry in enumerate(spec.get("models", [])):
        unknown = sorted(set(entry) - {"path", "args", "label"})
        if "path" not in entry or unknown:
            raise SystemExit(f"scripts/compare-table: '{path}' models[{i}]: needs 'path' (and only 'args', 'label')")
        args = [str(a) for a in entry.get("args", [])]
        args = [str(path.parent / a) if k and args[k - 1] == "--loops" else a for k, a in enumerate(args)]
        out.append((path.parent / entry["path"], tuple(args), entry.get("label")))
    return out


def row(model: Path, extra: tuple[str, ...], samples: int, seed: int, folder: Path, label: str | None = None) -> str:
    out = folder / f"{model.stem}-{abs(hash(str(model)))}.json"
    shown = [a if not a.startswith("/") else Path(a).name for a in extra]
    note = f" ({' '.join(shown)})" if extra else ""
    name = label or (f"{model.parent.name}/{model.name}" if model.stem == "robot" else model.name)  # robot.urdf
    argv = ["closed-loop", "compare", str(model), "--samples", str(samples), "--seed", str(seed), "-o", str(out), *extra]
    done = subprocess.run([str(ROOT / ".venv" / "bin" / argv[0]), *argv[1:]], capture_output=True, text=True)
    if done.returncode == 2 or not out.exists():
        return f"| `{name}`{note} | refused: {done.stderr.strip().splitlines()[-1] if done.stderr.strip() else ''} | | | | | | | |"
    result = json.loads(out.read_text())

    exact = [p for p in result["pairs"] if not approximate(result, p)]
    worst = {q: max((measure(p["quantities"][q]) for p in exact if q in p["quantities"]), default=None)
             for q in QUANTITIES}
    declared = max((measure(st) for p in result["pairs"] if approximate(result, p)
                    for key, st in p["quantities"].items() if key in QUANTITIES[:3]), default=None)
    cells = " | ".join("-" if v is None else f"{v:.1e}" for v in [*worst.values(), declared])
    verdict = f"{'passes' if result['passes'] else 'FAILS'} at {result['tolerance']:g}"
    left_out = [k for k, why in result["skipped_engines"].items() if not why.startswith("only for MJCF")]
    if left_out:
        verdict += f" without {', '.join(left_out)}"
    odd = result.get("odd_one_out")
    if odd:
        verdict += f" ({odd['text']})"
    return f"| `{name}`{note} | {len(result['engines'])} | {result['rejected']} | {cells} | {verdict} (exit {done.returncode}) |"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="scripts/compare-table", description=__doc__)
    parser.add_argument("models", nargs="*", type=Path, help="URDF (+ sidecar) or MJCF files (default: the fixtures)")
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--list", type=Path, action="append", default=[], metavar="MODELS.toml",
                        help="a TOML list of models with per-model extra arguments (see read_list); repeatable")
    args = parser.parse_args(argv)
    print(f"`closed-loop compare MODEL --samples {args.samples} --seed {args.seed}` (extra arguments after the name); "
          "largest relative error over every pair of exact engines, forward dynamics in force; the last column: "
          "the largest of the pairs of an engine that declares its own accuracy (lagrange, 1e-8), over inverse and "
          "forward dynamics and the mass matrix:\n")
    print("| model | engines | rejected | inverse dynamics | forward dynamics | mass matrix | dependent positions | "
          "lagrange pairs | verdict |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        models = [(m, (), None) for m in args.models] + [x for f in args.list for x in read_list(f)]
        counts = {"pass": 0, "fail": 0, "refused": 0}
        for model, extra, label in models or [(m, e, None) for m, e in FIXTURES]:
            line = row(model, extra, args.samples, args.seed, Path(folder), label)
            counts["refused" if "| refused: " in line else "pass" if "| passes at " in line else "fail"] += 1
            print(line, flush=True)
    print(f"\n{sum(counts.values())} models: {counts['pass']} pass, {counts['fail']} fail, "
          f"{counts['refused']} refused in one line")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
