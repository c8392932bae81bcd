"""Hostile user models (``closed-loop compare --model FILE.py:NAME``): code that ends the process, prints,
or answers with numbers that are not real. Each one gives one stderr line naming the model and exit 2
(130 for a KeyboardInterrupt it raises), never the verdict 0; standard output stays pure JSON; the model
file and the outputs are left untouched."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from closed_loop.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
FIVEBAR = ROOT / "tests" / "fixtures" / "closed_loop" / "fivebar.urdf"
EXAMPLE = ROOT / "examples" / "fivebar_closed_form.py"


def user_model(tmp_path: Path, at_import: str = "", in_method: str = "pass", answer: str = "out") -> Path:
    """A user model file: the worked five-bar example, with ``at_import`` run when it is imported and
    ``in_method`` at every inverse_dynamics call, which returns ``answer`` (``out``: the right one)."""
    path = tmp_path / "user_model.py"
    path.write_text(f"""\
import importlib.util, os, sys
import numpy as np
_spec = importlib.util.spec_from_file_location("fivebar_example", {str(EXAMPLE)!r})
_example = sys.modules["fivebar_example"] = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_example)
{at_import}

class Model:
    def __init__(self):
        self.inner = _example.model()

    def inverse_dynamics(self, q, dq, ddq):
        out = self.inner.inverse_dynamics(q, dq, ddq)
        {in_method}
        return {answer}


def make():
    return Model()
""")
    return path


def compare(capfd, model: Path, *more) -> tuple[int, str, list[str]]:
    code = main(["compare", str(FIVEBAR), "--engines", "pinocchio", "--model", f"{model}:make", "--samples", "3",
                 *(str(a) for a in more)])
    out, err = capfd.readouterr()
    return code, out, [x for x in err.splitlines() if x.strip()]


@pytest.mark.parametrize("jobs", [1, 2])
@pytest.mark.parametrize("where, code, status, message", [
    ("import", "sys.exit(0)", 2, "importing '{path}' tried to end the process (sys.exit(0))"),
    ("method", "sys.exit(0)", 2, "inverse_dynamics tried to end the process (sys.exit(0))"),
    ("method", "sys.exit('bye')", 2, "inverse_dynamics tried to end the process (sys.exit('bye'))"),
    ("method", "raise SystemExit(3)", 2, "tried to end the process (sys.exit(3))"),
    ("method", "raise KeyboardInterrupt", 130, "inverse_dynamics raised KeyboardInterrupt"),
    ("import", "raise KeyboardInterrupt", 130, "importing '{path}' raised KeyboardInterrupt"),
])
def test_a_model_that_ends_the_process_is_one_line_naming_it(tmp_path, capfd, jobs, where, code, status, message):
    path = user_model(tmp_path, **({"at_import": code} if where == "import" else {"in_method": code}))
    before = path.read_bytes()
    result = tmp_path / "r.json"
    got, out, lines = compare(capfd, path, "--jobs", jobs, "-o", result)
    assert got == status and len(lines) == 1, lines
    assert lines[0].startswith(f"closed-loop compare: error: user model {path}:make: "), lines[0]
    assert message.format(path=path) in lines[0] and out == "" and not result.exists()
    assert path.read_bytes() == before


@pytest.mark.parametrize("jobs", [1, 2])
def test_what_a_model_prints_goes_to_stderr_and_stdout_stays_json(tmp_path, capfd, jobs):
    path = user_model(tmp_path, at_import="print('imported'); os.write(1, b'fd 1 at import\\n')",
                      in_method="print('called', len(q)); os.write(1, b'fd 1 in a method\\n')")
    got, out, lines = compare(capfd, path, "--jobs", jobs, "-o", "-")
    assert got == 0, lines
    result = json.loads(out)  # nothing but the JSON
    assert result["passes"] is True and f"{path}:make" in result["engines"]
    assert {"imported", "fd 1 at import", "fd 1 in a method"} <= set(lines) and any(x.startswith("called ") for x in lines)


@pytest.mark.parametrize("answer, kind", [
    ("out + 1e-3j", "complex values"),
    ("out + 0j", "complex values"),  # imaginary parts all zero: still not a real answer
    ("np.array(out.tolist(), dtype=object) * 0 + 10**40", "Python object values (an integer too large"),
    ("out > 0", "boolean values"),
    ("np.zeros(out.shape, dtype=np.int64)", "integer values (integer arithmetic wraps around"),
    ("np.zeros(out.shape, dtype=np.uint8)", "unsigned integer values"),
    ("[['1.0'] * out.shape[1]] * out.shape[0]", "string values"),
])
def test_an_answer_that_is_not_real_floating_point_is_refused_by_its_dtype(tmp_path, capfd, answer, kind):
    path = user_model(tmp_path, answer=answer)
    got, out, lines = compare(capfd, path, "--jobs", 1)
    assert got == 2 and len(lines) == 1, lines
    assert f"user model {path}:make: inverse_dynamics returned {kind}" in lines[0] and out == ""


@pytest.mark.parametrize("jobs", [1, 2])
@pytest.mark.parametrize("code, how", [("os._exit(0)", "exit status 0"),
                                       ("import ctypes; ctypes.string_at(0)", "signal 11")])
def test_a_model_that_kills_its_process_never_gives_a_verdict(tmp_path, jobs, code, how):
    """os._exit and a crash in compiled code raise nothing: the verdict comes only from a process that finished."""
    path = user_model(tmp_path, in_method=code)
    result = tmp_path / "r.json"
    proc = subprocess.run([sys.executable, "-m", "closed_loop.cli", "compare", str(FIVEBAR), "--engines", "pinocchio",
                           "--model", f"{path}:make", "--samples", "3", "--jobs", str(jobs), "-o", str(result)],
                          capture_output=True, text=True, timeout=300)
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert proc.returncode == 2 and len(lines) == 1, (proc.returncode, proc.stderr)
    how = how if jobs == 1 else how.replace("signal ", "exit status -")  # a --jobs worker's death, as it is told
    assert f"user model {path}:make" in lines[0] and how in lines[0] and "Traceback" not in proc.stderr
    assert proc.stdout == "" and not result.exists()


def test_a_model_file_that_is_a_fifo_is_refused_without_opening_it(tmp_path, capfd):
    fifo = tmp_path / "fifo_model.py"
    os.mkfifo(fifo)
    got, out, lines = compare(capfd, fifo)
    assert got == 2 and lines == [f"closed-loop compare: error: user model {fifo}:make: file '{fifo}' is not a "
                                  "regular file (a FIFO, a folder?)"]


def test_ctrl_c_while_a_model_runs_is_the_commands_own_interrupt(tmp_path):
    """SIGINT to the whole process group (Ctrl-C) reaches the parent, the child running the model and its
    --jobs workers: one line "interrupted", status 130, no process left, nothing written."""
    import os
    import signal
    import time

    path = user_model(tmp_path, in_method="__import__('time').sleep(0.5)")
    result = tmp_path / "r.json"
    proc = subprocess.Popen([sys.executable, "-m", "closed_loop.cli", "compare", str(FIVEBAR), "--engines", "pinocchio",
                             "--model", f"{path}:make", "--samples", "40", "--jobs", "2", "-o", str(result)],
                            start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True,
                                                              text=True).stdout.split()) < 4:
        time.sleep(0.2)  # the parent, the child that runs the comparison and its two workers
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    time.sleep(0.5)
    assert proc.returncode == 130 and err.splitlines() == ["closed-loop compare: interrupted"], err
    assert out == "" and not result.exists() and not list(tmp_path.glob(".*"))
    assert subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True).stdout == ""
