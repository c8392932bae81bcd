"""``closed-loop compare``: every engine pair on the fixtures, the worked five-bar example, user-model errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from closed_loop.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "closed_loop"
EXAMPLE = ROOT / "examples" / "fivebar_closed_form.py"


def run(capfd, *argv) -> tuple[int, str, str]:
    code = main(["compare", *(str(a) for a in argv)])
    out, err = capfd.readouterr()
    return code, out, err


def relative(result: dict, a: str, b: str, quantity: str) -> float:
    pair = next(p for p in result["pairs"] if set(p["engines"]) == {a, b})
    return pair["quantities"][quantity]["relative"]


@pytest.mark.parametrize("model, tolerance", [("fivebar.xml", 1e-9), ("floating.xml", 1e-9), ("leg.xml", 1e-9),
                                              ("delta.urdf", 1e-9), ("spm.xml", 1e-6)])
def test_every_engine_pair_agrees_on_the_fixtures(capfd, tmp_path, model, tolerance):
    out_json = tmp_path / "r.json"
    code, out, err = run(capfd, FIXTURES / model, "--samples", 6, "--jobs", 1, "--tolerance", tolerance, "-o", out_json)
    result = json.loads(out_json.read_text())
    assert code == 0, out
    assert result["passes"] is True and set(result) >= {"engines", "pairs", "rejected", "passes"}
    expected = {"pinocchio", "mujoco"} | ({"mujoco-file"} if model.endswith(".xml") else set())
    assert expected <= set(result["engines"])
    # spm's closures are over-constrained by 1e-7 m: Pinocchio's proximal solver does not apply
    assert ("pinocchio-constraint" in result["engines"]) == (not model.startswith("spm"))
    assert len(result["pairs"]) == len(result["engines"]) * (len(result["engines"]) - 1) // 2
    for pair in result["pairs"]:
        for key, st in pair["quantities"].items():
            measure = {"relative": st["relative"], "absolute": st["max_abs"]}.get(st["judged"])
            if st["judged"] == "force_equivalent":  # forward dynamics where a mass matrix is known
                assert key == "forward_dynamics" and st["force_equivalent"]["mass_matrix_condition_max"] >= 1.0
                measure = st["force_equivalent"]["relative"]
            # judged against the tolerance, or the larger accuracy an engine of the pair declares (lagrange's)
            assert measure <= st.get("tolerance", tolerance), (pair["error"], key, st)
            assert "tolerance" not in st or "lagrange" in pair["engines"]
            assert st["scale"] > 0 or key == "closure_residual"
        assert pair["passes"] is True
    assert relative(result, "pinocchio", "mujoco", "inverse_dynamics") > 0.0  # two computations, not one copied
    for name, detail in result["engine_details"].items():
        assert detail["cost_s_per_sample"] > 0.0, name


def test_worked_example_agrees_and_its_wrong_variant_fails(capfd, tmp_path):
    code, out, err = run(capfd, FIXTURES / "fivebar.urdf", "--model", f"{EXAMPLE}:model", "--samples", 25,
                         "--tolerance", 1e-10, "--jobs", 1, "-o", tmp_path / "ok.json")
    assert (code, err) == (0, ""), out
    result = json.loads((tmp_path / "ok.json").read_text())
    spec = f"{EXAMPLE}:model"
    assert spec in result["engines"]
    for other in ("pinocchio", "pinocchio-constraint", "mujoco"):
        for q in ("inverse_dynamics", "forward_dynamics", "mass_matrix"):
            assert relative(result, spec, other, q) <= 1e-10
    wrong = f"{EXAMPLE}:model_inertia_off"
    code, out, err = run(capfd, FIXTURES / "fivebar.urdf", "--model", wrong, "--samples", 10, "--tolerance", 1e-10,
                         "--jobs", 1, "-o", tmp_path / "wrong.json")
    assert code == 1 and err == ""
    assert f"{wrong} - pinocchio: FAILS" in out
    result = json.loads((tmp_path / "wrong.json").read_text())
    assert result["passes"] is False
    failing = [p for p in result["pairs"] if not p["passes"]]
    assert failing and all(wrong in p["engines"] for p in failing)
    # a 1 % inertia error of the distal links shows as 1e-5..1e-2 relative
    assert 1e-5 < relative(result, wrong, "pinocchio", "inverse_dynamics") < 1e-2


def test_jobs_give_identical_numbers_and_errors_csv(capfd, tmp_path):
    outs = []
    for jobs in (1, 2):
        code, _, _ = run(capfd, FIXTURES / "leg.urdf", "--samples", 8, "--seed", 3, "--jobs", jobs,
                         "-o", tmp_path / f"j{jobs}.json", "--errors", tmp_path / f"j{jobs}.csv")
        assert code == 0
        result = json.loads((tmp_path / f"j{jobs}.json").read_text())
        for detail in result.pop("engine_details").values():
            detail.pop("cost_s_per_sample")
        outs.append((result, (tmp_path / f"j{jobs}.csv").read_text()))
    assert outs[0] == outs[1]
    rows = list(csv.reader(outs[0][1].splitlines()))
    assert len(rows) == 1 + outs[0][0]["samples"]["accepted"]
    assert rows[0][:2] == ["sample", "q_hip"] and any(h.startswith("inverse_dynamics: mujoco - pinocchio") for h in rows[0])
    # each row carries the sample's velocities and accelerations too
    names = outs[0][0]["independent"]
    assert rows[0][1 : 1 + 3 * len(names)] == ([f"q_{c}" for c in names] + [f"dq_{c}" for c in names]
                                                + [f"ddq_{c}" for c in names])
    assert outs[0][0]["rejected"] == sum(outs[0][0]["rejected_by_reason"].values())


def _one_line(code, err) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert code == 2 and len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("body, message", [
    ("def inverse_dynamics(self, q, dq, ddq):\n        raise RuntimeError('boom')", "inverse_dynamics raised RuntimeError: boom"),
    ("def inverse_dynamics(self, q, dq, ddq):\n        return np.zeros((len(q), 3))", "returned shape"),
    ("def inverse_dynamics(self, q, dq, ddq):\n        return q * np.nan", "not finite"),
    ("pass", "has no inverse_dynamics"),
])
def test_a_bad_user_model_is_one_line_naming_it(capfd, tmp_path, body, message):
    f = tmp_path / "user.py"
    f.write_text(f"import numpy as np\n\nclass Model:\n    {body}\n")
    code, out, err = run(capfd, FIXTURES / "fivebar.urdf", "--model", f"{f}:Model", "--samples", 2, "--jobs", 1)
    line = _one_line(code, err)
    assert f"user model {f}:Model" in line and message in line and "Traceback" not in err


@pytest.mark.parametrize("argv, message", [
    (["--model", "no_colon"], "FILE.py:NAME"),
    (["--model", "/nonexistent/m.py:model"], "does not exist"),
    (["--model", "nosuch_pkg.mod:model"], "No module named"),
    (["--engines", "bullet"], "unknown engine"),
    (["--engines", "mujoco-file"], "only for MJCF"),
    (["--engines", "pinocchio"], "at least two engines"),
    (["--span", "-1"], "--span"),
])
def test_bad_input_is_one_line(capfd, argv, message):
    code, out, err = run(capfd, FIXTURES / "fivebar.urdf", "--samples", 2, "--jobs", 1, *argv)
    assert message in _one_line(code, err)


def test_output_is_not_overwritten_without_force(capfd, tmp_path):
    target = tmp_path / "r.json"
    target.write_text("keep")
    code, _, err = run(capfd, FIXTURES / "fivebar.urdf", "--samples", 2, "-o", target)
    assert "exists" in _one_line(code, err) and target.read_text() == "keep"
    code, _, _ = run(capfd, FIXTURES / "fivebar.urdf", "--samples", 2, "--jobs", 1, "-o", target, "--force")
    assert code == 0 and json.loads(target.read_text())["passes"] is True


MJCF_FIXTURES = sorted(p.name for p in (ROOT / "tests" / "fixtures" / "mjcf").glob("*.xml") if p.name != "defaults_part.xml")


@pytest.mark.parametrize("model", MJCF_FIXTURES)
def test_every_engine_pair_agrees_on_the_mjcf_fixtures(capfd, tmp_path, model):
    # defaults.xml: a four-bar whose closure Jacobian is poorly conditioned at the reference, where mujoco-file's
    # assembly without a tangent prediction once jumped to the other assembly mode
    out_json = tmp_path / "r.json"
    code, out, err = run(capfd, ROOT / "tests" / "fixtures" / "mjcf" / model, "--samples", 8, "--jobs", 1,
                         "-o", out_json)
    result = json.loads(out_json.read_text())
    assert code == 0 and result["passes"] is True and result["tolerance"] == 1e-9, out
    assert {"pinocchio", "mujoco", "mujoco-file"} <= set(result["engines"])
