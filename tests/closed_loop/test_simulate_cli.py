"""``closed-loop simulate``: rows, engines, the energy report and the bad-input contract."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import closed_loop as cl
from closed_loop import simulate as sim
from conftest import run_closed_loop as run, one_line_error

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "closed_loop"




def _read(path: Path) -> tuple[list[str], np.ndarray]:
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _write(path: Path, header: list[str], rows) -> Path:
    path.write_text(",".join(header) + "\n" + "".join(",".join(repr(float(x)) for x in r) + "\n" for r in rows))
    return path


def _fivebar_forces(tmp_path: Path, times: np.ndarray) -> Path:
    tau = np.stack([0.02 * np.sin(3.0 * times), 0.01 * np.cos(2.0 * times)], axis=-1)  # N m
    return _write(tmp_path / "forces.csv", ["t", "tau_motor_1", "tau_motor_2"], np.column_stack([times, tau]))


def _start(tmp_path: Path, mech, qi, dqi) -> Path:
    header = [f"q_{n}" for n in mech.independent_q_names] + [f"dq_{n}" for n in mech.independent_coordinates]
    return _write(tmp_path / "start.csv", header, [np.concatenate([qi, dqi])])


def test_rows_at_every_step_and_every_forces_time(capfd, tmp_path):
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    times = np.array([0.0, 0.0015, 0.004, 0.0045, 0.01])  # s; not on the 1 ms grid
    forces = _fivebar_forces(tmp_path, times)
    qi0 = mech.independent_positions(mech.q_reference) + [0.05, -0.02]
    start = _start(tmp_path, mech, qi0, [0.3, -0.1])
    code, out, err = run(capfd, "simulate", FIXTURES / "fivebar.urdf", "--forces", forces, "--start", start,
                         "-o", tmp_path / "states.csv", "--step", 1e-3)
    assert (code, out, err) == (0, "", "")
    header, rows = _read(tmp_path / "states.csv")
    assert header == ["t", "q_motor_1", "q_motor_2", "dq_motor_1", "dq_motor_2", "closure_residual", "energy"]
    np.testing.assert_allclose(rows[:, 0], np.union1d(np.arange(11) * 1e-3, times), rtol=0, atol=1e-15)
    # the same run through the library, row for row
    f = sim.PiecewiseLinear(times, np.loadtxt(forces, delimiter=",", skiprows=1)[:, 1:])
    run_ = sim.Simulation(mech, f)
    states = list(run_.run(run_.start(0.0, qi0, [0.3, -0.1]), rows[:, 0]))
    np.testing.assert_array_equal(rows[:, 1:3], [x.qi for x in states])
    np.testing.assert_array_equal(rows[:, 3:5], [x.dqi for x in states])
    np.testing.assert_allclose(rows[:, 6], [sim.energy(mech, x.q, x.v) for x in states], rtol=1e-15)
    assert rows[:, 5].max() < 1e-12  # closure residual, m or rad


def test_mujoco_soft_constraints_follow_the_same_motion(capfd, tmp_path):
    times = np.linspace(0.0, 0.3, 31)
    forces = _fivebar_forces(tmp_path, times)
    for engine in ("pinocchio", "mujoco"):
        code, out, err = run(capfd, "simulate", FIXTURES / "fivebar.xml", "--forces", forces, "--model", engine,
                             "-o", tmp_path / f"{engine}.csv", "--step", 1e-3)
        assert (code, err) == (0, "")
    (h1, pinocchio), (h2, mujoco) = _read(tmp_path / "pinocchio.csv"), _read(tmp_path / "mujoco.csv")
    assert h1 == h2 and pinocchio.shape == mujoco.shape == (301, 7)
    np.testing.assert_array_equal(pinocchio[:, 0], mujoco[:, 0])
    moved = np.abs(pinocchio[:, 1:3] - pinocchio[0, 1:3]).max()
    assert moved > 0.1  # rad
    assert np.abs(pinocchio[:, 1:3] - mujoco[:, 1:3]).max() < 1e-3 * moved  # hardened soft constraints
    assert 0.0 < mujoco[:, 5].max() < 1e-4  # MuJoCo lets the closure open a little (m or rad)


def test_every_engine_of_the_registry_simulates_by_the_one_rule():
    from closed_loop.cli.simulate import model_help
    from closed_loop.engines.simulation import can_simulate
    from closed_loop.engines.registry import ENGINES

    assert ENGINES.names()[0] == "pinocchio" and {"mujoco", "lagrange", "mujoco-file"} <= set(ENGINES)
    for name, entry in ENGINES.items():
        offers = ENGINES.factory(name).capabilities
        assert can_simulate(offers), name
        # the registry's phrase on an engine's own integrator is there exactly when the engine declares one
        assert bool(entry.simulation) == ("native_simulation" in offers), name
        assert name in model_help()
    assert ENGINES.factory("mujoco").capabilities.native_only  # MuJoCo's soft constraints, never the generic RK4


class InverseOnly:
    """An engine that offers inverse dynamics alone: it cannot be simulated."""

    name = "inverse-only"
    capabilities = cl.Capabilities()

    def __init__(self, mech):
        self.ni = mech.split.ni

    def inverse_dynamics(self, q, dq, ddq):
        return np.zeros((len(q), self.ni))


def test_an_engine_that_cannot_simulate_or_does_not_apply_is_one_line(capfd, files, monkeypatch):
    from closed_loop.engines.registry import ENGINES, EngineEntry

    tmp_path, forces = files
    monkeypatch.setitem(ENGINES, "inverse-only", EngineEntry("test_simulate_cli:InverseOnly"))
    out_path = tmp_path / "states.csv"
    code, out, err = run(capfd, "simulate", FIXTURES / "fivebar.urdf", "--forces", forces, "--model", "inverse-only",
                         "-o", out_path)
    assert one_line_error(code, err).endswith(
        "--model inverse-only cannot simulate (it declares neither native_simulation nor forward_dynamics); the "
        "engines that can: pinocchio, pinocchio-constraint, mujoco, mujoco-file, lagrange")
    code, out, err = run(capfd, "simulate", FIXTURES / "fivebar.urdf", "--forces", forces, "--model", "mujoco-file",
                         "-o", out_path)
    assert one_line_error(code, err).endswith("--model mujoco-file does not apply to this model: only for MJCF models "
                                              "(MuJoCo loads the file itself)")
    assert not out_path.exists()


def test_lagrange_follows_the_pinocchio_run_by_the_same_rk4(capfd, tmp_path):
    """Both runs are the RK4 of closed_loop.simulate.Simulation on the same grid, with the stages assembled by the
    same mechanism; only the independent accelerations differ, lagrange's (Euler-Lagrange by central differences)
    within its declared relative accuracy ACCURACY of Pinocchio's. A difference da in the accelerations moves the
    velocities by at most about da T and the positions by da T^2 / 2 over a run of T s (the motion being far from
    singular, the difference is not amplified over 0.1 s): that bound, with a factor 10 of margin."""
    from closed_loop.engines.lagrange import ACCURACY

    times = np.linspace(0.0, 0.1, 11)
    forces = _fivebar_forces(tmp_path, times)
    mech = cl.load_path(FIXTURES / "fivebar.urdf")
    start = _start(tmp_path, mech, mech.independent_positions(mech.q_reference) + [0.05, -0.02], [0.3, -0.1])
    for engine in ("pinocchio", "lagrange"):
        code, out, err = run(capfd, "simulate", FIXTURES / "fivebar.urdf", "--forces", forces, "--start", start,
                             "--model", engine, "-o", tmp_path / f"{engine}.csv", "--step", 5e-3)
        assert code == 0 and _said(err) == [], err
    (h1, pinocchio), (h2, lagrange) = _read(tmp_path / "pinocchio.csv"), _read(tmp_path / "lagrange.csv")
    assert h1 == h2 and pinocchio.shape == lagrange.shape == (21, 7)
    np.testing.assert_array_equal(pinocchio[:, 0], lagrange[:, 0])
    T = pinocchio[-1, 0] - pinocchio[0, 0]
    acceleration = np.abs(np.diff(pinocchio[:, 3:5], axis=0) / np.diff(pinocchio[:, :1], axis=0)).max()  # rad/s^2
    da = ACCURACY * acceleration
    dq, ddq = np.abs(lagrange[:, 1:3] - pinocchio[:, 1:3]).max(), np.abs(lagrange[:, 3:5] - pinocchio[:, 3:5]).max()
    assert 0.0 < dq <= 10 * da * T**2 / 2 and 0.0 < ddq <= 10 * da * T  # two computations, within lagrange's accuracy
    assert np.abs(lagrange[:, 5:] - pinocchio[:, 5:]).max() <= 1e-12  # closure residual (m or rad), energy (J)


def test_the_engines_own_integrators_are_the_library_runs_row_for_row(capfd, tmp_path):
    """--model mujoco is MuJoCo's replay at the hardened settings (closed_loop.mujoco.simulate.replay) and --model
    pinocchio closed_loop.simulate.Simulation, each read in Pinocchio's coordinates: the same numbers."""
    import closed_loop.mujoco as clm
    from closed_loop.mujoco import kinematics
    from closed_loop.mujoco import simulate as mjsim

    times = np.linspace(0.0, 0.02, 5)
    forces = _fivebar_forces(tmp_path, times)
    mech = cl.load_path(FIXTURES / "fivebar.xml")
    qi0, dqi0 = mech.independent_positions(mech.q_reference), np.zeros(mech.split.ni)
    grid = sim.time_grid(0.0, 0.02, 1e-3, knots=times)
    tau = np.loadtxt(forces, delimiter=",", skiprows=1)[:, 1:]
    mm = clm.build(mech, clm.HARDENED)
    qpos0, qvel0, _ = kinematics.complete(mm, qi0, dqi0)
    rep = mjsim.replay(mm, times, tau, qpos0, qvel0, float(np.diff(grid).max()), grid=grid)  # opt.timestep: the step
    q = [mm.compiled.map.q_from_mujoco(x) for x in rep.qpos]
    v = np.array([mm.compiled.map.v_from_mujoco(a, b) for a, b in zip(q, rep.qvel)])
    run_ = sim.Simulation(mech, sim.PiecewiseLinear(times, tau))
    states = list(run_.run(run_.start(0.0, qi0, dqi0), grid))
    expected = {"mujoco": (np.array([mech.independent_positions(x) for x in q]), v[:, mech.split.ind_v],
                           rep.closure_residual, [sim.energy(mech, a, b) for a, b in zip(q, v)]),
                "pinocchio": ([x.qi for x in states], [x.dqi for x in states],
                              [np.abs(mech.closure_residual(x.q)[0]).max() for x in states],
                              [sim.energy(mech, x.q, x.v) for x in states])}
    for engine, (qi, dqi, residual, energy) in expected.items():
        code, out, err = run(capfd, "simulate", FIXTURES / "fivebar.xml", "--forces", forces, "--model", engine,
                             "-o", tmp_path / f"{engine}.csv", "--step", 1e-3)
        assert (code, err) == (0, "")
        rows = _read(tmp_path / f"{engine}.csv")[1]
        np.testing.assert_array_equal(rows[:, 0], grid)
        np.testing.assert_array_equal(rows[:, 1:3], qi)
        np.testing.assert_array_equal(rows[:, 3:5], dqi)
        np.testing.assert_array_equal(rows[:, 5], residual)
        np.testing.assert_array_equal(rows[:, 6], energy)


