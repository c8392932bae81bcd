"""Hostile inputs to ``closed-loop``: every family of bad input gives one stderr line, exit 2, no traceback,
and no output file touched (bad model files, bad CSVs, out-of-reach rows, over-constrained and
over-actuated models, outputs that exist, read-only folders, /dev/full, SIGKILL mid-run)."""

from __future__ import annotations

import importlib.util
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from closed_loop.cli.main import main

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"
ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("make_fixtures", FIXTURES / "make_fixtures.py")
make = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make)

FIVEBAR = FIXTURES / "fivebar.urdf"
HEADER = "q_motor_1,q_motor_2,dq_motor_1,dq_motor_2,ddq_motor_1,ddq_motor_2"
GOOD = HEADER + "\n0.1,-0.2,0.3,0.1,1.0,-2.0\n"
DELTA_COORDS = ("shoulder_0", "shoulder_1", "shoulder_2", "elbow_0_x", "elbow_1_y", "elbow_2_y")


def one_line(capfd, *argv) -> str:
    """Run in process; assert exit 2 and exactly one non-empty stderr line without a traceback; return it."""
    code = main([str(a) for a in argv])
    out, err = capfd.readouterr()
    lines = [x for x in err.splitlines() if x.strip()]
    assert code == 2, (code, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"closed-loop {argv[0]}: error: "), lines[0]
    return lines[0]


def model_files(tmp_path: Path, name: str, urdf: str | bytes, sidecar: str) -> Path:
    path = tmp_path / f"{name}.urdf"
    path.write_bytes(urdf) if isinstance(urdf, bytes) else path.write_text(urdf)
    (tmp_path / f"{name}.loops.toml").write_text(sidecar)
    return tmp_path / f"{name}.urdf"


def bad_models(tmp_path: Path) -> list[tuple[Path, str]]:
    fivebar_urdf, fivebar_toml = FIVEBAR.read_text(), (FIXTURES / "fivebar.loops.toml").read_text()
    (tmp_path / "binary.xml").write_bytes(bytes(range(256)) * 4)
    (tmp_path / "cut.xml").write_text((FIXTURES / "fivebar.xml").read_text()[:300])
    (tmp_path / "nosite.xml").write_text((FIXTURES / "fivebar.xml").read_text().replace('site1="tip_1"', 'site1="nope"'))
    (tmp_path / "folder.urdf").mkdir()
    balls = (FIXTURES / "delta.xml").read_text()
    for i in range(3):  # each rod on one ball joint: its spin is free inside a 3-dof joint
        balls = re.sub(rf'<joint name="elbow_{i}_x"[^>]*/>\s*<joint name="elbow_{i}_y"[^>]*/>\s*<joint name="elbow_{i}_z"[^>]*/>',
                       f'<joint name="elbow_{i}" type="ball"/>', balls)
    (tmp_path / "balls.xml").write_text(balls)
    spm = make.spm(1e-3)  # axes 1 mm off: the closures cannot all hold
    over_actuated = fivebar_toml.replace('["motor_1", "motor_2"]', '["motor_1", "motor_2", "elbow_1"]')
    too_wide = make.fivebar()
    too_wide["links"][0]["xyz"] = (-2.0, 0.0, 0.0)  # base joints 2 m apart: the reference cannot close
    return [
        (tmp_path / "missing.urdf", "model file '{d}/missing.urdf' does not exist"),
        (tmp_path / "folder.urdf", "is a folder"),
        (model_files(tmp_path, "binary", bytes(range(256)), fivebar_toml), "not UTF-8 text"),
        (model_files(tmp_path, "cut", fivebar_urdf[:200], fivebar_toml), "cannot build a Pinocchio model from the URDF"),
        (model_files(tmp_path, "toml", fivebar_urdf, 'actuated_joints = ["motor_1"'), "sidecar is not valid TOML"),
        (model_files(tmp_path, "key", fivebar_urdf, fivebar_toml + "\nspeed = 3\n"), "unknown key 'speed'"),
        (model_files(tmp_path, "joint", fivebar_urdf, fivebar_toml.replace('"motor_2"]', '"motor_9"]')), "motor_9"),
        (model_files(tmp_path, "huge", fivebar_urdf, fivebar_toml.replace("stiffness = 0.8", "stiffness = " + "9" * 401)),
         "an integer of 401 digits"),
        (model_files(tmp_path, "nosidecar", fivebar_urdf, fivebar_toml), None),  # sidecar removed below
        (tmp_path / "binary.xml", "not"),
        (tmp_path / "cut.xml", "is not valid XML"),
        (tmp_path / "nosite.xml", "nope"),
        (model_files(tmp_path, "spm", make.urdf("spm", spm), make.sidecar("spm", spm)), "over-constrained"),
        (model_files(tmp_path, "overact", fivebar_urdf, over_actuated), "declare fewer actuated joints"),
        (model_files(tmp_path, "wide", make.urdf("wide", too_wide), make.sidecar("wide", too_wide)),
         "the reference configuration cannot be assembled"),
    ]


