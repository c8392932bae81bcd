"""Forward simulation (RK4) with both models, energy, and ``pps3 simulate``."""

from conftest import run
import math

import numpy as np
import pytest

from closed_loop import Capabilities
from comparisons.cli.csvio import write_columns
from pps3_pin.closed_form import dynamics as D
from pps3_pin.mechanism import kinematics as K
from pps3_pin.errors import InputError, WorkspaceError
from pps3_pin.closed_form.energy import closed_form_energy
from pps3_pin.engines.registry import get_model
from pps3_pin.engines.simulation import PiecewiseLinear, Simulator, rk4_step, simulate, time_grid
from pps3_pin.mechanism.trajectory import paper_trajectory

ZERO = lambda t: np.zeros(3)  # noqa: E731


@pytest.fixture(scope="module")
def pin_sim(params):
    return Simulator(get_model("pinocchio", params))


def replay(sim, params, duration, step, table_step):
    """Open-loop replay of the paper trajectory: error (m) vs the trajectory sampled at ``step``."""
    tab = paper_trajectory(params, duration=duration, step=table_step)
    forces = PiecewiseLinear(tab.t, D.inverse_dynamics(tab.qa, tab.dqa, tab.ddqa, params))
    r = simulate(sim, tab.qa[0], tab.dqa[0], forces, 0.0, duration, step)
    ref = paper_trajectory(params, duration=duration, step=step)
    np.testing.assert_allclose(r.t, ref.t, rtol=0, atol=1e-15)
    return r, float(np.abs(r.qa - ref.qa).max())


# ------------------------------------------------------------------ generic parts
def test_piecewise_linear_interpolates_and_clamps():
    f = PiecewiseLinear(np.array([0.0, 1.0, 3.0]), np.array([[0.0, 1.0], [2.0, 1.0], [0.0, 5.0]]))
    np.testing.assert_allclose(f(0.5), [1.0, 1.0])
    np.testing.assert_allclose(f(2.0), [1.0, 3.0])
    np.testing.assert_allclose(f(3.0), [0.0, 5.0])
    np.testing.assert_allclose(f(-1.0), [-2.0, 1.0])  # the first segment continued (only reached by rounding)
    with pytest.raises(InputError, match="increase"):
        PiecewiseLinear(np.array([0.0, 1.0, 1.0]), np.zeros((3, 2)))


def test_time_grid_ends_exactly_at_the_end():
    g = time_grid(0.0, 1.0, 0.3)
    np.testing.assert_allclose(g, [0.0, 0.3, 0.6, 0.9, 1.0])
    assert time_grid(0.0, 4.0, 1e-3).size == 4001
    with pytest.raises(InputError):
        time_grid(0.0, 1.0, 0.0)


def test_rk4_is_fourth_order_on_a_harmonic_oscillator():
    f = lambda t, x: np.array([x[1], -x[0]])  # noqa: E731
    errors = []
    for n in (20, 40):
        x, h = np.array([1.0, 0.0]), 2.0 / n
        for k in range(n):
            x = rk4_step(f, k * h, x, h)
        errors.append(abs(x[0] - math.cos(2.0)))
    assert 3.8 < math.log2(errors[0] / errors[1]) < 4.2


# ------------------------------------------------------------------ feed-forward replay
def test_closed_form_replay_error_shrinks_like_h4(params):
    """Forces sampled at every RK4 stage time (table step h/2): only the integrator's error remains."""
    sim = Simulator(get_model("closed-form", params))
    r1, e1 = replay(sim, params, 0.5, 4e-3, 2e-3)
    r2, e2 = replay(sim, params, 0.5, 2e-3, 1e-3)
    assert 3.5 < math.log2(e1 / e2) < 4.5
    # Richardson: the error of the coarse run is (16/15) |x_h - x_h/2| to leading order
    estimate = 16.0 / 15.0 * np.abs(r1.qa - r2.qa[::2]).max()
    assert 0.8 * estimate < e1 < 1.25 * estimate
    assert e1 < 1e-9  # the paper's trajectory is reproduced to below a nanometre at h = 4 ms