def _said(err: str) -> list[str]:
    """stderr's lines without the heartbeats a run slowed down by a loaded machine adds after 5 s of silence."""
    return [x for x in err.splitlines() if "(still running, " not in x]


def test_energy_drift_is_reported_for_an_unforced_undamped_run(capfd, tmp_path):
    urdf = tmp_path / "fivebar.urdf"
    urdf.write_text((FIXTURES / "fivebar.urdf").read_text())
    sidecar = (FIXTURES / "fivebar.loops.toml").read_text()
    (tmp_path / "fivebar.loops.toml").write_text(sidecar[: sidecar.index("[[dampers]]")])  # no damper
    mech = cl.load_path(urdf)
    assert not mech.physics.damped
    start = _start(tmp_path, mech, mech.independent_positions(mech.q_reference), [1.0, 1.0])
    code, out, err = run(capfd, "simulate", urdf, "--duration", 0.2, "--start", start, "-o", "-", "--step", 2.5e-4)
    assert code == 0
    (line,) = _said(err)
    drift = float(re.search(r"max \|E - E\(0\)\| = (\S+) J over 801 rows", line).group(1))
    energy = np.loadtxt(out.splitlines()[1:], delimiter=",")[:, -1]
    assert drift == pytest.approx(np.abs(energy - energy[0]).max(), rel=1e-2)
    assert drift < 1e-11  # J, with a kinetic energy of about 1 J


