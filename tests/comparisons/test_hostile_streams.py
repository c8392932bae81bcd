"""Hostile conditions around ``pps3`` itself: signals, closed or odd standard streams, outputs that are
inputs, long file names, FIFOs, paired outputs, and the flags the README promises. Each gives one
stderr line (or none, where stderr is closed) and the documented status, never a traceback, and
leaves the previous outputs whole with no temporary file behind."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import closed_loop
from closed_loop.io import atomic
from comparisons.cli import progress
from comparisons.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
PPS3 = [sys.executable, "-m", "comparisons.cli.main"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def one_line(capsys, *argv, code=2) -> str:
    got = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = [x for x in err.splitlines() if x.strip()]
    assert got == code and len(lines) == 1 and "Traceback" not in err, (argv, got, err)
    return lines[0]


def hidden(folder: Path) -> list[str]:
    """Temporary files and folders the atomic writers leave beside an output."""
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


def wait_for(proc: subprocess.Popen, ready, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, "the command ended before the signal could be sent"
        assert time.monotonic() < end, "the command never got there"
        time.sleep(0.01)


def numpy_loaded(pid: int) -> bool:
    """The process has imported numpy: its ``main`` runs (the parser imports the command modules)."""
    try:
        return "_multiarray_umath" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def start(argv, **kw) -> subprocess.Popen:
    return subprocess.Popen([*PPS3, *map(str, argv)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env=ENV, **kw)


# ------------------------------------------------------------------ signals
@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_command_starts_is_one_line(tmp_path, signum, status):
    out = tmp_path / "traj.csv"
    out.write_text("old\n")
    proc = start(["trajectory", "-o", out, "--force", "--duration", "3600", "--step", "1e-3"])
    wait_for(proc, lambda: numpy_loaded(proc.pid))
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == status and "Traceback" not in stderr, stderr
    assert stderr.splitlines() and len(stderr.splitlines()) == 1 and stderr.rstrip().endswith(": interrupted"), stderr
    assert out.read_text() == "old\n" and hidden(tmp_path) == []


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_during_a_write_keeps_the_old_output_and_no_temporary(tmp_path, signum, status):
    src, out = tmp_path / "in.csv", tmp_path / "tau.csv"
    src.write_text("t,qa1,qa2,qa3,dqa1,dqa2,dqa3,ddqa1,ddqa2,ddqa3\n" + "0.0,0.01,0.012,0.011,0,0,0,0.1,0.2,0.3\n" * 400_000)
    out.write_text("old\n")
    proc = start(["inverse-dynamics", "-i", src, "-o", out, "--force"])
    wait_for(proc, lambda: any(n.startswith(".tau.csv.") for n in hidden(tmp_path)))
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == status, stderr
    assert [x for x in stderr.splitlines() if "interrupted" in x] == ["pps3 inverse-dynamics: interrupted"], stderr
    assert "Traceback" not in stderr and out.read_text() == "old\n" and hidden(tmp_path) == []


def test_a_signal_during_export_c_leaves_no_folder(tmp_path):
    out = tmp_path / "c"
    proc = start(["export-c", "-o", out])
    wait_for(proc, lambda: numpy_loaded(proc.pid))
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    if proc.returncode == 0:  # the export (a second or so) won the race: then it is complete
        assert sorted(p.name for p in out.iterdir()) == ["pps3_dynamics.c", "pps3_dynamics.h"]
    else:
        assert proc.returncode == 130 and stderr.rstrip().endswith(": interrupted") and len(stderr.splitlines()) == 1
        assert not out.exists()
    assert hidden(tmp_path) == []


# ------------------------------------------------------------------ standard streams
def _closing(*fds):
    return lambda: [os.close(fd) for fd in fds]


def test_closed_stdout_is_one_line_on_stderr(tmp_path):
    r = subprocess.run([*PPS3, "params"], stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV, timeout=60,
                       preexec_fn=_closing(1))
    assert r.returncode == 2 and r.stderr.splitlines() == [
        "pps3 params: error: standard output is closed; redirect it (e.g. >/dev/null) instead"]


def test_closed_stdin_is_one_line_when_the_command_reads_it(tmp_path):
    r = subprocess.run([*PPS3, "inverse-dynamics", "-i", "-", "-o", tmp_path / "t.csv"], stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV, timeout=60, preexec_fn=_closing(0))
    assert r.returncode == 2 and r.stderr.splitlines() == [
        "pps3 inverse-dynamics: error: cannot read standard input: it is closed"], r.stderr
    assert not (tmp_path / "t.csv").exists() and hidden(tmp_path) == []
    r = subprocess.run([*PPS3, "trajectory", "-o", tmp_path / "t.csv", "--duration", "0.01"], stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV, timeout=60, preexec_fn=_closing(0))
    assert r.returncode == 0 and r.stderr == "" and len((tmp_path / "t.csv").read_text().splitlines()) == 12


def test_closed_stderr_never_sends_the_error_to_stdout(tmp_path):
    r = subprocess.run([*PPS3, "trajectory", "-o", tmp_path / "t.csv", "--step", "0"], stdout=subprocess.PIPE,
                       text=True, cwd=ROOT, env=ENV, timeout=60, preexec_fn=_closing(2))
    assert r.returncode == 2 and r.stdout == ""
    r = subprocess.run([*PPS3, "params"], stdout=subprocess.PIPE, text=True, cwd=ROOT, env=ENV, timeout=60,
                       preexec_fn=_closing(2))
    assert r.returncode == 0 and r.stdout.startswith("# pps3-pin mechanism parameters")


def test_stdout_open_for_reading_only_is_one_line(tmp_path):
    f = tmp_path / "ro.txt"
    f.write_text("")
    with open(f) as read_only:
        r = subprocess.run([*PPS3, "params"], stdout=read_only, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=ENV,
                           timeout=60)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "cannot write to standard output" in r.stderr


def test_a_reader_that_stops_early_gives_141_from_pps3(tmp_path):
    """`pps3 trajectory -o - | head`: pps3 itself ends with 141 (what `${PIPESTATUS[0]}` shows), quietly."""
    proc = subprocess.Popen([*PPS3, "trajectory", "-o", "-"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            cwd=ROOT, env=ENV)
    proc.stdout.readline()
    proc.stdout.close()
    assert proc.wait(timeout=60) == 141 and proc.stderr.read() == b""
    shell = f"{' '.join(PPS3)} trajectory -o - | head -2 >/dev/null; echo ${{PIPESTATUS[0]}}"  # one 700 kB write
    r = subprocess.run(["bash", "-c", shell], capture_output=True, text=True, cwd=ROOT, env=ENV, timeout=60)
    assert r.stdout == "141\n" and r.stderr == ""


# ------------------------------------------------------------------ outputs that are inputs, names, FIFOs
def test_an_output_that_is_one_of_the_inputs_is_refused_before_any_work(tmp_path, capsys):
    p = tmp_path / "p.toml"
    assert main(["params", "-o", str(p)]) == 0
    text = p.read_text()
    assert "is the --params file itself" in one_line(capsys, "params", "--params", p, "-o", p, "--force")
    traj = tmp_path / "traj.csv"
    assert main(["trajectory", "-o", str(traj), "--duration", "0.01"]) == 0
    before = traj.read_text()
    assert "is the --input file itself" in one_line(capsys, "inverse-dynamics", "-i", traj, "-o", traj, "--force")
    link = tmp_path / "link.csv"
    link.symlink_to(traj)
    assert "is the --input file itself" in one_line(capsys, "inverse-dynamics", "-i", traj, "-o", link, "--force")
    assert "is the --trajectory file itself" in one_line(capsys, "view", "--trajectory", traj, "--html", traj,
                                                         "--force")
    assert p.read_text() == text and traj.read_text() == before and hidden(tmp_path) == []


@pytest.mark.parametrize("length", [200, 245, 255])
def test_names_up_to_the_file_system_limit_work(tmp_path, capsys, length):
    out = tmp_path / ("t" * (length - 4) + ".csv")
    assert main(["trajectory", "-o", str(out), "--duration", "0.01"]) == 0
    assert main(["trajectory", "-o", str(out), "--duration", "0.02", "--force"]) == 0
    assert len(out.read_text().splitlines()) == 22 and hidden(tmp_path) == []
    urdf = tmp_path / ("u" * (length - 15) + ".urdf")  # its sidecar .loops.toml name is 255 - 10 + ...
    if len(urdf.stem + ".loops.toml") <= 255:
        assert main(["urdf", "-o", str(urdf)]) == 0
    capsys.readouterr()


def test_a_name_beyond_the_limit_is_one_line(tmp_path, capsys):
    assert "too long" in one_line(capsys, "trajectory", "-o", tmp_path / ("t" * 256), "--duration", "0.01").lower()


def test_a_fifo_is_refused_as_parameters_and_read_as_a_csv_stream(tmp_path, capsys):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    assert "is a FIFO" in one_line(capsys, "params", "--params", fifo)  # refused without opening it: no hang
    traj = tmp_path / "traj.csv"
    assert main(["trajectory", "-o", str(traj), "--duration", "0.01"]) == 0
    writer = threading.Thread(target=lambda: fifo.write_bytes(traj.read_bytes()))
    writer.start()
    out = tmp_path / "tau.csv"
    assert main(["inverse-dynamics", "-i", str(fifo), "-o", str(out)]) == 0
    writer.join(timeout=30)
    assert out.read_text().splitlines()[0] == "t,tau1,tau2,tau3" and len(out.read_text().splitlines()) == 12


# ------------------------------------------------------------------ outputs written as a set
def _failing_second_rename(monkeypatch):
    real = atomic.commit
    calls = []

    def commit(tmp, dest, force):
        calls.append(dest)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(tmp, dest, force)

    monkeypatch.setattr(atomic, "commit", commit)
    return calls


def test_urdf_and_its_sidecar_appear_together_or_not_at_all(tmp_path, capsys, monkeypatch):
    out, side = tmp_path / "m.urdf", tmp_path / "m.loops.toml"
    calls = _failing_second_rename(monkeypatch)
    assert "no space left" in one_line(capsys, "urdf", "-o", out)
    assert len(calls) == 2 and not out.exists() and not side.exists() and hidden(tmp_path) == []
    out.write_text("old urdf")
    side.write_text("old sidecar")
    calls.clear()
    assert "no space left" in one_line(capsys, "urdf", "-o", out, "--force", "--stiffness", "20N/mm")
    assert out.read_text() == "old urdf" and side.read_text() == "old sidecar" and hidden(tmp_path) == []
    monkeypatch.undo()
    assert main(["urdf", "-o", str(out), "--force", "--stiffness", "20N/mm"]) == 0
    assert "<robot" in out.read_text() and "20000.0" in side.read_text() and hidden(tmp_path) == []


def test_a_full_disk_while_writing_the_pair_leaves_nothing(tmp_path, capsys, monkeypatch):
    real = atomic._Pending.finish

    def finish(self):
        if self.dest.suffix == ".urdf":
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self)

    monkeypatch.setattr(atomic._Pending, "finish", finish)
    assert "no space left" in one_line(capsys, "urdf", "-o", tmp_path / "m.urdf")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ errors of the general layer, NaN scenes
def test_errors_of_the_general_layer_are_one_line(capsys, monkeypatch):
    from comparisons.cli.commands import params as params_command

    def broken(args):
        raise closed_loop.MechanismError("the closures are singular")

    monkeypatch.setattr(params_command, "run", broken)
    assert one_line(capsys, "params") == "pps3 params: error: the closures are singular"


def test_view_refuses_a_scene_that_is_not_finite(tmp_path, capsys, monkeypatch):
    import numpy as np

    from comparisons.viewer import view_states

    real = view_states.compute_states

    def with_nan(*a, **kw):
        states = real(*a, **kw)
        states.tau[0, 1] = np.nan
        return states

    monkeypatch.setattr(view_states, "compute_states", with_nan)
    line = one_line(capsys, "view", "--joints", "0.01,0.01,0.01", "--html", tmp_path / "v.html")
    assert "tau2 is not finite at t = 0 s" in line and list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ the flags the README promises
def test_dash_is_offered_only_where_it_works(capsys):
    for name in ("urdf", "reproduce", "export-c"):
        assert main([name, "--help"]) == 0
        help_text = capsys.readouterr().out
        section = help_text[help_text.index("\n  --output"):]
        assert "'-'" not in section.split("\n  --force")[0], (name, section)
        assert "give" in one_line(capsys, name, "-o", "-")


def test_simulate_reads_its_forces_with_i(tmp_path, capsys):
    traj, tau, out = tmp_path / "traj.csv", tmp_path / "tau.csv", tmp_path / "state.csv"
    assert main(["trajectory", "-o", str(traj), "--duration", "0.02"]) == 0
    assert main(["inverse-dynamics", "-i", str(traj), "-o", str(tau)]) == 0
    start = ",".join(traj.read_text().splitlines()[1].split(",")[1:7])
    assert main(["simulate", "-i", str(tau), "--start", start, "-o", str(out)]) == 0
    assert len(out.read_text().splitlines()) == 22


def test_export_c_replaces_only_an_earlier_export_and_only_with_force(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["export-c", "-o", str(out)]) == 0
    first = (out / "pps3_dynamics.c").read_text()
    assert "pass --force" in one_line(capsys, "export-c", "-o", out, "--stiffness", "20N/mm")
    assert main(["export-c", "-o", str(out), "--stiffness", "20N/mm", "--force"]) == 0
    assert (out / "pps3_dynamics.c").read_text() != first and hidden(tmp_path) == []
    (out / "notes.txt").write_text("mine")
    assert "not empty" in one_line(capsys, "export-c", "-o", out, "--force")
    assert (out / "notes.txt").read_text() == "mine"


def test_reproduce_replaces_an_earlier_report_only_with_force(tmp_path, capsys):
    out = tmp_path / "results"
    out.mkdir()
    (out / "summary.json").write_text('{"validation": 1, "stiffness_sweep": 2, "files": ["summary.json"]}')
    assert "holds an earlier pps3 report; pass --force" in one_line(capsys, "reproduce", "-o", out)
    (out / "mine.txt").write_text("mine")
    assert "even with --force" in one_line(capsys, "reproduce", "-o", out, "--force")
    assert (out / "mine.txt").read_text() == "mine"


def test_a_long_step_is_never_silent_for_5_s(capsys, monkeypatch):
    monkeypatch.setattr(progress, "HEARTBEAT_S", 0.3)
    progress.begin("reproduce")
    progress.step("section 1/11: the paper's trajectory")
    time.sleep(1.0)
    progress.end()
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "pps3 reproduce: section 1/11: the paper's trajectory"
    assert len(lines) >= 2 and all(x.startswith("pps3 reproduce: section 1/11: the paper's trajectory (still running, ")
                                   for x in lines[1:])
    time.sleep(0.5)
    assert capsys.readouterr().err == ""  # stopped with the command


def test_the_wrappers_run_the_commands_without_path_in_the_current_folder(tmp_path):
    """`scripts/pps3` and `scripts/closed-loop` (a checkout copied beside a stand-in .venv whose commands
    echo what they get): the arguments arrive whole, the current folder is kept, no set-up runs twice."""
    import shutil

    checkout = tmp_path / "checkout"
    shutil.copytree(ROOT / "scripts", checkout / "scripts", symlinks=True)
    shutil.copy(ROOT / "pyproject.toml", checkout / "pyproject.toml")
    bin_ = checkout / ".venv" / "bin"
    bin_.mkdir(parents=True)
    (bin_ / "python").write_text("#!/bin/sh\necho \"python $*\" >> \"$(dirname \"$0\")/../calls\"\n")
    for name in ("pps3", "closed-loop"):
        (bin_ / name).write_text(f'#!/bin/sh\necho "{name} [$*] in $(pwd)"\n')
    for f in bin_.iterdir():
        f.chmod(0o755)
    work = tmp_path / "work dir"
    work.mkdir()
    for name in ("pps3", "closed-loop"):
        r = subprocess.run([checkout / "scripts" / name, "trajectory", "-o", "a b.csv"], cwd=work, capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 0 and r.stdout == f"{name} [trajectory -o a b.csv] in {work}\n", r
    calls = (checkout / ".venv" / "calls").read_text().splitlines()
    assert len(calls) == 2 and all("pip install" in c for c in calls)  # installed once (pip upgraded, then the package)
    assert (checkout / ".venv" / ".pps3-installed").exists()
