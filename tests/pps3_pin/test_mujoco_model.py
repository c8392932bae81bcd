"""The 3PPS on MuJoCo (pps3_pin.engines.mujoco) against the closed form and the Pinocchio model."""

from __future__ import annotations

import numpy as np
import pytest

import closed_loop.mujoco as clm
from pps3_pin.closed_form import dynamics
from pps3_pin.errors import InputError, WorkspaceError
from pps3_pin.closed_form.model import ClosedFormModel
from pps3_pin.engines.mujoco import SIMULATION_SETTINGS, MujocoModel, mujoco_costs, simulate_mujoco
from pps3_pin.engines.pinocchio import PinocchioModel
from pps3_pin.mechanism.trajectory import paper_trajectory


@pytest.fixture(scope="module")
def mj(params):
    return MujocoModel(params)


@pytest.fixture(scope="module")
def random_samples(samples):
    return tuple(x[:150] for x in samples)


@pytest.mark.parametrize("stiffness", [0.0, 10e3, 20e3])
def test_forces_agree_with_the_closed_form_on_random_samples_and_the_paper_trajectory(params, samples, stiffness):
    p = params.with_stiffness(stiffness)
    mj = MujocoModel(p)
    qa, dqa, ddqa = (x[150:250] for x in samples)  # samples the other tests here do not use
    np.testing.assert_allclose(mj.inverse_dynamics(qa, dqa, ddqa), dynamics.inverse_dynamics(qa, dqa, ddqa, p),
                               rtol=0, atol=1e-9)
    tr = paper_trajectory(p)
    sl = slice(None, None, 2 if stiffness else 1)  # the whole trajectory once, every other sample after
    tau = mj.inverse_dynamics(tr.qa[sl], tr.dqa[sl], tr.ddqa[sl])
    ref = dynamics.inverse_dynamics(tr.qa[sl], tr.dqa[sl], tr.ddqa[sl], p)
    assert np.abs(tau - ref).max() < 1e-9
    assert np.abs(ref).max() > 10.0


def test_name_and_batch_shapes(mj, random_samples):
    qa, dqa, ddqa = (x[:12].reshape(3, 4, 3) for x in random_samples)
    assert mj.name == "mujoco"
    assert mj.inverse_dynamics(qa, dqa, ddqa).shape == (3, 4, 3)
    assert mj.forward_dynamics(qa, dqa, np.zeros((3, 4, 3))).shape == (3, 4, 3)
    assert mj.mass_matrix(qa).shape == (3, 4, 3, 3)
    R, P = mj.platform_pose(qa)
    assert R.shape == (3, 4, 3, 3) and P.shape == (3, 4, 3)


def test_forward_dynamics_inverts_the_closed_form(mj, params, random_samples):
    qa, dqa, ddqa = random_samples
    tau = dynamics.inverse_dynamics(qa, dqa, ddqa, params)
    np.testing.assert_allclose(mj.forward_dynamics(qa, dqa, tau), ddqa, rtol=0, atol=1e-9)


def test_mass_matrix_pose_and_passive_joints_agree_with_the_other_models(mj, params, random_samples):
    qa = random_samples[0][:40]
    cf, pm = ClosedFormModel(params), PinocchioModel(params)
    np.testing.assert_allclose(mj.mass_matrix(qa), cf.mass_matrix(qa), rtol=0, atol=1e-12)
    np.testing.assert_allclose(mj.mass_matrix(qa), pm.mass_matrix(qa), rtol=0, atol=1e-13)
    R, P = mj.platform_pose(qa)
    R_cf, P_cf = cf.platform_pose(qa)
    assert np.abs(R - R_cf).max() < 1e-12 and np.abs(P - P_cf).max() < 1e-12
    np.testing.assert_allclose(mj.passive_joints(qa), cf.passive_joints(qa), rtol=0, atol=1e-12)