def test_leaving_the_reachable_set_keeps_the_rows_before(capfd, tmp_path):
    out_path = tmp_path / "states.csv"
    code, out, err = run(capfd, "simulate", FIXTURES / "spm.urdf", "--duration", 1.0, "-o", out_path)
    # unforced and undamped: the energy warning and the drift line come before the one error line
    warning, drift, error = _said(err)
    error = one_line_error(code, error)
    assert warning.startswith("closed-loop simulate: warning: the energy error passed 0.001 of the largest kinetic")
    assert re.fullmatch(r"closed-loop simulate: energy drift \(no actuator force, no damping\): max \|E - E\(0\)\| = "
                        r"\S+ J over \d+ rows up to the error, \S+ of the largest kinetic energy", drift)
    n = int(re.search(r"holds the (\d+) rows up to the last valid step", error).group(1))
    assert f"over {n} rows up to the error" in drift
    assert re.search(r"left the reachable set at t = 0\.1\d+ s: out of reach", error)
    header, rows = _read(out_path)
    assert rows.shape[0] == n > 100 and rows[-1, 0] < 0.2


@pytest.fixture
def files(tmp_path):
    forces = _fivebar_forces(tmp_path, np.linspace(0.0, 0.01, 3))
    return tmp_path, forces


@pytest.mark.parametrize("case, expected", [
    (["--forces", "{nocol}"], r"missing column 'tau_motor_2'"),
    (["--forces", "{back}"], r"line 4: t = 0\.001 s does not increase \(previous 0\.002 s\)"),
    (["--forces", "{nan}"], r"line 2: column 'tau_motor_1' is nan \(must be finite\)"),
    (["--forces", "{forces}", "--step", "0"], r"--step must be 1e-07\.\.1 s"),
    (["--forces", "{forces}", "--step", "2"], r"--step must be"),
    (["--forces", "{forces}", "--duration", "1"], r"--duration 1 s is longer than"),
    (["--forces", "{forces}", "--duration", "-1"], r"--duration must be a positive"),
    ([], r"give --forces FORCES\.csv, or --duration"),
    (["--duration", "100", "--step", "1e-4", "--model", "mujoco"], r"more than 2e\+05 steps"),
    (["--forces", "{forces}", "--start", "{two_rows}"], r"must hold one row"),
    (["--forces", "{forces}", "--model", "bullet"], r"invalid choice: 'bullet'"),
])
def test_bad_input_is_one_line_and_writes_nothing(capfd, files, case, expected):
    tmp_path, forces = files
    text = forces.read_text().splitlines()
    paths = {
        "forces": forces,
        "nocol": _write(tmp_path / "nocol.csv", ["t", "tau_motor_1"], [[0.0, 0.0], [1.0, 0.0]]),
        "back": tmp_path / "back.csv",
        "nan": tmp_path / "nan.csv",
        "two_rows": _write(tmp_path / "two.csv", ["q_motor_1", "q_motor_2", "dq_motor_1", "dq_motor_2"],
                           [[0.0] * 4, [0.0] * 4]),
    }
    paths["back"].write_text("\n".join([text[0], "0.0,0,0", "0.002,0,0", "0.001,0,0"]) + "\n")
    paths["nan"].write_text("\n".join([text[0], "0.0,nan,0", "0.002,0,0"]) + "\n")
    out_path = tmp_path / "states.csv"
    argv = [a.format(**paths) for a in case]
    code, out, err = run(capfd, "simulate", FIXTURES / "fivebar.urdf", *argv, "-o", out_path)
    assert re.search(expected, one_line_error(code, err)), err
    assert not out_path.exists()


