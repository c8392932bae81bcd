"""The comparison harness and `pps3 compare`, on closed-form models with known differences."""

from conftest import run
import json

import numpy as np
import pytest

from closed_loop import Capabilities
from comparisons.crosscheck import harness as H
from comparisons.crosscheck.samplers import standard_set, uniform
from comparisons.cli.main import main
from pps3_pin.engines.registry import get_model
from pps3_pin.mechanism.passive import passive_jacobian, passive_joints


class ForcesOnly:
    """A model with the required method only, adding ``offset(qa)`` to the closed-form forces."""

    capabilities = Capabilities()

    def __init__(self, params, offset=None):
        self.inner = get_model("closed-form", params)
        self.offset = offset

    def inverse_dynamics(self, qa, dqa, ddqa):
        tau = self.inner.inverse_dynamics(qa, dqa, ddqa)
        return tau if self.offset is None else tau + self.offset(qa)


@pytest.fixture(scope="module")
def samples(params):
    return standard_set(params, n_uniform=300, seed=11)


def test_identical_models_agree_exactly(params, samples):
    m = get_model("closed-form", params)
    r = H.compare(m, get_model("closed-form", params), samples)
    assert set(r.stats) == {q.name for q in H.QUANTITIES} and r.skipped == ()
    for st in r.stats.values():
        assert st.worst == 0.0 and (st.rms == 0.0).all()
    assert r.passes(0.0)


def test_stiffness_perturbation_shows_only_where_it_should(params, samples):
    dk = 37.0  # N/m
    a, b = get_model("closed-form", params), get_model("closed-form", params.with_stiffness(params.stiffness + dk))
    r = H.compare(a, b, samples, chunk=97, keep_values=True)  # uneven chunks
    # tau_b - tau_a = J_qa2p^T (dk q_p) (Eq. 51 is linear in k)
    e = dk * np.einsum("kji,kj->ki", passive_jacobian(samples.qa, params), passive_joints(samples.qa, params))
    st = r.stats[H.FORCES]
    va, vb = r.values[H.FORCES]
    np.testing.assert_array_equal(va, a.inverse_dynamics(samples.qa, samples.dqa, samples.ddqa))
    np.testing.assert_allclose(vb - va, e, rtol=1e-7, atol=1e-13)
    np.testing.assert_allclose(st.max_abs, np.abs(e).max(0), rtol=1e-9)
    np.testing.assert_allclose(st.mean_abs, np.abs(e).mean(0), rtol=1e-9)
    np.testing.assert_allclose(st.rms, np.sqrt((e**2).mean(0)), rtol=1e-9)
    k, j = np.unravel_index(np.argmax(np.abs(e)), e.shape)
    assert st.worst_sample == k and st.worst_component == f"tau{j + 1}"
    assert st.worst_values[1] - st.worst_values[0] == pytest.approx(e[k, j], rel=1e-9)
    assert r.stats["forward dynamics"].worst > 0.0
    for name in ("mass matrix", "platform rotation", "platform position", "passive joints"):
        assert r.stats[name].worst == 0.0, name
    assert r.passes(st.worst) and not r.passes(st.worst * 0.999)
    w = r.worst_sample()
    assert w["index"] == k and w["qa"] == samples.qa[k].tolist() and w["family"] == samples.family[k]


def test_missing_methods_are_skipped_and_progress_counts(params):
    s = uniform(250, params, seed=2)
    seen = []
    r = H.compare(get_model("closed-form", params), ForcesOnly(params), s, chunk=100, progress=seen.append)
    assert seen == [100, 100, 50]
    assert list(r.stats) == [H.FORCES]
    assert set(r.skipped) == {q.name for q in H.QUANTITIES[1:]}
    assert r.model_a == "closed-form" and r.model_b == "ForcesOnly"