def test_inputs_outside_the_workspace_are_refused_like_the_other_models(mj, params):
    bad = np.array([[0.01, 0.01, params.active_stroke[1] + 1e-3]])
    with pytest.raises(WorkspaceError, match="active stroke"):
        mj.inverse_dynamics(bad, np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(WorkspaceError):
        mj.platform_pose(np.array([0.01, 0.01]))
    with pytest.raises(InputError, match="leading shape"):
        mj.inverse_dynamics(np.full((2, 3), 0.01), np.zeros((3, 3)), np.zeros((2, 3)))


@pytest.fixture(scope="module")
def paper_forces(params):
    tr = paper_trajectory(params)
    return tr, dynamics.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params)


def test_hardened_replay_of_the_paper_trajectory_stays_within_1e_7_m(mj, params, paper_forces):
    tr, tau = paper_forces
    run = simulate_mujoco(params, tr.t, tau, np.concatenate([tr.qa[0], tr.dqa[0]]), 1e-4, model=mj)
    assert run.model == "mujoco" and run.t.size == 40001 and run.t[-1] == pytest.approx(4.0)
    on_samples = run.qa[::10]
    err = np.abs(on_samples - tr.qa).max()
    assert err < 1e-7
    assert err > 1e-12  # the soft constraints leave a measurable trace
    assert np.abs(run.P[::10] - ClosedFormModel(params).platform_pose(tr.qa)[1]).max() < 1e-6
    assert mj.engine.numerics.settings == SIMULATION_SETTINGS
    assert 0.0 < run.closure_position.max() < 1e-9 and 0.0 < run.closure_velocity.max() < 1e-6


def test_default_settings_replay_drifts_far_more(mj, params, paper_forces):
    tr, tau = paper_forces
    n = 201  # 0.2 s is enough to see it
    run = simulate_mujoco(params, tr.t[:n], tau[:n], np.concatenate([tr.qa[0], tr.dqa[0]]), 1e-4, clm.DEFAULT,
                          model=mj)
    assert np.abs(run.qa[::10] - tr.qa[:n]).max() > 1e-5
    mj.engine.set_settings(SIMULATION_SETTINGS)


def test_simulation_input_errors(mj, params, paper_forces):
    tr, tau = paper_forces
    with pytest.raises(InputError, match="start state"):
        simulate_mujoco(params, tr.t[:5], tau[:5], np.zeros(5), model=mj)
    with pytest.raises(WorkspaceError, match="start state is outside"):
        simulate_mujoco(params, tr.t[:5], tau[:5], np.array([-0.01, 0, 0, 0, 0, 0]), model=mj)
    with pytest.raises(InputError, match="increasing times"):
        simulate_mujoco(params, tr.t[:5][::-1], tau[:5], np.concatenate([tr.qa[0], tr.dqa[0]]), model=mj)
    with pytest.raises(WorkspaceError, match="left the workspace at t ="):
        simulate_mujoco(params, tr.t[:101], tau[:101] + 200.0, np.concatenate([tr.qa[0], tr.dqa[0]]), model=mj)


def test_costs_are_reported_in_microseconds():
    costs = mujoco_costs(samples=4, repeat=1)
    assert set(costs) == {"mj_forward_us", "mj_inverse_us", "mj_step_rk4_us", "rk4_step_us",
                          "inverse_dynamics_us", "forward_dynamics_us", "build_ms"}
    assert all(0.0 < v < 1e6 for v in costs.values())


def test_report_section_redoes_figure_10_and_separates_softness_from_model(tmp_path, params):
    from comparisons.report.mujoco_engine import report_section

    section = report_section(tmp_path, params)
    assert section.markdown.startswith("## MuJoCo")
    assert all(p.exists() and p.suffix == ".png" for p in section.files)
    s = section.summary["mujoco"]
    assert s["inverse_dynamics_max_diff_N"] < 1e-9
    mae = [row["force_mae_N"] for row in s["study"]]
    assert s["study"][0]["label"] == "default" and mae[0] == pytest.approx(np.mean(s["default_force_mae_N"]))
    assert mae[0] > 100 * mae[-1] and mae[-1] < 1e-4
    joint = [row["joint_max_m"] for row in s["study"]]
    assert joint[-1] < 1e-7 < joint[0]
    assert s["seconds"] < 60.0
