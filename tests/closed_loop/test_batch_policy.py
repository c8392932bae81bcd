"""The batch policy: a row's result does not depend on the other rows (closed_loop.solve).

``closed-loop inverse-dynamics`` on workspace samples of every fixture model, and on the same rows
reversed, gives the same numbers (to 1e-13 relative); and the solver is one Gauss-Newton.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import closed_loop as cl
from closed_loop.solve import NotClosed, follow, gauss_newton, tangent_basis

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))  # as when the script runs: compare_table beside it
_spec = importlib.util.spec_from_file_location("reversed_rows", ROOT / "scripts" / "reversed_rows.py")
reversed_rows = importlib.util.module_from_spec(_spec)  #: scripts/reversed-rows, whose figures this test asserts
_spec.loader.exec_module(reversed_rows)
sys.path.remove(str(ROOT / "scripts"))
MODELS = [
    *(f"tests/fixtures/closed_loop/{name}.{ext}" for name in ("delta", "fivebar", "floating", "leg", "spm", "spm_cad")
      for ext in ("urdf", "xml")),
    *(f"tests/fixtures/mjcf/{name}" for name in ("arm.urdf", "armature.xml", "ball_rod.xml", "defaults.xml",
                                                 "fourbar_geoms.xml", "name_clash.xml", "pinned_free.xml", "ref.xml",
                                                 "unnamed_joints.xml")),
    "urdf/pps3.urdf",
]


@pytest.mark.parametrize("model", MODELS)
def test_inverse_dynamics_of_rows_and_of_the_same_rows_reversed_agree(capfd, tmp_path, model):
    path = ROOT / model
    mech = cl.load_path(path)
    s = cl.sample_workspace(mech, 24, seed=3)
    assert len(s.q) == 24
    tau, back = reversed_rows.both_ways(mech, path, None, s, tmp_path)
    assert capfd.readouterr().err == ""
    assert tau.shape == (24, mech.split.ni) and np.isfinite(tau).all()
    scale = max(float(np.abs(tau).max()), 1e-300)
    np.testing.assert_allclose(back, tau, rtol=1e-13, atol=1e-13 * scale)
    # the rows are spread over the workspace (the check compares different samples, not one sample twice)
    assert np.ptp(s.q, axis=0).max() > 0.02


def test_gauss_newton_closes_a_circle_and_reports_what_it_cannot_close():
    # x on the unit circle with x[0] fixed: e = x . x - 1, unknown x[1]
    def evaluate(x):
        return np.array([x.dot(x) - 1.0]), 2.0 * x[None, :]

    x = gauss_newton(np.array([0.6, 1.5]), evaluate, lambda x, dv: x + dv, np.array([1]), 1e-14, 50).x
    np.testing.assert_allclose(x, [0.6, 0.8], rtol=0, atol=1e-15)
    with pytest.raises(NotClosed) as info:  # x[0] = 2 is off the circle: the residual stalls at 3
        gauss_newton(np.array([2.0, 1.0]), evaluate, lambda x, dv: x + dv, np.array([1]), 1e-14, 50)
    assert info.value.reason == "out of reach" and abs(info.value.residual - 3.0) < 1e-6


def test_the_continuation_follows_the_branch_of_its_start_and_the_tangent_basis_is_the_null_space():
    # the unit circle x = cos t, y = sin t from (1, 0) (upper branch) to x = -0.9: y stays positive
    def evaluate(x):
        return np.array([x.dot(x) - 1.0]), 2.0 * x[None, :]

    def tangent(x, G=None):
        return tangent_basis(evaluate(x)[1], np.array([0]), np.array([1]), 1e-12)[0]

    start = np.array([0.999, np.sqrt(1 - 0.999**2)])

    def predict(x, G, h, target):
        return np.array([target, x[1] + G[1, 0] * (target - x[0])])

    def correct(x, target):
        return gauss_newton(np.array([target, x[1]]), evaluate, lambda x, dv: x + dv, np.array([1]), 1e-14, 50).x

    end = follow(start, tangent(start), np.array([-0.9 - 0.999]), lambda t: 0.999 + t * (-0.9 - 0.999), predict,
                 correct, tangent, lambda a, b: float(np.abs(b - a).max()))
    np.testing.assert_allclose(end, [-0.9, np.sqrt(1 - 0.81)], rtol=0, atol=1e-14)
    G = tangent(end)
    assert abs((evaluate(end)[1] @ G).item()) < 1e-14 and G[0, 0] == 1.0
