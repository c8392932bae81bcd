"""The fused kernel equals the paper's route (Eqs. 32-51) term by term."""

import numpy as np
import pytest

from pps3_pin.closed_form import dynamics as D
from pps3_pin.closed_form import backends as F
from pps3_pin.closed_form import kernel
from pps3_pin.mechanism.trajectory import paper_trajectory


@pytest.mark.parametrize("which", ["paper", "other"])
def test_inverse_dynamics_equals_the_paper_route(params, other_params, samples, which):
    p = params if which == "paper" else other_params
    qa, dqa, ddqa = samples
    ref = D.paper_inverse_dynamics(qa, dqa, ddqa, p)
    np.testing.assert_allclose(F.inverse_dynamics(qa, dqa, ddqa, p), ref, rtol=0, atol=1e-12)
    for i in range(3):  # single samples take the Python-float path
        np.testing.assert_allclose(F.inverse_dynamics(qa[i], dqa[i], ddqa[i], p), ref[i], rtol=0, atol=1e-12)


def test_paper_trajectory_and_zero_tilt(params):
    tr = paper_trajectory(params)
    ref = D.paper_inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params)
    np.testing.assert_allclose(D.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params), ref, rtol=0, atol=1e-12)
    qa = np.full(3, 0.011)
    dqa, ddqa = np.array([0.03, -0.01, 0.02]), np.array([-0.4, 0.1, 0.9])
    np.testing.assert_allclose(F.inverse_dynamics(qa, dqa, ddqa, params), D.paper_inverse_dynamics(qa, dqa, ddqa, params), atol=1e-12)


@pytest.mark.parametrize("which", ["paper", "other"])
def test_mass_matrix_and_forward_dynamics(params, other_params, samples, which):
    p = params if which == "paper" else other_params
    qa, dqa, ddqa = samples
    np.testing.assert_allclose(F.mass_matrix(qa, p), D.reduced_mass_matrix(qa, p), rtol=0, atol=1e-13)
    np.testing.assert_allclose(F.mass_matrix(qa[0], p), D.reduced_mass_matrix(qa[0], p), rtol=0, atol=1e-13)
    tau = D.paper_inverse_dynamics(qa, dqa, ddqa, p)
    np.testing.assert_allclose(F.forward_dynamics(qa, dqa, tau, p), ddqa, atol=1e-11)
    np.testing.assert_allclose(F.forward_dynamics(qa[1], dqa[1], tau[1], p), ddqa[1], atol=1e-11)


def test_chunked_large_batches_and_shapes(params, monkeypatch):
    monkeypatch.setattr(kernel, "CHUNK", 7)
    rng = np.random.default_rng(3)
    qa = rng.uniform(0.0, 0.02, (4, 5, 3))
    dqa, ddqa = rng.normal(size=(4, 5, 3)) * 0.05, rng.normal(size=(4, 5, 3))
    out = F.inverse_dynamics(qa, dqa, ddqa, params)
    assert out.shape == (4, 5, 3)
    np.testing.assert_allclose(out, D.paper_inverse_dynamics(qa, dqa, ddqa, params), atol=1e-12)
    # broadcasting a single velocity/acceleration over a batch
    np.testing.assert_allclose(F.inverse_dynamics(qa, dqa[0, 0], ddqa[0, 0], params),
                               D.paper_inverse_dynamics(qa, np.broadcast_to(dqa[0, 0], qa.shape), np.broadcast_to(ddqa[0, 0], qa.shape), params), atol=1e-12)
