"""Shared fixtures and helpers: the paper's and a second parameter set, seeded random workspace
samples, and the command line run in-process (``run(capsys, *argv)``, importable from ``conftest``)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from closed_loop.cli.main import main as closed_loop_main
from closed_loop.viewer import screenshot
from comparisons.cli.main import main
from pps3_pin.mechanism.params import Params
from pps3_pin.mechanism.passive import passive_joints


@pytest.fixture(scope="session")
def params() -> Params:
    return Params.paper()


@pytest.fixture(scope="session")
def other_params(params: Params) -> Params:
    """A second parameter set: other geometry, unequal masses and springs, an inertia with products,
    an offset COM and a tilted gravity vector (checks that nothing holds for the paper's values only)."""
    return params.replace(
        r=0.07, H=0.2, m_active=np.array([1.0, 1.1, 1.2]), m_passive=np.array([0.1, 0.2, 0.3]),
        com_platform=np.array([0.001, -0.002, 0.05]), gravity=np.array([1.0, -2.0, 9.0]),
        stiffness=np.array([5e3, 1e4, 2e4]),
        inertia_platform=np.array([[7e-3, 1e-4, -2e-4], [1e-4, 6e-3, 3e-4], [-2e-4, 3e-4, 4e-3]]),
    )


def run(capsys, *argv) -> tuple[int, str, str]:
    """``pps3 *argv`` in-process: (exit status, stdout, stderr); arguments may be paths or numbers."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def random_workspace_samples(params: Params, n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """n samples (qa, dqa, ddqa) with qa inside the stroke and q_p inside the flexure range."""
    rng = np.random.default_rng(seed)
    lo, hi = params.active_stroke
    out = np.empty((0, 3))
    while len(out) < n:
        qa = rng.uniform(lo, hi, (2 * n, 3))
        qp = passive_joints(qa, params)
        ok = np.all((qp >= params.passive_range[0]) & (qp <= params.passive_range[1]), axis=1)
        out = np.concatenate([out, qa[ok]])
    return out[:n], rng.uniform(-0.05, 0.05, (n, 3)), rng.uniform(-1.0, 1.0, (n, 3))


@pytest.fixture(scope="session")
def samples(params: Params) -> tuple[np.ndarray, ...]:
    return random_workspace_samples(params, 300, seed=42)


def independent_samples(mech, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n random states of a closed_loop mechanism near its reference: independent positions (n, ni_q),
    velocities and accelerations (n, ni) (a small random step along the independent velocities)."""
    import pinocchio as pin

    rng = np.random.default_rng(seed)
    qi = np.empty((n, mech.split.ind_q.size))
    for k in range(n):
        dv = np.zeros(mech.split.nv)
        dv[mech.split.ind_v] = rng.uniform(-0.05, 0.05, mech.split.ni)
        qi[k] = mech.independent_positions(pin.integrate(mech.physics.model, mech.q_reference, dv))
    return qi, rng.normal(0.0, 0.5, (n, mech.split.ni)), rng.normal(0.0, 2.0, (n, mech.split.ni))


#: the closed-loop fixtures of our own (each as URDF + sidecar and as MJCF)
CLOSED_LOOP_FIXTURES = Path(__file__).resolve().parent / "fixtures" / "closed_loop"


def run_closed_loop(capfd, *argv) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``closed-loop ARGV`` run in-process."""
    code = closed_loop_main([str(a) for a in argv])
    out, err = capfd.readouterr()
    return code, out, err


def one_line_error(code: int, err: str) -> str:
    """The one stderr line of a refused command (exit status 2, no traceback)."""
    assert code == 2
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def chromium():
    """Debian's chromium for the browser checks: skipped where it is missing, a failure with CI=true."""
    exe = screenshot.find_chromium()
    if exe is None:
        reason = "Chromium is not installed (Debian: apt-get install chromium), so the browser check cannot run"
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but {reason}")
        pytest.skip(reason)
    return exe
