"""``closed_loop.testing.assert_cross_check``: the cross-check as an assertion of a user's own suite, used here on
the worked example (the five-bar's closed form) and on its variant with the distal inertias 1 % off."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

import closed_loop
from closed_loop.testing import CrossCheckFailure, assert_cross_check, judged_figure

ROOT = Path(__file__).resolve().parents[2]
FIVEBAR = ROOT / "tests" / "fixtures" / "closed_loop" / "fivebar.urdf"
EXAMPLE = ROOT / "examples" / "fivebar_closed_form.py"


def test_the_worked_example_passes_against_every_engine():
    result = assert_cross_check(FIVEBAR, user_model=f"{EXAMPLE}:model", samples=10, tolerance=1e-10)
    assert result["passes"] and f"{EXAMPLE}:model" in result["engines"]
    assert {"pinocchio", "pinocchio-constraint", "mujoco"} <= set(result["engines"])
    for pair in result["pairs"]:
        for q in pair["quantities"].values():
            figure, _ = judged_figure(q)
            assert figure <= 1e-10


def test_a_model_one_percent_off_fails_naming_the_pair_the_quantity_and_the_worst_sample():
    spec = f"{EXAMPLE}:model_inertia_off"
    with pytest.raises(CrossCheckFailure) as info:
        assert_cross_check(FIVEBAR, user_model=spec, engines=["pinocchio", "mujoco"], samples=10, tolerance=1e-10)
    failure = info.value
    assert isinstance(failure, AssertionError) and failure.result["passes"] is False
    text = str(failure)
    pairs = {pair for pair, _, _ in failure.failures}
    assert pairs == {f"{spec} - pinocchio", f"{spec} - mujoco"}  # the engines agree with each other
    quantities = {key for _, key, _ in failure.failures}
    assert quantities == {"inverse_dynamics", "forward_dynamics", "mass_matrix"}
    pair = next(p for p in failure.result["pairs"] if p["error"] == f"{spec} - pinocchio")
    inverse = pair["quantities"]["inverse_dynamics"]
    worst = inverse["worst"]
    head = rf"{re.escape(spec)} - pinocchio: inverse dynamics (\S+) relative > 1e-10\n"
    match = re.search(head + rf"  worst: sample {worst['sample']}, {worst['component']} = ", text)
    assert match and float(match.group(1)) == pytest.approx(inverse["relative"], rel=1e-2)
    assert 1e-5 < inverse["relative"] < 1e-2  # a 1 % inertia error of the distal links
    coordinates = ", ".join(f"q_{n}={v:.3g}" for n, v in zip(("motor_1", "motor_2"), worst["q"]))
    assert f"  at {coordinates}; dq_motor_1=" in text
    forward = pair["quantities"]["forward_dynamics"]
    assert f"forward dynamics {forward['force_equivalent']['relative']:.2e} relative in force > 1e-10" in text


def test_an_object_is_a_user_model_too():
    sys.path.insert(0, str(EXAMPLE.parent))
    try:
        import fivebar_closed_form as example
    finally:
        sys.path.remove(str(EXAMPLE.parent))
    result = assert_cross_check(FIVEBAR, user_model=[example.model(), example.model()], engines=["pinocchio"],
                                samples=5, tolerance=1e-10)
    assert result["engines"] == ["pinocchio", "FiveBarModel", "FiveBarModel #2"]
    with pytest.raises(CrossCheckFailure, match=r"^cross-check of .*\nFiveBarModel - pinocchio: inverse dynamics"):
        assert_cross_check(FIVEBAR, user_model=example.model_inertia_off(), engines=["pinocchio"], samples=5,
                           tolerance=1e-10)


def test_bad_input_is_the_error_the_command_prints():
    with pytest.raises(closed_loop.UserModelError, match="has no callable nothing"):
        assert_cross_check(FIVEBAR, user_model=f"{EXAMPLE}:nothing", engines=["pinocchio"], samples=5)
    with pytest.raises(closed_loop.ClosedLoopError, match="no loop sidecar"):
        assert_cross_check(EXAMPLE.with_suffix(".urdf"), engines=["pinocchio"])
