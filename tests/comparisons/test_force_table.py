"""``pps3 simulate`` streams its force table (:mod:`comparisons.cli.force_table`): the states are bitwise those
of the whole table, the checks keep their line numbers across chunks, standard input works, and a one-piece
MuJoCo run is not silent. The memory figures (flat from 4e3 to 2e5 steps) come from ``scripts/simulate-memory``."""

from __future__ import annotations

import io
import sys

import numpy as np
import pytest

from comparisons.cli import force_table, progress
from comparisons.cli.main import main
from pps3_pin.engines.registry import get_model
from pps3_pin.engines.simulation import PiecewiseLinear, Simulator, simulate
from pps3_pin.mechanism.params import Params

START = "0.014,0.0217,0.0063,-0.028,0.014,0.014"


@pytest.fixture
def small_windows(monkeypatch):
    """Windows, blocks and reads of a few rows, so that a short table crosses many of them."""
    for name, value in (("BLOCK_ROWS", 7), ("WINDOW_ROWS", 5), ("READ_ROWS", 4), ("READ_CHARS", 64)):
        monkeypatch.setattr(force_table, name, value)


def table(tmp_path, n: int = 120, seed: int = 1):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.0005, 0.004, n))  # knots off the grid: pieces and stages straddle them
    tau = np.column_stack([-20.0 + rng.normal(0, 0.5, n), -18.0 + rng.normal(0, 0.5, n), -23.0 + rng.normal(0, 0.5, n)])
    path = tmp_path / "forces.csv"
    path.write_text("t,tau1,tau2,tau3\n" + "".join(",".join(repr(float(x)) for x in row) + "\n" for row in np.column_stack([t, tau])))
    return path, t, tau


def test_windows_interpolate_bitwise_as_the_whole_table(tmp_path, small_windows):
    path, t, tau = table(tmp_path)
    whole = PiecewiseLinear(t, tau)
    times = np.concatenate([np.linspace(t[0] - 1e-9, t[-1] + 1e-9, 997), t, t[-1:] + 1e-12])
    with force_table.StreamedForces(str(path), ["tau1", "tau2", "tau3"]) as streamed:
        assert (streamed.rows, streamed.t0, streamed.t1) == (len(t), t[0], t[-1])
        got = np.array([streamed(float(s)) for s in times])  # forwards, as a run asks
        assert np.array_equal(got, np.array([whole(float(s)) for s in times]))
        assert np.array_equal(streamed(times[::-1]), whole(times[::-1]))  # a batch, backwards
        for a, b in ((t[3], t[9]), (t[0], t[0]), (t[-2] + 1e-6, t[-1]), (0.5 * (t[10] + t[11]), t[40])):
            w = streamed.window(float(a), float(b))
            inside = np.linspace(a, b, 50)
            assert np.array_equal(w(inside), whole(inside)) and w.t.size <= 40
        assert np.array_equal(streamed.whole().values, tau)


@pytest.mark.parametrize("model", ["closed-form", "pinocchio"])
def test_pps3_simulate_gives_the_states_of_the_whole_table(tmp_path, capsys, small_windows, model):
    path, t, tau = table(tmp_path, n=80)
    out = tmp_path / "s.csv"
    assert main(["simulate", "--model", model, "--forces", str(path), "--start", START, "-o", str(out)]) == 0
    capsys.readouterr()
    params = Params.paper()
    q0 = [float(x) for x in START.split(",")]
    ref = simulate(Simulator(get_model(model, params)), np.array(q0[:3]), np.array(q0[3:]), PiecewiseLinear(t, tau),
                   float(t[0]), float(t[-1]), 1e-3)
    got = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.array_equal(got[:, 0], ref.t) and np.array_equal(got[:, 1:7], np.column_stack([ref.qa, ref.dqa]))


def test_standard_input_is_streamed_too(tmp_path, capsys, monkeypatch, small_windows):
    path, _, _ = table(tmp_path, n=60)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["simulate", "--forces", str(path), "--start", START, "-o", str(a)]) == 0
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(path.read_bytes())))
    assert main(["simulate", "--forces", "-", "--start", START, "-o", str(b)]) == 0
    capsys.readouterr()
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("row, text, message", [
    (10, "{t},1,2,x", "line 11: "),  # a bad number: the reader's own line
    (10, "{t},1,2,inf", "line 11: column 'tau3' is inf"),
    (9, "{prev},1,2,3", "line 10: t = "),  # a time that does not increase, at a chunk boundary (4 rows a read)
    (13, "0,1,2,3", "line 14: t = 0.0 s does not increase"),
])
def test_bad_rows_keep_their_line_numbers_across_chunks(tmp_path, capsys, small_windows, row, text, message):
    path, t, _ = table(tmp_path, n=30)
    lines = path.read_text().splitlines()
    lines[row] = text.format(t=t[row - 1], prev=t[row - 2])
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "s.csv"
    assert main(["simulate", "--forces", str(path), "--start", START, "-o", str(out)]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(err) == 1 and message in err[0] and not out.exists(), err


def test_a_one_piece_mujoco_run_is_not_silent(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(progress, "HEARTBEAT_S", 0.02)
    trajectory, forces = tmp_path / "t.csv", tmp_path / "f.csv"
    assert main(["trajectory", "--duration", "4", "-o", str(trajectory)]) == 0
    assert main(["inverse-dynamics", "-i", str(trajectory), "-o", str(forces)]) == 0
    start = ",".join(trajectory.read_text().splitlines()[1].split(",")[1:7])
    capsys.readouterr()
    code = main(["simulate", "--model", "mujoco", "--forces", str(forces), "--start", start, "-o", str(tmp_path / "s.csv")])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "pps3 simulate: forward simulation, mujoco model: 4000 steps in one run (still running, " in err
