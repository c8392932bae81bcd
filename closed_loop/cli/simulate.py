r"""``closed-loop simulate``: forward simulation of any mechanism under tabulated actuator forces.

Pinocchio (default): RK4 in the independent coordinates with the loops re-assembled at every stage
(:mod:`closed_loop.simulate`); ``--model mujoco``: MuJoCo's own soft-constraint integration of the same
mechanism at the hardened settings (:data:`closed_loop.mujoco.HARDENED`, :mod:`closed_loop.mujoco.simulate`).
The forces are ``t, tau_J`` (s; N or N m) read as piecewise linear in t; the grid has a point at every
time of the table, and one every ``--step`` s between. Output rows ``t, q_J, dq_J, closure_residual``
(largest residual of every closure row, m or rad) and ``energy`` (kinetic + gravity + springs, J), streamed
in chunks (Pinocchio). With no actuator force and no damping the energy is conserved, and its drift is
reported on stderr, also when the run ends on an error; a warning is printed once, as the run goes, when
the energy error :math:`\max |E - E(0)|` passes :data:`ENERGY_WARNING_FRACTION` of the largest kinetic
energy so far (the step is too large for the motion, or it nears a singular configuration).
A motion that leaves the reachable set (or crosses a singular configuration) ends the run: the rows
up to the last valid step are kept and the one-line error says so.
"""

from __future__ import annotations

import math

import numpy as np

NAME = "simulate"
HELP = ("forward simulation (RK4) under actuator forces t, tau_J (s, N or N m) read as piecewise linear in t, "
        "from a start state; writes t, q_J, dq_J, closure_residual (m or rad) and energy (J) at every step")
STEP_RANGE_S = (1e-7, 1.0)
MAX_STEPS = 10_000_000
#: MuJoCo's replay holds the whole run in memory
MUJOCO_MAX_STEPS = 200_000
CHUNK_ROWS = 500
#: an unforced, undamped run warns once when its energy error passes this fraction of the largest kinetic energy
ENERGY_WARNING_FRACTION = 1e-3


def add_arguments(p) -> None:
    from closed_loop.io.roles import input_argument, output_argument

    input_argument(p, "--forces", metavar="FORCES.csv",
                   help="actuator forces: columns t (s) and tau_J (N or N m) of every actuated joint J, read as "
                        "piecewise linear in t; the run covers the table's times. '-' reads standard input. "
                        "Without it: no actuator force, for --duration s from t = 0")
    input_argument(p, "--start", metavar="START.csv",
                   help="one row with the q_J and dq_J columns of every independent coordinate (m or rad, m/s or "
                        "rad/s); default: the reference configuration at rest")
    output_argument(p, "-o", "--output", "--out", dest="output", required=True, metavar="STATES.csv",
                   help="output CSV, one row per step: t, q_J, dq_J, closure_residual (m or rad), energy (J); "
                        "'-' writes to standard output")
    p.add_argument("--step", type=float, default=1e-3, metavar="SECONDS",
                   help=f"RK4 step, s, {STEP_RANGE_S[0]:g}..{STEP_RANGE_S[1]:g} (default 0.001); at most "
                        f"{MAX_STEPS:.0e} steps ({MUJOCO_MAX_STEPS:.0e} with --model mujoco)")
    p.add_argument("--duration", type=float, metavar="SECONDS",
                   help="simulated time, s: the first SECONDS of the forces table, or the whole run without --forces")
    p.add_argument("--model", dest="engine", choices=("pinocchio", "mujoco"), default="pinocchio",
                   help="pinocchio: RK4 with the loops assembled at every stage (default); mujoco: MuJoCo's "
                        "soft-constraint RK4 at hardened settings (solref 2e-4 s, 1; solimp 0.9999, 0.9999)")


def _columns(prefix: str, names) -> list[str]:
    return [f"{prefix}_{n}" for n in names]


