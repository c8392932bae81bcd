"""Couplings (gears, mimic joints, tendon equalities) and fixed tendons, checked against MuJoCo loading the same files."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

import closed_loop as cl
from closed_loop.compare import build_engines, cross_check
from closed_loop.engines.mujoco import MujocoFileEngine
from closed_loop.engines.pinocchio import PinocchioEngine
from closed_loop.couplings import Coupling, shifted
from closed_loop.errors import MechanismError
from closed_loop.loaders.mjcf import MjcfReader

MJCF = Path(__file__).resolve().parents[1] / "fixtures" / "mjcf"
URDF = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"


def _mujoco_rows(path: Path, mech, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's own equality rows (efc_pos, efc_J in Pinocchio's velocity order) of ``path`` at Pinocchio's ``q``
    (hinges and slides only: qpos = q, matched by joint name)."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    model = mech.physics.model
    for j in range(m.njnt):
        d.qpos[m.jnt_qposadr[j]] = q[model.joints[model.getJointId(m.joint(j).name)].idx_q]
    mujoco.mj_fwdPosition(m, d)
    rows = np.flatnonzero(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    J_mj = d.efc_J[: d.nefc * m.nv].reshape(d.nefc, m.nv)[rows]
    J = np.zeros((rows.size, model.nv))
    for j in range(m.njnt):
        J[:, model.joints[model.getJointId(m.joint(j).name)].idx_v] = J_mj[:, m.jnt_dofadr[j]]
    return d.efc_pos[rows], J


@pytest.mark.parametrize("name", ["gear_coupling", "tendon_equality"])
def test_coupling_rows_are_mujocos_own(name):
    """Residual and Jacobian of joint and tendon equalities (polynomials of degree 2 and 4, joint refs, tendon
    lengths at qpos0) equal MuJoCo's efc rows away from the assembled configuration."""
    path = MJCF / f"{name}.xml"
    mech = cl.load_path(path)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = mech.q_reference + rng.uniform(-0.4, 0.4, mech.split.nq)
        e, J = mech.physics.stack.position(q)
        e_mj, J_mj = _mujoco_rows(path, mech, q)
        assert np.abs(e).max() > 1e-3  # not assembled: the rows are compared where they are not zero
        np.testing.assert_allclose(e, e_mj, rtol=0, atol=1e-14)
        np.testing.assert_allclose(J, J_mj, rtol=0, atol=1e-14)


def test_coupling_bias_is_the_derivative_of_J_v():
    mech = cl.load_path(MJCF / "tendon_equality.xml")
    rng = np.random.default_rng(2)
    q, v = mech.q_reference + rng.uniform(-0.8, 0.8, mech.split.nq), np.array([2.0, -2.0, 1.0, 1.0])  # a, b, c, d
    h = 1e-5
    Jv = [mech.physics.stack.position(q + s * h * v)[1] @ v for s in (1, -1, 2, -2)]
    numeric = (8 * (Jv[0] - Jv[1]) - (Jv[2] - Jv[3])) / (12 * h)
    bias = mech.physics.stack.bias(q, v)
    assert abs(bias[0]) > 0.1  # t2's length moves at 3 rad/s
    np.testing.assert_allclose(bias, numeric, rtol=0, atol=1e-8)


def test_polynomial_re_expansion_is_exact():
    c = [0.3, -1.0, 0.1, 0.15, 0.2]
    x, d = np.linspace(-1, 1, 7), 0.37
    np.testing.assert_allclose(np.polynomial.polynomial.polyval(x, shifted(c, d)),
                               np.polynomial.polynomial.polyval(x + d, c), rtol=0, atol=1e-14)


@pytest.mark.parametrize("path, engines", [
    (MJCF / "gear_coupling.xml", {"pinocchio", "mujoco", "mujoco-file", "lagrange"}),
    (MJCF / "tendon_actuator.xml", {"pinocchio", "mujoco", "mujoco-file", "lagrange"}),
    (MJCF / "tendon_equality.xml", {"pinocchio", "mujoco", "mujoco-file", "lagrange"}),
    (URDF / "mimic_gripper.urdf", {"pinocchio", "mujoco", "lagrange"}),
])
def test_every_engine_that_applies_agrees(path, engines):
    mech = cl.load_path(path)
    built, skipped = build_engines(mech, path)
    assert {e.name for e in built} == engines
    assert "joint coupling" in skipped["pinocchio-constraint"]
    result = cross_check(mech, built, samples=6, seed=3)
    assert result["passes"], result["pairs"]


