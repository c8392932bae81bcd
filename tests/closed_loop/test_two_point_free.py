"""A body on a free joint held at two points (closed_loop.loaders.two_point_free): its swing about the line
through them as the independent coordinate, checked against the compound pendulum's own equation of motion
(inertia about the line by the parallel-axis theorem, from the box's dimensions) and against MuJoCo loading
the file itself (our fixture tests/fixtures/mjcf/two_point_pendulum.xml, and MuJoCo's own island_efc.xml
when the published models are checked out)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import run_closed_loop as run

import closed_loop as cl
from closed_loop.compare import build_engines, cross_check
from closed_loop.loaders.followers import file_with_followers
from closed_loop.loaders.mjcf import MjcfReader
from closed_loop.mujoco import CoordinateMap

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "mjcf" / "two_point_pendulum.xml"
ISLAND = Path("/work/published/google-deepmind+mujoco/test/engine/testdata/island/island_efc.xml")

# the fixture, as written in it (m, kg/m^3): the box's origin, the two points, the box's half sizes, centre, turn
ORIGIN = np.array([0.0, 0.0, 1.0])
P1, P2 = ORIGIN + [-0.1, 0.05, 0.12], np.array([0.15, -0.02, 1.2])
HALF, CENTRE, TURN, DENSITY = np.array([0.12, 0.05, 0.03]), ORIGIN + [0.02, 0.01, -0.04], [0.9, 0.2, 0.3, 0.1], 800.0
G = np.array([0.0, 0.0, -9.81])


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: the rotation by ``angle`` (rad) about the unit ``axis``."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _pendulum():
    """(unit axis u, mass m, I_u about the line, gravity torque about the line as a function of the swing):
    the box's inertia about its centre from its dimensions, turned by its quaternion, plus m d^2."""
    mass = DENSITY * 8 * np.prod(HALF)
    w, x, y, z = np.array(TURN) / np.linalg.norm(TURN)
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    a, b, c = HALF
    Ic = R @ np.diag(mass / 3 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])) @ R.T
    u = (P2 - P1) / np.linalg.norm(P2 - P1)
    r = CENTRE - P1
    d = r - (r @ u) * u  # the centre's offset square to the line
    inertia = u @ Ic @ u + mass * d @ d
    return u, mass, inertia, lambda theta: u @ np.cross(_rotation(u, theta) @ r, mass * G)


def _csv(text: str) -> dict[str, np.ndarray]:
    rows = list(csv.DictReader(io.StringIO(text)))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_a_free_body_held_at_two_points_swings_about_the_line_through_them():
    with pytest.raises(cl.FreeJointError, match="within a multi-dof joint"):
        MjcfReader(FIXTURE).mechanism()  # the plain reading: the free joint is neither held nor free as a block
    mech = cl.load_path(FIXTURE)
    assert mech.spin_rods == ("box_spin",) and mech.independent_coordinates == ("box_spin",)
    m = mech.physics.model
    assert [m.names[j] for j in range(1, m.njoints)] == ["box", "box_slide_x", "box_slide_y", "box_slide_z",
                                                           "box_swing_1", "box_swing_2", "box_spin"]
    _, mass, inertia, _ = _pendulum()
    # the box's own 5.23e-3 kg m^2 about its centre plus m d^2 = 1.152 kg (0.1902 m)^2 = 4.168e-2 kg m^2
    assert mass == pytest.approx(1.152, rel=1e-15) and inertia == pytest.approx(5.2287e-3 + 4.16793e-2, rel=1e-4)
    for theta in (0.0, 0.4, -1.1):
        M = mech.mass_matrix_independent(np.array([theta]))
        assert M.shape == (1, 1) and M[0, 0] == pytest.approx(inertia, rel=1e-12)


