"""Report section: computed-torque tracking of the paper trajectory (:mod:`comparisons.control.tracking`).

:func:`~comparisons.control.tracking.control_cases` computes the runs (:class:`ControlRun` data);
:func:`control_section` renders their figures and text. :func:`report_section`, the entry of
:data:`comparisons.report.reproduce.SECTIONS`, puts the simulators' own checks
(:mod:`comparisons.report.simulation_checks`) first.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pps3_pin.mechanism.params import Params

from comparisons.report import figures as F
from comparisons.report.section import Section, fmt, md_table
from comparisons.control.tracking import OFFSET, ControlRun, Gains, control_cases

#: length of the zoom on the start transient in control_forces.png, s
ZOOM_S = 0.3


def _figures(out_dir: Path, runs: list[ControlRun]) -> list[Path]:
    fig, ax = F.new_figure(len(runs), 1, "Computed-torque tracking error (closed-form model, Pinocchio plant)")
    for a, run in zip(ax[:, 0], runs):
        for i in range(3):
            a.semilogy(run.t, np.maximum(np.abs(run.error[:, i]), 1e-12) * 1e6, color=F.LEG_COLOURS[i],
                       label=f"$|e_{i + 1}|$")
        a.set_title(run.label, fontsize=9)
        F.label(a, None, "|q_d - q_a| (µm)")
    F.label(ax[-1, 0], "t (s)")
    err = F.finish(fig, out_dir / "control_errors.png")
    fig, ax = F.new_figure(len(runs) + 2, 1, "Computed-torque actuator forces and their feedback part",
                           sharex=False)
    run = runs[0]
    zoom = min(ZOOM_S, float(run.t[-1]) / 2.0)  # a short run still has a steady part
    steady = run.t >= zoom
    lo, hi = run.tau_ff.min(), run.tau_ff.max()
    for a, window in ((ax[0, 0], slice(None)), (ax[1, 0], run.t <= zoom)):
        for i in range(3):  # applied: wide and pale; feed-forward: dark dashes on top, visible where they coincide
            a.plot(run.t[window], run.tau[window, i], color=F.LEG_COLOURS[i], lw=3.5, alpha=0.35,
                   label=f"$\\tau_{i + 1}$ applied")
            a.plot(run.t[window], run.tau_ff[window, i], color=F.LEG_COLOURS[i], ls=(0, (4, 2)), lw=1.1,
                   label=f"$\\tau_{i + 1}$ feed-forward")
        F.label(a, None, "force (N)", legend=False)
    span = max(hi - lo, np.abs(run.tau[steady] - run.tau_ff[steady]).max())
    ax[0, 0].set_ylim(lo - 0.15 * span, hi + 0.15 * span)  # the start transient is in the panel below
    ax[0, 0].set_title(f"{run.label}: applied (pale, wide) and feed-forward (dashed); start transient: below",
                       fontsize=9)
    ax[1, 0].set_xlim(0.0, zoom)
    ax[1, 0].set_title(f"{run.label}: the first {zoom:g} s (start offset corrected by the feedback)", fontsize=9)
    F.label(ax[1, 0], "t (s)", None, legend=False)
    ax[1, 0].legend(fontsize=8, loc="upper right", ncol=3)
    for a, run in zip(ax[2:, 0], runs):
        a.sharex(ax[0, 0])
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
                     fmt(pred_dev * 1e6), fmt(np.abs(run.tau).max()), fmt(dtau)))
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
        "model; see comparisons/control/tracking.py): the mismatch error is mostly the mis-modelled weight. With the "
        "exact model the remaining error is the O(h) effect of holding the force over a control period "
        "(it halves with the period).",
        "",
        md_table(["case", "initial max abs e (µm)", f"max abs e, {after} (µm)", f"RMS e, {after} (µm)",
                  f"predicted max abs e, {after} (µm)", f"max abs (e - predicted), {after} (µm)",
                  "max abs force (N)", f"max abs (tau - tau_ff), {after} (N)"], rows),
        *(F.markdown_image(p, c) for p, c in zip(files, (
            "Tracking error per joint (log scale, µm).",
            f"Actuator forces of the exact-model case over the whole run and its first {min(ZOOM_S, duration / 2):g} s (applied: pale "
            "and wide; feed-forward of the desired motion: dashed) and, per case, the applied force minus the "
            "inverse dynamics of the desired motion with the true parameters (symmetric log scale, linear below 0.01 N).",
        ))),
    ]
    summary = {"gains": {"kp_per_s2": gains.kp, "kd_per_s": gains.kd}, "step_s": step, "duration_s": duration,
               "settle_s": settle, "offset_m": list(OFFSET), "cases": summary}
    return Section("\n".join(md), {"control": summary}, tuple(files))


def report_section(out_dir: Path, params: Params) -> Section:
    """The entry of :data:`comparisons.report.reproduce.SECTIONS`: the simulators' checks
    (:func:`comparisons.report.simulation_checks.simulation_section`) then :func:`control_section`
    (the paper's 4 s at 1 ms)."""
    from comparisons.report.simulation_checks import simulation_section

    sim, ctl = simulation_section(out_dir, params), control_section(out_dir, params)
    return Section(sim.markdown + "\n" + ctl.markdown, {**sim.summary, **ctl.summary}, sim.files + ctl.files)
