"""Computed-torque tracking with the closed-form model on the Pinocchio plant."""

import numpy as np
import pytest

from comparisons.control.report_section import control_section
from comparisons.control.tracking import OFFSET, Gains, scaled_params, track
from comparisons.report import progress as P
from comparisons.report.simulation_checks import simulation_section
from pps3_pin.closed_form import dynamics as D
from pps3_pin.engines.registry import get_model
from pps3_pin.engines.simulation import Simulator
from pps3_pin.mechanism.trajectory import paper_trajectory


@pytest.fixture(scope="module")
def plant(params):
    return Simulator(get_model("pinocchio", params))


@pytest.fixture(scope="module")
def desired(params):
    return paper_trajectory(params, duration=0.5, step=2e-3)


def test_scaled_params_scale_masses_inertia_and_stiffness_so_forces_scale(params, samples):
    qa, dqa, ddqa = samples
    p = scaled_params(params, 1.1)
    assert p.total_mass == pytest.approx(1.1 * params.total_mass)
    np.testing.assert_allclose(p.stiffness, 1.1 * params.stiffness)
    # the dynamics are linear in these parameters: every force term scales by the same factor
    np.testing.assert_allclose(D.inverse_dynamics(qa, dqa, ddqa, p), 1.1 * D.inverse_dynamics(qa, dqa, ddqa, params),
                               rtol=1e-12, atol=1e-12)


def test_exact_model_converges_like_the_designed_error_dynamics(params, plant, desired):
    """Exact model: the error obeys e'' = -K_p e_k - K_d e'_k with the command held over each step
    (a double integrator under a zero-order hold, from e(0) = -OFFSET, e'(0) = 0)."""
    gains = Gains()
    run = track(plant, params, desired, gains, OFFSET)
    h = float(desired.t[1] - desired.t[0])
    e, de = -np.asarray(OFFSET), np.zeros(3)
    linear = [e]
    for _ in range(len(run.t) - 1):
        u = -gains.kp * e - gains.kd * de
        e, de = e + h * de + 0.5 * h * h * u, de + h * u
        linear.append(e)
    # the rest is the variation of the desired acceleration within a step: O(h), ~1 um here
    np.testing.assert_allclose(run.error, np.array(linear), rtol=0, atol=2e-3 * np.abs(OFFSET).max())
    np.testing.assert_allclose(run.error[0], -np.asarray(OFFSET), rtol=0, atol=1e-15)
    assert run.max_error_after(0.3) < 2e-3 * np.abs(OFFSET).max()  # 1 mm -> below 2 um
    # the continuous design (1 + w t) exp(-w t) is approached: the hold only delays it slightly
    w, t = gains.omega, run.t[:, None]
    continuous = -np.asarray(OFFSET) * (1.0 + w * t) * np.exp(-w * t)
    assert np.abs(run.error - continuous).max() < 0.05 * np.abs(OFFSET).max()


def test_hold_remainder_halves_with_the_control_period(params, plant):
    late = []
    for step in (2e-3, 1e-3):
        run = track(plant, params, paper_trajectory(params, duration=0.4, step=step), Gains(), OFFSET)
        late.append(run.max_error_after(0.3))
    assert 1.7 < late[0] / late[1] < 2.3


@pytest.mark.parametrize("factor", [1.1, 0.9])
def test_mismatch_leaves_the_predicted_quasi_static_error(params, plant, desired, factor):
    run = track(plant, scaled_params(params, factor), desired, Gains(), OFFSET)
    late = run.t >= 0.3
    predicted = run.predicted_error()[late]
    assert np.abs(predicted).max() > 1e-4  # ~0.25 mm: the mis-modelled weight over K_p
    np.testing.assert_allclose(run.error[late], predicted, rtol=0, atol=0.03 * np.abs(predicted).max())
    # bounded, and far below the start offset's transient
    assert run.max_error_after(0.3) < 0.5 * np.abs(OFFSET).max()


def test_control_section_writes_its_figures_and_summary(tmp_path, params, monkeypatch):
    from comparisons.control import report_section as C
    from comparisons.report import figures as F

    said, figs, finish = [], {}, F.finish

    def keep(fig, path):
        figs[path.name] = fig
        return finish(fig, path)

    monkeypatch.setattr(F, "finish", keep)
    with P.listening(said.append):
        sec = control_section(tmp_path, params, duration=0.6, step=3e-3)
    top, zoom = figs["control_forces.png"].axes[:2]
    for a in (top, zoom):  # the feed-forward: dashed, narrower and drawn over the applied force, so both show
        applied = [ln for ln in a.get_lines() if ln.get_label().endswith("applied")]
        ff = [ln for ln in a.get_lines() if ln.get_label().endswith("feed-forward")]
        assert len(applied) == len(ff) == 3
        assert all(f.get_linestyle() != "-" and f.get_linewidth() < b.get_linewidth() for f, b in zip(ff, applied))
        assert all(a.get_lines().index(f) > a.get_lines().index(b) for f, b in zip(ff, applied))
    assert zoom.get_xlim() == (0.0, C.ZOOM_S)
    lo, hi = top.get_ylim()
    run_ff = np.concatenate([ln.get_ydata() for ln in top.get_lines() if ln.get_label().endswith("feed-forward")])
    assert lo < run_ff.min() and run_ff.max() < hi and hi - lo < 2 * np.ptp(run_ff)  # zoomed on the feed-forward
    for label in ("exact model", "model +10 %", "model -10 %"):  # progress inside the section, in words
        what = f"forward simulation, Pinocchio plant, {label}"
        mine = [m for m in said if m.startswith(what + ": ")]
        assert mine[0] == f"{what}: 0 %" and mine[-1] == f"{what}: 100 %", said
    assert sec.markdown.startswith("## Model-based tracking control")
    assert len(sec.files) == 2 and all(p.exists() and p.stat().st_size > 1000 for p in sec.files)
    cases = sec.summary["control"]["cases"]
    assert set(cases) == {"exact model", "model +10 %", "model -10 %"}
    assert cases["exact model"]["max_error_after_settle_m"] < cases["model +10 %"]["max_error_after_settle_m"]
    for p in sec.files:
        assert f"({p.name})" in sec.markdown


def test_simulation_section_reports_fourth_order_and_the_interpolation_floor(tmp_path, params):
    said = []
    with P.listening(said.append):
        sec = simulation_section(tmp_path, params, duration=0.3, steps=(4e-3, 2e-3, 1e-3))
    for what in ("open-loop replays, closed-form model", "open-loop replays, Pinocchio plant",
                 "free motion, closed-form model", "free motion, Pinocchio plant"):
        assert f"{what}: 0 %" in said and f"{what}: 100 %" in said, said
    assert sec.markdown.startswith("## Forward simulation")
    assert all(p.exists() for p in sec.files)
    rep = sec.summary["simulation"]["replay_max_error_m"]
    exact = rep["closed-form"]["table at h/2"]
    assert 3.5 < np.log2(exact["0.004"] / exact["0.002"]) < 4.5
    table = rep["closed-form"]["1 ms table"]
    assert table["0.002"] < 1e-2 * table["0.001"]  # 2 ms steps only evaluate the table at its samples
    np.testing.assert_allclose(rep["pinocchio"]["table at h/2"]["0.002"], exact["0.002"], rtol=0, atol=5e-13)
    free = sec.summary["simulation"]["free_motion"]
    assert free["max_qa_difference_m"] < 1e-11 and free["max_closure_residual_m"] < 1e-12
    assert max(free["energy_drift_J"].values()) < 1e-9 * free["energy_J"]
