r"""Report sections of the paper's Sec. 4.2 and 5: Figure 11 (stiffness sweep), Figures 12-14
(stiffness-related force :math:`F_{K,i}` against :math:`q_{p,i}`, with spectra) and the
decomposition of Eq. (47) into inertial, Coriolis/centrifugal, gravity and stiffness parts.

Forces come from the closed-form model; at the ends of the sweep the Pinocchio model is
evaluated too, and its largest difference reported. :math:`F_{K,i}` is the i-th entry of
:math:`\tilde N_K = J_{qa2p}^\top(k_{s}q_p)` (Eq. 51).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pps3_pin.models import get_model
from pps3_pin.params import Params

from . import figures as F
from .paper_data import PAPER, trajectory_forces, validation_run
from .section import Section, fmt, md_table
from .spectra import amplitude_spectrum, peaks

MM = 1e3
N_PER_MM = 1e-3  # N/m -> N/mm
PARTS = ("inertial", "coriolis", "gravity", "stiffness")
PART_LABELS = {"inertial": r"inertial $\tilde M\ddot q_a$", "coriolis": r"Coriolis/centrifugal $\tilde C\dot q_a$",
               "gravity": r"gravity $\tilde N_G$", "stiffness": r"stiffness $\tilde N_K$"}


def stiffness_sweep_section(out_dir: Path, params: Params) -> Section:
    """Figure 11: forces on the paper trajectory for k = 0, 5, 10, 15, 20 N/mm."""
    run = validation_run(params)
    t, tr = run.t, run.trajectory
    ks = PAPER["sweep_N_per_m"]
    taus = [trajectory_forces(params.with_stiffness(k)) for k in ks]
    check = {}
    for k in (ks[0], ks[-1]):  # the ends, against the other model
        p = params.with_stiffness(k)
        ref = get_model("pinocchio", p).inverse_dynamics(tr.qa, tr.dqa, tr.ddqa)
        check[k] = float(np.abs(ref - taus[ks.index(k)]).max())
    colours = [F.plt.cm.viridis(x) for x in np.linspace(0.0, 0.9, len(ks))]
    fig, ax = F.new_figure(3, 1, "Figure 11 - active forces for flexure stiffness 0..20 N/mm (closed form)",
                           size=(8.0, 8.0))
    for i in range(3):
        for k, tau, c in zip(ks, taus, colours):
            ax[i, 0].plot(t, tau[:, i], color=c, lw=1.0, label=f"{k * N_PER_MM:g} N/mm")
        F.label(ax[i, 0], "time t (s)" if i == 2 else None, rf"active force $\tau_{i + 1}$ (N)", legend=False)
    F.legend_above(ax[0, 0], ncol=len(ks), title="flexure stiffness $k_s$")
    files = [F.finish(fig, out_dir / "fig11_stiffness_sweep.png")]

    maxima = np.array([np.abs(tau).max(0) for tau in taus])  # (k, joint)
    fig, ax = F.new_figure(1, 1, "Figure 11 (summary) - maximum absolute active force", size=(7.0, 3.8))
    kk = np.array(ks) * N_PER_MM
    ax[0, 0].plot(kk, maxima.max(1), "ko-", label="this model, max over the 3 joints")
    for i in range(3):
        ax[0, 0].plot(kk, maxima[:, i], "x--", color=F.LEG_COLOURS[i], lw=0.8, label=rf"this model, $|\tau_{i + 1}|$")
    pk = list(PAPER["max_abs_force_N"])
    ax[0, 0].plot(np.array(pk) * N_PER_MM, [PAPER["max_abs_force_N"][k] for k in pk], "s", color=F.PAPER_COLOUR,
                  ms=9, mfc="none", mew=2, label="paper (Sec. 4.2)")
    F.label(ax[0, 0], "flexure stiffness $k_s$ (N/mm)", r"max$_t$ $|\tau|$ (N)", loc="upper left")
    files.append(F.finish(fig, out_dir / "fig11b_max_force_vs_stiffness.png"))

    rows = []
    sweep = []
    for k, m in zip(ks, maxima):
        paper = PAPER["max_abs_force_N"].get(k)
        rows.append((f"{k * N_PER_MM:g}", f"{m.max():.3f}", *(f"{x:.3f}" for x in m),
                     "" if paper is None else f"{paper:.2f}",
                     "" if paper is None else f"{m.max() - paper:+.3f}",
                     "" if k not in check else f"{check[k]:.1e}"))
        sweep.append({"stiffness_N_per_m": float(k), "max_abs_force_N": float(m.max()),
                      "max_abs_force_per_joint_N": m.tolist(), "paper_max_abs_force_N": paper,
                      "pinocchio_max_abs_difference_N": check.get(k)})
    md = [
        "## Stiffness sweep: Figure 11 (paper Sec. 4.2)",
        "",
        *(F.markdown_image(p, c) for p, c in zip(files, (
            "Figure 11: active forces for k_s = 0, 5, 10, 15, 20 N/mm.",
            "Maximum absolute active force against stiffness, with the paper's two values."))),
        md_table(["k_s (N/mm)", "max abs force (N)", "joint 1 (N)", "joint 2 (N)", "joint 3 (N)", "paper (N)",
                  "ours - paper (N)", "pinocchio - closed form (N)"], rows),
        f"Increase 0 -> 20 N/mm: {maxima[-1].max() - maxima[0].max():.3f} N here, "
        f"{PAPER['max_abs_force_N'][20e3] - PAPER['max_abs_force_N'][0.0]:.2f} N in the paper; "
        "the trend (stiffer flexures need more force) is the same. The absolute values differ by about "
        f"{maxima[0].max() - PAPER['max_abs_force_N'][0.0]:.2f} N; see *Differences from the paper* below.",
        "",
    ]
    return Section("\n".join(md), {"stiffness_sweep": sweep}, tuple(files))


def stiffness_component_section(out_dir: Path, params: Params) -> Section:
    """Figures 12-14: F_K,i beside q_p,i, and the paper's frequency claim checked from spectra."""
    run = validation_run(params)
    t, dt = run.t, float(run.t[1] - run.t[0])
    n = len(t) - 1  # 4000 steps = two whole periods; the sample at t = 4 s repeats t = 0
    files, rows, legs = [], [], []
    for i in range(3):
        fk, qp = run.terms.stiffness[:n, i], run.qp[:n, i]
        pf, pq = peaks(fk, dt), peaks(qp, dt)
        ratio = pf.dominant / pq.dominant
        legs.append({"leg": i + 1, "F_K_dominant_Hz": pf.dominant, "q_p_dominant_Hz": pq.dominant,
                     "ratio": ratio, "F_K_lines_Hz": pf.frequencies.tolist(),
                     "F_K_amplitudes_N": pf.amplitudes.tolist(),
                     "q_p_lines_Hz": pq.frequencies.tolist(), "q_p_amplitudes_m": pq.amplitudes.tolist(),
                     "q_p_mean_m": pq.mean, "F_K_mean_N": pf.mean})
        rows.append((f"{i + 1}", f"{pf.dominant:g}", f"{pq.dominant:g}", f"{ratio:g}",
                     ", ".join(f"{f:g} Hz: {a:.4g} N" for f, a in zip(pf.frequencies, pf.amplitudes)),
                     ", ".join(f"{f:g} Hz: {a * MM:.4g} mm" for f, a in zip(pq.frequencies, pq.amplitudes))))
        fig, ax = F.new_figure(2, 1, f"Figure {12 + i} - stiffness-related force $F_{{K{i + 1}}}$ and passive "
                               f"joint $q_{{p{i + 1}}}$ (k = {run.params.stiffness[i] * N_PER_MM:g} N/mm)",
                               size=(8.0, 6.0), sharex=False)
        a, b = ax[0, 0], ax[0, 0].twinx()
        a.plot(t, run.terms.stiffness[:, i], color=F.LEG_COLOURS[i], label=f"$F_{{K{i + 1}}}$ (left)")
        b.plot(t, run.qp[:, i] * MM, color="k", ls="--", lw=1.0, label=f"$q_{{p{i + 1}}}$ (right)")
        F.label(a, "time t (s)", f"$F_{{K{i + 1}}}$ (N)", legend=False)
        F.label(b, None, f"$q_{{p{i + 1}}}$ (mm)", legend=False)
        a.legend(a.get_lines() + b.get_lines(), [h.get_label() for h in a.get_lines() + b.get_lines()],
                 fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2)
        f, af = amplitude_spectrum(fk, dt)
        _, aq = amplitude_spectrum(qp, dt)
        c, d = ax[1, 0], ax[1, 0].twinx()
        for axis, amp, scale, colour, marker, dx in ((c, af, 1.0, F.LEG_COLOURS[i], "o", -0.02),
                                                     (d, aq, MM, "k", "s", 0.02)):
            sel = (f <= 4.0) & (amp >= 1e-6 * amp.max())  # the lines, not the round-off floor
            markers, stems, _ = axis.stem(f[sel] + dx, amp[sel] * scale, markerfmt=marker, basefmt=" ")
            markers.set_color(colour)
            stems.set_color(colour)
            axis.set_ylim(0.0, 1.15 * amp.max() * scale)
        c.set_xlim(0.0, 4.0)
        c.set_title(f"amplitude spectra (mean removed): dominant {pf.dominant:g} Hz ($F_{{K{i + 1}}}$), "
                    f"{pq.dominant:g} Hz ($q_{{p{i + 1}}}$)", fontsize=9)
        F.label(c, "frequency f (Hz)", "amplitude (N)", legend=False)
        F.label(d, None, "amplitude (mm)", legend=False)
        c.legend([c.containers[0], d.containers[0]], [f"$F_{{K{i + 1}}}$ (left)", f"$q_{{p{i + 1}}}$ (right)"],
                 fontsize=8, loc="upper right")
        c.set_xticks(np.arange(0.0, 4.01, 0.5))
        files.append(F.finish(fig, out_dir / f"fig{12 + i}_stiffness_force_leg{i + 1}.png"))
    holds = all(abs(leg["ratio"] - PAPER["frequency_ratio_FK_to_qp"]) < 1e-9 for leg in legs)
    md = [
        "## Stiffness-related force components: Figures 12-14 (paper Sec. 5)",
        "",
        "F_K,i is the i-th entry of the stiffness term of Eq. (51), J_qa2p^T (k_s q_p), at the paper's "
        f"{run.params.stiffness[0] * N_PER_MM:g} N/mm. Spectra from the 4000 samples on [0, 4) s (two whole "
        "periods of the 2 s cone swing, so the 0.25 Hz bins are exact); the mean is removed.",
        "",
        *(F.markdown_image(p, f"Figure {12 + i}: F_K{i + 1} and q_p{i + 1} over time (top) and their amplitude "
                           "spectra (bottom).") for i, p in enumerate(files)),
        md_table(["leg", "F_K dominant (Hz)", "q_p dominant (Hz)", "ratio", "F_K lines", "q_p lines (around its mean)"],
                 rows, "lrrrll"),
        f"The paper's claim, the frequency of F_K,i is half that of q_p,i: **{'holds' if holds else 'does not hold'}** "
        "here. Why: at a constant tilt of 8 deg, q_p,i = r c(s) u^T P_i u is quadratic in the tilt vector u, whose "
        "components turn at the 0.5 Hz swing, so q_p,i oscillates at 1 Hz around a constant; J_qa2p is linear in u "
        "(0.5 Hz), and the product J_qa2p^T (k_s q_p) has its line at 0.5 Hz. Heave does not enter either.",
        "",
    ]
    return Section("\n".join(md), {"stiffness_component": {"legs": legs, "paper_claim_half_frequency_holds": holds}},
                   tuple(files))


