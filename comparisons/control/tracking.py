r"""Model-based tracking control: computed torque with the closed-form model, Pinocchio as the plant.

At every control instant :math:`t_k` (period = the simulation step, forces held
constant over the step) the controller measures :math:`(q_a, \dot q_a)` and applies

.. math::
    e = q_d - q_a,\qquad
    \tau_a = \tilde M(q_a)\,(\ddot q_d + K_d\dot e + K_p e) + \tilde C(q_a,\dot q_a)\,\dot q_a + \tilde N(q_a),

with :math:`\tilde M, \tilde C, \tilde N` of the closed-form model (Eqs. 47-51),
evaluated in one call as :func:`pps3_pin.dynamics.inverse_dynamics` with the
commanded acceleration. :math:`K_p=\omega^2`, :math:`K_d=2\zeta\omega`. With an
exact model (and continuous control) the error obeys
:math:`\ddot e + K_d\dot e + K_p e = 0` and decays like :math:`(1+\omega t)e^{-\omega t}`
for :math:`\zeta=1` (the zero-order hold leaves an :math:`O(h)` remainder). With a model
:math:`\hat M, \hat h` instead of the true :math:`M, h` the plant obeys
:math:`M\ddot q_a + h = \hat M(\ddot q_d + K_d\dot e + K_p e) + \hat h`; where the motion
is slow against :math:`\omega` (the trajectory's 0.5-1 Hz) this leaves

.. math::  e \approx -\hat M^{-1}(q_d)\,\Delta\tau/K_p,\qquad
    \Delta\tau = \hat\tau(q_d,\dot q_d,\ddot q_d) - \tau(q_d,\dot q_d,\ddot q_d)

(:meth:`ControlRun.predicted_error`); scaling every mass and stiffness by
:math:`1+\delta` gives :math:`\Delta\tau = \delta\tau` and :math:`\hat M=(1+\delta)M`.

The plant is the Pinocchio model in :class:`pps3_pin.simulation.Simulator` (RK4, constrained
tree) with the true parameters; the controller's model can have its masses,
inertia and flexure stiffness scaled by :math:`1+\delta` (:func:`scaled_params`).

The report entry :func:`report_section` first shows the simulators' own checks
(:mod:`comparisons.report.simulation_checks`: open-loop replay error against the RK4 step,
energy in free motion, agreement of the two simulators), then the control results
(:func:`control_section`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pps3_pin import dynamics, workspace
from pps3_pin.params import Params
from pps3_pin.models import get_model
from pps3_pin.simulation import Simulator
from pps3_pin.trajectory import Trajectory, paper_trajectory

from ..report import figures as F
from ..report.section import Section, fmt, md_table

#: default start offset from the trajectory's first sample, m
OFFSET = (1.0e-3, -0.5e-3, 0.5e-3)
#: (label, model scale factor 1 + delta) of the report's cases
CASES = (("exact model", 1.0), ("model +10 %", 1.1), ("model -10 %", 0.9))


@dataclass(frozen=True)
class Gains:
    """PD gains of the error dynamics, :math:`K_p = \\omega^2` (1/s^2), :math:`K_d = 2\\zeta\\omega` (1/s)."""

    omega: float = 2.0 * math.pi * 10.0  #: natural frequency, rad/s
    zeta: float = 1.0  #: damping ratio

    @property
    def kp(self) -> float:
        return self.omega**2

    @property
    def kd(self) -> float:
        return 2.0 * self.zeta * self.omega


def scaled_params(params: Params, factor: float) -> Params:
    """``params`` with every mass, the platform inertia and the flexure stiffness multiplied by ``factor``."""
    return params.replace(
        m_active=params.m_active * factor,
        m_passive=params.m_passive * factor,
        m_platform=params.m_platform * factor,
        inertia_platform=params.inertia_platform * factor,
        stiffness=params.stiffness * factor,
    )


@dataclass(frozen=True)
class ControlRun:
    """One closed-loop run: desired and actual joint motion (m, m/s) and applied forces (N)."""

    label: str
    t: np.ndarray  #: control instants, s (n,)
    desired: Trajectory
    qa: np.ndarray  #: (n, 3)
    dqa: np.ndarray  #: (n, 3)
    tau: np.ndarray  #: force applied over [t_k, t_k+1), (n, 3); the last row repeats the previous
    tau_ff: np.ndarray  #: inverse dynamics of the desired motion with the true parameters, (n, 3)
    tau_model: np.ndarray  #: the same with the controller's model parameters, (n, 3)
    kp: float  #: position gain, 1/s^2
    model_params: Params  #: the controller's model parameters

    @property
    def error(self) -> np.ndarray:
        """Tracking error :math:`q_d - q_a`, m, (n, 3)."""
        return self.desired.qa - self.qa

    def predicted_error(self) -> np.ndarray:
        r"""Quasi-static error of the module docstring, :math:`-\hat M^{-1}(q_d)\,\Delta\tau/K_p`, m, (n, 3)."""
        M = dynamics.reduced_mass_matrix(self.desired.qa, self.model_params)
        return -np.linalg.solve(M, (self.tau_model - self.tau_ff)[..., None])[..., 0] / self.kp

    def max_error_after(self, t: float) -> float:
        """Largest :math:`|e_i|` (m) at times >= ``t``."""
        return float(np.abs(self.error[self.t >= t]).max())

    def rms_error_after(self, t: float) -> float:
        """RMS of :math:`e` (m) over the times >= ``t`` and the three joints."""
        return float(np.sqrt(np.mean(self.error[self.t >= t] ** 2)))


def track(
    plant: Simulator,
    model_params: Params,
    desired: Trajectory,
    gains: Gains = Gains(),
    offset: np.ndarray = OFFSET,
    label: str = "",
) -> ControlRun:
    """Track ``desired`` (sampled at the control instants) with the plant starting at ``desired.qa[0] + offset``.

    The step of the plant's RK4 integrator is the control period ``desired.t[1] - desired.t[0]``.
    """
    t = desired.t
    n = t.size
    x = np.empty((n, 6))
    x[0, :3] = desired.qa[0] + np.asarray(offset, dtype=float)
    x[0, 3:] = desired.dqa[0]
    workspace.check_workspace(x[0, :3], plant.params, what="start state")
    tau = np.empty((n, 3))
    for k in range(n - 1):
        qa, dqa = x[k, :3], x[k, 3:]
        command = desired.ddqa[k] + gains.kd * (desired.dqa[k] - dqa) + gains.kp * (desired.qa[k] - qa)
        tau[k] = dynamics.inverse_dynamics(qa, dqa, command, model_params)
        x[k + 1] = plant.step(t[k], x[k], t[k + 1] - t[k], lambda s, held=tau[k]: held)  # zero-order hold
    tau[-1] = tau[-2]
    workspace.check_workspace(x[:, :3], plant.params, what="closed-loop state")
    tau_ff = dynamics.inverse_dynamics(desired.qa, desired.dqa, desired.ddqa, plant.params)
    tau_model = dynamics.inverse_dynamics(desired.qa, desired.dqa, desired.ddqa, model_params)
    return ControlRun(label, t, desired, x[:, :3], x[:, 3:], tau, tau_ff, tau_model, gains.kp, model_params)


def control_cases(
    params: Params, duration: float = 4.0, step: float = 1e-3, gains: Gains = Gains(), offset=OFFSET, cases=CASES
) -> list[ControlRun]:
    """The runs of :data:`CASES` on the paper trajectory, plant = Pinocchio with ``params``."""
    desired = paper_trajectory(params, duration=duration, step=step)
    plant = Simulator(get_model("pinocchio", params))
    return [track(plant, scaled_params(params, f), desired, gains, offset, label) for label, f in cases]


# ------------------------------------------------------------------ report section
def _figures(out_dir: Path, runs: list[ControlRun]) -> list[Path]:
    fig, ax = F.new_figure(len(runs), 1, "Computed-torque tracking error (closed-form model, Pinocchio plant)")
    for a, run in zip(ax[:, 0], runs):
        for i in range(3):
            a.semilogy(run.t, np.maximum(np.abs(run.error[:, i]), 1e-12) * 1e6, color=F.LEG_COLOURS[i],
                       label=f"$|e_{i + 1}|$")  # fmt: skip
        a.set_title(run.label, fontsize=9)
        F.label(a, None, "|q_d - q_a| (um)")
    F.label(ax[-1, 0], "t (s)")
    err = F.finish(fig, out_dir / "control_errors.png")
    fig, ax = F.new_figure(len(runs) + 1, 1, "Computed-torque actuator forces and their feedback part")
    for i in range(3):
        ax[0, 0].plot(runs[0].t, runs[0].tau[:, i], color=F.LEG_COLOURS[i], label=f"$\\tau_{i + 1}$")
        ax[0, 0].plot(runs[0].t, runs[0].tau_ff[:, i], color=F.LEG_COLOURS[i], ls=":", lw=1)
    ax[0, 0].set_title(f"{runs[0].label}: applied (solid) and feed-forward of the desired motion (dotted)", fontsize=9)
    F.label(ax[0, 0], None, "force (N)")
    for a, run in zip(ax[1:, 0], runs):
        for i in range(3):
            a.plot(run.t[:-1], (run.tau - run.tau_ff)[:-1, i], color=F.LEG_COLOURS[i], label=f"joint {i + 1}")
        a.set_yscale("symlog", linthresh=1e-2)
        a.set_title(f"{run.label}: applied minus feed-forward", fontsize=9)
        F.label(a, None, "force (N)")
    F.label(ax[-1, 0], "t (s)")
    return [err, F.finish(fig, out_dir / "control_forces.png")]


def control_section(out_dir: Path, params: Params, duration: float = 4.0, step: float = 1e-3) -> Section:
    """Report section: computed-torque tracking of the paper trajectory with and without model mismatch.

    Errors are summarised after ``settle = min(1 s, duration / 2)``, when the start transient has decayed."""
    gains, settle = Gains(), min(1.0, duration / 2.0)
    runs = control_cases(params, duration=duration, step=step, gains=gains)
    files = _figures(Path(out_dir), runs)
    rows, summary = [], {}
    for run in runs:
        late = run.t >= settle
        e0, e_max, e_rms = float(np.abs(run.error[0]).max()), run.max_error_after(settle), run.rms_error_after(settle)
        pred = run.predicted_error()[late]
        pred_max, pred_dev = float(np.abs(pred).max()), float(np.abs(run.error[late] - pred).max())
        dtau = float(np.abs(run.tau[:-1] - run.tau_ff[:-1])[late[:-1]].max())
        rows.append((run.label, fmt(e0 * 1e6), fmt(e_max * 1e6), fmt(e_rms * 1e6), fmt(pred_max * 1e6),
                     fmt(pred_dev * 1e6), fmt(np.abs(run.tau).max()), fmt(dtau)))  # fmt: skip
        summary[run.label] = {
            "initial_max_error_m": e0,
            "max_error_after_settle_m": e_max,
            "rms_error_after_settle_m": e_rms,
            "predicted_max_error_after_settle_m": pred_max,
            "max_error_minus_predicted_after_settle_m": pred_dev,
            "max_abs_force_N": float(np.abs(run.tau).max()),
            "max_force_minus_feedforward_after_settle_N": dtau,
        }
    after = f"t >= {settle:g} s"
    md = [
        "## Model-based tracking control (computed torque)",
        "",
        "The closed-form model (Eq. 47) as the controller's model, "
        "tau = M~(q_a)(q_d'' + K_d e' + K_p e) + C~(q_a, q_a') q_a' + N~(q_a) with e = q_d - q_a, "
        f"K_p = {gains.kp:.4g} 1/s^2 and K_d = {gains.kd:.4g} 1/s (omega = 2 pi {gains.omega / (2 * math.pi):g} "
        f"rad/s, zeta = {gains.zeta:g}), updated every {step * 1e3:g} ms and held over the step. The plant is the "
        "Pinocchio constrained tree (RK4, re-assembled at every stage) with the true parameters, tracking the "
        f"paper trajectory (Eqs. 52-54, {duration:g} s) from a start offset of "
        f"({', '.join(f'{o * 1e3:g}' for o in OFFSET)}) mm. The mismatched cases scale every mass, the platform "
        "inertia and the flexure stiffness of the controller's model by 1.1 or 0.9. 'Predicted' is the "
        "quasi-static error -Mhat^-1 (tauhat - tau) / K_p along the desired motion (hat: the controller's "
        "model; see comparisons/control.py): the mismatch error is mostly the mis-modelled weight. With the "
        "exact model the remaining error is the O(h) effect of holding the force over a control period "
        "(it halves with the period).",
        "",
        md_table(["case", "initial max abs e (um)", f"max abs e, {after} (um)", f"RMS e, {after} (um)",
                  f"predicted max abs e, {after} (um)", f"max abs (e - predicted), {after} (um)",
                  "max abs force (N)", f"max abs (tau - tau_ff), {after} (N)"], rows),
        *(F.markdown_image(p, c) for p, c in zip(files, (
            "Tracking error per joint (log scale, um).",
            "Actuator forces (top) and, per case, the applied force minus the inverse dynamics of the desired "
            "motion with the true parameters (symmetric log scale, linear below 0.01 N).",
        ))),
    ]  # fmt: skip
    summary = {"gains": {"kp_per_s2": gains.kp, "kd_per_s": gains.kd}, "step_s": step, "duration_s": duration,
               "settle_s": settle, "offset_m": list(OFFSET), "cases": summary}  # fmt: skip
    return Section("\n".join(md), {"control": summary}, tuple(files))


def report_section(out_dir: Path, params: Params) -> Section:
    """The entry of :data:`comparisons.report.reproduce.SECTIONS`: the simulators' checks
    (:func:`comparisons.report.simulation_checks.simulation_section`) then :func:`control_section`
    (the paper's 4 s at 1 ms)."""
    from ..report.simulation_checks import simulation_section

    sim, ctl = simulation_section(out_dir, params), control_section(out_dir, params)
    return Section(sim.markdown + "\n" + ctl.markdown, {**sim.summary, **ctl.summary}, sim.files + ctl.files)