def test_the_tendons_forces_are_not_left_out():
    """Without its tendons (spring, damper) the mechanism disagrees with MuJoCo's reading of the file."""
    path = MJCF / "tendon_equality.xml"
    reader = MjcfReader(path)
    qi = np.array([[0.5, 0.2]])
    dq, ddq = np.array([[0.7, -0.4]]), np.array([[1.0, 2.0]])
    for tendons, agree in ((reader.tendons, True), ((), False)):
        mech = reader.mechanism(tendons=tendons)
        a = MujocoFileEngine(mech=mech, path=path).inverse_dynamics(qi, dq, ddq)
        b = PinocchioEngine(mech).inverse_dynamics(qi, dq, ddq)
        assert np.allclose(a, b, rtol=1e-11, atol=1e-13) == agree


def test_mimic_joints_against_mujocos_urdf_import(tmp_path, monkeypatch):
    """MuJoCo reads a URDF <mimic> as a joint equality: with the sidecar's coupling added to its spec, its
    dynamics are those of the mechanism (the compiled spec itself: ``MjSpec.to_xml`` rounds the inertias'
    principal axes to ~1e-7)."""
    path = URDF / "mimic_gripper.urdf"
    mech = cl.load_path(path)
    assert [c.name for c in mech.closures[1:]] == ["mimic right", "mimic pusher"]
    assert mech.independent_coordinates == ("left",)
    spec = mujoco.MjSpec.from_file(str(path))
    spec.option.gravity = [0.0, -9.81, 0.0]
    eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT)
    eq.name1, eq.name2 = "wrist", "left"
    eq.data[:3] = [0.05 + 0.02, 0.8, 0.3]  # the sidecar's joint_ref 0.02 moved into c0 (MuJoCo's refs are 0)
    compiled = spec.compile()
    xml = tmp_path / "mimic.xml"
    xml.write_text(spec.to_xml())
    monkeypatch.setattr(mujoco.MjModel, "from_xml_path", staticmethod(lambda _: compiled))
    qi, dq, ddq = np.array([[0.3], [-0.5]]), np.array([[0.8], [-1.1]]), np.array([[2.0], [0.5]])
    a = MujocoFileEngine(mech=mech, path=xml).inverse_dynamics(qi, dq, ddq)
    b = PinocchioEngine(mech).inverse_dynamics(qi, dq, ddq)
    assert np.abs(b).min() > 1e-3
    np.testing.assert_allclose(a, b, rtol=1e-11)


def test_a_tendon_actuator_drives_the_first_joint_of_its_tendon():
    path = MJCF / "tendon_actuator.xml"
    reader = MjcfReader(path)
    assert reader.transmissions == {"fingers": ("split", "right_driver")}
    mech = reader.mechanism()
    assert mech.actuated_joints == ("right_driver", "right_pad")
    # MuJoCo's moment arm of the tendon actuator is gear * c: its generalized force c u on the coordinate
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # ctrl 0: the position actuator pulls (force -kp * gear * L), the motor does nothing
    u = d.actuator_force[0]
    assert abs(u) > 1e-3 and d.actuator_force[1] == 0.0
    moment = d.qfrc_actuator / u
    assert moment[m.joint("right_driver").dofadr[0]] == pytest.approx(2 * 0.5, abs=1e-14)
    assert moment[m.joint("left_driver").dofadr[0]] == pytest.approx(2 * 0.5, abs=1e-14)
    G = mech.tangent_basis(mech.q_reference)
    c = np.zeros(mech.split.nv)
    for joint in ("right_driver", "left_driver"):
        c[mech.physics.model.joints[mech.physics.model.getJointId(joint)].idx_v] = 0.5
    assert c @ G[:, 0] == pytest.approx(1.0, abs=1e-14)  # the drivers move 1:1: one unit of u per unit of tau


def test_sidecar_couplings_and_their_refusals():
    urdf = (URDF / "mimic_gripper.urdf").read_text()
    base = 'actuated_joints = ["left"]\n[[closures]]\ntype = "coupling"\n'
    mech = cl.load(urdf, base + 'joint = {wrist = 2.0}\nleader = "left"\npolycoef = [0.0, 0.5]\n')
    c = mech.closures[0]
    assert isinstance(c, Coupling) and c.follower == (("wrist", 2.0),) and c.polycoef == (0.0, 0.5, 0.0, 0.0, 0.0)
    for extra, message in (('joint = "wrist"\ngear = 2\n', "unknown key 'gear'"),
                           ('leader = "left"\n', "missing key 'joint'"),
                           ('joint = "wrist"\npolycoef = [1, 2, 3, 4, 5, 6]\n', "polycoef must be 1 to 5"),
                           ('joint = "nope"\n', "unknown joint 'nope'"),
                           ('joint = "wrist"\nleader = 3\n', "'leader' must be a joint name")):
        with pytest.raises(MechanismError, match=message):
            cl.load(urdf, base + extra)
    with pytest.raises(MechanismError, match="names no joint"):
        cl.load(urdf.replace('<mimic joint="left" multiplier="0.02"/>', '<mimic joint="thumb"/>'),
                'actuated_joints = ["left"]\n')


