"""One engine protocol and one registry: an engine is one module and one registry line; a user factory may take
the mechanism; an undeclared operation is one error whatever the engine."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import closed_loop as cl
from closed_loop.cli.compare import DESCRIPTION
from closed_loop.compare import build_engines, cross_check
from closed_loop.engines import registry
from closed_loop.engines.pinocchio import PinocchioConstraintEngine, PinocchioEngine
from closed_loop.engines.user import load_user_model, required_parameters

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"


def test_the_help_text_and_the_applicable_engines_come_from_the_registry():
    for name, entry in cl.ENGINES.items():
        assert f"{name}: {entry.summary}" in DESCRIPTION
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    assert set(registry.applicable(mech, FIXTURES / "fivebar.urdf")) == set(cl.ENGINES)
    assert registry.applicable(mech, FIXTURES / "fivebar.urdf")["mujoco-file"] == (
        "only for MJCF models (MuJoCo loads the file itself)")
    assert registry.applicable(mech, FIXTURES / "fivebar.xml")["mujoco-file"] is None
    with pytest.raises(TypeError, match="EngineEntry"):
        cl.ENGINES["wrong"] = "closed_loop.engines.pinocchio:PinocchioEngine"
    with pytest.raises(ValueError, match="module:callable"):
        cl.EngineEntry("no colon")


def test_a_new_engine_is_one_registry_line(monkeypatch):
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    monkeypatch.setitem(cl.ENGINES, "copy", cl.EngineEntry("closed_loop.engines.pinocchio:PinocchioEngine",
                                                           summary="a second closed_loop"))
    engines, skipped = build_engines(mech, str(FIXTURES / "fivebar.urdf"), ["pinocchio", "copy"])
    assert [type(e) for e in engines] == [PinocchioEngine, PinocchioEngine] and skipped == {}
    result = cross_check(mech, engines, 3, seed=0, tolerance=1e-12)
    assert result["passes"] and result["engines"] == ["pinocchio", "copy"]
    assert result["pairs"][0]["quantities"]["inverse_dynamics"]["max_abs"] == 0.0  # the same engine twice
    with pytest.raises(cl.EngineError, match="unknown engine 'nope' \\(choose from pinocchio, .*, copy\\)"):
        build_engines(mech, None, ["nope"])


def test_a_user_factory_that_takes_the_mechanism_is_given_it(tmp_path):
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    f = tmp_path / "mine.py"
    f.write_text(
        "from closed_loop.engines.pinocchio import PinocchioEngine\n"
        "def model(mech):\n"
        "    return PinocchioEngine(mech)\n"
        "def model_with_path(mech, path):\n"
        "    if path != 'here.urdf':\n"
        "        raise ValueError(f'given {path}')\n"
        "    return PinocchioEngine(mech)\n")
    engine = load_user_model(f"{f}:model", mech)
    assert engine.capabilities == PinocchioEngine.capabilities  # declared by the object, every operation
    with_path = load_user_model(f"{f}:model_with_path", mech, "here.urdf")
    with pytest.raises(cl.UserModelError, match="model_with_path\\(\\) raised ValueError: given there.urdf"):
        load_user_model(f"{f}:model_with_path", mech, "there.urdf")
    qi = mech.independent_positions(mech.q_reference)[None] + 0.01
    dq, ddq = np.full((1, mech.split.ni), 0.3), np.full((1, mech.split.ni), -1.0)
    ref = PinocchioEngine(mech)
    for user in (engine, with_path):
        np.testing.assert_array_equal(user.inverse_dynamics(qi, dq, ddq), ref.inverse_dynamics(qi, dq, ddq))
        np.testing.assert_array_equal(user.dependent_positions(qi), ref.dependent_positions(qi))
        np.testing.assert_array_equal(user.closure_residual(qi), ref.closure_residual(qi))
    result = cross_check(mech, [ref, engine], 3, seed=0, tolerance=1e-12)
    assert result["passes"] and set(result["pairs"][0]["quantities"]) == set(cl.engines.QUANTITY_METHODS)
    assert required_parameters(lambda: 0) == 0 and required_parameters(lambda m, p=None: 0) == 1


def test_an_undeclared_operation_is_one_error_whatever_the_engine(tmp_path):
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    f = tmp_path / "forces.py"
    f.write_text("import numpy as np\n"
                 "class Forces:\n"
                 "    def inverse_dynamics(self, q, dq, ddq):\n"
                 "        return np.zeros((len(q), 2))\n"
                 "def model():\n"
                 "    return Forces()\n")
    user = load_user_model(f"{f}:model", mech)
    constraint = PinocchioConstraintEngine(mech)
    for engine, op in ((user, "mass_matrix"), (constraint, "closure_residual"), (user, "forward_dynamics")):
        with pytest.raises(cl.UndeclaredOperation, match=f"engine {engine.name} does not declare {op} "
                                                         r"\(it declares inverse_dynamics"):
            cl.operation(engine, op)
    with pytest.raises(cl.UndeclaredOperation, match="does not declare mass_matrix"):
        user.mass_matrix(np.zeros((1, 2)))  # its wrapper follows the same rule


class _Failing(PinocchioEngine):
    """closed_loop's engine failing on the second sample with the error ``error``."""

    def __init__(self, mech, error):
        super().__init__(mech)
        self.name, self.error = "failing", error

    def inverse_dynamics(self, q, dq, ddq):
        if len(q) > 1:
            raise cl.ClosedLoopError("the block")  # evaluated sample by sample then
        if np.array_equal(q[0], self.second):
            raise self.error
        return super().inverse_dynamics(q, dq, ddq)


