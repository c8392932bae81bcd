"""What a first model meets: a user model beside its helper module, frame and joint names that are nearly right,
numbers shown as numbers (no numpy reprs), and ``closed-loop info`` listing the springs, dampers and gravity read."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import closed_loop as cl
from closed_loop.errors import nearest_names, shown
from closed_loop.loaders.urdf import build_tree
from conftest import one_line_error, run_closed_loop as run

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "fivebar_closed_form.py"
NUMPY_REPR = re.compile(r"array\(|np\.float|np\.int|float64\(|dtype=")


def test_a_user_model_imports_a_helper_module_beside_it(capfd, tmp_path, monkeypatch):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "fivebar_params.py").write_text(EXAMPLE.read_text())  # the closed form, in a helper module
    (folder / "fivebar_model.py").write_text("from fivebar_params import model  # the sibling module\n")
    monkeypatch.chdir(tmp_path)  # run from elsewhere: only the file's own folder can make the import work
    import sys

    path_before = list(sys.path)
    code, out, err = run(capfd, "compare", FIXTURES / "fivebar.urdf", "--engines", "pinocchio", "--model",
                         "mine/fivebar_model.py:model", "--samples", 5, "--jobs", 1)
    assert code == 0, err
    assert "passes" in out.splitlines()[-1]
    assert sys.path == path_before  # the folder is on the import path while the file loads, not after
    sys.modules.pop("fivebar_params", None)


def test_a_missing_sibling_is_still_one_line_naming_the_module(capfd, tmp_path):
    (tmp_path / "model.py").write_text("import not_there_at_all\n\ndef model():\n    return None\n")
    code, _, err = run(capfd, "compare", FIXTURES / "fivebar.urdf", "--model", f"{tmp_path / 'model.py'}:model")
    assert "No module named 'not_there_at_all'" in one_line_error(code, err)


@pytest.mark.parametrize("wrong, kind, nearest", [
    ('frame_b = "pin_frame"', 'frame_b = "pin_fram"', "nearest frames: 'pin_frame', 'pin_frame_fixed'"),
    ('actuated_joints = ["motor_1", "motor_2"]', 'actuated_joints = ["motr_1", "motor_2"]',
     "nearest joints: 'motor_1', 'motor_2'"),
])
def test_an_unknown_name_lists_the_nearest_existing_ones(capfd, tmp_path, wrong, kind, nearest):
    urdf = tmp_path / "fivebar.urdf"
    urdf.write_text((FIXTURES / "fivebar.urdf").read_text())
    sidecar = (FIXTURES / "fivebar.loops.toml").read_text()
    assert wrong in sidecar
    (tmp_path / "fivebar.loops.toml").write_text(sidecar.replace(wrong, kind))
    code, _, err = run(capfd, "info", urdf)
    line = one_line_error(code, err)
    assert re.search(r"unknown (frame 'pin_fram'|joint 'motr_1'); ", line) and line.endswith(nearest), line


def test_a_name_near_nothing_lists_the_names_there_are():
    model = build_tree(FIXTURES / "fivebar.urdf")
    with pytest.raises(cl.MechanismError) as info:
        cl.ClosedLoopMechanism(model, [cl.PointClosure("tip_1", "xyzzy")], ["motor_1", "motor_2"], [])
    assert str(info.value).startswith("point closure: unknown frame 'xyzzy'; frames of the model: 'world', ")
    assert nearest_names("a", [f"n{i}" for i in range(12)], "joints").endswith("'n7' and 4 more")
    assert nearest_names("a", [], "joints") == "; the model has no joints"


def test_messages_show_numbers_not_numpy_reprs():
    assert shown(np.array([0.0, -9.81])) == "[0.0, -9.81]"
    assert shown(np.float64("nan")) == "nan" and shown([np.int64(3), "x"]) == "[3, 'x']"
    model = build_tree(FIXTURES / "fivebar.urdf")
    bad = [
        lambda: cl.ClosedLoopMechanism(model, [], ["motor_1", "motor_2"], [], np.array([0.0, -9.81])),
        lambda: cl.ClosedLoopMechanism(model, [], ["motor_1", "motor_2"], [cl.JointSpring("tip", np.float64("nan"))]),
        lambda: cl.PointClosure("tip_1", "tip", tolerance=np.float64(-1.0)),
        lambda: cl.MaskedClosure("tip_1", "tip", np.zeros(6, dtype=bool)),
        lambda: cl.time_grid(np.float64(0.0), np.float64(1.0), np.float64(-1e-3)),
        lambda: cl.load(FIXTURES / "fivebar.urdf", {"actuated_joints": ["motor_1"], "gravity_m_per_s2": np.zeros(3)}),
    ]
    for make in bad:
        with pytest.raises(ValueError) as info:
            make()
        assert not NUMPY_REPR.search(str(info.value)), str(info.value)
    with pytest.raises(ValueError, match=r"got \[0\.0, -9\.81\]$"):
        bad[0]()


def test_parameter_messages_show_numbers_not_numpy_reprs():
    from pps3_pin import Params
    from pps3_pin.errors import ParameterError

    with pytest.raises(ParameterError) as info:
        Params.paper().replace(r=np.float64("nan"))
    assert not NUMPY_REPR.search(str(info.value)) and "nan" in str(info.value)


def test_info_lists_closures_springs_dampers_and_gravity(capfd):
    code, out, err = run(capfd, "info", FIXTURES / "fivebar.urdf")
    assert code == 0, err
    lines = out.splitlines()
    assert "  frame tip_1 - pin_frame" in lines
    assert "gravity: (0, -9.81, 0) m/s^2" in lines
    assert "springs (1): tip 0.8 N m/rad (rest 0.3 rad)" in lines
    assert "dampers (1): elbow_1 0.02 N m s/rad" in lines
    code, out, _ = run(capfd, "info", Path(__file__).resolve().parents[2] / "urdf" / "pps3.urdf")
    assert "springs (3): passive_1 10000 N/m (rest 0 m), passive_2 10000 N/m (rest 0 m), passive_3 10000 N/m" \
           " (rest 0 m)" in out.splitlines() and "dampers (0): -" in out.splitlines()