def test_the_keyframe_swing_is_the_reference():
    """The file's keyframe has the box swung by 0.7 rad (qpos to 12 digits): the follower's slides and hinges
    are set where the key puts the box, so the reference is the key's, not the follower's zero."""
    mech = cl.load_path(FIXTURE)
    np.testing.assert_allclose(mech.independent_positions(mech.q_reference), [0.7], atol=1e-10)
    m = mujoco.MjModel.from_xml_path(str(FIXTURE))
    key = CoordinateMap(mech.physics.model, file_with_followers(FIXTURE)).q_to_mujoco(mech.q_reference)[: m.nq]
    np.testing.assert_allclose(key, m.key_qpos[0], atol=1e-11)  # the box where the file's key puts it


def test_the_swing_obeys_the_pendulums_equation_in_forward_and_inverse_dynamics(tmp_path, capfd):
    """I_u theta'' = u . ((c - P1) x m g) + tau: no velocity term about a fixed line, whatever theta'."""
    _, _, inertia, torque = _pendulum()
    theta, rate, acc = np.array([0.0, 0.4, -1.1, 2.5]), np.array([0.0, 1.5, -3.0, 0.7]), np.array([1.0, -2.0, 0.5, 4.0])
    states = tmp_path / "states.csv"
    states.write_text("q_box_spin,dq_box_spin,ddq_box_spin\n"
                      + "".join(f"{a:.17g},{b:.17g},{c:.17g}\n" for a, b, c in zip(theta, rate, acc)))
    code, out, err = run(capfd, "forward-dynamics", FIXTURE, "-i", states, "-o", "-")
    assert code == 0, err
    expected = np.array([torque(t) for t in theta]) / inertia
    np.testing.assert_allclose(_csv(out)["ddq_box_spin"], expected, rtol=1e-13)
    code, out, err = run(capfd, "inverse-dynamics", FIXTURE, "-i", states, "-o", "-")
    assert code == 0, err
    np.testing.assert_allclose(_csv(out)["tau_box_spin"], inertia * acc - [torque(t) for t in theta], rtol=1e-13)


def test_mujoco_loading_the_file_has_the_same_swing():
    """MuJoCo's own mj_forward on the file (no follower), the box swung by theta about the line at rest: the
    constrained acceleration from MuJoCo's mass matrix, bias forces and constraint Jacobian (hard constraints)
    is the pendulum's; MuJoCo's own soft solution (its default impedance) is within 1 %."""
    u, _, inertia, torque = _pendulum()
    m = mujoco.MjModel.from_xml_path(str(FIXTURE))
    d = mujoco.MjData(m)
    for theta in (0.3, -0.8):
        R = _rotation(u, theta)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R.ravel())
        d.qpos[:] = np.r_[P1 + R @ (ORIGIN - P1), quat]
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        J = d.efc_J[: d.nefc * m.nv].reshape(d.nefc, m.nv)[d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY]
        assert np.abs(d.efc_pos[: d.nefc]).max() < 1e-15  # still assembled: the swing moves neither point
        kkt = np.block([[M, J.T], [J, np.zeros((len(J), len(J)))]])
        qacc = np.linalg.lstsq(kkt, np.r_[-d.qfrc_bias, np.zeros(len(J))], rcond=1e-12)[0][: m.nv]
        expected = torque(theta) / inertia
        assert u @ (R @ qacc[3:6]) == pytest.approx(expected, rel=1e-12)  # angular velocity in the body's frame
        np.testing.assert_allclose(R @ qacc[3:6], expected * u, atol=1e-11 * abs(expected))
        assert u @ (R @ d.qacc[3:6]) == pytest.approx(expected, rel=1e-2)


def test_the_pendulum_passes_compare_with_mujoco_loading_the_file():
    mech = cl.load_path(FIXTURE)
    engines, skipped = build_engines(mech, str(FIXTURE))
    assert [e.name for e in engines] == ["pinocchio", "mujoco", "mujoco-file", "lagrange"]
    assert "proximal iterations do not converge" in skipped["pinocchio-constraint"]
    result = cross_check(mech, engines, 6, seed=3)
    assert result["passes"] and result["rejected"] == 0, result["pairs"]
    assert any("free body held at two points" in n for n in result["notes"])


