"""Every number of a URDF parsed and physically valid, or one line and exit 2 (closed_loop.loaders.urdf_check).

tests/fixtures/mjcf/arm.urdf is valid; each case breaks one number (or the tree) and must be refused
naming the element, the attribute and the text, never loaded with a silent zero. A 2000-link chain
loads (no recursion), a joint cycle is refused instead of crashing Pinocchio.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import closed_loop as cl
from closed_loop.cli.main import main
from closed_loop.loaders.urdf import build_tree

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "mjcf"
ARM = (FIXTURES / "arm.urdf").read_text()
SIDECAR = (FIXTURES / "arm.loops.toml").read_text()

CASES = [
    ('ixx="0.001"', 'ixx="np.float64(0.001)"', "<link 'upper'> <inertia ixx>: must be a finite number, got 'np.float64(0.001)'"),
    ('<mass value="1.2"/>', '<mass value="nan"/>', "<link 'upper'> <mass value>: must be a finite number, got 'nan'"),
    ('<mass value="1.2"/>', '<mass value="inf"/>', "<mass value>: must be a finite number, got 'inf'"),
    ('<mass value="1.2"/>', '<mass value="-0.3"/>', "<link 'upper'> <mass value>: must be >= 0, got '-0.3'"),
    ('<mass value="1.2"/>', '<mass value="abc"/>', "<mass value>: must be a finite number, got 'abc'"),
    ('<mass value="1.2"/>', '<mass value=""/>', "<mass value>: must be a finite number, got ''"),
    ('<mass value="1.2"/>', "", "<link 'upper'> <inertial>: no <mass value>"),
    ('ixx="0.001" ', "", "<inertial>: missing ixx"),
    ('ixx="0.001"', 'ixx="-0.001"', "not positive semi-definite"),
    ('ixx="0.001"', 'ixx="nan"', "<inertia ixx>: must be a finite number, got 'nan'"),
    ('ixx="0.001" ixy="0"', 'ixx="0.001" ixy="0.01"', "not positive semi-definite"),
    ('izz="0.0003"/>\n    </inertial>\n    <visual>', 'izz="0.003"/>\n    </inertial>\n    <visual>', "triangle inequality"),
    ('<origin xyz="0 0 0.5" rpy="0 0 0"/>', '<origin xyz="0 0 0.5" rpy="0 0"/>', "<joint 'shoulder'> <origin rpy>: must be 3 finite numbers, got '0 0'"),
    ('<origin xyz="0 0 0.5"', '<origin xyz="0 0 inf"', "<origin xyz>: must be 3 finite numbers"),
    ('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>', "<joint 'shoulder'> <axis xyz>: a joint axis cannot be zero"),
    ('effort="50"', 'effort="lots"', "<limit effort>: must be a finite number, got 'lots'"),
    ('damping="0.1"', 'damping="-0.1"', "<dynamics damping>: must be >= 0"),
    ('radius="0.02"', 'radius="0,02"', "<cylinder radius>: must be a finite number, got '0,02'"),
    ('<child link="fore"/>', '<child link="upper"/>', "link 'upper' is the child of two joints ('shoulder', 'elbow')"),
    ('<child link="fore"/>', '<child link="nowhere"/>', "<joint 'elbow'>: <child link='nowhere'> names no link"),
]


@pytest.mark.parametrize("old, new, message", CASES, ids=[c[2][:50] for c in CASES])
def test_bad_numbers_are_refused_in_one_line(tmp_path, capfd, old, new, message):
    assert old in ARM, old
    path = tmp_path / "arm.urdf"
    path.write_text(ARM.replace(old, new, 1))
    (tmp_path / "arm.loops.toml").write_text(SIDECAR)
    with pytest.raises(cl.MechanismError, match=re.escape(message)) as info:
        cl.load_path(path)
    assert "\n" not in str(info.value)
    capfd.readouterr()
    assert main(["info", str(path)]) == 2
    out, err = capfd.readouterr()
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in err, err


def test_the_valid_arm_loads_with_every_number_of_the_file():
    mech = cl.load_path(FIXTURES / "arm.urdf")
    upper = mech.physics.model.inertias[mech.physics.model.getJointId("shoulder")]
    assert upper.mass == 1.2
    np.testing.assert_array_equal(upper.lever, [0.0, 0.0, 0.15])
    np.testing.assert_allclose(upper.inertia, np.diag([0.001, 0.0012, 0.0003]), rtol=0, atol=1e-18)  # about the centre
    assert mech.physics.damping.tolist() == [0.1, 0.0]


def test_the_generator_bug_would_have_changed_the_torques(tmp_path):
    # what Pinocchio alone makes of ixx="np.float64(0.001)": zero inertia, other torques, no word
    broken = ARM.replace('ixx="0.001"', 'ixx="np.float64(0.001)"', 1)
    good, silent = pin.buildModelFromXML(ARM), pin.buildModelFromXML(broken)
    q, v, a = np.array([0.3, -0.5]), np.zeros(2), np.array([2.0, -1.0])
    tau_good = pin.rnea(good, good.createData(), q, v, a)
    tau_silent = pin.rnea(silent, silent.createData(), q, v, a)
    assert abs(tau_good[0] - tau_silent[0]) > 1e-4  # the error our check prevents
    with pytest.raises(cl.MechanismError, match="np.float64"):
        cl.load(broken, SIDECAR)


def test_a_joint_cycle_is_refused_not_a_crash(capfd):
    assert main(["info", str(FIXTURES / "cyclic.urdf")]) == 2
    err = capfd.readouterr().err.strip()
    assert err.count("\n") == 0 and "URDF joints form a cycle through joint" in err


def test_a_2000_link_chain_loads():
    n = 2000
    inertial = '<inertial><origin xyz="0 0 0.05"/><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-5"/></inertial>'
    links = "".join(f'<link name="l{i}">{inertial if i else ""}</link>' for i in range(n + 1))
    joints = "".join(f'<joint name="j{i}" type="{"revolute" if i == 0 else "fixed"}"><parent link="l{i}"/>'
                     f'<child link="l{i + 1}"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>'
                     '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>' for i in range(n))
    mech = cl.load(f'<robot name="chain">{links}{joints}</robot>', {"actuated_joints": ["j0"]})
    assert mech.split.nv == 1 and len(mech.physics.model.frames) == 2 * n + 2
    body = mech.physics.model.inertias[1]  # 2000 links of 0.1 kg, every 0.1 m, merged on the one joint
    assert body.mass == pytest.approx(200.0, rel=1e-12)
    assert body.lever[2] == pytest.approx(np.mean(0.1 * np.arange(n) + 0.05), rel=1e-12)
    revolute = joints.replace('"fixed"', '"revolute"')  # every link moving: the tree (the mechanism's data is O(nv^3))
    assert build_tree(f'<robot name="chain">{links}{revolute}</robot>').nv == n


TOOL = ('<joint name="tool_mount" type="fixed"><parent link="fore"/><child link="tool"/>'
        '<origin xyz="0 0 0.25"/>{axis}</joint>'
        '<link name="tool"><inertial><origin xyz="0 0 0.02"/><mass value="0.3"/>'
        '<inertia ixx="2e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="1e-4"/></inertial></link></robot>')


@pytest.mark.parametrize("joint_type", ["fixed", "revolute"])
def test_a_zero_axis_is_refused_only_where_the_joint_moves_about_it(capfd, tmp_path, joint_type):
    # URDF ignores the <axis> of a fixed joint; CAD exporters (onshape-to-robot) write xyz="0 0 0" there
    tool = TOOL.replace('type="fixed"', f'type="{joint_type}"').replace(
        "</joint>", '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>', 1)
    with_zero = ARM.replace("</robot>", tool.format(axis='<axis xyz="0 0 0"/>'))
    path = tmp_path / "arm.urdf"
    path.write_text(with_zero)
    (tmp_path / "arm.loops.toml").write_text(SIDECAR)
    if joint_type == "revolute":
        assert main(["info", str(path)]) == 2
        assert "<joint 'tool_mount'> <axis xyz>: a joint axis cannot be zero" in capfd.readouterr().err
        return
    mech = cl.load_path(path)
    reference = pin.buildModelFromXML(ARM.replace("</robot>", tool.format(axis="")))
    assert mech.split.nv == 2 and mech.physics.model.nv == reference.nv
    fore = mech.physics.model.inertias[mech.physics.model.getJointId("elbow")]
    assert fore.mass == pytest.approx(0.7 + 0.3, rel=1e-15)  # the tool merged onto the forearm
    np.testing.assert_allclose(fore.lever, reference.inertias[reference.getJointId("elbow")].lever, rtol=0, atol=1e-15)
    assert fore.lever[2] == pytest.approx((0.7 * 0.12 + 0.3 * 0.27) / 1.0, rel=1e-12)
