"""The closed-loop command line: info, inverse and forward dynamics on the fixtures, and its bad-input contract."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import closed_loop as cl
from conftest import run_closed_loop as run, one_line_error

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"




@pytest.mark.parametrize("model", ["leg.urdf", "leg.xml"])
def test_info_json(capfd, tmp_path, model):
    code, out, err = run(capfd, "info", FIXTURES / model, "--json", tmp_path / "leg.json")
    assert (code, err) == (0, "")
    d = json.loads((tmp_path / "leg.json").read_text())
    assert set(d["actuated"]) == {"hip", "knee_motor"}
    assert set(d["free"]) == {"rod_end_x", "rod_end_z"}
    assert len(d["independent"]) == 3 and set(d["actuated"]) < set(d["independent"])
    assert (d["closure_rows"], d["rank"], d["redundant_rows"]) == (6, 5, 1)
    assert d["residual_at_reference"] < 1e-12
    assert "rank 5" in out
    inverse = d["columns"]["inverse-dynamics"]
    assert inverse["output"] == [f"tau_{n}" for n in d["independent"]]
    assert inverse["input"] == [f"{p}_{n}" for p in ("q", "dq", "ddq") for n in d["independent"]]
    assert d["columns"]["forward-dynamics"]["input"][-2:] == ["tau_hip", "tau_knee_motor"]
    mech = cl.load_path(FIXTURES / model)
    np.testing.assert_array_equal(list(d["reference"].values()), mech.independent_positions(mech.q_reference))


def test_floating_base_columns_and_values(capfd, tmp_path):
    # the floating base is independent as a whole: 7 positions (x y z, quaternion x y z w), 6 velocities
    mech = cl.load_path(FIXTURES / "floating.xml")
    qi, dqi, ddqi = _inputs(mech, 3, seed=4)
    qi[:, 4:8] = [0.0, 0.0, np.sin(0.1), np.cos(0.1)]  # a unit quaternion for the base
    names_q, names_v = mech.independent_q_names, mech.independent_coordinates
    assert (len(names_q), len(names_v)) == (8, 7)
    cols = {**{f"q_{n}": qi[:, k] for k, n in enumerate(names_q)}, **{f"dq_{n}": dqi[:, k] for k, n in enumerate(names_v)},
            **{f"ddq_{n}": ddqi[:, k] for k, n in enumerate(names_v)}}
    _write(tmp_path / "in.csv", cols)
    assert run(capfd, "inverse-dynamics", FIXTURES / "floating.xml", "-i", tmp_path / "in.csv", "-o", tmp_path / "tau.csv")[0] == 0
    tau = _read(tmp_path / "tau.csv")
    expected, _ = mech.inverse_dynamics_independent(qi, dqi, ddqi, method="tangent")
    np.testing.assert_allclose(np.column_stack([tau[f"tau_{n}"] for n in names_v]), expected, rtol=1e-12, atol=1e-12)
    assert np.abs(expected[:, 1:]).max() > 0.1  # the base carries a force: this motion is not its free motion


def _inputs(mech: cl.ClosedLoopMechanism, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    qi = mech.q_reference[mech.split.ind_q] + rng.uniform(-0.05, 0.05, (n, mech.split.ind_q.size))
    return qi, rng.normal(0.0, 0.5, (n, mech.split.ni)), rng.normal(0.0, 2.0, (n, mech.split.ni))


def _write(path: Path, columns: dict[str, np.ndarray]) -> None:
    names = list(columns)
    rows = np.column_stack([columns[c] for c in names])
    path.write_text(",".join(names) + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n")


def _read(path: Path) -> dict[str, np.ndarray]:
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {n: data[n] for n in data.dtype.names}


def test_inverse_then_forward_dynamics_in_any_row_order(capfd, tmp_path):
    mech = cl.load_path(FIXTURES / "delta.urdf")
    qi, dqi, ddqi = _inputs(mech, 6)
    names = mech.independent_coordinates
    cols = {**{f"q_{n}": qi[:, k] for k, n in enumerate(names)}, **{f"dq_{n}": dqi[:, k] for k, n in enumerate(names)},
            **{f"ddq_{n}": ddqi[:, k] for k, n in enumerate(names)}, "t": np.arange(6.0)}
    _write(tmp_path / "in.csv", cols)
    assert run(capfd, "inverse-dynamics", FIXTURES / "delta.urdf", "-i", tmp_path / "in.csv", "-o", tmp_path / "tau.csv")[0] == 0
    tau = _read(tmp_path / "tau.csv")
    expected, _ = mech.inverse_dynamics_independent(qi, dqi, ddqi)
    for k, n in enumerate(names):
        np.testing.assert_allclose(tau[f"tau_{n}"], expected[:, k], rtol=1e-12, atol=1e-12)
    # reversed rows: the same numbers, reversed
    _write(tmp_path / "rev.csv", {c: v[::-1] for c, v in cols.items()})
    run(capfd, "inverse-dynamics", FIXTURES / "delta.urdf", "-i", tmp_path / "rev.csv", "-o", tmp_path / "rev_tau.csv")
    rev = _read(tmp_path / "rev_tau.csv")
    for n in names:
        np.testing.assert_allclose(rev[f"tau_{n}"][::-1], tau[f"tau_{n}"], rtol=1e-12, atol=1e-12)
    # forward dynamics with the actuated forces gives back ddq on the actuated coordinates
    fwd = {c: v for c, v in cols.items() if not c.startswith("ddq_")}
    fwd.update({f"tau_{n}": tau[f"tau_{n}"] for n in mech.actuated_joints})
    _write(tmp_path / "fwd.csv", fwd)
    assert run(capfd, "forward-dynamics", FIXTURES / "delta.urdf", "-i", tmp_path / "fwd.csv", "-o", tmp_path / "a.csv")[0] == 0
    a = _read(tmp_path / "a.csv")
    assert list(a) == ["t"] + [f"ddq_{n}" for n in names]  # t carried through, then every independent coordinate
    np.testing.assert_array_equal(a["t"], np.arange(6.0))
    expected, _ = mech.forward_dynamics_independent(qi, dqi, np.column_stack([tau[f"tau_{n}"] for n in mech.actuated_joints]))
    for k, n in enumerate(names):
        np.testing.assert_allclose(a[f"ddq_{n}"], expected[:, mech.split.ind_v[k]], rtol=1e-12, atol=1e-12)


def test_bad_inputs_give_one_line_and_exit_2(capfd, tmp_path):
    model = FIXTURES / "fivebar.urdf"
    good = "q_motor_1,q_motor_2,dq_motor_1,dq_motor_2,ddq_motor_1,ddq_motor_2\n0,0,0,0,0,0\n"
    cases = {
        "missing column 'ddq_motor_2'": good.replace(",ddq_motor_2", "").replace("0,0,0,0,0,0", "0,0,0,0,0"),
        "line 3: column 'dq_motor_1' is not a number": good + "0,0,zero,0,0,0\n",
        "line 3: column 'dq_motor_1' is nan (must be finite)": good + "0,0,nan,0,0,0\n",
    }
    for message, text in cases.items():
        (tmp_path / "in.csv").write_text(text)
        code, _, err = run(capfd, "inverse-dynamics", model, "-i", tmp_path / "in.csv", "-o", tmp_path / "out.csv")
        assert message in one_line_error(code, err)
        assert not (tmp_path / "out.csv").exists()
    spm = ",".join(f"{p}_actuator_{i}" for p in ("q", "dq", "ddq") for i in range(3)) + "\n0,0,0,0,0,0,0,0,0\n1,-1,0,0,0,0,0,0,0\n"
    (tmp_path / "in.csv").write_text(spm)
    code, _, err = run(capfd, "inverse-dynamics", FIXTURES / "spm.xml", "-i", tmp_path / "in.csv", "-o", tmp_path / "out.csv")
    # the warm start from sample 0 lands on another branch; neither the reference nor continuation reach it
    assert f"'{tmp_path / 'in.csv'}' line 3: at independent coordinates [1, -1, 0] the loops close only on " \
        "another assembly branch" in one_line_error(code, err)
    (tmp_path / "in.csv").write_text(good)
    (tmp_path / "out.csv").write_text("keep me")
    code, _, err = run(capfd, "inverse-dynamics", model, "-i", tmp_path / "in.csv", "-o", tmp_path / "out.csv")
    assert "pass --force" in one_line_error(code, err)
    assert (tmp_path / "out.csv").read_text() == "keep me"
    assert run(capfd, "inverse-dynamics", model, "-i", tmp_path / "in.csv", "-o", tmp_path / "out.csv", "--force")[0] == 0
    assert (tmp_path / "out.csv").read_text().startswith("tau_motor_1,tau_motor_2\n")
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary file left


def test_bad_models_give_one_line(capfd, tmp_path):
    (tmp_path / "binary.urdf").write_bytes(bytes(range(256)))
    (tmp_path / "binary.loops.toml").write_text('actuated_joints = []\n')
    big = (FIXTURES / "fivebar.loops.toml").read_text().replace("stiffness = 0.8", "stiffness = " + "9" * 401)
    (tmp_path / "big.urdf").write_text((FIXTURES / "fivebar.urdf").read_text())
    (tmp_path / "big.loops.toml").write_text(big)
    (tmp_path / "nosidecar.urdf").write_text((FIXTURES / "fivebar.urdf").read_text())
    cases = [
        (["info", tmp_path / "binary.urdf"], "not UTF-8 text"),
        (["info", tmp_path / "big.urdf"], "an integer of 401 digits"),
        (["info", tmp_path / "nosidecar.urdf"], "no loop sidecar"),
        (["info", FIXTURES / "fivebar.xml", "--loops", FIXTURES / "fivebar.loops.toml"], "--loops does not apply"),
        (["info", FIXTURES / "make_fixtures.py"], "a model is a .urdf"),
        (["info"], "the following arguments are required"),
        (["inverse-dynamics", FIXTURES / "fivebar.xml", "-i", "x.csv"], "required: -o/--output"),
    ]
    for argv, message in cases:
        code, _, err = run(capfd, *argv)
        assert message in one_line_error(code, err), err


def test_console_script_module_runs_without_stray_stderr(tmp_path):
    r = subprocess.run([sys.executable, "-m", "closed_loop.cli", "info", str(FIXTURES / "spm.urdf")],
                       capture_output=True, text=True, check=False)
    assert (r.returncode, r.stderr) == (0, "")
    assert "12 rows, rank 6, 6 redundant rows dropped" in r.stdout
