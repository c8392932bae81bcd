"""Over-constrained (CAD), passive and 0-DOF mechanisms through the engines and the workspace sampler."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import closed_loop as cl
from closed_loop.compare import build_engines, cross_check, sample
from closed_loop.cli.main import main

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"


# ------------------------------------------------------------------ over-constrained: the CAD-made SPM
@pytest.mark.parametrize("name", ["spm_cad", "spm"])
def test_cad_spms_agree_at_1e9_with_every_engine_over_half_a_radian(name):
    # the exact dynamics on U_r^T e = 0 (closed_loop.projection) in every engine: no tolerance excuse
    path = FIXTURES / f"{name}.xml"
    mech = cl.load_path(path)
    assert (mech.split.nc, mech.split.rank) == (12, 6) and mech.residual_at_reference > 1e-8  # inconsistent closures
    engines, skipped = build_engines(mech, path, ["pinocchio", "mujoco", "mujoco-file"])
    result = cross_check(mech, engines, samples=4, seed=5, span=0.5, tolerance=1e-9)
    assert result["passes"], result["pairs"]  # forward dynamics judged in force
    for pair in result["pairs"]:
        for key in ("inverse_dynamics", "mass_matrix"):
            assert pair["quantities"][key]["relative"] <= 1e-9
        # every engine assembles the same least-squares configuration
        assert pair["quantities"]["dependent_positions"]["relative"] <= 1e-10
    # the two MuJoCo paths (world axes, the basis's motion included) agree closer still
    mujocos = next(p for p in result["pairs"] if set(p["engines"]) == {"mujoco", "mujoco-file"})
    assert mujocos["quantities"]["inverse_dynamics"]["relative"] <= 1e-10


def _with_kept_rows(mech, rows, project: bool):
    """``mech`` working with the closure rows ``rows``: projected (the default for such closures) or as a
    fixed subset (the behaviour projection replaces, for comparison)."""
    mech.physics.stack.keep(rows)
    if project:
        mech.physics.stack.project(rows)
    mech.q_reference = mech.q_reference  # the reference tangent and branch of the new rows
    return mech


def test_the_answer_does_not_depend_on_the_rows_dropped():
    path = FIXTURES / "spm_cad.urdf"
    reference = cl.load_path(path)
    assert reference.physics.stack.projected
    s = sample(reference, 6, seed=2, span=0.5)
    # three sets of six rows, each regular at the reference: every rotation row, or a translation row mixed in
    out = {}
    for rows in ([3, 4, 5, 9, 10, 11], [3, 4, 5, 6, 9, 11], [1, 4, 5, 6, 7, 9]):
        for project in (True, False):
            mech = _with_kept_rows(cl.load_path(path), rows, project)
            tau = mech.inverse_dynamics_independent(s.q, s.dq, s.ddq)[0]
            ddq = mech.forward_dynamics_independent(s.q, s.dq, np.ones((len(s), 3)))[0][:, mech.split.ind_v]
            out[tuple(rows), project] = (tau, ddq)
    base_tau, base_ddq = out[(3, 4, 5, 9, 10, 11), True]
    scale_tau, scale_ddq = np.abs(base_tau).max(), np.abs(base_ddq).max()
    subset_spread = 0.0
    for (rows, project), (tau, ddq) in out.items():
        rel = max(np.abs(tau - base_tau).max() / scale_tau, np.abs(ddq - base_ddq).max() / scale_ddq)
        if project:
            assert rel < 1e-11, rows
        else:
            subset_spread = max(subset_spread, rel)
    assert subset_spread > 1e-8  # a fixed subset of rows does depend on the choice: the test can fail


# ------------------------------------------------------------------ passive and 0-DOF
@pytest.fixture
def passive_fivebar(tmp_path):
    text = (FIXTURES / "fivebar.loops.toml").read_text().replace('actuated_joints = ["motor_1", "motor_2"]',
                                                                 "actuated_joints = []")
    assert "actuated_joints = []" in text
    sidecar = tmp_path / "passive.loops.toml"
    sidecar.write_text(text)
    return FIXTURES / "fivebar.urdf", sidecar


def test_a_passive_mechanism_moves_under_gravity_and_springs(passive_fivebar):
    urdf, sidecar = passive_fivebar
    mech = cl.load(urdf, sidecar)
    assert (mech.split.na, mech.split.ni) == (0, 2)
    s = sample(mech, 4, seed=1, span=0.3)
    ddq = mech.forward_dynamics_independent(s.q, s.dq, np.zeros((4, 0)))[0][:, mech.split.ind_v]
    assert np.abs(ddq).min() > 1e-3  # it falls: not a stub
    # the free motion needs no generalized force: inverse dynamics of it is zero
    tau = mech.inverse_dynamics_independent(s.q, s.dq, ddq)[0]
    assert np.abs(tau).max() < 1e-12 * np.abs(mech.mass_matrix_independent(s.q)).max() * np.abs(ddq).max() + 1e-12


def test_compare_on_a_passive_mechanism(capfd, passive_fivebar, tmp_path):
    urdf, sidecar = passive_fivebar
    code = main(["compare", str(urdf), "--loops", str(sidecar), "--samples", "5", "--jobs", "1",
                 "-o", str(tmp_path / "p.json")])
    out, err = capfd.readouterr()
    assert code == 0, out + err
    assert "forward dynamics" in out and "Traceback" not in err


TRIANGLE = """<?xml version="1.0"?>
<robot name="triangle">
  <link name="world"/>
  <joint name="j1" type="revolute"><parent link="world"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="0.2"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="l2"><inertial><origin xyz="0.1 0 0"/><mass value="0.2"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
  <joint name="tip_fixed" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>
  <link name="tip"/>
  <joint name="anchor_fixed" type="fixed"><parent link="world"/><child link="anchor"/><origin xyz="0.2 0.2 0"/></joint>
  <link name="anchor"/>
