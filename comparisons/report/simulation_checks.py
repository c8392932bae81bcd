r"""The simulators' own checks for the reproduction report.

- *Feed-forward replay*: the forces of the paper trajectory's inverse dynamics
  (:func:`pps3_pin.closed_form.dynamics.inverse_dynamics`) applied open loop, read as piecewise
  linear in t; the largest :math:`|q_a - q_d|` against the RK4 step h shows the
  integrator's order :math:`\log_2(e(h)/e(h/2))` when every stage time is a force
  sample (table at h/2), and the :math:`O(\Delta^2)` floor of linear interpolation
  when it is not (table every :math:`\Delta` = 1 ms).
- *Free motion*: :math:`\tau_a = 0`, gravity off, springs on; the total energy
  (each model's ``energies``, :data:`pps3_pin.engines.registry.OPERATIONS`)
  is conserved to the integrator's accuracy and both simulators agree.

:func:`simulation_checks` computes a :class:`SimulationChecks`; :func:`simulation_section`
renders its figure and text from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pps3_pin.closed_form import dynamics
from pps3_pin.mechanism import kinematics
from pps3_pin.mechanism.params import Params
from pps3_pin.engines.registry import get_model
from pps3_pin.engines.simulation import PiecewiseLinear, Simulator, simulate
from pps3_pin.mechanism.trajectory import paper_trajectory

from comparisons.report import figures as F
from comparisons.report import progress as P
from comparisons.report.section import Section, fmt, md_table


#: the simulators' names in progress messages
PLANTS = {"closed-form": "closed-form model", "pinocchio": "Pinocchio plant"}


def _replay_error(sim: Simulator, params: Params, duration: float, step: float, table_step: float,
                  progress=None) -> float:
    """Largest |q_a - q_d| (m) replaying the paper trajectory open loop under forces tabulated every
    ``table_step``; ``progress(n)`` is told the steps done (as in :func:`pps3_pin.engines.simulation.simulate`)."""
    tab = paper_trajectory(params, duration=duration, step=table_step)
    forces = PiecewiseLinear(tab.t, dynamics.inverse_dynamics(tab.qa, tab.dqa, tab.ddqa, params))
    run = simulate(sim, tab.qa[0], tab.dqa[0], forces, 0.0, duration, step, progress=progress)
    return float(np.abs(run.qa - paper_trajectory(params, duration=duration, step=step).qa).max())


@dataclass(frozen=True)
class FreeMotion:
    """A free-motion run of one model: its result and energy drift."""

    run: object  #: :class:`pps3_pin.engines.simulation.SimulationResult`
    drift: float  #: largest |E(t) - E(0)|, J
    energy: float  #: E(0), J


@dataclass(frozen=True)
class SimulationChecks:
    """Replay errors against the step and free-motion energy, both simulators."""

    duration: float  #: replay length, s
    steps: tuple[float, ...]  #: RK4 steps h, s
    errors: dict[str, dict[str, list[float]]]  #: model -> force table -> max |q_a - q_d| per step, m
    free: dict[str, FreeMotion]  #: model -> free motion
    pin_states_drift: float  #: closed-form energy drift of the Pinocchio states, J
    agree: float  #: largest |q_a| difference between the two free motions, m
    closure: float  #: largest closure residual of the Pinocchio free motion, m
    tolerance: float  #: Pinocchio's closure tolerance, m


TABLES = {"1 ms table": lambda h: 1e-3, "table at h/2": lambda h: h / 2.0}


def simulation_checks(params: Params, duration: float = 4.0, steps=(2e-3, 1e-3, 5e-4)) -> SimulationChecks:
    """Run the replays (Pinocchio at the two larger steps) and the free motions."""
    errors: dict[str, dict[str, list[float]]] = {}
    for name in ("closed-form", "pinocchio"):
        sim = Simulator(get_model(name, params))
        use = steps if name == "closed-form" else steps[:2]
        advance = P.counter(len(TABLES) * sum(round(duration / h) for h in use),
                            f"open-loop replays, {PLANTS.get(name, name)}")
        errors[name] = {k: [_replay_error(sim, params, duration, h, f(h), advance) for h in use]
                        for k, f in TABLES.items()}
    p0 = params.replace(gravity=np.zeros(3))
    qa0 = kinematics.inverse(np.array([math.sin(math.radians(6.0)), 0.0, p0.H + 0.0125]), p0)
    free = {}
    models = {name: get_model(name, p0) for name in ("closed-form", "pinocchio")}
    for name, model in models.items():
        advance = P.counter(1000, f"free motion, {PLANTS.get(name, name)}")
        run = simulate(Simulator(model), qa0, np.zeros(3), lambda t: np.zeros(3), 0.0, 1.0, 1e-3, progress=advance)
        E = model.energies(run.qa, run.dqa)
        free[name] = FreeMotion(run, float(np.abs(E.total - E.total[0]).max()), float(E.total[0]))
    E = models["closed-form"].energies(free["pinocchio"].run.qa, free["pinocchio"].run.dqa)
    return SimulationChecks(
        duration, tuple(steps), errors, free,
        pin_states_drift=float(np.abs(E.total - E.total[0]).max()),
        agree=float(np.abs(free["closed-form"].run.qa - free["pinocchio"].run.qa).max()),
        closure=float(free["pinocchio"].run.closure_position.max()),
        tolerance=models["pinocchio"].tolerance,
    )


def _figure(out_dir: Path, d: SimulationChecks) -> Path:
    steps = d.steps
    fig, ax = F.new_figure(1, 1, "Open-loop replay of the paper trajectory under its inverse-dynamics forces",
                           size=(7.0, 4.2))
    for (name, per), colour, mk in zip(d.errors.items(), ("tab:blue", "tab:orange"), (("o", 5), ("s", 10))):
        for (table, e), ls in zip(per.items(), ("-", "--")):
            ax[0, 0].loglog(steps[: len(e)], e, ls, marker=mk[0], ms=mk[1], mfc="none", color=colour,
                            label=f"{name}, {table}")
    e_ref = d.errors["closed-form"]["table at h/2"]
    ax[0, 0].loglog(steps, [e_ref[0] * (h / steps[0]) ** 4 for h in steps], ":", color="grey", label="slope 4")
    F.label(ax[0, 0], "RK4 step h (s)", f"max |q_a - q_d| over {d.duration:g} s (m)")
    return F.finish(fig, Path(out_dir) / "simulation_replay.png")


def simulation_section(out_dir: Path, params: Params, duration: float = 4.0, steps=(2e-3, 1e-3, 5e-4)) -> Section:
    """Feed-forward replay error against the step (both simulators) and energy conservation in free motion."""
    d = simulation_checks(params, duration, steps)
    files = [_figure(out_dir, d)]
    rows = []
    for name, per in d.errors.items():
        for table, e in per.items():
            cells = [fmt(x, 3) for x in e] + ["-"] * (len(steps) - len(e))
            orders = ", ".join(f"{math.log2(e[i] / e[i + 1]):.2f}" for i in range(len(e) - 1))
            rows.append((name, table, *cells, orders if table == "table at h/2" else "floor below 2 ms"))
    free = d.free
    md = [
        "## Forward simulation: feed-forward replay and free motion",
        "",
        f"RK4 with a fixed step h, state (q_a, q_a'); the Pinocchio tree is re-assembled at every stage. The "
        f"forces of the paper trajectory's inverse dynamics are applied open loop, read as piecewise linear in t, "
        f"from the trajectory's first state; the table is the largest |q_a - q_d| over {duration:g} s (m) and the "
        "observed order log2(e(h)/e(h/2)). With the forces tabulated at h/2 every RK4 stage time is a sample "
        "and the error is the integrator's (order 4). With the 1 ms table (what `pps3 inverse-dynamics` writes) "
        "steps below 2 ms evaluate the linear interpolation between samples: the error settles on that of the "
        "interpolated forces, O((1 ms)^2), independent of h; h = 2 ms only evaluates at samples.",
        "",
        md_table(["model", "forces", *(f"h = {h * 1e3:g} ms" for h in steps), "observed order"], rows),
        F.markdown_image(files[0], "Replay error against the step; dotted: slope 4."),
        "Free motion: tau = 0, gravity set to 0 (with gravity the unactuated platform leaves the 25 mm stroke "
        "within 0.05 s), springs on, from rest at 6 deg tilt and mid-stroke, 1 s at h = 1 ms. Energy "
        "(kinetic + gravity + springs) drift, largest |E(t) - E(0)|: closed form "
        f"{fmt(free['closed-form'].drift, 3)} J, Pinocchio {fmt(free['pinocchio'].drift, 3)} J, of E(0) = "
        f"{fmt(free['closed-form'].energy, 4)} J. Pinocchio's energy comes from its own kinetic and potential "
        "energy and the spring energy of the re-assembled passive joints (closed to "
        f"{d.tolerance:g} m); the closed-form energy of the Pinocchio states drifts by "
        f"{fmt(d.pin_states_drift, 3)} J. The two simulators agree to {fmt(d.agree, 3)} m in q_a; the largest "
        f"closure residual is {fmt(d.closure, 3)} m.",
        "",
    ]
    summary = {
        "replay_max_error_m": {
            n: {t: dict(zip(map(str, steps), e)) for t, e in per.items()} for n, per in d.errors.items()
        },
        "free_motion": {"energy_drift_J": {n: v.drift for n, v in free.items()}, "energy_J": free["closed-form"].energy,
                        "closed_form_energy_drift_of_pinocchio_states_J": d.pin_states_drift,
                        "max_qa_difference_m": d.agree, "max_closure_residual_m": d.closure},
    }
    return Section("\n".join(md), {"simulation": summary}, tuple(files))
