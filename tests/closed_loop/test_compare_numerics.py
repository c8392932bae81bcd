"""The compare harness's numerics: forward dynamics judged in force, the sampler's way from the reference,
MuJoCo's continuation on the reference's branch, and worker processes that die."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest

import closed_loop as cl
from closed_loop.compare import cross_check, harness, sample
from closed_loop.compare import sampler as sampler_module
from closed_loop.engines.mujoco import MujocoFileEngine
from closed_loop.engines.pinocchio import PinocchioEngine
from closed_loop.compare.workers import map_blocks
from closed_loop.errors import ClosedLoopError

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"


def test_force_equivalent_error_is_the_difference_of_accelerations_times_the_mass_matrix():
    rng = np.random.default_rng(0)
    n = 5
    M = np.array([np.diag([2.0, 1e-8]) for _ in range(n)])  # a heavy link beside a light spin: cond 2e8
    a = rng.normal(size=(n, 2))
    b = a + np.array([0.0, 1e-3])  # the light coordinate's acceleration 1e-3 off
    forces = rng.normal(size=(n, 2)) * 10.0
    out = harness.force_equivalent(a, b, M.reshape(n, 4), forces)
    assert out["max_abs"] == pytest.approx(1e-11, rel=1e-9)  # 1e-8 kg m^2 times 1e-3 rad/s^2
    assert out["relative"] == pytest.approx(1e-11 / np.abs(forces).max(), rel=1e-9)
    assert out["mass_matrix_condition_max"] == pytest.approx(2e8, rel=1e-9)


class _LightSpinError(PinocchioEngine):
    """closed_loop's forward dynamics with an error that costs the given generalized force on every coordinate."""

    name = "perturbed"

    def __init__(self, mech, force: float):
        super().__init__(mech)
        self.force = force

    def forward_dynamics(self, q, dq, tau):
        out = super().forward_dynamics(q, dq, tau)
        M = self.mass_matrix(q)
        return out + np.linalg.solve(M, np.full(out.shape, self.force)[..., None])[..., 0]


@pytest.mark.parametrize("force, passes", [(1e-13, True), (1e-4, False)])
def test_forward_dynamics_is_judged_by_the_force_its_difference_amounts_to(force, passes):
    mech = cl.load_path(FIXTURES / "closed_loop" / "fivebar.urdf")
    result = cross_check(mech, [PinocchioEngine(mech), _LightSpinError(mech, force)], 6, seed=0, tolerance=1e-10)
    st = result["pairs"][0]["quantities"]["forward_dynamics"]
    assert st["judged"] == "force_equivalent"
    scale = st["force_equivalent"]["scale"]
    assert st["force_equivalent"]["max_abs"] == pytest.approx(force, rel=1e-3, abs=1e-14)
    assert st["force_equivalent"]["relative"] == pytest.approx(st["force_equivalent"]["max_abs"] / scale)
    assert st["passes"] is passes and result["passes"] is passes


def test_without_a_mass_matrix_forward_dynamics_is_judged_in_acceleration():
    mech = cl.load_path(FIXTURES / "closed_loop" / "fivebar.urdf")

    class NoMass(PinocchioEngine):
        name = "no-mass"
        capabilities = cl.Capabilities("forward_dynamics")

    a, b = NoMass(mech), NoMass(mech)
    b.name = "no-mass-2"
    result = cross_check(mech, [a, b], 4, seed=0, tolerance=1e-12)
    st = result["pairs"][0]["quantities"]["forward_dynamics"]
    assert st["judged"] == "relative" and "force_equivalent" not in st and st["passes"]


def test_samples_whose_way_from_the_reference_nears_a_singularity_are_rejected(monkeypatch):
    mech = cl.load_path(FIXTURES / "closed_loop" / "fivebar.urdf")
    reference = sampler_module.gain(mech, mech.q_reference)
    loose = sample(mech, 30, seed=4, span=0.6, max_rounds=1)
    assert not loose.rejected.get("near a singularity on the way")
    worst = max(sampler_module.gain(mech, q) for q in mech.assemble_independent(loose.q))
    assert worst > 1.05 * reference  # the workspace reaches where the gain grows
    monkeypatch.setattr(sampler_module, "GAIN_MAX", 1.05 * reference)  # (limit: GAIN_MAX * max(1, reference))
    strict = sample(mech, 30, seed=4, span=0.6, max_rounds=1)
    rejected = strict.rejected.get("near a singularity on the way", 0)
    assert 0 < rejected and len(strict) + strict.n_rejected == 30
    limit = 1.05 * reference * max(1.0, reference)
    for qi in strict.q:  # the kept ones: the gain stays below the limit on the whole way
        t = np.linspace(0.0, 1.0, 12)[1:, None]
        way = t * qi[None, :] + (1.0 - t) * mech.independent_positions(mech.q_reference)
        assert all(sampler_module.gain(mech, q) <= limit * 1.01 for q in mech.assemble_independent(way))


def test_mujoco_file_follows_the_reference_branch_where_its_closure_jacobian_is_poorly_conditioned():
    # at the reference of this four-bar a Gauss-Newton run without a tangent prediction jumps to the other
    # assembly mode after 0.075 rad of the crank; the predictor-corrector continuation stays on it
    path = FIXTURES / "mjcf" / "defaults.xml"
    mech = cl.load_path(path)
    engine = MujocoFileEngine(mech, str(path))
    for crank in (-0.15, -0.2496, 0.3):
        qi = np.array([crank])
        ours = mech.assemble_independent(qi[None, :])[0]
        theirs = engine.map.q_from_mujoco(engine.assemble(qi))
        np.testing.assert_allclose(theirs, ours, atol=1e-10)


def _doubled_or_dies(block):
    if block == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    if block == 3:
        raise ValueError("block 3 is refused")
    return 2 * block


def test_workers_return_in_order_and_a_dead_worker_ends_the_run_at_once():
    seen = []
    assert map_blocks(lambda b: 2 * b, list(range(7)), 2, seen.append) == [0, 2, 4, 6, 8, 10, 12]
    assert sorted(seen) == list(range(7))
    with pytest.raises(ClosedLoopError, match="ended abruptly"):
        map_blocks(_doubled_or_dies, [0, 1, 2, 4], 2)
    with pytest.raises(ValueError, match="block 3 is refused"):
        map_blocks(_doubled_or_dies, [0, 1, 3, 4], 2)


def test_every_model_is_judged_at_1e9_by_default_over_constrained_ones_included(capfd, tmp_path):
    from closed_loop.cli.main import main

    for name, noted in (("spm_cad.urdf", True), ("fivebar.urdf", False)):
        out = tmp_path / f"{name}.json"
        code = main(["compare", str(FIXTURES / "closed_loop" / name), "--samples", "4", "--jobs", "1", "-o", str(out)])
        text = capfd.readouterr().out
        result = json.loads(out.read_text())
        assert (code, result["tolerance"], bool(result["notes"])) == (0, 1e-9, noted), text
        assert ("note: the closures are numerically over-constrained" in text) is noted
        assert "own ambiguity" not in text