def test_rods_on_one_ball_each_load_with_their_spins(capfd, tmp_path):
    """Each rod of the delta on one ball joint (its spin free inside a 3-dof joint), once refused: the spins are
    independent coordinates of spin followers."""
    bad_models(tmp_path)
    assert main(["info", str(tmp_path / "balls.xml")]) == 0
    out, _ = capfd.readouterr()
    line = next(x for x in out.splitlines() if x.startswith("independent coordinates"))
    assert line == ("independent coordinates (6): shoulder_0, shoulder_1, shoulder_2, "
                    "elbow_0_spin, elbow_1_spin, elbow_2_spin")


def test_bad_model_files(capfd, tmp_path):
    cases = bad_models(tmp_path)
    (tmp_path / "nosidecar.loops.toml").unlink()
    (tmp_path / "in.csv").write_text(GOOD)
    (tmp_path / "out.csv").write_text("keep me")
    for model, message in cases:
        message = "no loop sidecar" if message is None else message.format(d=tmp_path)
        assert message in one_line(capfd, "info", model), model
        line = one_line(capfd, "inverse-dynamics", model, "-i", tmp_path / "in.csv", "-o", tmp_path / "out.csv", "--force")
        assert message in line, model
        assert (tmp_path / "out.csv").read_text() == "keep me"
    assert "--loops file" in one_line(capfd, "info", FIVEBAR, "--loops", tmp_path / "none.toml")


@pytest.mark.parametrize(("text", "message"), [
    ("", "is empty"),
    (HEADER + "\n", "has a header but no data rows"),
    (HEADER.replace(",ddq_motor_2", "") + "\n0,0,0,0,0\n", "missing column 'ddq_motor_2'"),
    (GOOD + "0,0,zero,0,0,0\n", "line 3: column 'dq_motor_1' is not a number: 'zero'"),
    (GOOD + "0,0,nan,0,0,0\n", "line 3: column 'dq_motor_1' is nan (must be finite)"),
    (GOOD + "0,0,0,-inf,0,0\n", "line 3: column 'dq_motor_2' is -inf (must be finite)"),
    (GOOD + "0,0,0,0,0\n", "line 3 has 5 cells, the header has 6"),
    (GOOD + "0,0,1e200,0,0,0\n", "line 3: the result is not finite; check the size and units"),
    (HEADER + ",q_motor_1\n" + "0,0,0,0,0,0,0\n", "column 'q_motor_1' appears 2 times"),
    ('"a\nb",' + HEADER + "\n1,0,0,0,0,0,x\n", "line 3: column 'ddq_motor_2' is not a number: 'x'"),
])
def test_bad_csv(capfd, tmp_path, text, message):
    (tmp_path / "in.csv").write_text(text)
    line = one_line(capfd, "inverse-dynamics", FIVEBAR, "-i", tmp_path / "in.csv", "-o", tmp_path / "out.csv")
    assert message in line
    assert not (tmp_path / "out.csv").exists() and not any(tmp_path.glob(".out.csv*"))


