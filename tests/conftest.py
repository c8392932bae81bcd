"""Shared fixtures: the paper's parameters and seeded random workspace samples."""

from __future__ import annotations

import numpy as np
import pytest

from pps3_pin.params import Params
from pps3_pin.passive import passive_joints


@pytest.fixture(scope="session")
def params() -> Params:
    return Params.paper()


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
