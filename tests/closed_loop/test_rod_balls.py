"""Rods with a ball at each end in URDF + sidecar models (closed_loop.loaders.rod_balls): the S-S rod hexapod of
tests/fixtures/closed_loop (make_ss_rods.py), its balls as sidecar rewrites, against the same mechanism written
by hand with three URDF revolutes per ball."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import independent_samples, one_line_error, run_closed_loop as run

import closed_loop as cl
from closed_loop.compare import build_engines, cross_check
from closed_loop.errors import FreeJointError, MechanismError
from closed_loop.loaders import rod_balls
from closed_loop.loaders.joint_rewrites import rewrite
from closed_loop.loaders.urdf import build_tree, read_sidecar

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"
BALLS, HINGES = FIXTURES / "ss_rods.urdf", FIXTURES / "ss_rods_hinges.urdf"
RODS = ["ball_0", "ball_5b", "ball_1", "ball_2", "ball_3", "ball_4"]  # Pinocchio's joint order
SPINS = tuple(f"{b}_spin" for b in RODS)


def _maker():
    spec = importlib.util.spec_from_file_location("make_ss_rods", FIXTURES / "make_ss_rods.py")
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    return make


@pytest.fixture(scope="module")
def mechs():
    return cl.load_path(BALLS), cl.load_path(HINGES)


def test_the_fixture_files_are_those_make_ss_rods_writes():
    for name, text in _maker().files().items():
        assert (FIXTURES / name).read_text() == text, name


def test_the_rule_finds_each_rod_once_and_no_other_ball():
    tree = rewrite(build_tree(BALLS), read_sidecar(FIXTURES / "ss_rods.loops.toml")["joint_types"])
    closures = cl.load_path(HINGES).closures
    found = rod_balls.rods(tree, closures)
    # not platform_ball (the platform is held at five points), not ball_5a (rod 5's second ball: one per group)
    assert [r.ball for r in found] == RODS
    assert dict((r.ball, r.group) for r in found)["ball_5b"] == ("ball_5b", "ball_5a")
    g = _maker().geometry()
    for r in found:  # every frame is world-aligned at the neutral configuration: the axes are world directions
        i = int(r.ball[5])
        start, end = (g["P"][5], g["C"][5]) if r.ball == "ball_5b" else (g["C"][i], g["P"][i])
        np.testing.assert_allclose(r.axis, (end - start) / np.linalg.norm(end - start), rtol=0, atol=1e-15)
        assert r.length == pytest.approx(np.linalg.norm(end - start), rel=1e-15)
    R0 = rod_balls.chart(found[0].axis)
    np.testing.assert_allclose(R0.T @ R0, np.eye(3), atol=1e-15)
    assert np.linalg.det(R0) == pytest.approx(1.0) and np.allclose(R0[:, 2], found[0].axis)


def test_a_ball_held_otherwise_is_no_rod():
    tree = rewrite(build_tree(BALLS), read_sidecar(FIXTURES / "ss_rods.loops.toml")["joint_types"])
    closures = list(cl.load_path(HINGES).closures)
    weld_to_world = cl.FrameClosure("tip_1", "world")  # rod 1 held whole: no spin left
    masked = cl.MaskedClosure("tip_2", "anchor_3", [True, True, True, True, False, False])
    assert [r.ball for r in rod_balls.rods(tree, [*closures, weld_to_world, masked])] == ["ball_0", "ball_5b",
                                                                                       "ball_3", "ball_4"]


def test_the_chart_is_swing_swing_spin_about_the_rods_axis_and_the_neutral_is_the_balls():
    sidecar = read_sidecar(FIXTURES / "ss_rods.loops.toml")
    balls = rewrite(build_tree(BALLS), sidecar["joint_types"])
    axis = rod_balls.rods(balls, cl.load_path(HINGES).closures)[2].axis  # ball_1
    hinged = rewrite(build_tree(BALLS), sidecar["joint_types"], spins={"ball_1": (axis, np.eye(3))})
    assert [hinged.names[j] for j in range(6, 9)] == ["ball_1_swing_1", "ball_1_swing_2", "ball_1_spin"]
    assert all(hinged.existFrame(n, pin.FrameType.JOINT) for n in hinged.names[6:9])
    assert all(hinged.inertias[j].mass == 0.0 for j in (6, 7))  # the intermediate bodies are massless
    data_b, data_h = balls.createData(), hinged.createData()
    pin.framesForwardKinematics(balls, data_b, pin.neutral(balls))
    pin.framesForwardKinematics(hinged, data_h, pin.neutral(hinged))
    for f in balls.frames[1:]:  # every frame where the ball tree puts it at the neutral configuration
        if f.type != pin.FrameType.JOINT:
            assert data_h.oMf[hinged.getFrameId(f.name, f.type)].isApprox(data_b.oMf[balls.getFrameId(f.name, f.type)], 1e-15)
    q = pin.neutral(hinged)
    q1, q2, q3 = 0.3, -0.7, 1.1
    q[[hinged.joints[j].idx_q for j in (6, 7, 8)]] = q1, q2, q3
    pin.framesForwardKinematics(hinged, data_h, q)
    R0 = rod_balls.chart(axis)
    rot = [pin.exp3(np.array(e) * x) for e, x in zip(np.eye(3), (q1, q2, q3))]
    expected = data_b.oMf[balls.getFrameId("rod_1", pin.FrameType.BODY)].rotation @ R0 @ rot[0] @ rot[1] @ rot[2] @ R0.T
    np.testing.assert_allclose(data_h.oMf[hinged.getFrameId("rod_1", pin.FrameType.BODY)].rotation, expected, atol=1e-15)


def test_info_lists_the_spin_hinges_as_independent_coordinates(capfd):
    code, out, err = run(capfd, "info", BALLS)
    assert code == 0
    assert err.count("closed-loop info: notice:") == 1
    assert "ball(s) ball_0, ball_5b, ball_1, ball_2, ball_3, ball_4 end rods" in err and "NAME_spin" in err
    assert (f"independent coordinates (12): crank_0, crank_1, crank_2, crank_3, crank_4, crank_5, {', '.join(SPINS)}"
            in out.splitlines())
    assert "closures: 5, 18 rows, rank 18, 0 redundant rows dropped" in out


def test_compare_passes_with_every_engine_that_applies(capfd, mechs):
    engines, skipped = build_engines(mechs[0], str(BALLS))
    assert [e.name for e in engines] == ["pinocchio", "pinocchio-constraint", "mujoco", "lagrange"]
    assert list(skipped) == ["mujoco-file"]  # only for MJCF models
    code, out, err = run(capfd, "compare", BALLS, "--samples", "6")
    assert code == 0 and out.splitlines()[-1] == "passes (without mujoco-file: left out, see above)", out
    result = cross_check(mechs[0], engines, 6, seed=4)
    assert result["passes"] and result["rejected"] == 0, result["pairs"]


def test_the_same_dynamics_as_the_mechanism_written_with_1_dof_joints(mechs):
    """An exact, independent check: the hand-written revolutes are parsed by Pinocchio from the URDF, no rewrite."""
    balls, hinges = mechs
    assert balls.independent_coordinates == hinges.independent_coordinates == (*(f"crank_{i}" for i in range(6)),
                                                                                *SPINS)
    qi, dqi, ddqi = independent_samples(hinges, 6, seed=2)
    qi = qi + np.random.default_rng(5).uniform(-1.0, 1.0, qi.shape) * np.r_[np.zeros(6), np.ones(6)]  # spins too
    tau_b, _ = balls.inverse_dynamics_independent(qi, dqi, ddqi)
    tau_h, _ = hinges.inverse_dynamics_independent(qi, dqi, ddqi)
    assert np.abs(tau_h).max() > 1e-2
    np.testing.assert_allclose(tau_b, tau_h, rtol=0, atol=1e-14 * np.abs(tau_h).max())
    for k in range(len(qi)):
        Mb, Mh = balls.mass_matrix_independent(qi[k]), hinges.mass_matrix_independent(qi[k])
        np.testing.assert_allclose(Mb, Mh, rtol=0, atol=1e-13 * np.abs(Mh).max())


def test_the_spins_carry_the_rods_own_axial_inertia_only(mechs):
    r"""The independent mass matrix's diagonal on a spin is the rod's inertia about the line through its ball
    centres, :math:`k^T (I_c + m(|d|^2 1 - d d^T)) k` summed over the rod's bodies (d: centre of mass from the
    ball), from the fixture's own numbers, at any configuration: a spin moves that rod only."""
    make = _maker()
    g = make.geometry()
    expected = {}
    for ball in RODS:
        i = int(ball[5])
        if ball == "ball_5b":
            M5 = 0.5 * (g["C"][5] + g["P"][5])
            parts = [(make.rod_inertia(np.zeros(3), M5 - g["P"][5], 0.01), np.zeros(3)),
                     (make.rod_inertia(np.zeros(3), M5 - g["C"][5], 0.01), g["C"][5] - g["P"][5])]
            k = g["C"][5] - g["P"][5]
        else:
            parts = [(make.rod_inertia(np.zeros(3), g["P"][i] - g["C"][i], 0.02), np.zeros(3))]
            k = g["P"][i] - g["C"][i]
        k = k / np.linalg.norm(k)
        total = 0.0
        for inertia, origin in parts:  # each body's frame origin from the rewritten ball's centre
            d = origin + inertia["com"]
            d_perp = d - (d @ k) * k
            total += k @ inertia["I"] @ k + inertia["mass"] * d_perp @ d_perp
        expected[f"{ball}_spin"] = total
    mech = mechs[0]
    names = mech.independent_coordinates
    qi, _, _ = independent_samples(mech, 3, seed=7)
    for q in (mech.independent_positions(mech.q_reference), *qi):
        M = mech.mass_matrix_independent(q)
        for name, value in expected.items():
            s = names.index(name)
            assert M[s, s] == pytest.approx(value, rel=1e-12), name
    assert 4e-7 < min(expected.values()) < 1e-6  # the rods' own axial 4e-7 kg m^2 plus 1 mm off axis