def test_unreadable_inputs(capfd, tmp_path):
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00" * 100)
    assert "not UTF-8" in one_line(capfd, "inverse-dynamics", FIVEBAR, "-i", tmp_path / "bin.csv", "-o", tmp_path / "o.csv")
    assert "cannot read" in one_line(capfd, "inverse-dynamics", FIVEBAR, "-i", tmp_path / "no.csv", "-o", tmp_path / "o.csv")
    assert not (tmp_path / "o.csv").exists()


def _delta_csv(path: Path, qa: list[float], rows: int = 1, t: bool = False) -> None:
    header = [f"{p}_{j}" for p in ("q", "dq", "ddq") for j in DELTA_COORDS]
    row = qa + [0.0] * (18 - len(qa))
    data = np.tile(row, (rows, 1))
    if t:
        header, data = ["t"] + header, np.column_stack([np.arange(rows) * 1e-3, data])
    path.write_text(",".join(header) + "\n" + "".join(",".join(map(repr, r)) + "\n" for r in data.tolist()))


def test_free_coordinates_out_of_reach_rows_and_forward_inputs(capfd, tmp_path):
    delta = FIXTURES / "delta.urdf"
    # the free spins are coordinates of their own: a file with only the actuated ones names what is missing
    (tmp_path / "act.csv").write_text(",".join(f"{p}_shoulder_{i}" for p in ("q", "dq", "ddq") for i in range(3)) +
                                      "\n" + ",".join(["0"] * 9) + "\n")
    line = one_line(capfd, "inverse-dynamics", delta, "-i", tmp_path / "act.csv", "-o", tmp_path / "o.csv")
    assert "missing column 'q_elbow_0_x' (joint elbow_0_x is an unactuated independent coordinate" in line
    # forward dynamics needs tau of the actuated coordinates only, not of the free ones
    line = one_line(capfd, "forward-dynamics", delta, "-i", tmp_path / "act.csv", "-o", tmp_path / "o.csv")
    assert "missing column 'q_elbow_0_x'" in line
    # the second row cannot close: named by its line, nothing written
    path = tmp_path / "reach.csv"
    _delta_csv(path, [0.1, 0.0, 0.0])
    path.write_text(path.read_text() + ",".join(["3"] + ["0"] * 17) + "\n")
    line = one_line(capfd, "inverse-dynamics", delta, "-i", path, "-o", tmp_path / "o.csv")
    assert f"'{path}' line 3: out of reach at independent coordinates [3, 0, 0, 0, 0, 0]" in line
    assert not (tmp_path / "o.csv").exists() and not any(tmp_path.glob(".o.csv*"))


def test_outputs_are_never_clobbered(capfd, tmp_path):
    (tmp_path / "in.csv").write_text(GOOD)
    out = tmp_path / "out.csv"
    out.write_text("keep me")
    args = ("inverse-dynamics", FIVEBAR, "-i", tmp_path / "in.csv", "-o")
    assert "exists; pass --force" in one_line(capfd, *args, out)
    assert "exists; pass --force" in one_line(capfd, "info", FIVEBAR, "--json", out)
    assert out.read_text() == "keep me"
    assert "is a directory" in one_line(capfd, *args, tmp_path)
    assert "does not exist" in one_line(capfd, *args, tmp_path / "no" / "out.csv")
    (tmp_path / "link.csv").symlink_to(tmp_path / "elsewhere.csv")
    assert "dangling symbolic link" in one_line(capfd, *args, tmp_path / "link.csv")
    assert not (tmp_path / "elsewhere.csv").exists()
    assert "no space left on the device" in one_line(capfd, *args, "/dev/full")
    assert "no space left on the device" in one_line(capfd, "info", FIVEBAR, "--json", "/dev/full")
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            assert "permission denied" in one_line(capfd, *args, ro / "out.csv")
        finally:
            ro.chmod(0o700)
    assert main([str(a) for a in (*args, out, "--force")]) == 0
    assert out.read_text().startswith("tau_motor_1,tau_motor_2\n")
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary file left