def test_an_existing_output_is_kept_without_force(capfd, files):
    tmp_path, forces = files
    out_path = tmp_path / "states.csv"
    out_path.write_text("precious\n")
    code, out, err = run(capfd, "simulate", FIXTURES / "fivebar.urdf", "--forces", forces, "-o", out_path)
    assert "exists; pass --force" in one_line_error(code, err)
    assert out_path.read_text() == "precious\n"
    code, out, err = run(capfd, "simulate", FIXTURES / "fivebar.urdf", "--forces", forces, "-o", out_path, "--force")
    assert code == 0 and _read(out_path)[1].shape == (11, 7)


def test_a_start_out_of_reach_is_refused(capfd, tmp_path):
    mech = cl.load_path(FIXTURES / "delta.urdf")
    qi = mech.independent_positions(mech.q_reference)
    qi[mech.independent_q_names.index("shoulder_0")] = 3.0  # rad: the rods cannot reach the platform
    start = _start(tmp_path, mech, qi, np.zeros(mech.split.ni))
    code, out, err = run(capfd, "simulate", FIXTURES / "delta.urdf", "--duration", 0.01, "--start", start,
                         "-o", tmp_path / "states.csv")
    assert "out of reach at independent coordinates [3, " in one_line_error(code, err)
    assert not (tmp_path / "states.csv").exists()