def _decomposition_text(run, closure: float) -> str:
    """Which parts carry the mean and the variation, worded from the numbers."""
    std = {p: float(np.sqrt(((getattr(run.terms, p) - getattr(run.terms, p).mean(0)) ** 2).mean(0)).max())
           for p in PARTS}
    order = sorted(PARTS, key=std.get, reverse=True)
    weight = run.params.total_mass * float(np.linalg.norm(run.params.gravity))
    ratio = std[order[0]] / std[order[-1]]
    return (
        f"The gravity part carries the mean, {run.terms.gravity.mean(0).sum():.3f} N summed over the joints (the "
        f"total weight is {weight:.3f} N). Ordered by their variation (largest standard deviation over the "
        f"joints): {', '.join(f'{p} {std[p]:.3g} N' for p in order)}; the {order[0]} part varies "
        f"{ratio:.0f} times more than the {order[-1]} part. The four parts add up to the "
        f"{run.reference} forces within {closure:.1e} N."
    )


def decomposition_section(out_dir: Path, params: Params) -> Section:
    """The parts of Eq. (47): inertial, Coriolis/centrifugal, gravity and stiffness forces."""
    run = validation_run(params)
    t = run.t
    fig, ax = F.new_figure(3, 2, "Decomposition of the active forces (Eq. 47), closed form", size=(12.0, 8.0))
    styles = {"inertial": "-", "coriolis": "-", "gravity": "-", "stiffness": "-"}
    colours = {"inertial": "tab:purple", "coriolis": "tab:brown", "gravity": "tab:gray", "stiffness": "tab:olive"}
    for i in range(3):
        ax[i, 0].plot(t, run.tau[:, i], color=F.LEG_COLOURS[i], label=r"total $\tau_i$")
        ax[i, 0].plot(t, run.terms.gravity[:, i], color=colours["gravity"], ls="--", label=PART_LABELS["gravity"])
        F.label(ax[i, 0], "time t (s)" if i == 2 else None, f"joint {i + 1} force (N)", legend=False)
        for part in ("inertial", "coriolis", "stiffness"):
            ax[i, 1].plot(t, getattr(run.terms, part)[:, i], color=colours[part], ls=styles[part],
                          label=PART_LABELS[part])
        F.label(ax[i, 1], "time t (s)" if i == 2 else None, f"joint {i + 1} force (N)", legend=False)
    F.legend_above(ax[0, 0], ncol=2)
    F.legend_above(ax[0, 1], ncol=3)
    files = [F.finish(fig, out_dir / "fig15_force_decomposition.png")]
    rows, summary = [], {"max_abs_N": {}, "rms_N": {}, "mean_N": {}}
    for part in PARTS:
        x = getattr(run.terms, part)
        summary["max_abs_N"][part] = np.abs(x).max(0).tolist()
        summary["rms_N"][part] = np.sqrt((x * x).mean(0)).tolist()
        summary["mean_N"][part] = x.mean(0).tolist()
        rows.append((part, *(fmt(v) for v in np.abs(x).max(0)), *(fmt(v) for v in x.mean(0)),
                     *(fmt(v) for v in np.sqrt(((x - x.mean(0)) ** 2).mean(0)))))
    closure = float(np.abs(sum(getattr(run.terms, p) for p in PARTS) - run.tau_ref).max())
    md = [
        "## Decomposition of the forces (paper Sec. 4.2, Eq. 47)",
        "",
        F.markdown_image(files[0], "Total force and gravity part (left); inertial, Coriolis/centrifugal and "
                         "stiffness parts (right), per joint."),
        md_table(["part", "max abs 1 (N)", "max abs 2 (N)", "max abs 3 (N)", "mean 1 (N)", "mean 2 (N)", "mean 3 (N)",
                  "std 1 (N)", "std 2 (N)", "std 3 (N)"], rows),
        _decomposition_text(run, closure),
        "",
    ]
    return Section("\n".join(md), {"decomposition": summary}, tuple(files))