def test_stdin_stdout_version_and_no_stray_stderr(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}

    def cli(*argv, stdin=None):
        return subprocess.run([sys.executable, "-m", "closed_loop.cli", *map(str, argv)], input=stdin,
                              capture_output=True, text=True, env=env, check=False)

    r = cli("inverse-dynamics", FIXTURES / "fivebar.xml", "-i", "-", "-o", "-", stdin=GOOD)
    assert (r.returncode, r.stderr) == (0, "")
    header, row = r.stdout.splitlines()
    assert header == "tau_motor_1,tau_motor_2" and len(row.split(",")) == 2
    assert not (tmp_path / "-").exists() and not Path("-").exists()
    r = cli("info", FIXTURES / "leg.xml", "--json", "-")
    assert r.returncode == 0 and r.stdout.lstrip().startswith("{") and '"rank": 5' in r.stdout
    r = cli("--version")
    assert r.returncode == 0 and r.stdout.startswith("closed-loop (pps3-pin) ")
    r = cli("inverse-dynamics", FIXTURES / "fivebar.xml", "-i", "-", "-o", "-", stdin=GOOD + "0,0,nan,0,0,0\n")
    assert r.returncode == 2 and r.stdout == "" and len(r.stderr.splitlines()) == 1


def test_sigkill_mid_run_leaves_the_previous_output(tmp_path):
    big = tmp_path / "big.csv"
    _delta_csv(big, [0.1, -0.05, 0.02], rows=200_000, t=True)
    out = tmp_path / "out.csv"
    out.write_text("previous output\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "closed_loop.cli", "inverse-dynamics", str(FIXTURES / "delta.urdf"),
                          "-i", str(big), "-o", str(out), "--force"], env=env, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not any(tmp_path.glob(".out.csv.*.part")) and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.05)
    time.sleep(0.5)  # well inside the run: the temporary file is being written
    assert p.poll() is None, "the run ended before it could be killed"
    p.send_signal(signal.SIGKILL)
    p.wait()
    p.stderr.close()
    assert out.read_text() == "previous output\n"  # never a partial file at the path


def test_closed_pipe_is_quiet_and_a_full_stdout_is_one_line(tmp_path):
    big = tmp_path / "big.csv"
    _delta_csv(big, [0.1, -0.05, 0.02], rows=40_000)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [sys.executable, "-m", "closed_loop.cli", "inverse-dynamics", str(FIXTURES / "delta.urdf"), "-i", str(big), "-o", "-"]
    p = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout.readline().startswith(b"tau_shoulder_0,")  # the reader stops after one line (| head -1)
    p.stdout.close()
    assert (p.wait(timeout=120), p.stderr.read()) == (141, b"")
    p.stderr.close()
    with open("/dev/full", "w") as full:
        r = subprocess.run(argv, env=env, stdout=full, stderr=subprocess.PIPE, text=True, check=False)
    assert r.returncode == 2 and r.stderr.splitlines() == [
        "closed-loop inverse-dynamics: error: cannot write to standard output: no space left on the device"]


