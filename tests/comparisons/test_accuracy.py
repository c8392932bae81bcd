"""The accuracy suite: the closed-form model against the Pinocchio model, and `pps3 compare`
of all three models (closed form, Pinocchio, MuJoCo).

The forces must agree within 1e-9 N on >= 2000 random workspace samples (plus the
grid, edge and zero-tilt samples) and on the paper's trajectory at 0, 10 and 20 N/mm.
The other outputs are held to bounds of the same relative size (1e-9 N on ~20 N is
5e-11 relative): positions 1e-12 m, rotations 1e-12, mass matrices 1e-11 kg,
accelerations 1e-9 m/s^2.
"""

import json

import numpy as np
import pytest

from comparisons.crosscheck.harness import FORCE_TOLERANCE_N, FORCES, compare
from comparisons.report.paper_data import trajectory_samples
from comparisons.crosscheck.samplers import standard_set
from comparisons.cli.main import main
from pps3_pin.engines.registry import get_model
from pps3_pin.mechanism.trajectory import paper_trajectory

FORCE_TOL_N = FORCE_TOLERANCE_N
BOUNDS = {
    FORCES: FORCE_TOL_N,
    "forward dynamics": 1e-9,  # m/s^2
    "mass matrix": 1e-11,  # kg
    "platform rotation": 1e-12,
    "platform position": 1e-12,  # m
    "passive joints": 1e-12,  # m
}


@pytest.fixture(scope="module")
def workspace_result(params):
    samples = standard_set(params, n_uniform=2000, seed=2024)
    assert samples.families["uniform"] == 2000 and len(samples) > 2300
    return compare(get_model("closed-form", params), get_model("pinocchio", params), samples)


@pytest.mark.parametrize("quantity", list(BOUNDS))
def test_models_agree_across_the_workspace(workspace_result, quantity):
    st = workspace_result.stats[quantity]
    assert np.isfinite(st.max_abs).all()
    assert st.worst <= BOUNDS[quantity], (quantity, st.worst, workspace_result.worst_sample(quantity))


def test_every_sample_family_is_checked(workspace_result):
    assert set(workspace_result.samples.families) == {"uniform", "grid", "edge", "zero-tilt"}
    assert workspace_result.skipped == ()
    # the forces are not trivially equal: gravity alone is ~20 N per joint
    assert np.abs(workspace_result.stats[FORCES].worst_values).min() > 5.0


@pytest.mark.parametrize("stiffness", [0.0, 10e3, 20e3])
def test_models_agree_on_the_paper_trajectory(params, stiffness):
    p = params.with_stiffness(stiffness)
    r = compare(get_model("closed-form", p), get_model("pinocchio", p), trajectory_samples(paper_trajectory(p)))
    assert len(r.samples) == 4001
    for quantity, bound in BOUNDS.items():
        assert r.stats[quantity].worst <= bound, (quantity, r.stats[quantity].worst)


def test_compare_cli_all_three_models_every_pair(tmp_path, capsys):
    path = tmp_path / "c.json"
    code = main(["compare", "--samples", "100", "--json", str(path)])
    out, err = capsys.readouterr()
    assert code == 0, err
    pairs = ("pinocchio - closed-form", "mujoco - closed-form", "mujoco - pinocchio")
    assert all(f"{p}:" in out for p in pairs) and out.count("PASS") == 4
    data = json.loads(path.read_text())
    assert data["models"] == ["closed-form", "pinocchio", "mujoco"] and data["passes"] is True
    assert [p["name"] for p in data["pairs"]] == list(pairs)
    for p in data["pairs"]:
        assert p["skipped"] == [] and 0.0 < p["quantities"][FORCES]["worst"] <= FORCE_TOL_N
        assert p["n_samples"] == data["n_samples"] > 100
    assert data["worst_force_N"] == max(p["quantities"][FORCES]["worst"] for p in data["pairs"])


def test_compare_cli_exit_codes_against_pinocchio(tmp_path, capsys):
    path = tmp_path / "c.json"
    code = main(["compare", "--samples", "200", "--models", "closed-form,pinocchio", "--json", str(path)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "pinocchio - closed-form" in out and "PASS" in out and "mujoco" not in out
    data = json.loads(path.read_text())
    assert data["models"] == ["closed-form", "pinocchio"] and len(data["pairs"]) == 1
    pair = data["pairs"][0]
    assert pair["model_a"] == "closed-form" and pair["model_b"] == "pinocchio"
    assert 0.0 < pair["quantities"][FORCES]["worst"] <= FORCE_TOL_N
    # round-off differences are real: a zero tolerance must fail, with exit status 1
    code = main(["compare", "--samples", "200", "--models", "closed-form,mujoco", "--tolerance", "0"])
    out, _ = capsys.readouterr()
    assert code == 1 and "FAIL" in out and "mujoco - closed-form" in out


def test_every_pair_of_engines_on_the_paper_trajectory(params):
    """The report's validation data (pps3 reproduce): every pair of the three engines within the bounds,
    the closed-form pairs are the validation runs, the third pair is the difference of the two runs' forces."""
    from comparisons.report.paper_sections import ENGINES, trajectory_pairs
    from comparisons.report.summary_text import at_a_glance

    tp = trajectory_pairs(params)
    assert ENGINES == ("closed-form", "pinocchio", "mujoco")
    assert [(c.model_a, c.model_b) for c in tp.pairs] == [("closed-form", "pinocchio"), ("closed-form", "mujoco"),
                                                           ("pinocchio", "mujoco")]
    for c in tp.pairs:
        assert len(c.samples) == 4001 and c.skipped == ()
        for quantity, bound in BOUNDS.items():
            assert 0.0 <= c.stats[quantity].worst <= bound, (c.model_b, c.model_a, quantity)
    assert tp.pairs[0] is tp.primary.comparison and tp.primary.reference == "pinocchio"
    e = tp.runs["mujoco"].tau_ref - tp.runs["pinocchio"].tau_ref
    np.testing.assert_array_equal(tp.pairs[2].stats[FORCES].max_abs, np.abs(e).max(0))
    assert np.abs(e).max() > 0.0  # two independent engines: rounding differs
    text = at_a_glance({"validation": {"models": list(ENGINES), "error": "pinocchio - closed-form",
                                       "mae_N": [1e-15] * 3, "max_abs_error_N": [2e-15] * 3, "paper_mae_N": [7e-4] * 3,
                                       "pairs": [{"name": "pinocchio - closed-form"},
                                                 {"name": "mujoco - closed-form", "mae_N": [3e-15] * 3,
                                                  "max_abs_error_N": [4e-15] * 3}]}})
    assert "`closed-form`, `pinocchio`, `mujoco`" in text and "mujoco - closed-form (N) | 3.00e-15" in text
    assert "4.00e-15" in text