def test_non_finite_values_fail_and_serialise_as_null(params, tmp_path):
    s = uniform(50, params, seed=4)
    bad = s.qa[17].copy()

    def offset(qa):
        out = np.zeros_like(qa)
        out[np.all(qa == bad, axis=-1), 1] = np.nan
        return out

    r = H.compare(get_model("closed-form", params), ForcesOnly(params, offset), s)
    st = r.stats[H.FORCES]
    assert st.worst_sample == 17 and st.worst_component == "tau2"
    assert not r.passes(1e300)
    data = json.loads(r.to_json(tolerance=1e-9), parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    q = data["quantities"][H.FORCES]
    assert q["max_abs"][1] is None and q["max_abs"][0] == 0.0 and q["worst"] is None
    assert data["passes"] is False and data["n_samples"] == 50


def test_json_round_trip_of_a_result(params, samples):
    b = get_model("closed-form", params.replace(m_platform=params.m_platform * 1.001))
    r = H.compare(get_model("closed-form", params), b, samples)
    data = json.loads(r.to_json(tolerance=1e-3))
    assert data["model_a"] == data["model_b"] == "closed-form"
    assert data["families"] == samples.families and data["n_samples"] == len(samples)
    for name, st in r.stats.items():
        q = data["quantities"][name]
        assert q["max_abs"] == st.max_abs.tolist() and q["unit"] == st.unit
        assert q["worst_sample_values"]["index"] == st.worst_sample
    assert data["quantities"]["mass matrix"]["worst"] > 0.0  # a heavier platform shows in M
    assert data["passes"] == r.passes(1e-3)


def test_table_lists_components_and_matrices(params, samples):
    r = H.compare(get_model("closed-form", params), get_model("closed-form", params.with_stiffness(0.0)), samples)
    text = H.format_table(r)
    lines = text.splitlines()
    assert lines[0].split()[:3] == ["quantity", "unit", "component"]
    assert sum("inverse dynamics" in ln for ln in lines) == 3
    assert sum("mass matrix" in ln and "all 9" in ln for ln in lines) == 1
    row = next(ln for ln in lines if "tau2" in ln and "inverse" in ln)
    assert float(row.split()[-3]) == pytest.approx(r.stats[H.FORCES].max_abs[1], rel=1e-3)


# ------------------------------------------------------------------ several models, every pair
def test_compare_all_pairs_are_the_two_model_comparisons(params, samples):
    """Each pair of compare_all is compare() of the two models fed the first model's forces, and the
    pairs' differences add up (c - a = (b - a) + (c - b))."""
    a = get_model("closed-form", params)
    b = get_model("closed-form", params.with_stiffness(params.stiffness + 50.0))
    c = get_model("closed-form", params.replace(m_platform=params.m_platform * 1.002))
    models = [("a", a), ("b", b), ("c", c), ("forces only", ForcesOnly(params))]
    r = H.compare_all(models, samples, chunk=211, keep_values=True)
    assert r.models == ("a", "b", "c", "forces only")
    assert [(p.model_a, p.model_b) for p in r.pairs] == [("a", "b"), ("a", "c"), ("a", "forces only"), ("b", "c"),
                                                          ("b", "forces only"), ("c", "forces only")]
    for x, y in (("a", "b"), ("a", "c")):
        single = H.compare(dict(models)[x], dict(models)[y], samples, names=(x, y))
        for name, st in single.stats.items():
            np.testing.assert_array_equal(r.pair(x, y).stats[name].max_abs, st.max_abs)
    # forward dynamics of b and c are fed a's forces, not b's
    tau_a = a.inverse_dynamics(samples.qa, samples.dqa, samples.ddqa)
    fb, fc = r.pair("b", "c").values["forward dynamics"]
    np.testing.assert_array_equal(fb, b.forward_dynamics(samples.qa, samples.dqa, tau_a))
    np.testing.assert_array_equal(fc, c.forward_dynamics(samples.qa, samples.dqa, tau_a))
    ab, ac, bc = (r.pair(*p).values[H.FORCES] for p in (("a", "b"), ("a", "c"), ("b", "c")))
    np.testing.assert_allclose(ac[1] - ac[0], (ab[1] - ab[0]) + (bc[1] - bc[0]), atol=1e-12)
    assert r.pair("c", "b") is r.pair("b", "c")
    assert set(r.pair("a", "forces only").skipped) == {q.name for q in H.QUANTITIES[1:]}
    worst = max(p.worst() for p in r.pairs)
    assert r.worst() == worst and r.worst_pair().worst() == worst and worst > 0
    assert r.passes(worst) and not r.passes(worst * 0.999)
    data = json.loads(r.to_json(tolerance=worst))
    assert data["models"] == list(r.models) and data["passes"] is True and data["worst_force_N"] == worst
    assert [p["name"] for p in data["pairs"]] == [f"{p.model_b} - {p.model_a}" for p in r.pairs]
    assert data["pairs"][3]["quantities"][H.FORCES]["max_abs"] == r.pairs[3].stats[H.FORCES].max_abs.tolist()
    with pytest.raises(ValueError, match="two models"):
        H.compare_all(models[:1], samples)


def test_compare_all_given_forces_and_a_failing_pair(params):
    s = uniform(40, params, seed=9)
    a, b = get_model("closed-form", params), get_model("closed-form", params)
    tau = a.inverse_dynamics(s.qa, s.dqa, s.ddqa) + 1.0  # 1 N more: other accelerations, same in both
    r = H.compare_all([("a", a), ("b", b), ("bad", ForcesOnly(params, lambda qa: np.full_like(qa, 1e-6)))], s,
                      forces=tau, keep_values=True)
    fa, _ = r.pair("a", "b").values["forward dynamics"]
    np.testing.assert_array_equal(fa, a.forward_dynamics(s.qa, s.dqa, tau))
    assert r.pair("a", "b").worst() == 0.0 and r.pair("a", "b").passes(0.0)
    assert r.worst_pair().model_b == "bad" and r.worst() == pytest.approx(1e-6, rel=1e-6)
    assert not r.passes(1e-9) and r.passes(2e-6)


# ------------------------------------------------------------------ pps3 compare (closed form only)
def test_compare_cli_table_json_and_overwrite(tmp_path, capsys, params):
    path = tmp_path / "c.json"
    argv = ["compare", "--models", "closed-form", "closed-form", "--samples", "150", "--seed", "3", "--json", str(path)]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    assert "150 uniform" in out and "PASS" in out and "inverse dynamics" in out
    data = json.loads(path.read_text())
    assert data["families"]["uniform"] == 150 and data["tolerance_N"] == 1e-9 and data["passes"] is True
    expected = standard_set(params, 150, 3)
    assert data["n_samples"] == len(expected)
    code, _, err = run(capsys, *argv)  # exists: refuse
    assert code == 2 and "exists" in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert run(capsys, *argv, "--force")[0] == 0


def test_compare_cli_stiffness_and_rates_reach_the_models(tmp_path, capsys):
    path = tmp_path / "c.json"
    code, out, err = run(capsys, "compare", "--models", "closed-form", "closed-form", "--samples", "10",
                         "--stiffness", "0", "--velocity", "0", "--acceleration", "0", "--json", str(path))
    assert code == 0, err
    assert "stiffness 0, 0, 0 N/m" in out
    w = json.loads(path.read_text())["pairs"][0]["quantities"][H.FORCES]["worst_sample_values"]
    assert w["dqa"] == [0.0, 0.0, 0.0] and w["ddqa"] == [0.0, 0.0, 0.0]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--samples", "abc"], "--samples"),
        (["--samples", "-1"], "--samples"),
        (["--seed", "1.5"], "--seed"),
        (["--tolerance", "-1e-9"], "--tolerance"),
        (["--tolerance", "nan"], "--tolerance"),
        (["--models", "closed-form", "bogus"], "--models"),
        (["--models", "closed-form,bogus"], "bogus"),
        (["--models", "closed-form"], "at least two models"),
        (["--models", ","], "--models"),
        (["--velocity", "inf"], "--velocity"),
        (["--stiffness", "-5", "--models", "closed-form", "closed-form"], "--stiffness"),
        (["--params", "/nonexistent.toml", "--models", "closed-form", "closed-form"], "nonexistent"),
    ],
)
def test_compare_cli_bad_flags(capsys, argv, message):
    with pytest.raises(SystemExit) as exc_info:
        code = main(["compare", *argv])
        raise SystemExit(code)
    _, err = capsys.readouterr()
    assert exc_info.value.code == 2
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_compare_cli_json_into_a_folder(tmp_path, capsys):
    code, _, err = run(capsys, "compare", "--models", "closed-form", "closed-form", "--json", str(tmp_path))
    assert code == 2 and "directory" in err
