"""The verdict names the odd one out: the engine that disagrees with the others, which agree among themselves."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from closed_loop.cli.main import main
from closed_loop.compare.verdict import odd_one_out
from closed_loop.constraint_stack import ConstraintStack
from closed_loop.mujoco.mechanism import MujocoMechanism

FIVEBAR = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop" / "fivebar.urdf"


def _pairs(names, failing):
    return [{"engines": [a, b], "passes": (a, b) not in failing}
            for i, a in enumerate(names) for b in names[i + 1 :]]


def test_the_odd_one_out_is_the_one_engine_in_every_failing_pair_while_the_others_agree():
    names = ["a", "b", "c", "d"]
    verdict = odd_one_out(_pairs(names, {("a", "c"), ("b", "c"), ("c", "d")}))
    assert verdict["engine"] == "c" and verdict["agreeing"] == ["a", "b", "d"]
    assert verdict["text"] == "c disagrees with a, b and d, which agree among themselves"
    assert odd_one_out(_pairs(names, set())) is None  # every pair passes
    assert odd_one_out(_pairs(["a", "b"], {("a", "b")})) is None  # two engines: no majority to speak of
    # one pair apart while both agree with the third, or two engines wrong: no majority
    for failing in ({("a", "b")}, {("a", "b"), ("a", "c"), ("b", "c")}, {("a", "c"), ("b", "c"), ("a", "d")}):
        verdict = odd_one_out(_pairs(names[:3] if len(failing) < 3 else names, failing))
        assert verdict["engine"] is None and verdict["text"].startswith("no majority"), failing


def test_an_engine_off_by_less_than_a_declared_accuracy_is_named_among_the_exact_ones():
    names = ["a", "b", "c", "lagrange"]  # a is off by less than lagrange's declared accuracy: a - lagrange passes
    pairs = _pairs(names, {("a", "b"), ("a", "c")})
    assert odd_one_out(pairs)["engine"] is None
    verdict = odd_one_out(pairs, {"lagrange"})
    assert verdict["engine"] == "a" and verdict["agreeing"] == ["b", "c"]
    assert verdict["text"] == ("a disagrees with b and c, which agree among themselves (lagrange, judged at its own "
                               "accuracy, set aside)")


def _compare(capfd, tmp_path):
    out = tmp_path / "r.json"
    code = main(["compare", str(FIVEBAR), "--samples", "4", "--jobs", "1", "-o", str(out), "--force"])
    text = capfd.readouterr().out
    return code, text, json.loads(out.read_text())


@pytest.mark.parametrize("broken, engine", [(MujocoMechanism, "mujoco"), (ConstraintStack, "pinocchio")])
def test_a_wrong_closure_acceleration_offset_in_one_engine_is_named(monkeypatch, capfd, tmp_path, broken, engine):
    """J-dot v (the closures' acceleration offset) 10 % off in one engine on purpose: the verdict names that engine,
    in the JSON and the last line of the output."""
    code, text, result = _compare(capfd, tmp_path)
    assert code == 0 and result["odd_one_out"] is None, text
    right = broken.closure_bias if broken is MujocoMechanism else broken.bias
    monkeypatch.setattr(broken, "closure_bias" if broken is MujocoMechanism else "bias",
                        lambda self, *args: 1.1 * np.asarray(right(self, *args)))
    code, text, result = _compare(capfd, tmp_path)
    others = [n for n in result["engines"] if n != engine]
    assert code == 1 and len(others) >= 2, text
    assert result["odd_one_out"]["engine"] == engine and result["odd_one_out"]["agreeing"] == others
    assert all(p["passes"] == (engine not in p["engines"]) for p in result["pairs"])
    assert text.rstrip().splitlines()[-1].startswith(f"FAILS: {result['odd_one_out']['text']}")
    assert f"FAILS: {engine} disagrees with " in text


def test_a_pair_s_relative_is_the_figure_it_was_judged_by(capfd, tmp_path):
    out = tmp_path / "r.json"
    code = main(["compare", str(FIVEBAR), "--engines", "pinocchio,mujoco", "--samples", "4", "--jobs", "1",
                 "--acceleration", "0", "-o", str(out)])
    text = capfd.readouterr().out
    assert code == 0, text
    st = json.loads(out.read_text())["pairs"][0]["quantities"]
    fd = st["forward_dynamics"]
    assert fd["judged"] == "force_equivalent" and fd["relative"] == fd["force_equivalent"]["relative"] < 1e-13
    # under --acceleration 0 every coordinate of the five-bar is actuated: its accelerations are zero to rounding
    assert fd["acceleration_relative"] is None and fd["accelerations_zero_to_rounding"] is True
    assert fd["scale"] < 1e-12
    assert "accelerations zero to rounding, no relative figure" in text and "e-01 relative" not in text
    res = st["closure_residual"]
    assert res["judged"] == "absolute" and res["relative"] is None and res["max_abs"] < 1e-15
    code = main(["compare", str(FIVEBAR), "--engines", "pinocchio,mujoco", "--samples", "4", "--jobs", "1",
                 "-o", str(out), "--force"])
    text = capfd.readouterr().out
    fd = json.loads(out.read_text())["pairs"][0]["quantities"]["forward_dynamics"]
    assert fd["relative"] == fd["force_equivalent"]["relative"] and 0 < fd["acceleration_relative"] < 1e-12
    assert "accelerations zero" not in text


def test_a_user_model_with_only_inverse_dynamics_says_what_was_not_compared(capfd, tmp_path):
    model = tmp_path / "only_inverse.py"
    model.write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(FIVEBAR.parents[3] / 'examples')!r})\n"
        "from fivebar_closed_form import model as full\n\n\n"
        "class OnlyInverse:\n"
        "    def __init__(self):\n"
        "        self.inverse_dynamics = full().inverse_dynamics\n\n\n"
        "def model():\n"
        "    return OnlyInverse()\n")
    out = tmp_path / "r.json"
    code = main(["compare", str(FIVEBAR), "--engines", "pinocchio", "--model", f"{model}:model", "--samples", "3",
                 "--jobs", "1", "-o", str(out)])
    text = capfd.readouterr().out
    assert code == 0, text
    pair = json.loads(out.read_text())["pairs"][0]
    assert list(pair["quantities"]) == ["inverse_dynamics"]
    assert pair["not_compared"]["forward_dynamics"] == {"name": "forward dynamics", "not_provided_by": [f"{model}:model"]}
    assert set(pair["not_compared"]) == {"forward_dynamics", "mass_matrix", "dependent_positions", "closure_residual"}
    assert f"  not compared: forward dynamics, reduced mass matrix ({model}:model does not provide them)" in text
    assert "not compared: dependent" not in text  # the assembly's quantities: in the JSON only
