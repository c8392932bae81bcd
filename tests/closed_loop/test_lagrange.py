"""``lagrange``: the reduced dynamics from the energies alone agree with closed_loop's own path on every fixture,
catch a wrong model on their own, and use neither the closure Jacobian's derivatives nor Pinocchio's dynamics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from closed_loop.cli.main import main
from closed_loop.compare import cross_check, load_for_comparison, sample
from closed_loop.engines import lagrange
from closed_loop.engines.lagrange import LagrangeEngine, stencil
from closed_loop.engines.pinocchio import PinocchioEngine

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures"
MODELS = sorted(
    [f"closed_loop/{p.name}" for p in (FIXTURES / "closed_loop").iterdir() if p.suffix in (".urdf", ".xml")]
    + [f"mjcf/{p.name}" for p in (FIXTURES / "mjcf").glob("*.xml") if p.name != "defaults_part.xml"]
    + ["mjcf/arm.urdf", "mjcf/rewrites.urdf"]
)
EXAMPLE = ROOT / "examples" / "fivebar_closed_form.py"


@pytest.mark.parametrize("order", [4, 6, 8])
def test_the_stencils_are_exact_on_polynomials_of_their_order(order):
    k, first, second = stencil(order)
    h = 0.3
    for degree in range(order + 1):
        f = (0.7 + k * h) ** degree
        f0 = 0.7**degree
        assert np.sum(first * f) / h == pytest.approx(degree * 0.7 ** max(degree - 1, 0), rel=1e-11, abs=1e-11)
        assert np.sum(second * (f - f0)) / h**2 == pytest.approx(degree * (degree - 1) * 0.7 ** max(degree - 2, 0),
                                                                 rel=1e-10, abs=1e-10)


def _relative(a, b):
    return float(np.abs(a - b).max() / np.abs(a).max())


@pytest.mark.parametrize("model", MODELS + ["../../urdf/pps3.urdf"])
def test_agrees_with_closed_loop_on_every_fixture_at_its_declared_accuracy(model):
    mech = load_for_comparison(FIXTURES / model)
    s = sample(mech, 3, 1, 0.3, 1.0, 5.0)
    ref, eng = PinocchioEngine(mech), LagrangeEngine(mech)
    tau = ref.inverse_dynamics(s.q, s.dq, s.ddq)
    M = ref.mass_matrix(s.q)
    accuracy = eng.capabilities.accuracy
    assert _relative(tau, eng.inverse_dynamics(s.q, s.dq, s.ddq)) <= accuracy
    assert _relative(M, eng.mass_matrix(s.q)) <= accuracy
    # forward dynamics in the force its difference amounts to, as compare judges it
    ddq = eng.forward_dynamics(s.q, s.dq, tau[:, : mech.split.na])
    force = np.einsum("nij,nj->ni", M, ddq - ref.forward_dynamics(s.q, s.dq, tau[:, : mech.split.na]))
    assert np.abs(force).max() <= accuracy * np.abs(tau).max()
    # the unactuated coordinates under the forces they need: the sample's own accelerations back
    if mech.split.na == mech.split.ni:
        assert np.abs(ddq - s.ddq).max() <= 1e-6 * np.abs(s.ddq).max()


def test_is_a_computation_of_its_own(monkeypatch):
    """No RNEA, CRBA, ABA, non-linear effects, constrained dynamics, closure bias (J-dot v, but inside the
    position-level assembly, whose continuation predicts its starting points with it) or tangent basis: every one of
    them raises, and the energy engine still gives the dynamics closed_loop gave before."""
    mech = load_for_comparison(FIXTURES / "closed_loop" / "fivebar.urdf")
    s = sample(mech, 2, 0, 0.3, 1.0, 5.0)
    ref = PinocchioEngine(mech)
    tau, M = ref.inverse_dynamics(s.q, s.dq, s.ddq), ref.mass_matrix(s.q)

    def forbidden(*args, **kwargs):
        raise AssertionError("the energy engine called a dynamics algorithm")

    for name in ("rnea", "crba", "aba", "nonLinearEffects", "computeGeneralizedGravity", "constraintDynamics",
                 "computeAllTerms", "computeCoriolisMatrix", "computeMinverse"):
        monkeypatch.setattr(pin, name, forbidden)
    bias = type(mech.physics.stack).bias

    def assembly_only(self, *args, **kwargs):  # the assembly's continuation predicts its starts to second order
        import inspect

        if not any(f.filename.endswith(("closed_loop/assembly.py", "closed_loop/solve.py")) for f in inspect.stack()):
            raise AssertionError("the energy engine called J-dot v")
        return bias(self, *args, **kwargs)

    monkeypatch.setattr(type(mech.physics.stack), "bias", assembly_only)
    monkeypatch.setattr(type(mech), "tangent_basis", forbidden)
    eng = LagrangeEngine(mech)
    assert _relative(tau, eng.inverse_dynamics(s.q, s.dq, s.ddq)) <= eng.capabilities.accuracy
    assert _relative(M, eng.mass_matrix(s.q)) <= eng.capabilities.accuracy


def test_the_steps_halve_where_the_curvature_asks_or_a_line_leaves_the_workspace(monkeypatch):
    """The leg's sample 2 is near the edge of its knee four-bar's workspace: at the full step a line leaves it (the
    assembly fails) and at half of it the truncation shows; halving the step where the two orders of differences
    disagree, or where a point cannot be assembled, brings it within the declared accuracy."""
    from closed_loop.errors import AssemblyError

    mech = load_for_comparison(FIXTURES / "closed_loop" / "leg.urdf")
    s = sample(mech, 4, 0, 0.3, 1.0, 5.0)
    tau = PinocchioEngine(mech).inverse_dynamics(s.q, s.dq, s.ddq)
    errors = {}
    for step, halvings in ((lagrange.STEP, 0), (lagrange.STEP / 2, 0), (lagrange.STEP, lagrange.HALVINGS)):
        monkeypatch.setattr(LagrangeEngine._line, "__defaults__", (False, halvings))
        try:
            errors[step, halvings] = _relative(tau, LagrangeEngine(mech, step=step).inverse_dynamics(s.q, s.dq, s.ddq))
        except AssemblyError:
            errors[step, halvings] = None
    assert errors[lagrange.STEP, 0] is None
    assert errors[lagrange.STEP, lagrange.HALVINGS] <= lagrange.ACCURACY < errors[lagrange.STEP / 2, 0]


def test_catches_the_one_percent_off_five_bar_on_its_own(capfd, tmp_path):
    out = tmp_path / "r.json"
    code = main(["compare", str(FIXTURES / "closed_loop" / "fivebar.urdf"), "--engines", "lagrange", "--model",
                 f"{EXAMPLE}:model_inertia_off", "--samples", "6", "--jobs", "1", "-o", str(out)])
    text = capfd.readouterr().out
    assert code == 1, text
    pair = json.loads(out.read_text())["pairs"][0]
    assert pair["engines"] == ["lagrange", f"{EXAMPLE}:model_inertia_off"] and not pair["passes"]
    assert pair["quantities"]["mass_matrix"]["relative"] > 1e-4
    code = main(["compare", str(FIXTURES / "closed_loop" / "fivebar.urdf"), "--engines", "lagrange", "--model",
                 f"{EXAMPLE}:model", "--samples", "6", "--jobs", "1", "-o", str(out), "--force"])
    assert code == 0, capfd.readouterr().out
    result = json.loads(out.read_text())
    detail = result["engine_details"]["lagrange"]
    assert detail["accuracy"] == lagrange.ACCURACY and detail["cost_s_per_sample"] > 0
    assert detail["capabilities"] == ["inverse_dynamics", "forward_dynamics", "mass_matrix"]


@pytest.mark.parametrize("mask", [[True, True, False, False, False, False], [True] * 4 + [False] * 2])
def test_is_a_second_engine_for_masked_closures(mask):
    """The five-bar's weld as a masked closure, which Pinocchio's rigid constraints cannot express (and the MuJoCo
    rebuild only for some masks): by default, lagrange is among the engines and agrees."""
    import closed_loop as cl
    from closed_loop.compare import build_engines

    toml = (FIXTURES / "closed_loop" / "fivebar.loops.toml").read_text()
    mech = cl.load(FIXTURES / "closed_loop" / "fivebar.urdf",
                   toml.replace('type = "frame"', f'type = "masked"\nmask = {str(mask).lower()}'))
    engines, skipped = build_engines(mech, None)
    names = [e.name for e in engines]
    assert names[0] == "pinocchio" and names[-1] == "lagrange" and "pinocchio-constraint" in skipped, skipped
    assert set(names) <= {"pinocchio", "mujoco", "lagrange"}  # the MuJoCo rebuild where it writes the mask exactly
    result = cross_check(mech, engines, 3, seed=0, tolerance=1e-9)
    assert result["passes"], result["pairs"]
    pair = next(p for p in result["pairs"] if p["engines"] == ["pinocchio", "lagrange"])
    assert 0 < pair["quantities"]["inverse_dynamics"]["relative"] <= lagrange.ACCURACY


def test_at_rest_it_needs_no_line_along_the_velocity(monkeypatch):
    """With every velocity zero (``--velocity 0``) the Christoffel terms vanish: only the lines along the
    coordinates are assembled, and the forces (gravity, springs) and accelerations still agree."""
    mech = load_for_comparison(FIXTURES / "closed_loop" / "fivebar.urdf")
    s = sample(mech, 3, 2, 0.3, 0.0, 5.0)
    assert not s.dq.any()
    ref, eng = PinocchioEngine(mech), LagrangeEngine(mech)
    calls = []
    chart = eng._chart
    monkeypatch.setattr(eng, "_chart", lambda *a: calls.append(1) or chart(*a))
    tau = eng.inverse_dynamics(s.q, s.dq, s.ddq)
    assert len(calls) == mech.split.ni * (2 + len(eng.offsets))  # the first look (2 points) and one line per coordinate
    assert _relative(ref.inverse_dynamics(s.q, s.dq, s.ddq), tau) <= eng.capabilities.accuracy
    ddq = eng.forward_dynamics(s.q, s.dq, tau[:, : mech.split.na])
    assert np.abs(ddq - s.ddq).max() <= 1e-6 * np.abs(s.ddq).max()


@pytest.mark.parametrize("model", ["closed_loop/floating.urdf", "mjcf/ball_rod.xml", "mjcf/pinned_free.xml"])
def test_armature_on_every_kind_of_joint(model):
    """Armature on every velocity (a free joint's translation and rotation, a ball, 1-dof joints): the kinetic
    energy of each joint's own velocity, as Pinocchio adds it to the mass matrix's diagonal."""
    mech = load_for_comparison(FIXTURES / model)
    kinds = {mech.physics.model.joints[j].shortname() for j in range(1, mech.physics.model.njoints)}
    assert kinds & {"JointModelFreeFlyer", "JointModelSpherical"}, kinds
    mech.physics.model.armature = np.random.default_rng(0).uniform(0.01, 0.1, mech.physics.model.nv)
    s = sample(mech, 2, 0, 0.3, 1.0, 5.0)
    ref, eng = PinocchioEngine(mech), LagrangeEngine(mech)
    assert _relative(ref.mass_matrix(s.q), eng.mass_matrix(s.q)) <= eng.capabilities.accuracy
    assert _relative(ref.inverse_dynamics(s.q, s.dq, s.ddq), eng.inverse_dynamics(s.q, s.dq, s.ddq)) <= eng.capabilities.accuracy