def _mjcf(tmp_path, body: str) -> Path:
    path = tmp_path / "m.xml"
    path.write_text(f"""<mujoco><worldbody>
      <body><joint name="a" axis="0 0 1"/><geom size=".1" mass="1" pos=".2 0 0"/>
        <body pos=".4 0 0"><joint name="b" axis="0 0 1"/><geom size=".1" mass="1" pos=".2 0 0"/>
          <site name="s"/></body></body>
      <site name="w" pos="1 0 0"/></worldbody>{body}</mujoco>""")
    return path


def test_mjcf_refusals_and_notices(tmp_path):
    spatial = '<tendon><spatial name="rope"><site site="w"/><site site="s"/></spatial></tendon>'
    with pytest.raises(MechanismError, match="tendon 'rope': a spatial tendon .* only <fixed> tendons"):
        cl.load_path(_mjcf(tmp_path, spatial))
    armature = '<tendon><fixed name="t" armature="0.1"><joint joint="a" coef="1"/></fixed></tendon>'
    with pytest.raises(MechanismError, match="tendon armature is not supported"):
        cl.load_path(_mjcf(tmp_path, armature))
    limited = ('<tendon><fixed name="t" range="-1 1" frictionloss="0.2"><joint joint="a" coef="1"/>'
               '<joint joint="b" coef="-1"/></fixed></tendon>'
               '<equality><joint joint1="b" polycoef="0.1" active="false"/></equality>')
    mech = cl.load_path(_mjcf(tmp_path, limited))
    assert mech.closures == () and mech.split.ni == 2  # the inactive equality is skipped
    for notice in ("tendon 't': its range [-1, 1] is recorded, not enforced (as joint limits are)",
                   "tendon 't': its frictionloss 0.2 is left out (as the joints' friction loss is)"):
        assert notice in mech.notices
    held = cl.load_path(_mjcf(tmp_path, '<equality><joint joint1="b" polycoef="0.1"/></equality>'))
    assert held.independent_coordinates == ("a",)
    assert held.q_reference[held.physics.model.joints[held.physics.model.getJointId("b")].idx_q] == pytest.approx(0.1, abs=1e-15)


def test_info_prints_the_notices(tmp_path, capfd):
    from closed_loop.cli.main import main

    assert main(["info", str(MJCF / "tendon_equality.xml")]) == 0
    out, err = capfd.readouterr()
    assert "closures: 2 (2 couplings), 2 rows, rank 2" in out
    # the row as MuJoCo writes it: L1 - L1(qpos0) = p(L2 - L2(qpos0)), lengths and references in m or rad
    assert "  coupling eq_0: 2 c + 0.3 d - 0.1 = p(a - 0.5 b - 0.3), polycoef 0.02 0.4 -0.2 0.1 0.05\n" in out
    assert "notice: tendon 't2': its range [-1, 1] is recorded, not enforced" in err
    assert "notice: tendon 't2': its frictionloss 0.05 is left out" in err


def test_coupling_rows_in_the_structure():
    """A gear whose motor is actuated makes the link dependent; a coupling written twice is a redundant row."""
    mech = cl.load_path(MJCF / "gear_coupling.xml")
    link_v = mech.physics.model.joints[mech.physics.model.getJointId("link")].idx_v
    assert (mech.split.rank, mech.independent_coordinates, mech.split.dep_v.tolist()) == (1, ("motor", "tip"), [link_v])
    twice = cl.ClosedLoopMechanism(mech.physics.model, [*mech.closures, mech.closures[0]], mech.actuated_joints,
                                   mech.physics.springs.springs, dampers=mech.dampers, q_reference=mech.q_reference)
    assert (twice.split.nc, twice.split.rank) == (2, 1) and twice.singular_values[1] < 1e-12 * twice.singular_values[0]
    tau = twice.inverse_dynamics_independent(np.array([0.3, 0.1]), np.array([1.0, 0.5]), np.array([0.2, 0.3]))[0]
    ref = mech.inverse_dynamics_independent(np.array([0.3, 0.1]), np.array([1.0, 0.5]), np.array([0.2, 0.3]))[0]
    np.testing.assert_allclose(tau, ref, rtol=1e-13)