def test_a_model_that_loads_with_its_balls_keeps_them(capfd):
    """Only where the balls' free spins cannot be held by the other joints (FreeJointError) are they rewritten."""
    mech = cl.load_path(FIXTURES.parent / "mjcf" / "rewrites.urdf")
    assert "ball_a" in mech.physics.model.names and not mech.notices


def test_without_the_rule_the_model_is_refused_as_before():
    tree = rewrite(build_tree(BALLS), read_sidecar(FIXTURES / "ss_rods.loops.toml")["joint_types"])
    hinges = cl.load_path(HINGES)
    with pytest.raises(FreeJointError, match="within a multi-dof joint"):
        cl.ClosedLoopMechanism(tree, hinges.closures, hinges.actuated_joints)


def test_a_rewritten_revolute_with_damping_or_friction_is_refused_in_one_line(tmp_path, capfd):
    text = BALLS.read_text().replace('<axis xyz="0.0 0.0 1.0"/><limit lower="-100" upper="100" effort="1000" '
                                     'velocity="1000"/></joint>', '<axis xyz="0.0 0.0 1.0"/><limit lower="-100" '
                                     'upper="100" effort="1000" velocity="1000"/><dynamics damping="0.01" '
                                     'friction="0.2"/></joint>', 1)
    assert "damping" in text
    (tmp_path / "m.urdf").write_text(text)
    (tmp_path / "m.loops.toml").write_text((FIXTURES / "ss_rods.loops.toml").read_text())
    with pytest.raises(MechanismError, match="joint 'ball_0' becomes SPHERICAL but its URDF revolute has "
                                             "damping 0.01, friction 0.2"):
        cl.load_path(tmp_path / "m.urdf")
    line = one_line_error(*run(capfd, "info", tmp_path / "m.urdf")[::2])
    assert line.startswith("closed-loop info: error: sidecar 'joint_types': joint 'ball_0'")


