"""The command-line contract: flags, one column vocabulary, '-', --version, progress."""

import io
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from comparisons.cli import progress
from comparisons.cli.columns import COLUMN_TABLE, JOINT_COLUMNS, markdown_table
from conftest import run
from comparisons.cli.main import get_argument_parser
from pps3_pin.mechanism.workspace import check_workspace
from pps3_pin.engines.registry import get_model
from pps3_pin.engines.simulation import PiecewiseLinear, Simulator, simulate

CSV_REFERENCE = Path(__file__).resolve().parents[2] / "docs" / "reference" / "csv.md"  # the table moved from the README
COMPUTING = ["params", "trajectory", "inverse-dynamics", "urdf", "compare", "reproduce", "simulate", "bench", "view",
             "export-c"]
WRITING = COMPUTING  # every command writes something it can be told where to put


def subparsers():
    parser = get_argument_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices


def options(sub):
    return {s: a for a in sub._actions for s in a.option_strings}


def vocabulary():
    """Every column name the table allows, patterns expanded."""
    names = set()
    for pattern, *_ in COLUMN_TABLE:
        for part in pattern.split(", "):
            m = re.fullmatch(r"([a-z_]+?)(\d)\.\.([a-z_]*?)(\d)", part)
            if m:
                names |= {f"{m.group(1)}{i}" for i in range(int(m.group(2)), int(m.group(4)) + 1)}
            else:
                names.add(part)
    names |= {f"R{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)}
    return names


def header(path):
    return Path(path).read_text().splitlines()[0].split(",")


def test_version(capsys):
    code, out, err = run(capsys, "--version")
    assert code == 0 and re.fullmatch(r"pps3 \(pps3-pin\) \S+\nclosed-form kernel: (compiled|numpy) \(.+\)\n", out)
    assert err == ""


@pytest.mark.parametrize("name", COMPUTING)
def test_same_flags_everywhere(name):
    opts = options(subparsers()[name])
    assert {"--params", "--stiffness"} <= opts.keys(), name
    assert "--force" in opts or name == "export-c"  # export-c only writes into a new or empty folder
    assert {"-o", "--output", "--out"} <= opts.keys(), name
    assert opts["-o"].dest == opts["--out"].dest == opts["--output"].dest
    if "--model" in opts:
        assert opts["--model"].default == "closed-form"
    assert opts["--stiffness"].metavar == "K[N/mm|N/m]"


def test_metavars_name_units_not_letters():
    for name, sub in subparsers().items():
        for a in sub._actions:
            assert a.metavar not in ("N", "S"), (name, a.option_strings)


def test_column_table_in_help_and_the_csv_reference(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0
    for pattern, unit, meaning, _ in COLUMN_TABLE:
        assert re.search(rf"{re.escape(pattern)}\s+{re.escape(unit)}\s+{re.escape(meaning)}", out), pattern
    assert markdown_table() in CSV_REFERENCE.read_text()


def test_every_written_column_is_in_the_vocabulary_and_feeds_the_readers(tmp_path, capsys):
    traj, tau, state = tmp_path / "traj.csv", tmp_path / "tau.csv", tmp_path / "state.csv"
    assert run(capsys, "trajectory", "-o", traj, "--duration", "0.1", "--step", "0.01")[0] == 0
    assert run(capsys, "inverse-dynamics", "-i", traj, "-o", tau)[0] == 0
    data = np.genfromtxt(traj, delimiter=",", names=True)
    start = ",".join(repr(float(data[c][0])) for c in JOINT_COLUMNS[:6])
    code, _, err = run(capsys, "simulate", "--forces", tau, "--start", start, "-o", state, "--step", "0.01")
    assert code == 0, err
    words = vocabulary()
    for path in (traj, tau, state):
        assert set(header(path)) <= words, (path, set(header(path)) - words)
    # replaying the forces gives the motion back (to the interpolation error of forces tabulated every 10 ms)
    sim = np.genfromtxt(state, delimiter=",", names=True)
    np.testing.assert_allclose(sim["qa1"], data["qa1"], rtol=0, atol=1e-6)  # forces tabulated at the step: O(h^2)


def test_view_table_feeds_inverse_dynamics(tmp_path, capsys):
    traj, page, table, tau = (tmp_path / n for n in ("t.csv", "v.html", "frames.csv", "tau.csv"))
    assert run(capsys, "trajectory", "-o", traj, "--duration", "0.08", "--step", "0.02")[0] == 0
    code, _, err = run(capsys, "view", "--trajectory", traj, "-o", page, "--table", table, "--rate", "50")
    assert code == 0, err
    names = header(table)
    assert names[:10] == ["t", *JOINT_COLUMNS] and set(names) <= vocabulary()
    code, _, err = run(capsys, "inverse-dynamics", "-i", table, "-o", tau)
    assert code == 0, err
    frames = np.genfromtxt(table, delimiter=",", names=True)
    forces = np.genfromtxt(tau, delimiter=",", names=True)
    np.testing.assert_allclose(forces["tau2"], frames["tau_closed_form2"], rtol=0, atol=1e-12)


def test_dash_pipes_through_stdin_and_stdout(capsys, monkeypatch, tmp_path):
    code, out, _ = run(capsys, "trajectory", "-o", "-", "--duration", "0.01")
    assert code == 0 and out.startswith("t,qa1,") and not (Path.cwd() / "-").exists()
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(out.encode())))
    code, tau, err = run(capsys, "inverse-dynamics", "-i", "-", "-o", "-")
    assert code == 0, err
    assert tau.splitlines()[0] == "t,tau1,tau2,tau3" and len(tau.splitlines()) == 12
    code, out, _ = run(capsys, "compare", "--models", "closed-form", "closed-form", "--samples", "3", "--json", "-")
    assert code == 0 and json.loads(out)["families"]["uniform"] == 3  # the JSON alone on stdout


