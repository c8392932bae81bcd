"""No long silent run: once a command says what it does, a line comes at least every few seconds
(:class:`closed_loop.io.cli.Heartbeat`; 5 s in the product, shortened here so that the tests are quick),
and a short run prints nothing more."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

from closed_loop.cli import main as cli
from closed_loop.io.cli import Heartbeat

ROOT = Path(__file__).resolve().parents[2]
FIVEBAR = ROOT / "tests" / "fixtures" / "closed_loop" / "fivebar.urdf"
EXAMPLE = ROOT / "examples" / "fivebar_closed_form.py"


def test_the_heartbeat_fills_a_silence_and_only_a_silence():
    lines = []
    with Heartbeat(lines.append, every_s=0.2) as beat:
        beat.stage("loading")
        time.sleep(0.1)
    assert lines == []  # shorter than the silence allowed: nothing
    with Heartbeat(lines.append, every_s=0.2) as beat:
        beat.stage("loading")
        time.sleep(0.5)
        beat.tell("50 %")
        n = len(lines)
        time.sleep(0.1)
        assert len(lines) == n  # a line was just told: no heartbeat yet
        beat.stage(None)  # nothing worth repeating (serving until Ctrl-C)
        time.sleep(0.4)
    assert lines[0].startswith("loading (still running, ") and lines[n - 1] == "50 %" and len(lines) == n
    assert 1 <= n - 1 <= 3


def quick(every_s: float):
    return dataclasses.replace(cli.COMMAND_LINE, heartbeat_s=every_s)


def test_a_mujoco_simulation_is_not_silent(tmp_path, capfd):
    out = tmp_path / "s.csv"
    code = quick(0.02).main(["simulate", str(FIVEBAR), "--model", "mujoco", "--duration", "2", "-o", str(out)])
    err = capfd.readouterr().err
    assert code == 0, err
    assert "closed-loop simulate: simulate, mujoco model: 2000 steps (still running, " in err
    assert out.read_text().count("\n") == 2002


def test_a_slow_user_model_is_not_silent_and_stdout_stays_json(tmp_path, capfd):
    slow = tmp_path / "slow.py"
    slow.write_text(f"import importlib.util, sys, time\n"
                    f"spec = importlib.util.spec_from_file_location('ex', {str(EXAMPLE)!r})\n"
                    "ex = sys.modules['ex'] = importlib.util.module_from_spec(spec)\nspec.loader.exec_module(ex)\n"
                    "class Slow:\n    def __init__(self):\n        self.inner = ex.model()\n"
                    "    def inverse_dynamics(self, q, dq, ddq):\n        time.sleep(0.4)\n"
                    "        return self.inner.inverse_dynamics(q, dq, ddq)\n")
    code = quick(0.1).main(["compare", str(FIVEBAR), "--engines", "pinocchio", "--model", f"{slow}:Slow",
                            "--samples", "2", "--jobs", "1", "-o", "-"])
    out, err = capfd.readouterr()
    assert code == 0, err
    assert json.loads(out)["passes"] is True
    assert "closed-loop compare: 2 samples on every engine (still running, " in err


def test_a_short_run_says_nothing_more(tmp_path, capfd):
    assert cli.main(["info", str(FIVEBAR)]) == 0
    assert capfd.readouterr().err == ""