def test_samples_around_a_reference_outside_the_joint_range(tmp_path):
    """The sampler clips to the joint ranges widened to the reference's own value (a published model may close
    its loops outside a URDF range): the samples stay around the reference, none is out of reach."""
    from closed_loop.compare import sample

    text = (MJCF / "gear_coupling.xml").read_text().replace('name="tip" type="hinge"',
                                                             'name="tip" type="hinge" range="0.5 1.0"')
    path = tmp_path / "gear_range.xml"
    path.write_text(text)
    mech = cl.load_path(path)
    slot = mech.independent_coordinates.index("tip")
    assert mech.independent_positions(mech.q_reference)[slot] == 0.0  # below its range
    s = sample(mech, 20, seed=0, span=0.3)
    tip = s.q[:, slot]
    assert not s.rejected and tip.min() >= 0.0 and tip.max() <= 0.3 and np.count_nonzero(tip < 0.5) == 20


def test_sidecar_tendons_match_the_mujoco_rebuild():
    urdf = (URDF / "mimic_gripper.urdf").read_text()
    sidecar = ('actuated_joints = ["left"]\n[[tendons]]\nname = "t"\njoints = {wrist = 1.0, left = -0.5}\n'
               'stiffness = 0.3\ndamping = 0.05\nspringlength = 0.1\n')
    mech = cl.load(urdf, sidecar)
    assert mech.tendons == (cl.FixedTendon("t", (("wrist", 1.0), ("left", -0.5)), 0.3, 0.05, 0.1),)
    assert mech.physics.damped and mech.describe()["tendons"][0]["springlength"] == 0.1
    built, _ = build_engines(mech, None, ["pinocchio", "mujoco"])
    assert cross_check(mech, built, samples=4, seed=1)["passes"]
    with pytest.raises(MechanismError, match="unknown key 'coef'"):
        cl.load(urdf, sidecar + "coef = 1\n")
    with pytest.raises(MechanismError, match="'joints' must be a table"):
        cl.load(urdf, sidecar.replace("{wrist = 1.0, left = -0.5}", '"wrist"'))


FOLLOWER_NOTICE = ("actuated joint(s) that follow an actuated leader through a coupling, left out of the actuated "
                   "joints: right, wrist (leader left). Their motors' force is left out: it acts through the coupling "
                   "on the leader's coordinate, and inverse dynamics cannot split one coordinate's force between two "
                   "motors")


def test_actuated_followers_of_an_actuated_leader_are_left_out(capfd):
    """The right finger (a <mimic> follower) and the wrist (a sidecar coupling's follower), declared actuated beside
    their leader, add no motor: the mechanism is the one without them, to the last bit, and one notice says so."""
    from closed_loop.cli.main import main

    path = URDF / "mimic_gripper.urdf"
    mech = cl.load(path, URDF / "mimic_gripper_motors.loops.toml")
    ref = cl.load_path(path)
    assert (mech.actuated_joints, ref.actuated_joints) == (("left",), ("left",))
    assert mech.notices == (FOLLOWER_NOTICE,) and ref.notices == ()
    assert mech.describe()["notices"] == [FOLLOWER_NOTICE]
    qi, dq, ddq = np.array([[0.3], [-0.5]]), np.array([[0.8], [-1.1]]), np.array([[2.0], [0.5]])
    tau = mech.inverse_dynamics_independent(qi, dq, ddq)[0]
    assert np.abs(tau).min() > 1e-3
    np.testing.assert_array_equal(tau, ref.inverse_dynamics_independent(qi, dq, ddq)[0])
    built, _ = build_engines(mech, path, ["pinocchio", "mujoco"])
    assert cross_check(mech, built, samples=4, seed=1)["passes"]
    assert main(["info", str(path), "--loops", str(URDF / "mimic_gripper_motors.loops.toml")]) == 0
    out, err = capfd.readouterr()
    assert err.count("notice: ") == 1 and f"notice: {FOLLOWER_NOTICE}\n" in err
    assert "actuated (1): left\n" in out