def test_a_rod_far_from_its_neutral_at_the_reference_gets_its_chart_built_there(tmp_path, monkeypatch):
    """Rod 1 drawn 3 % too long: the reference (assembled) swings every rod away from its neutral orientation.
    With the threshold at 0 every rod's chart is built again at the reference: the hinges are zero there, the
    reference is the same configuration, and the engines still agree."""
    import re

    text = BALLS.read_text()
    line = next(x for x in text.splitlines() if 'name="tip_1_fixed"' in x)
    xyz = np.array([float(v) for v in re.search(r'origin xyz="([^"]+)"', line).group(1).split()])
    (tmp_path / "m.urdf").write_text(text.replace(line, line.replace(" ".join(repr(float(v)) for v in xyz),
                                                                      " ".join(repr(float(v)) for v in 1.03 * xyz))))
    (tmp_path / "m.loops.toml").write_text((FIXTURES / "ss_rods.loops.toml").read_text())
    neutral = cl.load_path(tmp_path / "m.urdf")
    monkeypatch.setattr(rod_balls, "SWING_MAX", 0.0)
    there = cl.load_path(tmp_path / "m.urdf")
    hinges = [j for j in range(1, there.physics.model.njoints) if "_swing_" in there.physics.model.names[j]
              or there.physics.model.names[j].endswith("_spin")]
    slots = [there.physics.model.joints[j].idx_q for j in hinges]
    assert len(slots) == 18 and np.abs(neutral.q_reference[slots]).max() > 1e-3
    np.testing.assert_allclose(there.q_reference[slots], 0.0, rtol=0, atol=1e-12)
    frames = []
    for mech in (neutral, there):
        model, data = mech.physics.model, mech.physics.model.createData()
        pin.framesForwardKinematics(model, data, mech.q_reference)
        frames.append({f.name: data.oMf[i] for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY})
    assert frames[0].keys() == frames[1].keys()
    for name, M in frames[0].items():
        assert frames[1][name].isApprox(M, 1e-12), name
    engines, _ = build_engines(there, str(tmp_path / "m.urdf"))
    result = cross_check(there, engines, 4, seed=1)
    assert result["passes"], result["pairs"]


