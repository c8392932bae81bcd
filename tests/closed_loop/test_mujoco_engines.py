"""The two MuJoCo engines (``mujoco``: the mechanism rebuilt; ``mujoco-file``: the file as MuJoCo loads it) against
the trajectory oracle, which shares none of their ideas (no null space, no SVD, no ``Jdot v``, no KKT
reduction: MuJoCo's kinematics along assembled paths, central differences, ``mj_inverse`` by virtual work)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import independent_samples
from trajectory_oracle import TrajectoryOracle

import closed_loop as cl
from closed_loop.engines.mujoco import MujocoEngine, MujocoFileEngine

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"


@pytest.mark.parametrize("name", ["delta", "fivebar", "spm", "leg", "floating"])
def test_inverse_and_forward_dynamics_agree_with_the_oracle(name):
    path = FIXTURES / f"{name}.xml"
    mech = cl.load_mjcf(path)
    oracle = TrajectoryOracle(path, mech)
    qi, dqi, ddqi = independent_samples(mech, 4, seed=len(name))  # the states of test_engines
    q, _, _ = mech.complete_independent(qi, dqi, ddqi)  # the branch and the start of the oracle's paths
    tau_a = np.random.default_rng(1).normal(0.0, 1.0, (len(qi), mech.split.na))
    rel = 1e-7 if name == "spm" else 1e-9  # the over-constrained SPM: each side's least squares
    for engine in (MujocoEngine(mech), MujocoFileEngine(mech, str(path))):
        tau, a = engine.inverse_dynamics(qi, dqi, ddqi), engine.forward_dynamics(qi, dqi, tau_a)
        for k in range(len(qi)):
            ref = oracle.inverse_dynamics(q[k], dqi[k], ddqi[k])
            assert np.linalg.norm(tau[k] - ref) <= rel * np.linalg.norm(ref), (engine.name, tau[k], ref)
            force, f = oracle.inverse_dynamics(q[k], dqi[k], a[k]), oracle.actuator_forces(tau_a[k])
            scale = max(np.linalg.norm(f), np.linalg.norm(ref))
            assert np.linalg.norm(force - f) <= rel * scale, (engine.name, force, f)
        assert np.linalg.norm(tau) > 1e-2  # not vacuous
