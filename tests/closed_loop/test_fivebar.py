"""The planar five-bar fixture (6D weld, 3 redundant rows) against its closed-form kinematics.

Cranks of length a at (-d, 0) and (d, 0), along +y at zero motor angle; distal links of
length b meeting at the apex P, the upper intersection of the circles of radius b about
the crank tips A_1, A_2. Velocities: differentiating |P - A_i|^2 = b^2 gives
(P - A_i) . (dP - dA_i) = 0, two linear equations for dP.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl
from closed_loop.closures import frame_id

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"
A, B, D = 0.12, 0.25, 0.1


def crank_tips(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Crank tips (2, 2) and their derivatives per unit motor rate (2, 2)."""
    base = np.array([[-D, 0.0], [D, 0.0]])
    tips = base + A * np.column_stack([-np.sin(th), np.cos(th)])
    return tips, A * np.column_stack([-np.cos(th), -np.sin(th)])


def apex(th: np.ndarray, dth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    (a1, a2), dtips = crank_tips(th)
    c = a2 - a1
    L = np.linalg.norm(c)
    h = np.sqrt(B**2 - (L / 2) ** 2)
    n = np.array([-c[1], c[0]]) / L
    P = (a1 + a2) / 2 + h * n
    if P[1] < (a1 + a2)[1] / 2:
        P = (a1 + a2) / 2 - h * n
    dA = dtips * dth[:, None]
    Mv = np.vstack([P - a1, P - a2])
    dP = np.linalg.solve(Mv, [(P - a1) @ dA[0], (P - a2) @ dA[1]])
    return P, dP


@pytest.mark.parametrize("model", ["fivebar.urdf", "fivebar.xml"])
def test_apex_position_and_velocity(model):
    mech = cl.load_path(FIXTURES / model)
    rng = np.random.default_rng(3)
    th = rng.uniform(-0.4, 0.4, (20, 2))
    dth = rng.normal(0.0, 1.0, (20, 2))
    q, v, _ = mech.complete(th, dth, None)
    data, fid = mech.physics.model.createData(), frame_id(mech.physics.model, "tip_1", "apex")
    for k in range(len(th)):
        P, dP = apex(th[k], dth[k])
        pin.forwardKinematics(mech.physics.model, data, q[k], v[k])
        pin.updateFramePlacements(mech.physics.model, data)
        np.testing.assert_allclose(data.oMf[fid].translation[:2], P, rtol=0, atol=2e-13)  # m; closes to 1e-13 m
        vel = pin.getFrameVelocity(mech.physics.model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear
        np.testing.assert_allclose(vel[:2], dP, rtol=0, atol=1e-12)  # m/s; the assembly closes to 1e-13 m
    assert mech.split.nc - mech.split.rank == 3