def test_replay_of_a_1ms_force_table_hits_the_interpolation_floor(params):
    """Steps that evaluate the table between samples converge to the piecewise-linear forces' motion:
    the error stops shrinking with the step (O(table step^2)); h = 2 ms only evaluates at samples."""
    sim = Simulator(get_model("closed-form", params))
    e_2ms = replay(sim, params, 0.5, 2e-3, 1e-3)[1]
    e_1ms = replay(sim, params, 0.5, 1e-3, 1e-3)[1]
    e_05ms = replay(sim, params, 0.5, 5e-4, 1e-3)[1]
    assert abs(e_1ms - e_05ms) < 0.02 * e_05ms
    assert e_2ms < 1e-3 * e_1ms
    # linear interpolation of 1 ms samples: force error <= (1 ms)^2/8 max|tau''|; its motion stays far below 1 um
    assert e_1ms < 1e-7


def test_pinocchio_replay_agrees_with_closed_form_and_keeps_the_loops_closed(params, pin_sim):
    cf, e_cf = replay(Simulator(get_model("closed-form", params)), params, 0.5, 2e-3, 1e-3)
    pn, e_pn = replay(pin_sim, params, 0.5, 2e-3, 1e-3)
    assert e_pn < 1e-10
    np.testing.assert_allclose(pn.qa, cf.qa, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pn.dqa, cf.dqa, rtol=0, atol=1e-10)
    np.testing.assert_allclose(pn.qp, cf.qp, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pn.R, cf.R, rtol=0, atol=1e-11)
    np.testing.assert_allclose(pn.P, cf.P, rtol=0, atol=1e-12)
    assert pn.closure_position.max() < 1e-12 and pn.closure_velocity.max() < 1e-12
    assert cf.closure_position is None