def _undamped_fivebar(tmp_path: Path) -> Path:
    urdf = tmp_path / "fivebar.urdf"
    urdf.write_text((FIXTURES / "fivebar.urdf").read_text())
    sidecar = (FIXTURES / "fivebar.loops.toml").read_text()
    (tmp_path / "fivebar.loops.toml").write_text(sidecar[: sidecar.index("[[dampers]]")])  # no damper
    return urdf


def test_a_growing_energy_error_is_warned_once_where_it_passes_the_fraction(capfd, tmp_path):
    from closed_loop.cli.simulate import ENERGY_WARNING_FRACTION

    urdf = _undamped_fivebar(tmp_path)
    mech = cl.load_path(urdf)
    start = _start(tmp_path, mech, mech.independent_positions(mech.q_reference), [1.0, 1.0])
    code, out, err = run(capfd, "simulate", urdf, "--duration", 0.6, "--start", start, "-o", "-", "--step", 0.05)
    assert code == 0 and ENERGY_WARNING_FRACTION == 1e-3
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1, err  # once, though the error stays above the fraction
    t_warn = float(re.search(r"at t = (\S+) s: \|E - E\(0\)\| = ", warnings[0]).group(1))
    rows = np.loadtxt(out.splitlines()[1:], delimiter=",")
    t, energy = rows[:, 0], rows[:, -1]
    kinetic = np.array([sim.kinetic_energy(mech, *_state(mech, r)) for r in rows])
    over = np.abs(energy - energy[0]) > ENERGY_WARNING_FRACTION * np.maximum.accumulate(kinetic)
    assert over.any() and t_warn == pytest.approx(t[np.argmax(over)], abs=1e-9)  # the first row over the fraction
    assert err.splitlines()[-1].startswith("closed-loop simulate: energy drift")


def test_a_conserving_run_does_not_warn(capfd, tmp_path):
    urdf = _undamped_fivebar(tmp_path)
    mech = cl.load_path(urdf)
    start = _start(tmp_path, mech, mech.independent_positions(mech.q_reference), [1.0, 1.0])
    code, _, err = run(capfd, "simulate", urdf, "--duration", 0.1, "--start", start, "-o", "-", "--step", 1e-3)
    assert code == 0 and "warning" not in err and "energy drift" in err


def _state(mech, row):
    """(q, v) of the full tree from an output row t, q_i, dq_i, ..."""
    ni_q = mech.split.ind_q.size
    qi, dqi = row[1: 1 + ni_q], row[1 + ni_q: 1 + ni_q + mech.split.ni]
    q, v, _ = mech.complete_independent(qi, dqi, np.zeros_like(dqi))
    return q, v
