r"""``closed-loop simulate``: forward simulation of any mechanism under tabulated actuator forces.

``--model NAME`` is an engine of the registry (:data:`closed_loop.engines.registry.ENGINES`, the table of
``closed-loop compare``; the choices and the help text are read from it), simulated by one rule
(:mod:`closed_loop.engines.simulation`): by its own integrator where its capabilities declare one
(``native_pieces``: in pieces, memory bounded; ``native_simulation``: the whole run at once, at most
:data:`NATIVE_MAX_STEPS` steps), else by the generic RK4 of :class:`closed_loop.simulate.Simulation` on its
``forward_dynamics`` (in the independent coordinates, the loops assembled at every stage by the mechanism);
an engine with neither cannot simulate (one line, exit 2, naming those that can). ``pinocchio`` (default):
RK4 with the loops assembled at every stage and the forward dynamics of the assembled tree
(:mod:`closed_loop.simulate`); ``mujoco``: MuJoCo's own soft-constraint integration of the same mechanism at
the hardened settings (:data:`closed_loop.mujoco.HARDENED`, :mod:`closed_loop.mujoco.simulate`); ``lagrange``,
``mujoco-file`` (MJCF models), ``pinocchio-constraint``: the generic RK4 on their forward dynamics.
The forces are ``t, tau_J`` (s; N or N m) read as piecewise linear in t; the grid has a point at every
time of the table, and one every ``--step`` s between. Output rows ``t, q_J, dq_J, closure_residual``
(largest residual of every closure row, m or rad) and ``energy`` (kinetic + gravity + springs, J, of the
mechanism at the state), streamed in chunks where the engine's integrator streams. With no actuator force and
no damping the energy is conserved, and its drift is reported on stderr, also when the run ends on an error; a
warning is printed once, as the run goes, when the energy error :math:`\max |E - E(0)|` passes
:data:`ENERGY_WARNING_FRACTION` of the largest kinetic energy so far (the step is too large for the motion, or it
nears a singular configuration). A motion that leaves the reachable set (or crosses a singular configuration)
ends the run: the rows up to the last valid step are kept and the one-line error says so.

The forces table is read whole (:func:`closed_loop.io.csvstream.read_all`): its rows are checked (finite,
increasing times) before the run starts, and the grid needs every time of the table (a knot at each).
"""

from __future__ import annotations

import math

import numpy as np

from closed_loop.engines.registry import ENGINES

NAME = "simulate"
HELP = ("forward simulation (RK4) under actuator forces t, tau_J (s, N or N m) read as piecewise linear in t, "
        "from a start state; writes t, q_J, dq_J, closure_residual (m or rad) and energy (J) at every step")
STEP_RANGE_S = (1e-7, 1.0)
MAX_STEPS = 10_000_000
#: the longest run of an engine's own integrator that holds the whole run in memory (``native_simulation``
#: without ``native_pieces``: MuJoCo's replay)
NATIVE_MAX_STEPS = 200_000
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
                        f"{MAX_STEPS:.0e} steps ({NATIVE_MAX_STEPS:.0e} with an engine whose own integrator holds "
                        "the whole run in memory)")
    p.add_argument("--duration", type=float, metavar="SECONDS",
                   help="simulated time, s: the first SECONDS of the forces table, or the whole run without --forces")
    p.add_argument("--model", dest="engine", choices=ENGINES.names(), default="pinocchio",
                   help=model_help())


def model_help() -> str:
    """The help of ``--model``, read from the registry: each engine and how it is simulated."""
    own = [f"{name}: {entry.simulation}" for name, entry in ENGINES.items() if entry.simulation]
    generic = [name for name, entry in ENGINES.items() if not entry.simulation]
    return ("the engine that simulates, one of 'closed-loop compare' (its own integrator where it has one, else RK4 "
            f"on its forward dynamics): {'; '.join(own)}"
            + (f"; {', '.join(generic)}: RK4 on their forward dynamics, the loops assembled at every stage"
               if generic else "") + " (default: pinocchio)")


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


def _engine(args, mech):
    """The engine ``--model`` names, built for ``mech`` (:func:`closed_loop.compare.setup.build_engine`); one line
    when it does not apply to the model or cannot simulate."""
    from closed_loop import ClosedLoopError
    from closed_loop.compare.setup import build_engine
    from closed_loop.engines.simulation import can_simulate

    name = args.engine
    why = ENGINES.reason(name, mech, args.model)
    if why is not None:
        raise ClosedLoopError(f"--model {name} does not apply to this model: {why}")
    engine = build_engine(name, mech, args.model)
    if not can_simulate(engine.capabilities):
        able = [n for n in ENGINES if can_simulate(ENGINES.factory(n).capabilities)]
        raise ClosedLoopError(f"--model {name} cannot simulate (it declares neither native_simulation nor "
                              f"forward_dynamics); the engines that can: {', '.join(able)}")
    return engine


def run(args) -> int:
    from closed_loop import ClosedLoopError
    from closed_loop import simulate as sim
    from closed_loop.cli.commands import load, stage
    from closed_loop.engines.simulation import holds_whole_run, runs
    from closed_loop.io.atomic import check_output, open_output
    from closed_loop.io.cli import Fraction
    from closed_loop.io.csvstream import CsvWriter

    if not (math.isfinite(args.step) and STEP_RANGE_S[0] <= args.step <= STEP_RANGE_S[1]):
        raise ClosedLoopError(f"--step must be {STEP_RANGE_S[0]:g}..{STEP_RANGE_S[1]:g} s, got {args.step!r}")
    check_output(args.output, args.force)
    mech = load(args)
    t, tau = _forces(args, mech)
    engine = _engine(args, mech)
    limit = NATIVE_MAX_STEPS if holds_whole_run(engine.capabilities) else MAX_STEPS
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
    states = runs(engine, mech, t, tau, grid, qi0, dqi0, CHUNK_ROWS)
    stage(args, f"simulate, {args.engine} model: {grid.size - 1} steps")
    with open_output(args.output, args.force) as fh:
        writer = CsvWriter(fh, header)
        try:
            for block, T in _rows(mech, states):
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


def _rows(mech, states):
    """Blocks of output rows (k, columns) and their kinetic energies (k,) (J) of the blocks of
    :class:`closed_loop.simulate.States` ``states``, as the run goes: t, q_J, dq_J, closure_residual, and the
    energy of the mechanism at each state."""
    from closed_loop import simulate as sim

    for x in states:
        T = np.array([sim.kinetic_energy(mech, q, v) for q, v in zip(x.q, x.v)])
        E = np.array([sim.energy(mech, q, v) for q, v in zip(x.q, x.v)])
        yield np.column_stack([x.t, x.qi, x.dqi, x.closure_residual, E]), T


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
