"""Print how closed_loop's engine agrees with the test oracle (tests/trajectory_oracle.py) on every fixture.

Per fixture (loaded as URDF + sidecar and as MJCF) and over 4 states near the reference (the tests'
``independent_samples``): the largest relative error, in norm, of the dependent velocities and
accelerations (MuJoCo's coordinates), of the inverse dynamics, and of forward dynamics judged in force
(the oracle's inverse dynamics of the accelerations found against the actuator forces, relative to the
forces of the sample). Run: ``.venv/bin/python scripts/oracle_table.py`` (after ``scripts/test`` made the venv).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]  # the packages first: tests/closed_loop is not the package

import closed_loop as cl  # noqa: E402
from conftest import independent_samples  # noqa: E402
from trajectory_oracle import TrajectoryOracle  # noqa: E402

FIXTURES = ROOT / "tests" / "fixtures" / "closed_loop"


def rel(a: np.ndarray, b: np.ndarray, scale: float | None = None) -> float:
    return float(np.linalg.norm(a - b) / (np.linalg.norm(b) if scale is None else scale))


def row(name: str, kind: str) -> str:
    mech = (cl.load(FIXTURES / f"{name}.urdf", FIXTURES / f"{name}.loops.toml") if kind == "urdf"
            else cl.load_mjcf(FIXTURES / f"{name}.xml"))
    oracle = TrajectoryOracle(FIXTURES / f"{name}.xml", mech)
    qi, dqi, ddqi = independent_samples(mech, 4, seed=len(name))
    tau, _ = mech.inverse_dynamics_independent(qi, dqi, ddqi)
    q, v, acc = mech.complete_independent(qi, dqi, ddqi)
    tau_a = np.random.default_rng(1).normal(0.0, 1.0, (len(qi), mech.split.na))
    a, _ = mech.forward_dynamics_independent(qi, dqi, tau_a)
    worst = np.zeros(4)
    for k in range(len(qi)):
        _, qvel, qacc = oracle.motion(q[k], dqi[k], ddqi[k])
        _, qvel_e, qacc_e = oracle.to_mujoco(q[k], v[k], acc[k])
        ref = oracle.inverse_dynamics(q[k], dqi[k], ddqi[k])
        force, f = oracle.inverse_dynamics(q[k], dqi[k], a[k, mech.split.ind_v]), oracle.actuator_forces(tau_a[k])
        scale = max(np.linalg.norm(f), np.linalg.norm(ref))
        worst = np.maximum(worst, [rel(qvel_e, qvel), rel(qacc_e, qacc), rel(tau[k], ref), rel(force, f, scale)])
    return f"| `{name}` ({kind}) | " + " | ".join(f"{x:.1e}" for x in worst) + " |"


def main() -> int:
    print("| fixture | velocities | accelerations | inverse dynamics | forward dynamics (in force) |")
    print("|---|---|---|---|---|")
    for name in ("delta", "fivebar", "spm", "leg", "floating"):
        for kind in ("urdf", "mjcf"):
            print(row(name, kind))
    return 0


if __name__ == "__main__":
    sys.exit(main())