# ------------------------------------------------------------------ free motion and energy
def test_free_motion_conserves_energy_and_both_simulators_agree(params):
    """tau = 0, gravity off (else the platform leaves the stroke in ~0.05 s), springs on, tilted start."""
    from pps3_pin.engines.pinocchio import PinocchioModel

    p = params.replace(gravity=np.zeros(3))
    qa0 = K.inverse(np.array([math.sin(math.radians(6.0)), 0.0, p.H + 0.0125]), p)
    cf = Simulator(get_model("closed-form", p))
    runs = {h: simulate(cf, qa0, np.zeros(3), ZERO, 0.0, 0.5, h) for h in (4e-3, 2e-3)}
    drift = {}
    for h, r in runs.items():
        E = closed_form_energy(r.qa, r.dqa, p)
        assert E.kinetic.max() > 0.9 * E.total[0]  # the springs swing the platform through zero tilt
        drift[h] = np.abs(E.total - E.total[0]).max()
    assert drift[2e-3] < 1e-9 * E.total[0]
    assert drift[4e-3] > 8.0 * drift[2e-3]  # the drift is the integrator's (RK4), not a modelling error
    pm = PinocchioModel(p)
    pn = simulate(Simulator(pm), qa0, np.zeros(3), ZERO, 0.0, 0.5, 2e-3)
    np.testing.assert_allclose(pn.qa, runs[2e-3].qa, rtol=0, atol=1e-11)
    Ep = pm.energies(pn.qa[::25], pn.dqa[::25])
    Ec = closed_form_energy(pn.qa[::25], pn.dqa[::25], p)
    np.testing.assert_allclose(Ep.kinetic, Ec.kinetic, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(Ep.spring, Ec.spring, rtol=1e-9, atol=1e-15)
    assert np.abs(Ep.total - Ep.total[0]).max() < 1e-8 * Ep.total[0]


def test_unactuated_fall_under_gravity_is_free_fall_and_conserves_energy(params, pin_sim):
    """From rest at zero tilt with tau = 0, every body falls along +z (gravity (0,0,+g)): qa = qa0 + g t^2/2."""
    qa0, g = np.full(3, 0.004), params.gravity[2]
    for sim in (Simulator(get_model("closed-form", params)), pin_sim):
        r = simulate(sim, qa0, np.zeros(3), ZERO, 0.0, 0.05, 2e-3)
        np.testing.assert_allclose(r.qa, qa0 + 0.5 * g * r.t[:, None] ** 2 * np.ones(3), rtol=0, atol=1e-13)
        E = closed_form_energy(r.qa, r.dqa, params)
        np.testing.assert_allclose(E.kinetic[-1], params.total_mass * g * (r.qa[-1, 0] - qa0[0]), rtol=1e-12)
        assert np.abs(E.total - E.total[0]).max() < 1e-13
    # Pinocchio's own energies (potential relative to home) are the same numbers
    Ep = pin_sim.model.energies(r.qa[::5], r.dqa[::5])
    np.testing.assert_allclose(Ep.gravity, E.gravity[::5], rtol=0, atol=1e-13)
    np.testing.assert_allclose(Ep.kinetic, E.kinetic[::5], rtol=1e-12, atol=1e-15)


def test_leaving_the_stroke_stops_with_the_time_and_the_limit(params):
    qa0 = np.full(3, 0.02)  # falls 5 mm to the top of the stroke in sqrt(2 * 0.005 / g) = 31.9 ms
    with pytest.raises(WorkspaceError, match=r"at t = 0\.03[12] s \(active stroke\)") as info:
        simulate(Simulator(get_model("closed-form", params)), qa0, np.zeros(3), ZERO, 0.0, 0.1, 1e-3)
    assert info.value.limit == "active stroke"
    t_exit = math.sqrt(2.0 * 0.005 / params.gravity[2])
    assert abs(float(str(info.value).split("t = ")[1].split(" s")[0]) - t_exit) <= 1e-3
    with pytest.raises(WorkspaceError, match="start state"):
        simulate(Simulator(get_model("closed-form", params)), np.array([0.03, 0.01, 0.01]), np.zeros(3), ZERO, 0.0, 0.1, 1e-3)


# ------------------------------------------------------------------ pps3 simulate
def write_forces(path, t, tau):
    tau = np.asarray(tau, dtype=float)
    write_columns(path, {"t": np.asarray(t, dtype=float), **{f"tau{i + 1}": tau[:, i] for i in range(3)}})
    return path


@pytest.fixture()
def forces_csv(tmp_path, params):
    tr = paper_trajectory(params, duration=0.2, step=1e-3)
    return write_forces(tmp_path / "F.csv", tr.t, D.inverse_dynamics(tr.qa, tr.dqa, tr.ddqa, params)), tr


@pytest.mark.parametrize("model", ["closed-form", "pinocchio"])
def test_cli_simulate_replays_the_trajectory(tmp_path, capsys, forces_csv, model):
    path, tr = forces_csv
    out = tmp_path / "S.csv"
    start = ",".join(repr(float(v)) for v in np.concatenate([tr.qa[0], tr.dqa[0]]))
    code, _, err = run(capsys, "simulate", "--model", model, "--forces", path, "--start", start, "-o", out,
                       "--step", "0.002")
    assert code == 0, err
    data = np.genfromtxt(out, delimiter=",", names=True)
    names = list(data.dtype.names)
    assert names[:7] == ["t", "qa1", "qa2", "qa3", "dqa1", "dqa2", "dqa3"]
    assert {"qp1", "R11", "R33", "Px", "Pz"} <= set(names)
    assert ("closure_position" in names) == (model == "pinocchio")
    np.testing.assert_allclose(data["t"], tr.t[::2], atol=1e-15)
    np.testing.assert_allclose(data["qa2"], tr.qa[::2, 1], rtol=0, atol=1e-11)
    np.testing.assert_allclose(data["Pz"], K.forward(tr.qa[::2])[:, 2], rtol=0, atol=1e-11)


def test_cli_simulate_bad_inputs_exit_2_with_one_line(tmp_path, capsys, forces_csv, params):
    path, tr = forces_csv
    out = tmp_path / "S.csv"
    good = ",".join(repr(float(v)) for v in np.concatenate([tr.qa[0], tr.dqa[0]]))
    base = ["simulate", "--model", "closed-form", "--forces", path, "-o", out]
    fall = write_forces(tmp_path / "zero.csv", [0.0, 0.1], np.zeros((2, 3)))
    unsorted = write_forces(tmp_path / "unsorted.csv", [0.0, 0.2, 0.1], np.zeros((3, 3)))
    cases = [
        (base + ["--start", "1,2,3"], "--start takes 6"),
        (base + ["--start", good, "--step", "-1"], "--step"),
        (["simulate", "--model", "closed-form", "--forces", tmp_path / "nope.csv", "-o", out, "--start", good],
         "cannot read"),
        (["simulate", "--model", "closed-form", "--forces", unsorted, "-o", out, "--start", good], "line 4"),
        (["simulate", "--model", "closed-form", "--forces", fall, "-o", out, "--start", "0.02,0.02,0.02,0,0,0"],
         "at t = 0.03"),
        (base + ["--start", "0.03,0.01,0.01,0,0,0"], "start state is outside"),
    ]
    for argv, needle in cases:
        code, _, err = run(capsys, *argv)
        assert code == 2, (argv, err)
        assert needle in err and err.count("\n") == 1, err
        if needle == "at t = 0.03":  # leaving the workspace keeps the rows up to the last valid step
            assert "rows up to the last valid step" in err and out.read_text().count("\n") > 1
            out.unlink()
        assert not out.exists()
    out.write_text("keep")
    code, _, err = run(capsys, *base, "--start", good)
    assert code == 2 and "--force" in err and out.read_text() == "keep"


class _NoNative:
    """The closed form without its own integrator: the simulator's generic RK4 loop."""

    def __init__(self, model):
        self._m, self.name, self.params = model, model.name, model.params
        self.capabilities = Capabilities(*(n for n in model.capabilities.names() if not n.startswith("native")))

    def __getattr__(self, attr):
        if attr == "native_simulation":
            raise AttributeError(attr)
        return getattr(self._m, attr)


@pytest.mark.parametrize("name", ["closed-form", "mujoco"])
def test_native_runs_keep_the_steps_before_leaving_the_workspace(params, name):
    from pps3_pin.mechanism.workspace import workspace_mask

    push = PiecewiseLinear(np.array([0.0, 1.0]), np.full((2, 3), 200.0))  # far beyond the weight: leaves the stroke
    model = get_model(name, params)
    with pytest.raises(WorkspaceError, match=r"left the workspace at t = 0\.\d+ s") as info:
        simulate(Simulator(model), np.full(3, 0.012), np.zeros(3), push, 0.0, 1.0, 1e-3)
    part = info.value.partial
    assert part is not None and part.model == name and 10 < part.t.size < 1000
    assert workspace_mask(part.qa, params).all()  # every kept state is inside, the next one is not
    np.testing.assert_allclose(np.diff(part.t), 1e-3, rtol=1e-9)
    if name == "closed-form":  # the compiled loop keeps exactly the rows of the generic loop
        with pytest.raises(WorkspaceError) as generic:
            simulate(Simulator(_NoNative(model)), np.full(3, 0.012), np.zeros(3), push, 0.0, 1.0, 1e-3)
        assert str(generic.value) == str(info.value)
        np.testing.assert_array_equal(generic.value.partial.t, part.t)
        np.testing.assert_allclose(generic.value.partial.qa, part.qa, rtol=0, atol=1e-15)