def test_a_sample_is_rejected_by_the_type_of_the_error_not_its_words():
    from closed_loop.compare import harness, sample
    from closed_loop.engines.placements import positions_layout
    from closed_loop.mujoco import MujocoAssemblyError

    assert issubclass(MujocoAssemblyError, cl.AssemblyError)
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    samples = sample(mech, 3, seed=0)
    qs = harness.quantities(mech, positions_layout(mech)[0])[:1]
    for error, reason in ((MujocoAssemblyError("no words of that kind"), "failing: cannot assemble"),
                          (cl.EngineError("the loops cannot close (not an assembly error)"), "failing: cannot evaluate")):
        engine = _Failing(mech, error)
        engine.second = samples.q[1]
        _, _, reasons = harness.evaluate_rejecting([PinocchioEngine(mech), engine], samples, mech.split.na, qs)
        assert reasons == [None, reason, None]


def test_every_engine_fails_to_assemble_with_an_assembly_error():
    from closed_loop.engines.mujoco import MujocoEngine, MujocoFileEngine

    path = FIXTURES / "leg.xml"  # its knee four-bar cannot reach knee_motor = -0.3 rad
    mech = cl.load_path(path)
    qi = (mech.independent_positions(mech.q_reference) + np.array([0.0, -0.3, 0.0]))[None]
    for engine in (PinocchioEngine(mech), MujocoEngine(mech), MujocoFileEngine(mech, str(path))):
        with pytest.raises(cl.AssemblyError):
            engine.dependent_positions(qi)


def test_a_user_engine_passes_its_own_integrator_through(tmp_path):
    from closed_loop.simulate import time_grid

    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    f = tmp_path / "own.py"
    f.write_text("from closed_loop.engines.pinocchio import PinocchioEngine\n"
                 "def model(mech):\n"
                 "    return PinocchioEngine(mech)\n")
    engine = load_user_model(f"{f}:model", mech)
    assert {"native_simulation", "native_pieces"} <= set(engine.capabilities.names())
    t, tau = np.array([0.0, 0.01]), np.array([[0.02, -0.01], [0.0, 0.01]])  # s, N m
    grid = time_grid(0.0, 0.01, 2.5e-3)
    qi0, dqi0 = mech.independent_positions(mech.q_reference), np.zeros(mech.split.ni)
    mine, ref = engine.native_simulation(t, tau, grid, qi0, dqi0), PinocchioEngine(mech).native_simulation(t, tau, grid, qi0, dqi0)
    assert mine.t.tolist() == grid.tolist()
    for a, b in zip(mine, ref):
        np.testing.assert_array_equal(a, b)
    assert np.abs(mine.dqi[-1]).max() > 0.0  # it moved
