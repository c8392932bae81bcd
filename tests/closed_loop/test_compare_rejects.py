"""The compare harness: per-sample rejection naming the engine, masses as positions, declared accuracy, ball blocks."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import closed_loop as cl
from closed_loop.compare import build_engines, cross_check, sample
from closed_loop.engines.pinocchio import PinocchioEngine
from closed_loop.engines.placements import positions_layout
from closed_loop.engines.protocol import Capabilities
from closed_loop.errors import AssemblyError

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"


class _FailsAboveZero(PinocchioEngine):
    """The pinocchio engine, unable to assemble where the first independent position is above 0 rad."""

    name = "fragile"

    def _check(self, q):
        if np.any(q[:, 0] > 0.0):
            raise AssemblyError("the closures cannot be closed", reason="reach")

    def inverse_dynamics(self, q, dq, ddq):
        self._check(q)
        return super().inverse_dynamics(q, dq, ddq)


class _TurnedOnce(PinocchioEngine):
    """The pinocchio engine assembling every revolute joint one whole turn further (the same poses)."""

    name = "turned"

    def _configurations(self, q):
        out = super()._configurations(q)
        model = self.mech.physics.model
        for j in range(1, model.njoints):
            if model.joints[j].shortname() in ("JointModelRX", "JointModelRY", "JointModelRZ",
                                               "JointModelRevoluteUnaligned"):
                out[:, model.joints[j].idx_q] += 2 * np.pi
        return out


class _Moved(PinocchioEngine):
    """The pinocchio engine reporting the configuration of slightly different independent positions."""

    name = "moved"

    def _configurations(self, q):
        return super()._configurations(q + 1e-3)


def test_a_sample_an_engine_cannot_assemble_is_rejected_and_counted_under_its_name():
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    engines, _ = build_engines(mech, None, ["pinocchio"])
    samples = sample(mech, 20, seed=3, span=0.3)
    above = int((samples.q[:, 0] > 0).sum())
    assert 0 < above < 20
    result = cross_check(mech, [engines[0], _FailsAboveZero(mech)], samples, tolerance=1e-12)
    assert result["rejected_by_reason"].get("fragile: cannot assemble") == above
    assert result["samples"]["accepted"] == 20 - above
    assert result["passes"], result["pairs"]


def test_dependent_positions_are_where_the_masses_are_the_same_whole_turns_apart():
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    labels = positions_layout(mech)[0]
    assert labels and all(lab.rsplit("_", 1)[1] in ("cx", "cy", "cz", "kxx", "kyy", "kzz", "kxy", "kxz", "kyz") for lab in labels)
    samples = sample(mech, 10, seed=1)
    turned = cross_check(mech, [PinocchioEngine(mech), _TurnedOnce(mech)], samples, tolerance=1e-12)
    st = turned["pairs"][0]["quantities"]["dependent_positions"]
    assert st["max_abs"] < 1e-12 and st["passes"]
    moved = cross_check(mech, [PinocchioEngine(mech), _Moved(mech)], samples, tolerance=1e-12)
    st = moved["pairs"][0]["quantities"]["dependent_positions"]
    assert 1e-5 < st["max_abs"] < 1e-2 and not st["passes"]  # a real difference is still seen


def test_pinocchio_constraint_agrees_to_rounding_and_declares_no_accuracy_of_its_own():
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    engines, _ = build_engines(mech, None, ["pinocchio", "pinocchio-constraint", "mujoco"])
    result = cross_check(mech, engines, 8, seed=0, tolerance=1e-12)
    assert result["engine_details"]["pinocchio-constraint"]["accuracy"] == 0.0
    assert result["passes"], result["pairs"]
    for pair in result["pairs"]:
        for st in pair["quantities"].values():
            assert "tolerance" not in st


class _Approximate(PinocchioEngine):
    """closed_loop's inverse dynamics made 1e-8 relative worse, declaring an accuracy of 1e-6."""

    name = "approximate"
    capabilities = Capabilities(accuracy=1e-6)

    def inverse_dynamics(self, q, dq, ddq):
        return super().inverse_dynamics(q, dq, ddq) * (1.0 + 1e-8)


def test_an_engine_that_declares_an_accuracy_has_its_pairs_judged_against_it():
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    result = cross_check(mech, [PinocchioEngine(mech), _Approximate(mech)], 6, seed=0, tolerance=1e-12)
    st = result["pairs"][0]["quantities"]["inverse_dynamics"]
    assert 5e-9 < st["relative"] < 2e-8  # above the tolerance, below the declared accuracy
    assert st["tolerance"] == 1e-6 and "approximate" in st["tolerance_from"] and st["passes"]


_CRANK_ROD_ROCKER = """<mujoco model="crank_rod_rocker">
  <worldbody>
    <body name="crank">
      <joint name="crank" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.01" mass="0.5"/>
      <body name="rod" pos="0.1 0 0">
        <joint name="rod" type="ball"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0.25" size="0.01" mass="0.2"/>
      </body>
    </body>
    <body name="rocker" pos="0.4 0 0">
      <joint name="rocker" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.01" mass="0.3"/>
      <body name="tip" pos="0 0 0.2">
        <joint name="tip" type="hinge" axis="1 0 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.05" size="0.01" mass="0.1"/>
      </body>
    </body>
  </worldbody>
  <equality><connect body1="rod" body2="tip" anchor="0.3 0 0.25"/></equality>
</mujoco>
"""


def test_a_ball_inside_a_loop_is_sampled_along_its_free_spin(tmp_path, monkeypatch):
    from closed_loop.compare import sampler

    path = tmp_path / "crank_rod_rocker.xml"
    path.write_text(_CRANK_ROD_ROCKER)
    mech = cl.load_path(path)
    assert mech.independent_coordinates == ("rod_0", "rod_1", "rod_2")  # the rod's ball, as a whole
    D = sampler.block_directions(mech)
    axis = np.array([0.3, 0.0, 0.25]) / np.hypot(0.3, 0.25)  # the rod's axis: its spin moves nothing else
    np.testing.assert_allclose(D @ axis, axis, atol=1e-12)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(D)), [sampler.BLOCK_SPAN, sampler.BLOCK_SPAN, 1.0],
                               atol=1e-12)
    kept = sample(mech, 30, seed=0, span=1.0, max_rounds=1)
    assert len(kept) == 30 and not kept.rejected
    monkeypatch.setattr(sampler, "BLOCK_SPAN", 1.0)  # the whole block drawn: most samples out of reach
    whole = sample(mech, 30, seed=0, span=1.0, max_rounds=1)
    assert whole.rejected.get("out of reach", 0) >= 15