# ------------------------------------------------------------------ signals, standard streams, names, FIFOs
CLOSED_LOOP = [sys.executable, "-m", "closed_loop.cli"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _hidden(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


def _wait(p: subprocess.Popen, ready) -> None:
    deadline = time.monotonic() + 60
    while not ready():
        assert p.poll() is None and time.monotonic() < deadline, "the command ended before the signal"
        time.sleep(0.01)


def _numpy_loaded(pid: int) -> bool:
    try:
        return "_multiarray_umath" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("when", ["starting", "writing"])
def test_sigint_and_sigterm_are_one_line_and_leave_no_temporary(tmp_path, signum, status, when):
    big = tmp_path / "big.csv"
    _delta_csv(big, [0.1, -0.05, 0.02], rows=200_000, t=True)
    out = tmp_path / "out.csv"
    out.write_text("previous output\n")
    p = subprocess.Popen([*CLOSED_LOOP, "inverse-dynamics", FIXTURES / "delta.urdf", "-i", big, "-o", out, "--force"],
                         env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if when == "starting":
        _wait(p, lambda: _numpy_loaded(p.pid))
    else:
        _wait(p, lambda: any(tmp_path.glob(".out.csv.*.part")))
    p.send_signal(signum)
    _, err = p.communicate(timeout=60)
    lines = [x for x in err.splitlines() if "interrupted" in x]
    assert p.returncode == status and "Traceback" not in err and len(lines) == 1, err
    assert lines[0] in ("closed-loop: interrupted", "closed-loop inverse-dynamics: interrupted")
    assert out.read_text() == "previous output\n" and _hidden(tmp_path) == []


def _closed(*fds):
    return lambda: [os.close(fd) for fd in fds]


def test_closed_standard_streams_are_one_line_and_exit_2(tmp_path):
    model = FIXTURES / "leg.xml"
    r = subprocess.run([*CLOSED_LOOP, "info", model, "--json", "-"], env=ENV, stderr=subprocess.PIPE, text=True,
                       preexec_fn=_closed(1), timeout=60)
    assert r.returncode == 2 and r.stderr.splitlines() == [
        "closed-loop info: error: standard output is closed; redirect it (e.g. >/dev/null) instead"]
    r = subprocess.run([*CLOSED_LOOP, "inverse-dynamics", FIVEBAR, "-i", "-", "-o", tmp_path / "o.csv"], env=ENV,
                       capture_output=True, text=True, preexec_fn=_closed(0), timeout=60)
    assert r.returncode == 2 and r.stderr.splitlines() == [
        "closed-loop inverse-dynamics: error: cannot read standard input: it is closed"]
    assert not (tmp_path / "o.csv").exists()
    for argv, status in ((["info", model], 0), (["info", tmp_path / "missing.xml"], 2)):
        r = subprocess.run([*CLOSED_LOOP, *argv], env=ENV, stdout=subprocess.PIPE, text=True, preexec_fn=_closed(2),
                           timeout=60)
        assert r.returncode == status  # not 1 from flushing a missing stderr
        assert ("error" not in r.stdout) and (r.stdout.startswith("model: ") if status == 0 else r.stdout == "")


def test_an_output_onto_the_model_is_refused_before_any_work(tmp_path, capfd):
    model = tmp_path / "m.xml"
    model.write_text((FIXTURES / "leg.xml").read_text())
    before = model.read_text()
    assert "is the model file itself" in one_line(capfd, "info", model, "--json", model, "--force")
    csv = tmp_path / "in.csv"
    csv.write_text(GOOD)
    fivebar = tmp_path / "fivebar.urdf"
    fivebar.write_text(FIVEBAR.read_text())
    (tmp_path / "fivebar.loops.toml").write_text((FIXTURES / "fivebar.loops.toml").read_text())
    assert "is the model file itself" in one_line(capfd, "inverse-dynamics", fivebar, "-i", csv, "-o", fivebar, "--force")
    assert "is the --loops file itself" in one_line(capfd, "inverse-dynamics", fivebar, "-i", csv, "-o",
                                                    tmp_path / "fivebar.loops.toml", "--force")
    assert "is the --input file itself" in one_line(capfd, "inverse-dynamics", fivebar, "-i", csv, "-o", csv, "--force")
    assert model.read_text() == before and csv.read_text() == GOOD and _hidden(tmp_path) == []


def test_a_255_character_output_name_works(tmp_path, capfd):
    out = tmp_path / ("j" * 250 + ".json")
    assert main(["info", str(FIXTURES / "leg.xml"), "--json", str(out)]) == 0
    assert main(["info", str(FIXTURES / "leg.xml"), "--json", str(out), "--force"]) == 0
    assert '"rank": 5' in out.read_text() and _hidden(tmp_path) == []
    capfd.readouterr()


@pytest.mark.parametrize("writer", [False, True])
def test_a_fifo_model_is_refused_in_one_line_and_never_hangs(tmp_path, writer):
    fifo = tmp_path / "m.xml"
    os.mkfifo(fifo)
    feeder = None
    if writer:  # a writer waiting on the other end: it must not be what the command waits for
        feeder = subprocess.Popen(["sh", "-c", f"cat {FIXTURES / 'leg.xml'} > {fifo}"])
    r = subprocess.run([*CLOSED_LOOP, "info", fifo], env=ENV, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.splitlines() == [
        f"closed-loop info: error: model file '{fifo}' is a FIFO (named pipe); give a regular file "
        "(save the stream to a file first)"]
    if feeder is not None:
        feeder.kill()
        feeder.wait()


def test_a_tree_with_no_movable_joint_is_one_line_and_no_lapack_chatter(tmp_path):
    urdf = ('<robot name="r"><link name="base"/><link name="a"><inertial><mass value="1"/>'
            '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
            '<joint name="j" type="fixed"><parent link="base"/><child link="a"/></joint></robot>')
    path = model_files(tmp_path, "fixed", urdf, "actuated_joints = []\n")
    r = subprocess.run([*CLOSED_LOOP, "info", path], env=ENV, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stdout == "" and r.stderr.splitlines() == [
        "closed-loop info: error: the tree has no movable joint (every joint is fixed): there is nothing to move"]


@pytest.mark.parametrize("which", ["include", "sidecar"])
def test_a_fifo_include_or_sidecar_is_refused_without_opening_it(tmp_path, which):
    """Checked with os.stat before anything opens it (MuJoCo's parser, the TOML reader would block on it)."""
    if which == "include":
        main_file = tmp_path / "m.xml"
        main_file.write_text((ROOT / "tests" / "fixtures" / "mjcf" / "defaults.xml").read_text()
                             .replace("defaults_part.xml", "part.xml"))
        os.mkfifo(tmp_path / "part.xml")
        expected = f"MJCF file '{main_file}': <include> file '{tmp_path / 'part.xml'}' is a FIFO (named pipe)"
    else:
        main_file = tmp_path / "fivebar.urdf"
        main_file.write_text(FIVEBAR.read_text())
        os.mkfifo(tmp_path / "fivebar.loops.toml")
        expected = f"sidecar file '{tmp_path / 'fivebar.loops.toml'}' is a FIFO (named pipe)"
    r = subprocess.run([*CLOSED_LOOP, "info", main_file], env=ENV, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stdout == "" and len(r.stderr.splitlines()) == 1, r.stderr
    assert expected in r.stderr


def test_view_refuses_a_coordinate_given_twice(capfd, tmp_path):
    out = tmp_path / "v.html"
    for joints in ("motor_1=0.1,motor_1=0.2", "q_motor_1=0.1,motor_2=0,motor_1=0.1"):
        line = one_line(capfd, "view", FIVEBAR, "--joints", joints, "-o", out)
        assert "--joints: motor_1 is given twice" in line and not out.exists()


@pytest.mark.parametrize("key, value, accepted", [
    ("tolerance_m", "1e9", False), ("tolerance_m", "0.01", False), ("tolerance_rad", "0.5", False),
    ("tolerance_m", "1e-6", True), ("tolerance_rad", "1e-4", True),
])
def test_sidecar_closure_tolerances_are_bounded_by_the_mechanism_size(capfd, tmp_path, key, value, accepted):
    """At most 1e-3 of the mechanism's size (the five-bar's frames span 0.402 m: 4.02e-4 m) and 1e-3 rad."""
    sidecar = (FIXTURES / "fivebar.loops.toml").read_text().replace('frame_b = "pin_frame"',
                                                                     f'frame_b = "pin_frame"\n{key} = {value}')
    path = model_files(tmp_path, "fivebar", FIVEBAR.read_text(), sidecar)
    if accepted:
        assert main(["info", str(path)]) == 0
        capfd.readouterr()
        return
    line = one_line(capfd, "info", path)
    assert f"sidecar closures[0]: '{key}' = {float(value):g}" in line
    assert ("at most 0.000402 m" in line) if key == "tolerance_m" else ("above 0.001 rad" in line)


@pytest.mark.parametrize("seed, message", [("-1", "must be 0..9223372036854775807, got -1"),
                                           (str(2**63), "must be 0..9223372036854775807"),
                                           ("1.5", "not an integer: '1.5'"), ("x", "not an integer: 'x'")])
def test_compare_seed_is_validated_like_every_integer_flag(capfd, seed, message):
    line = one_line(capfd, "compare", FIVEBAR, "--seed", seed)
    assert "argument --seed" in line and message in line