def test_trajectory_never_ends_past_its_duration(tmp_path, capsys):
    f = tmp_path / "t.csv"
    assert run(capsys, "trajectory", "--step", "0.38", "-o", f)[0] == 0
    t = np.genfromtxt(f, delimiter=",", names=True)["t"]
    assert t[-1] == pytest.approx(3.8) and t[-1] <= 4.0 and len(t) == 11


def test_simulate_keeps_the_rows_up_to_the_last_valid_step(tmp_path, capsys, params):
    forces = tmp_path / "zero.csv"
    forces.write_text("t,tau1,tau2,tau3\n0,0,0,0\n0.2,0,0,0\n")  # no force: the sliders fall out of the stroke
    out = tmp_path / "s.csv"
    code, _, err = run(capsys, "simulate", "--forces", forces, "--start", "0.02,0.02,0.02,0,0,0", "-o", out)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "left the workspace" in err and "rows up to the last valid step" in err
    rows = np.genfromtxt(out, delimiter=",", names=True)
    n = int(re.search(r"holds the (\d+) rows", err).group(1))
    assert len(rows) == n > 10
    qa = np.stack([rows[f"qa{i}"] for i in (1, 2, 3)], -1)
    check_workspace(qa, params)  # every kept row is valid
    zero = PiecewiseLinear(np.array([0.0, 0.2]), np.zeros((2, 3)))
    ref = simulate(Simulator(get_model("closed-form", params)), np.full(3, 0.02), np.zeros(3), zero, 0.0,
                   float(rows["t"][-1]), 1e-3, progress=lambda n: None)  # the library's stepping loop
    np.testing.assert_array_equal(qa, ref.qa)  # the same numbers as the library's run to that time


def test_progress_lines_are_words_and_rate_limited(capsys):
    progress.begin("simulate")
    bar = progress.Fraction("forward simulation, pinocchio model", 10, every_s=0.0)
    bar.update(4)
    progress.notice("note: hello")
    bar.update(6)
    err = capsys.readouterr().err.splitlines()
    assert err == ["pps3 simulate: forward simulation, pinocchio model: 40 %", "pps3 simulate: note: hello",
                   "pps3 simulate: forward simulation, pinocchio model: 100 %"]
    quiet = progress.Fraction("x", 10)  # default: nothing in the first 2 s
    quiet.update(10)
    assert capsys.readouterr().err == ""


def test_view_tables_keep_columns_apart_for_large_forces(params):
    from comparisons.viewer import view_states
    from pps3_pin.engines.pinocchio import PinocchioModel

    model = PinocchioModel(params)
    qa = np.array([[0.01, 0.012, 0.011]] * 3)
    st = view_states.compute_states(model, np.arange(3.0), qa, np.full((3, 3), 3.0), np.full((3, 3), -3e4))
    assert np.abs(st.tau).min() > 1e4
    table = view_states.summary(st).splitlines()
    assert all(len(row.split()) == 10 for row in table[1:4])  # t, qa1..3, qp1..3, tau1..3 stay apart
    panel = view_states.frame_text(st, 0).splitlines()
    assert all(len(row.split()) == 6 for row in panel[2:5])


@pytest.mark.parametrize("argv", [["compare", "--samples", "5", "--models", "closed-form,pinocchio"],
                                  ["bench", "--quick"]])
def test_json_on_standard_output_is_alone_there(capsys, argv):
    import json

    code, out, err = run(capsys, *argv, "-o", "-")
    assert code == 0
    data = json.loads(out)  # nothing but the JSON on stdout; the human-readable text went to stderr
    assert isinstance(data, dict) and err.strip()


def test_mujoco_simulation_longer_than_one_piece_is_refused_in_one_line(capsys, tmp_path):
    forces = tmp_path / "f.csv"
    forces.write_text("t,tau1,tau2,tau3\n0,-20.5,-20.5,-20.5\n30,-20.5,-20.5,-20.5\n", encoding="utf-8")
    code, out, err = run(capsys, "simulate", "--model", "mujoco", "--forces", forces, "--start",
                         "0.012,0.012,0.012,0,0,0", "--step", "1e-4", "-o", tmp_path / "s.csv")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "at most 2e+05 steps" in err
    assert not (tmp_path / "s.csv").exists()