</robot>
"""


def test_a_structure_that_cannot_move_gives_empty_results(capfd, tmp_path):
    (tmp_path / "triangle.urdf").write_text(TRIANGLE)
    (tmp_path / "triangle.loops.toml").write_text(
        'actuated_joints = []\ngravity_m_per_s2 = [0.0, -9.81, 0.0]\n\n'
        '[[closures]]\ntype = "point"\nframe_a = "tip"\nframe_b = "anchor"\n')
    mech = cl.load_path(tmp_path / "triangle.urdf")
    assert mech.split.ni == 0
    assert mech.inverse_dynamics_independent(np.zeros((2, 0)), np.zeros((2, 0)), np.zeros((2, 0)))[0].shape == (2, 0)
    for argv in (["info"], ["compare", "--samples", "3", "--jobs", "1", "-o", str(tmp_path / "t.json")]):
        code = main([argv[0], str(tmp_path / "triangle.urdf"), *argv[1:]])
        out, err = capfd.readouterr()
        assert code == 0 and "Traceback" not in err, err

    result = json.loads((tmp_path / "t.json").read_text())
    pair = next(p for p in result["pairs"] if set(p["engines"]) == {"pinocchio", "mujoco"})
    assert pair["quantities"]["inverse_dynamics"]["components"] == []
    # the joint angles of the triangle are still compared: both engines close it the same way
    assert pair["quantities"]["dependent_positions"]["relative"] < 1e-9


# ------------------------------------------------------------------ the sampler
def test_the_sampler_is_seeded_bounded_and_clipped():
    mech = cl.load_path(FIXTURES / "leg.urdf")
    a, b = sample(mech, 12, seed=4, span=0.4), sample(mech, 12, seed=4, span=0.4)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.ddq, b.ddq) and a.rejected == b.rejected
    assert not np.array_equal(a.q, sample(mech, 12, seed=5, span=0.4).q)
    ref = mech.independent_positions(mech.q_reference)
    assert np.all(np.abs(a.q - ref) <= 0.4 + 1e-12) and np.abs(a.dq).max() <= 1.0
    # every accepted sample assembles from the reference on its branch
    mech.assemble_independent(a.q)
    # nothing acceptable (every closure system counts as near-singular): one clear error after bounded work
    with pytest.raises(cl.ClosedLoopError, match=r"no sample is reachable within \+-0.1 m or rad") as info:
        sample(mech, 5, seed=0, span=0.1, rcond_min=1.0, max_rounds=4)
    counts = [int(x) for x in re.findall(r"(\d+) (?:near-singular|out of reach)", str(info.value))]
    assert sum(counts) == 20  # 4 rounds of 5 candidates, each counted once


def test_the_sampler_clips_to_the_joint_limits(tmp_path):
    text = (FIXTURES / "fivebar.urdf").read_text()
    limited = text.replace('<limit lower="-100" upper="100"', '<limit lower="-0.05" upper="0.05"', 2)
    (tmp_path / "fivebar.urdf").write_text(limited)
    (tmp_path / "fivebar.loops.toml").write_text((FIXTURES / "fivebar.loops.toml").read_text())
    mech = cl.load_path(tmp_path / "fivebar.urdf")
    s = sample(mech, 20, seed=0, span=0.3)
    col = list(mech.independent_q_names).index("motor_1")
    assert np.abs(s.q[:, col]).max() == pytest.approx(0.05) and np.abs(s.q[:, col]).max() <= 0.05


# ------------------------------------------------------------------ unnamed MJCF joints
UNNAMED = Path(__file__).resolve().parents[1] / "fixtures" / "mjcf" / "unnamed_joints.xml"


def test_unnamed_mjcf_joints_map_to_their_own_mujoco_joints():
    import mujoco

    from closed_loop.mujoco import CoordinateMap

    mech = cl.load_path(UNNAMED)
    names = [mech.physics.model.names[j] for j in range(1, mech.physics.model.njoints)]
    assert sorted(names) == ["coupler_0", "coupler_1", "coupler_2", "crank", "rocker"]
    m = mujoco.MjModel.from_xml_path(str(UNNAMED))
    q = np.zeros(mech.physics.model.nq)
    for k, name in enumerate(names):  # a distinct value per joint, by Pinocchio name
        q[mech.physics.model.joints[mech.physics.model.getJointId(name)].idx_q] = 0.1 * (k + 1)
    qpos = CoordinateMap(mech.physics.model, m).q_to_mujoco(q)
    # MuJoCo's joints in file order: crank; the coupler's slide x, slide z, hinge; the rocker's hinge
    expected = {"crank": 0, "coupler_0": 1, "coupler_1": 2, "coupler_2": 3, "rocker": 4}
    for k, name in enumerate(names):
        assert qpos[m.jnt_qposadr[expected[name]]] == pytest.approx(0.1 * (k + 1), abs=0)


def test_unnamed_mjcf_joints_agree_with_mujoco_reading_the_file():
    mech = cl.load_path(UNNAMED)
    assert (mech.split.ni, mech.split.rank) == (1, 4)
    engines, _ = build_engines(mech, UNNAMED, ["pinocchio", "mujoco-file"])
    result = cross_check(mech, engines, samples=8, seed=3, span=0.3, tolerance=1e-9)
    assert result["passes"], result["pairs"]
    (pair,) = result["pairs"]
    assert pair["quantities"]["dependent_positions"]["relative"] <= 1e-12
    assert pair["quantities"]["inverse_dynamics"]["relative"] <= 1e-10