def _forces(args, mech):
    """(times (n,) s, forces (n, na)) of the run."""
    from closed_loop import ClosedLoopError
    from closed_loop.io.csvstream import read_all

    names = _columns("tau", mech.independent_coordinates[: mech.split.na])
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0.0):
        raise ClosedLoopError(f"--duration must be a positive number of seconds, got {args.duration!r}")
    if args.forces is None:
        if args.duration is None:
            raise ClosedLoopError("give --forces FORCES.csv, or --duration SECONDS for a run with no actuator force")
        return np.array([0.0, args.duration]), np.zeros((2, mech.split.na))
    cols, lines = read_all(args.forces, ["t", *names])
    t = cols["t"]
    shown = "standard input" if args.forces == "-" else f"'{args.forces}'"
    tau = np.stack([cols[n] for n in names], axis=-1) if names else np.zeros((t.size, 0))
    bad = ~np.isfinite(np.column_stack([t, tau])).all(axis=1)
    if bad.any():
        raise ClosedLoopError(f"{shown} line {lines[int(np.argmax(bad))]}: a value is not a finite number")
    if t.size < 2:
        raise ClosedLoopError(f"{shown} needs at least 2 rows (a start and an end time), got {t.size}")
    back = np.flatnonzero(~(np.diff(t) > 0.0))
    if back.size:
        i = int(back[0]) + 1
        raise ClosedLoopError(f"{shown} line {lines[i]}: t = {float(t[i])!r} s does not increase "
                              f"(previous {float(t[i - 1])!r} s)")
    if args.duration is not None:
        if args.duration > t[-1] - t[0] * (1 + 1e-12) + 1e-12 * abs(t[-1]):
            raise ClosedLoopError(f"--duration {args.duration:g} s is longer than {shown}'s span of "
                                  f"{t[-1] - t[0]:.6g} s")
        end = t[0] + args.duration
        keep = t < end
        tau_end = np.array([np.interp(end, t, tau[:, i]) for i in range(tau.shape[1])])
        t, tau = np.append(t[keep], end), np.vstack([tau[keep], tau_end[None]])
    return t, tau


def _start(args, mech) -> tuple[np.ndarray, np.ndarray]:
    """(independent positions (ni_q,), velocities (ni,)) of the start."""
    from closed_loop import ClosedLoopError
    from closed_loop.io.csvstream import read_all

    if args.start is None:
        return mech.independent_positions(mech.q_reference), np.zeros(mech.split.ni)
    qn, vn = _columns("q", mech.independent_q_names), _columns("dq", mech.independent_coordinates)
    cols, lines = read_all(args.start, qn + vn)
    shown = "standard input" if args.start == "-" else f"'{args.start}'"
    if lines.size != 1:
        raise ClosedLoopError(f"{shown} must hold one row (the start state), got {lines.size}")
    x = np.array([cols[n][0] for n in qn + vn])
    if not np.isfinite(x).all():
        raise ClosedLoopError(f"{shown} line {lines[0]}: a value is not a finite number")
    return x[: len(qn)], x[len(qn) :]


def run(args) -> int:
    from closed_loop import ClosedLoopError
    from closed_loop import simulate as sim
    from closed_loop.cli.commands import load, stage
    from closed_loop.io.atomic import check_output, open_output
    from closed_loop.io.cli import Fraction
    from closed_loop.io.csvstream import CsvWriter

    if not (math.isfinite(args.step) and STEP_RANGE_S[0] <= args.step <= STEP_RANGE_S[1]):
        raise ClosedLoopError(f"--step must be {STEP_RANGE_S[0]:g}..{STEP_RANGE_S[1]:g} s, got {args.step!r}")
    check_output(args.output, args.force)
    mech = load(args)
    t, tau = _forces(args, mech)
    limit = MUJOCO_MAX_STEPS if args.engine == "mujoco" else MAX_STEPS
    if (t[-1] - t[0]) / args.step > limit:
        raise ClosedLoopError(f"{t[-1] - t[0]:.6g} s at --step {args.step:g} s is more than {limit:.0e} steps "
                              f"(--model {args.engine}); use a larger step")
    qi0, dqi0 = _start(args, mech)
    grid = sim.time_grid(float(t[0]), float(t[-1]), args.step, knots=t)
    header = ["t", *_columns("q", mech.independent_q_names), *_columns("dq", mech.independent_coordinates),
              "closure_residual", "energy"]
    unforced = not tau.any() and not mech.physics.damped
    tell = getattr(args, "tell", lambda text: None)
    bar = Fraction(tell, f"simulate, {args.engine} model", grid.size - 1)
    failure, drift = None, EnergyDrift(tell) if unforced else None
    rows = (_mujoco_rows if args.engine == "mujoco" else _pinocchio_rows)(mech, t, tau, grid, qi0, dqi0)
    stage(args, f"simulate, {args.engine} model: {grid.size - 1} steps")
    with open_output(args.output, args.force) as fh:
        writer = CsvWriter(fh, header)
        try:
            for block, T in rows:
                writer.write(block)
                if drift is not None:
                    drift.add(block[:, 0], block[:, -1], T)
                bar.update(block.shape[0])
        except sim.SimulationError as exc:
            failure = exc
        written = writer.rows
    if drift is not None:
        drift.report(None if failure is None else "up to the error")
    if failure is not None:  # one line: the error (the rows before it are in the file)
        raise ClosedLoopError(f"{failure}; '{args.output}' holds the {written} rows up to the last valid step")
    return 0


