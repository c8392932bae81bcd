"""Branch safety on the 3PPS: with a wider valid parameter set, Pinocchio and MuJoCo give the closed form's forces in any row order.

With a stroke of 0..0.2 m and a flexure range of +-0.1 m, a warm start from the previous
sample can land on the upside-down platform (another assembly branch); closed_loop detects
it by the sign of det [S; -J] and re-solves from the reference configuration.
"""

from __future__ import annotations

import numpy as np
import pytest

from pps3_pin.closed_form import dynamics
from pps3_pin.mechanism import kinematics  # noqa: F401 (kinematics before workspace: import order)
from pps3_pin.engines.registry import get_model
from pps3_pin.mechanism.params import Params
from pps3_pin.mechanism.workspace import workspace_mask


@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
def test_wide_workspace_forces_in_any_row_order(engine):
    p = Params.paper().replace(active_stroke=(0.0, 0.2), passive_range=(-0.1, 0.1))
    rng = np.random.default_rng(1)
    qa = rng.uniform(0.0, 0.2, (4000, 3))
    qa = qa[workspace_mask(qa, p)][:400]
    dqa, ddqa = rng.uniform(-0.05, 0.05, qa.shape), rng.uniform(-1.0, 1.0, qa.shape)
    ref = dynamics.inverse_dynamics(qa, dqa, ddqa, p)
    model = get_model(engine, p)
    for order in (np.arange(len(qa)), rng.permutation(len(qa)), np.arange(len(qa))[::-1]):
        tau = np.empty_like(ref)
        tau[order] = model.inverse_dynamics(qa[order], dqa[order], ddqa[order])
        scale = np.maximum(1.0, np.abs(ref).max(axis=1, keepdims=True))  # N; forces reach ~1e5 N near singularities
        assert np.all(np.abs(tau - ref) <= 1e-9 * scale)