def test_a_follower_reaches_its_actuated_leader_through_a_chain_of_couplings():
    """wrist follows right, right follows left (<mimic>): with left actuated, the wrist's motor is left out though
    its own leader is passive; the leader named is the chain's actuated one."""
    urdf = (URDF / "mimic_gripper.urdf").read_text()
    chain = '[[closures]]\ntype = "coupling"\njoint = "wrist"\nleader = "right"\npolycoef = [0.0, 0.5]\n'
    mech = cl.load(urdf, 'actuated_joints = ["wrist", "left"]\n' + chain)
    assert mech.actuated_joints == ("left",) and "wrist (leader left)" in mech.notices[0]
    alone = cl.load(urdf, 'actuated_joints = ["wrist"]\n' + chain)  # a follower driving a passive chain: accepted
    assert alone.actuated_joints == ("wrist",) and alone.notices == () and alone.independent_coordinates == ("wrist",)
    with pytest.raises(MechanismError, match="^actuated joint 'wrist' is listed twice$"):
        cl.load(urdf, 'actuated_joints = ["wrist", "left", "wrist"]\n' + chain)


def test_followers_of_a_passive_leader_refused_naming_the_leader():
    urdf = (URDF / "mimic_gripper.urdf").read_text()
    with pytest.raises(MechanismError) as exc:
        cl.load(urdf, 'actuated_joints = ["right", "pusher"]\n')
    assert str(exc.value) == (
        "the closures constrain the actuated joints themselves (closure rank 2, of which the passive joints carry 1): "
        "declare fewer actuated joints (declare the leader left actuated instead of its mimic followers right, pusher)")


def test_an_mjcf_joint_equality_follower_beside_its_actuated_leader(tmp_path):
    """joint1 of a joint equality follows joint2: a motor on each keeps only joint2's (MuJoCo's own reading of the
    file agrees with the mechanism's under that one motor)."""
    body = ('<equality><joint joint1="b" joint2="a" polycoef="0.1 -2"/></equality>'
            '<actuator><motor joint="b"/><motor joint="a"/></actuator>')
    path = _mjcf(tmp_path, body)
    mech = cl.load_path(path)
    assert mech.actuated_joints == ("a",) and mech.notices[0].endswith(
        "left out of the actuated joints: b (leader a). Their motors' force is left out: it acts through the coupling "
        "on the leader's coordinate, and inverse dynamics cannot split one coordinate's force between two motors")
    built, _ = build_engines(mech, path, ["pinocchio", "mujoco", "mujoco-file"])
    assert cross_check(mech, built, samples=4, seed=1)["passes"]


@pytest.mark.parametrize("joint, tolerance, bound", [
    ('"wrist"', 1e6, "0.001 rad"),  # a hinge: 1e-3 rad, as a frame closure's angular rows
    ('"wrist"', 2e-3, "0.001 rad"),
    ('{wrist = 2.0}', 2.5e-3, "0.002 rad"),  # the row is 2 wrist: the wrist itself may miss by 1.25e-3 rad
    ('"pusher"', 1e-3, "0.000163 m"),  # a slide: 1e-3 of the mechanism's size (its frames span 0.163 m)
    ('"wrist"', 1e-3, None), ('{wrist = 2.0}', 2e-3, None), ('"pusher"', 1.5e-4, None),
])
def test_a_coupling_tolerance_is_bounded_as_the_closures_are(capfd, tmp_path, joint, tolerance, bound):
    from closed_loop.cli.main import main

    urdf = (URDF / "mimic_gripper.urdf").read_text().replace('<mimic joint="left" multiplier="0.02"/>', "")
    sidecar = (f'actuated_joints = ["left"]\n[[closures]]\ntype = "coupling"\njoint = {joint}\nleader = "left"\n'
               f'tolerance = {tolerance!r}\n')
    (tmp_path / "m.urdf").write_text(urdf)
    (tmp_path / "m.loops.toml").write_text(sidecar)
    assert main(["info", str(tmp_path / "m.urdf")]) == (0 if bound is None else 2)
    err = capfd.readouterr().err
    if bound is None:
        assert "error" not in err
        return
    unit = bound.split()[1]
    assert err.count("\n") == 1 and (
        f"sidecar closures[0]: coupling 'tolerance' = {tolerance:g} {unit} is above {bound}, the bound of its follower"
        in err), err


def test_an_actuated_joint_a_coupling_holds_is_refused_naming_the_coupling(tmp_path):
    body = '<equality><joint name="hold" joint1="b" polycoef="0.1"/></equality><actuator><motor joint="b"/></actuator>'
    with pytest.raises(MechanismError) as exc:
        cl.load_path(_mjcf(tmp_path, body))
    assert str(exc.value).endswith("declare fewer actuated joints (b is held by its coupling 'hold': leave it out of "
                                   "the actuated joints)")
