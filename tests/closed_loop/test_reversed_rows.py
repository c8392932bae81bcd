"""scripts/reversed_rows.py: inverse dynamics of rows and of the same rows reversed (the batch policy)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))  # as when the script runs: compare_table beside it
spec = importlib.util.spec_from_file_location("reversed_rows", ROOT / "scripts" / "reversed_rows.py")
reversed_rows = importlib.util.module_from_spec(spec)
spec.loader.exec_module(reversed_rows)
sys.path.remove(str(ROOT / "scripts"))


def test_rows_and_reversed_rows_agree_and_a_listed_model_that_is_refused_says_why(tmp_path, capsys):
    (tmp_path / "bad.xml").write_text("<mujoco><worldbody>")
    listed = tmp_path / "models.toml"
    listed.write_text('[[models]]\npath = "bad.xml"\nlabel = "broken"\n')
    fixture = ROOT / "tests" / "fixtures" / "mjcf" / "two_point_pendulum.xml"
    assert reversed_rows.main([str(fixture), "--samples", "5", "--list", str(listed)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    name, rows, relative = [c.strip() for c in lines[2].strip("|").split("|")]
    assert name == "`two_point_pendulum.xml`" and rows == "5" and float(relative) <= 1e-13
    assert lines[3].startswith("| `broken` | - | refused: MJCF file") and "not valid XML" in lines[3]
