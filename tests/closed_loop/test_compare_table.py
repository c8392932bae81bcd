"""scripts/compare_table.py: the README's compare table, models listed in a TOML file with their own extra
arguments (published models kept outside the repository)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("compare_table", ROOT / "scripts" / "compare_table.py")
compare_table = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare_table)


def test_a_model_list_gives_paths_arguments_and_labels_from_its_folder(tmp_path):
    (tmp_path / "sub").mkdir()
    listed = tmp_path / "sub" / "models.toml"
    listed.write_text('[[models]]\npath = "../robot.urdf"\nargs = ["--loops", "robot.loops.toml", "--span", "0.2"]\n'
                      'label = "g_robot.urdf"\n\n[[models]]\npath = "/abs/model.xml"\n')
    (a, b) = compare_table.read_list(listed)
    assert a == (tmp_path / "sub" / "../robot.urdf", ("--loops", str(tmp_path / "sub" / "robot.loops.toml"), "--span",
                                                        "0.2"), "g_robot.urdf")
    assert b == (Path("/abs/model.xml"), (), None)
    listed.write_text('[[models]]\nfile = "x.xml"\n')
    with pytest.raises(SystemExit, match="needs 'path'"):
        compare_table.read_list(listed)


def test_a_row_of_the_table_runs_compare(tmp_path):
    fixture = ROOT / "tests" / "fixtures" / "mjcf" / "static_weld.xml"
    line = compare_table.row(fixture, ("--span", "0.2"), 4, 0, tmp_path, "static weld")
    assert line.startswith("| `static weld` (--span 0.2) | 5 | 0 | ") and line.endswith("| passes at 1e-09 (exit 0) |")


def test_the_table_ends_with_the_count_of_passes_failures_and_refusals(tmp_path, capsys):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><geom size='0.1'/></body>")  # not valid XML: refused in one line
    fixture = ROOT / "tests" / "fixtures" / "mjcf" / "static_weld.xml"
    assert compare_table.main([str(fixture), str(bad), "--samples", "4"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert "| refused: closed-loop compare: error: MJCF file" in lines[-3]
    assert lines[-1] == "2 models: 1 pass, 0 fail, 1 refused in one line"