AXLE = """<mujoco>
  <worldbody>
    <body name="bar" pos="0 0 1">
      <freejoint/>
      <geom type="box" size="0.2 0.05 0.05" pos="0 0 -0.1"/>
    </body>
  </worldbody>
  <equality>
    <connect body1="bar" body2="world" anchor="-0.1 0 0"/>
    <connect body1="bar" body2="world" anchor="0 0 0"/>
    <connect body1="bar" body2="world" anchor="0.1 0 0"/>
  </equality>
</mujoco>
"""


def test_three_bearings_of_one_axle_are_two_points(tmp_path):
    """Three connects on one line hold nothing more than two: the same follower, the swing about the axle
    (x), with the bar's inertia about it, m (b^2 + c^2) / 3 + m d^2 = 4 kg (2 * 0.05^2 / 3 + 0.1^2) m^2; three
    off one line hold the bar whole (plain reading, no follower, no independent coordinate)."""
    path = tmp_path / "axle.xml"
    path.write_text(AXLE)
    mech = cl.load_path(path)
    assert mech.independent_coordinates == ("bar_spin",) and mech.split.rank == 11
    M = mech.mass_matrix_independent(mech.independent_positions(mech.q_reference))
    assert M[0, 0] == pytest.approx(4.0 * (2 * 0.05**2 / 3 + 0.1**2), rel=1e-12)
    path.write_text(AXLE.replace('anchor="0 0 0"', 'anchor="0 0.05 0"'))
    mech = cl.load_path(path)
    assert mech.independent_coordinates == () and not getattr(mech, "spin_rods", ()) and mech.split.rank == 6


CHAIN = """<mujoco>
  <worldbody>
    <body name="a" pos="0 0 1">
      <freejoint name="a"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
      <body name="b" pos="0.3 0 0">
        <joint name="b" type="ball"/>
        <geom type="capsule" fromto="0 0 0 0 0.1 -0.3" size="0.02"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect body1="a" body2="world" anchor="0 0 0"/>
    <connect body1="b" body2="world" anchor="0 0.1 -0.3"/>
  </equality>
</mujoco>
"""


def test_a_free_body_held_by_a_child_ball_beside_a_rod(tmp_path):
    """Body a (free) is held at the world's connect and at its child's ball; the child b is a rod (its ball, a
    connect at its other end): both followers in one model, each spin independent, the one real motion (the
    two links' common circle) a third coordinate; every engine that applies agrees."""
    path = tmp_path / "chain.xml"
    path.write_text(CHAIN)
    mech = cl.load_path(path)
    assert mech.spin_rods == ("b_spin", "a_spin") and mech.split.ni == 3
    assert {"a_spin", "b_spin"} <= set(mech.independent_coordinates)
    engines, _ = build_engines(mech, str(path))
    assert [e.name for e in engines] == ["pinocchio", "mujoco", "mujoco-file", "lagrange"]
    result = cross_check(mech, engines, 4, seed=4)
    assert result["passes"] and result["rejected"] == 0, result["pairs"]


@pytest.mark.skipif(not ISLAND.is_file(), reason="MuJoCo's test models are not checked out")
def test_mujocos_island_model_loads_with_its_notices_true(capfd):
    code, out, err = run(capfd, "info", ISLAND)
    assert code == 0, err
    assert "independent coordinates (14): " in out and out.split("independent coordinates (14): ")[1].split("\n")[0].endswith(
        ", connect_spin")
    assert "closures: 4 (1 coupling), 13 rows, rank 12, 1 redundant rows dropped" in out
    # the file's limited slide and its two joints with friction loss: said, and what they say is the file's
    m = mujoco.MjModel.from_xml_path(str(ISLAND))
    assert np.flatnonzero(m.jnt_limited).tolist() == [0] and m.jnt_range[0].tolist() == [0.0, 1.0]
    assert np.flatnonzero(m.dof_frictionloss).tolist() == [5, 6] and m.dof_frictionloss[5:7].tolist() == [15.0, 0.01]
    assert "notice: the range of 1 joint(s) (body_1 [0, 1] m) is recorded, not enforced" in err
    assert "notice: the frictionloss of 2 joint(s) (body_6 15 N, body_7 0.01 N m) is left out" in err
    assert err.count("notice:") == 2
