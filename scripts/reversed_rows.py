"""Print how far ``closed-loop inverse-dynamics`` on rows and on the same rows reversed differ (see
``scripts/reversed-rows``): the batch policy says a row's result does not depend on the other rows."""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

import closed_loop as cl
from closed_loop.cli.main import main as closed_loop_main
from compare_table import read_list  # scripts/ is on the path of a script run from it


def _write(path: Path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    rows = np.column_stack([columns[c] for c in names])
    path.write_text(",".join(names) + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n")


def _forces(path: Path) -> np.ndarray:
    data = np.genfromtxt(path, delimiter=",", names=True)
    return np.column_stack([data[n] for n in data.dtype.names if n.startswith("tau_")])


def both_ways(mech, model: Path, loops: Path | None, s, folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """(tau of the rows of samples ``s``, tau of the same rows reversed, put back in order) from
    ``closed-loop inverse-dynamics MODEL`` (N or N m, (n, ni)); a RuntimeError naming the run that exits non-zero."""
    cols = {**{f"q_{n}": s.q[:, k] for k, n in enumerate(mech.independent_q_names)},
            **{f"dq_{n}": s.dq[:, k] for k, n in enumerate(mech.independent_coordinates)},
            **{f"ddq_{n}": s.ddq[:, k] for k, n in enumerate(mech.independent_coordinates)}}
    _write(folder / "rows.csv", cols)
    _write(folder / "reversed.csv", {c: v[::-1] for c, v in cols.items()})
    extra = ["--loops", str(loops)] if loops else []
    for name in ("rows", "reversed"):
        code = closed_loop_main(["inverse-dynamics", str(model), *extra, "-i", str(folder / f"{name}.csv"),
                                 "-o", str(folder / f"{name}_tau.csv"), "--force"])
        if code:
            raise RuntimeError(f"the {name} rows fail (exit {code})")
    return _forces(folder / "rows_tau.csv"), _forces(folder / "reversed_tau.csv")[::-1]


def row(model: Path, loops: Path | None, samples: int, seed: int, folder: Path, label: str | None = None) -> str:
    shown = label or model.name
    try:
        mech = cl.load_path(model, loops)
    except cl.ClosedLoopError as exc:
        return f"| `{shown}` | - | refused: {str(exc).splitlines()[0]} |"
    if not mech.split.ni:
        return f"| `{shown}` | - | no independent coordinate (nothing moves: no rows to compare) |"
    s = cl.sample_workspace(mech, samples, seed=seed)
    try:
        tau, back = both_ways(mech, model, loops, s, folder)
    except RuntimeError as exc:
        return f"| `{shown}` | {len(s.q)} | {exc} |"
    relative = float(np.abs(tau - back).max() / max(np.abs(tau).max(), 1e-300)) if tau.size else 0.0
    return f"| `{shown}` | {len(s.q)} | {relative:.2g} |"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="scripts/reversed-rows", description=__doc__)
    parser.add_argument("models", nargs="*", type=Path, help="URDF (+ sidecar) or MJCF files")
    parser.add_argument("--loops", type=Path, action="append", default=[],
                        help="the sidecar of the URDF model of the same position (repeat per model; '-' for none)")
    parser.add_argument("--samples", type=int, default=24)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--list", type=Path, action="append", default=[], metavar="MODELS.toml",
                        help="a TOML list of models, as scripts/compare-table reads it (its --loops arguments are "
                             "used, the others ignored); repeatable")
    args = parser.parse_args(argv)
    loops = [None if str(x) == "-" else x for x in args.loops] + [None] * (len(args.models) - len(args.loops))
    models = [(m, x, None) for m, x in zip(args.models, loops)]
    for listed in args.list:
        for model, extra, label in read_list(listed):
            sidecar = Path(extra[extra.index("--loops") + 1]) if "--loops" in extra else None
            models.append((model, sidecar, label))
    if not models:
        parser.error("give MODEL files or --list MODELS.toml")
    print("| model | rows | max abs(rows - reversed) / max abs(tau) |\n|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for model, sidecar, label in models:
            print(row(model, sidecar, args.samples, args.seed, Path(folder), label), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