def test_view_and_simulate_run_with_the_spins_as_coordinates(tmp_path, capfd):
    code, out, err = run(capfd, "view", BALLS, "-o", tmp_path / "v.html")
    assert code == 0 and (tmp_path / "v.html").stat().st_size > 10_000 and "notice:" in err
    code, out, err = run(capfd, "simulate", BALLS, "-o", tmp_path / "s.csv", "--duration", "0.02")
    assert code == 0, err
    header, *rows = (tmp_path / "s.csv").read_text().splitlines()
    columns = header.split(",")
    assert [c for c in columns if c.startswith("q_")] == [f"q_crank_{i}" for i in range(6)] + [f"q_{s}" for s in SPINS]
    table = np.array([[float(x) for x in r.split(",")] for r in rows])
    assert len(table) == 21 and np.abs(table[:, columns.index("closure_residual")]).max() < 1e-12
    energy = table[:, columns.index("energy")]
    assert np.ptp(energy) < 1e-9  # J: at rest under gravity, the rods spin up (centres of mass 1 mm off their axes)
    assert np.abs(table[-1, columns.index("dq_ball_1_spin")]) > 1e-3


def test_a_sidecar_damper_on_a_rods_ball_is_refused_in_one_line():
    spec = read_sidecar(FIXTURES / "ss_rods.loops.toml")
    spec["dampers"] = [{"joint": "ball_1", "damping": 0.1}]
    with pytest.raises(MechanismError, match=r"^damper on joint 'ball_1': that ball ends a rod and is written as three "
                                             r"hinges \(ball_1_swing_1, ball_1_swing_2, ball_1_spin\)"):
        cl.load(BALLS, spec)
    spec["dampers"] = [{"joint": "platform_ball", "damping": 0.1}]  # a ball that stays one keeps its damper
    mech = cl.load(BALLS, spec)
    ball = mech.physics.model.joints[mech.physics.model.getJointId("platform_ball")]
    assert mech.physics.damping[ball.idx_v : ball.idx_v + 3].tolist() == [0.1] * 3 and np.count_nonzero(mech.physics.damping) == 3


def test_the_sidecar_may_name_the_spin_hinges_as_independent_joints():
    spec = read_sidecar(FIXTURES / "ss_rods.loops.toml")
    spec["independent_joints"] = ["ball_2_spin"]
    assert cl.load(BALLS, spec).independent_coordinates[6:] == SPINS
    rewrites = FIXTURES.parent / "mjcf" / "rewrites"  # balls that keep them: no such hinge is made
    spec = read_sidecar(rewrites.with_suffix(".loops.toml"))
    spec["independent_joints"] = ["ball_a_spin"]
    with pytest.raises(MechanismError, match="independent joint 'ball_a_spin': no such joint"):
        cl.load(rewrites.with_suffix(".urdf"), spec)


def test_a_u_s_rod_has_no_free_spin_and_keeps_its_joints():
    """A rod on a universal joint with a ball at its other end (U-S): 2 + 3 joint velocities for the 5 relative
    ones a distance leaves two bodies, so no spin is idle; that rod is no rod of the rule, the five S-S ones are."""
    spec = read_sidecar(FIXTURES / "ss_rods.loops.toml")
    spec["joint_types"]["ball_2"] = "UJOINT_XY"
    mech = cl.load(BALLS, spec)
    assert mech.independent_coordinates[6:] == tuple(s for s in SPINS if s != "ball_2_spin")
    assert {"ball_2_X", "ball_2_Y"} <= set(mech.physics.model.names) and "ball(s) ball_0, ball_5b, ball_1, ball_3, " \
        "ball_4 end rods" in mech.notices[0]
    engines, _ = build_engines(mech, str(BALLS))
    result = cross_check(mech, engines, 4, seed=2)
    assert result["passes"], result["pairs"]
