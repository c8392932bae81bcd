"""Print how exactly each engine moves on its own assembled positions (see ``scripts/exactness``).

For every model given: one random state (independent positions reference +- 0.3, velocities +- 1, accelerations
+- 5, seed 1); the velocities and accelerations ``closed_loop`` and the MuJoCo rebuild complete it to, against the
time derivatives of each engine's own assembled positions along q_i(t) = q_i + t dq_i + t^2/2 ddq_i (8th-order
central differences, steps 1e-3 and 4e-3, assembled to 1e-15), relative to the largest component.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

import closed_loop as cl
from closed_loop import mujoco as clm
from closed_loop.mujoco import kinematics as mjk

D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])


def derivatives(assemble, difference, path):
    out = []
    for h, w, p in ((1e-3, D1, 1), (4e-3, D2, 2)):
        qs = [assemble(path(t)) for t in h * np.arange(-4, 5)]
        out.append(w @ np.array([difference(qs[4], x) for x in qs]) / h**p)
    return out


def engines_against_differences(mech) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """(engine, velocities, accelerations, their differences of assembled positions) for ``closed_loop`` and the
    MuJoCo rebuild (MuJoCo's coordinates) at the module docstring's random state of ``mech``."""
    rng = np.random.default_rng(1)
    qi = mech.independent_positions(mech.q_reference) + rng.uniform(-0.3, 0.3, mech.split.ni)
    dqi, ddqi = rng.uniform(-1, 1, mech.split.ni), rng.uniform(-5, 5, mech.split.ni)

    def way(t):
        return qi + t * dqi + t * t / 2 * ddqi

    rows = []
    q, v, a = mech.complete_independent(qi, dqi, ddqi)
    vf, af = derivatives(lambda x: mech.assemble_independent(x, guess=q), lambda p, x: pin.difference(mech.physics.model, p, x), way)
    rows.append(("pinocchio", v, a, vf, af))
    mm = clm.build(mech, tolerance=1e-15)
    qp, vp, ap = mjk.complete(mm, qi, dqi, ddqi)  # MuJoCo's coordinates

    def diff(p, x):
        out = np.zeros(mm.split.nv)
        mujoco.mj_differentiatePos(mm.compiled.model, out, 1.0, p, x)
        return out

    vf, af = derivatives(lambda x: mjk.assemble(mm, x, guess=qp), diff, way)
    rows.append(("mujoco", vp, ap, vf, af))
    return rows


def measure(path: Path) -> list[str]:
    mech = cl.load_path(path, tolerance=1e-15)
    label = f"{path.parent.name}/{path.name}" if path.stem == "robot" else path.name
    return [f"| `{label}` | {name} | {np.abs(v - vf).max() / np.abs(v).max():.1e} | "
            f"{np.abs(a - af).max() / np.abs(a).max():.1e} |" for name, v, a, vf, af in engines_against_differences(mech)]


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="scripts/exactness", description=__doc__)
    parser.add_argument("models", nargs="+", type=Path, help="URDF (+ sidecar) or MJCF files")
    args = parser.parse_args(argv)
    print("| model | engine | velocities - d/dt positions | accelerations - d2/dt2 positions |")
    print("|---|---|---|---|")
    for model in args.models:
        for line in measure(model):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
