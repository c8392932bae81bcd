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
    assert text.rstrip().splitlines()[-1] == f"FAILS: {result['odd_one_out']['text']}"
    assert f"FAILS: {engine} disagrees with " in text