class EnergyDrift:
    """The energy error of a conservative run (no actuator force, no damping), fed block by block: one warning
    when it first passes :data:`ENERGY_WARNING_FRACTION` of the largest kinetic energy so far, and the drift line
    at the end."""

    def __init__(self, tell):
        self.tell, self.e0, self.drift, self.kinetic, self.rows, self.warned = tell, None, 0.0, 0.0, 0, False

    def add(self, t: np.ndarray, energy: np.ndarray, kinetic: np.ndarray) -> None:
        """Rows at times ``t`` (s) with ``energy`` (J) and ``kinetic`` energy (J), in time order."""
        if energy.size == 0:
            return
        if self.e0 is None:
            self.e0 = float(energy[0])
        error = np.abs(energy - self.e0)
        largest = np.maximum.accumulate(np.maximum(kinetic, self.kinetic))  # the largest kinetic energy so far
        self.drift, self.kinetic, self.rows = max(self.drift, float(error.max())), float(largest[-1]), \
            self.rows + energy.size
        over = np.flatnonzero(error > ENERGY_WARNING_FRACTION * largest)
        if over.size and not self.warned:
            self.warned = True
            k = int(over[0])
            self.tell(f"warning: the energy error passed {ENERGY_WARNING_FRACTION:g} of the largest kinetic energy "
                      f"at t = {float(t[k]):.6g} s: |E - E(0)| = {float(error[k]):.3g} J, largest kinetic energy so "
                      f"far {float(largest[k]):.3g} J (no actuator force, no damping: the energy should be conserved; "
                      "take a smaller --step, or the motion nears a singular configuration)")

    def report(self, until: str | None = None) -> None:
        """The drift line (``until``: why the rows end early, e.g. "up to the error")."""
        if not self.rows:
            return
        relative = f", {self.drift / self.kinetic:.3g} of the largest kinetic energy" if self.kinetic > 0.0 else ""
        self.tell(f"energy drift (no actuator force, no damping): max |E - E(0)| = {self.drift:.3g} J over "
                  f"{self.rows} rows{' ' + until if until else ''}{relative}")


def _pinocchio_rows(mech, t, tau, grid, qi0, dqi0):
    """Blocks of output rows (k, columns) and their kinetic energies (k,) (J), as the run goes."""
    from closed_loop import simulate as sim

    run = sim.Simulation(mech, sim.PiecewiseLinear(t, tau))
    x0 = run.start(float(grid[0]), qi0, dqi0)
    block, T = [], []
    try:
        for x in run.run(x0, grid):
            e = mech.closure_residual(x.q)[0]
            T.append(sim.kinetic_energy(mech, x.q, x.v))
            block.append([x.t, *x.qi, *x.dqi, float(np.abs(e).max()) if e.size else 0.0, sim.energy(mech, x.q, x.v)])
            if len(block) == CHUNK_ROWS:
                yield np.array(block), np.array(T)
                block, T = [], []
    except sim.SimulationError:
        if block:  # the rows before the failure, then the failure
            yield np.array(block), np.array(T)
        raise
    if block:
        yield np.array(block), np.array(T)


def _mujoco_rows(mech, t, tau, grid, qi0, dqi0):
    """The rows of MuJoCo's soft-constraint replay at the hardened settings, as one block."""
    from closed_loop import mujoco as clm
    from closed_loop import simulate as sim
    from closed_loop.mujoco import kinematics
    from closed_loop.mujoco import simulate as mjsim

    mm = clm.build(mech, clm.HARDENED)
    qpos0, qvel0, _ = kinematics.complete(mm, qi0, dqi0)  # MuJoCo's coordinates
    rep = mjsim.replay(mm, t, tau, qpos0, qvel0, float(np.diff(grid).max()), grid=grid)
    out, T = np.empty((rep.t.size, 1 + mech.split.ind_q.size + mech.split.ni + 2)), np.empty(rep.t.size)
    for k, (qpos, qvel) in enumerate(zip(rep.qpos, rep.qvel)):
        q = mm.compiled.map.q_from_mujoco(qpos)
        v = mm.compiled.map.v_from_mujoco(q, qvel)
        T[k] = sim.kinetic_energy(mech, q, v)
        out[k] = [rep.t[k], *mech.independent_positions(q), *v[mech.split.ind_v], rep.closure_residual[k],
                  sim.energy(mech, q, v)]
    yield out, T
