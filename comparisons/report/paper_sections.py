"""Report sections reproducing the paper's Figures 6-10 (Sec. 3.2) and the workspace cross-check.

Each section computes one record first (:func:`trajectory_pairs` -> :class:`TrajectoryPairs`,
:func:`workspace_check` -> :class:`WorkspaceCheck`), then renders its figures, text and summary
entry from it. Each builder is ``(out_dir, params) -> Section`` (:mod:`comparisons.report.section`).

Forces are the closed-form model's (Eq. 47). Three engines are compared, every pair
(:data:`ENGINES`: closed form, Pinocchio, MuJoCo); the Pinocchio - closed form pair is the one of
Figures 9-10 and the first table. These are implementation checks: the trees are built from the
same URDF and parameters as the closed form. The paper's MAEs compare *its* model with
SOLIDWORKS, a modelling check none of ours reproduces: they are quoted beside ours, never
divided by them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from pps3_pin.mechanism.params import Params

from comparisons.report import figures as F
from comparisons.report import progress as P
from comparisons.crosscheck.harness import FORCE_TOLERANCE_N as TOLERANCE_N
from comparisons.crosscheck.harness import (
    FORCES,
    QUANTITIES,
    Comparison,
    statistics,
    compare,
    compare_all,
    table_rows,
)
from comparisons.report.paper_data import PAPER, ValidationRun, trajectory_samples, validation_run
from comparisons.crosscheck.samplers import standard_set
from comparisons.report.section import Section, fmt, md_table

MM = 1e3  # m -> mm
#: the engines compared, every pair (error = later - earlier); the closed form first
ENGINES = ("closed-form", "pinocchio", "mujoco")


def _pair_name(c: Comparison) -> str:
    return f"{c.model_b} - {c.model_a}"


@dataclass(frozen=True)
class TrajectoryPairs:
    """The paper trajectory through every engine: one validation run per reference engine
    (reference - closed form) and every pair of :data:`ENGINES` (:class:`Comparison`, forces included)."""

    runs: dict[str, ValidationRun]  #: reference engine -> its run against the closed form
    pairs: tuple[Comparison, ...]  #: (closed-form, pinocchio), (closed-form, mujoco), (pinocchio, mujoco)

    @property
    def primary(self) -> ValidationRun:
        """The Pinocchio run: Figures 6-10 and the first table."""
        return self.runs[ENGINES[1]]

    @property
    def seconds(self) -> dict[str, float]:
        """Wall time of each engine's inverse dynamics on the trajectory, s."""
        run = self.primary
        return {"closed-form": run.seconds["closed-form"], **{r: self.runs[r].seconds[r] for r in self.runs}}


@lru_cache(maxsize=4)
def trajectory_pairs(params: Params) -> TrajectoryPairs:
    """Every pair of :data:`ENGINES` on the paper trajectory (cached). The closed form's pairs are the
    cached :func:`~comparisons.report.paper_data.validation_run`; the pairs between the reference engines
    are computed with :func:`~comparisons.crosscheck.harness.compare_all`, forward dynamics fed the
    closed-form forces as in the runs."""
    from pps3_pin.engines.registry import get_model

    refs = ENGINES[1:]
    runs = {}
    for r in refs:
        P.say(f"closed form and {r} on the paper trajectory")
        runs[r] = validation_run(params, r)
    tau = runs[refs[0]].tau
    samples = trajectory_samples(runs[refs[0]].trajectory)
    pairs = [runs[r].comparison for r in refs]
    if len(refs) > 1:
        P.say(f"{' and '.join(refs)} against each other")
        rest = compare_all([(r, get_model(r, params)) for r in refs], samples, quantities=QUANTITIES[1:],
                           forces=tau)
        for c in rest.pairs:
            forces = statistics(QUANTITIES[0], runs[c.model_a].tau_ref, runs[c.model_b].tau_ref)
            pairs.append(Comparison(c.model_a, c.model_b, samples, {FORCES: forces, **c.stats}, c.skipped))
    return TrajectoryPairs(runs, tuple(pairs))


def _motion_figures(out_dir: Path, run) -> list[Path]:
    t, tr = run.t, run.trajectory
    fig, ax = F.new_figure(3, 1, "Figure 6 - platform motion (Eqs. 52-54)")
    ax[0, 0].plot(t, tr.pose[:, 0], label="$u_x$")
    ax[0, 0].plot(t, tr.pose[:, 1], label="$u_y$")
    F.label(ax[0, 0], ylabel="tilt vector $u$ (-)", loc="upper right")
    ax[1, 0].plot(t, tr.pose[:, 2] * MM, color="k", label="$M_z$")
    F.label(ax[1, 0], ylabel="heave $M_z$ (mm)", loc="upper right")
    ax[2, 0].plot(t, run.P[:, 0] * 1e6, label="$P_x$")
    ax[2, 0].plot(t, run.P[:, 1] * 1e6, label="$P_y$")
    F.label(ax[2, 0], "time t (s)", "parasitic motion (µm)", loc="upper right")
    paths = [F.finish(fig, out_dir / "fig06_platform_motion.png")]

    lo, hi = run.params.active_stroke * MM
    for name, values, ylabel, limits, title in (
        ("fig07_active_joints.png", tr.qa, "active joint $q_{a,i}$ (mm)", (lo, hi),
         "Figure 7 - active joint motion (Eqs. 10-12)"),
        ("fig08_passive_joints.png", run.qp, "passive joint $q_{p,i}$ (mm)", None,
         "Figure 8 - passive (flexure) joint motion (Eqs. 15-17)"),
    ):
        fig, ax = F.new_figure(1, 1, title, size=(8.0, 3.6))
        for i in range(3):
            ax[0, 0].plot(t, values[:, i] * MM, color=F.LEG_COLOURS[i], label=f"joint {i + 1}")
        if limits:
            for y in limits:
                ax[0, 0].axhline(y, color="grey", ls="--", lw=0.8)
            ax[0, 0].text(t[-1], limits[1], "stroke limit", ha="right", va="top", fontsize=8, color="grey")
        F.label(ax[0, 0], "time t (s)", ylabel, legend=False)
        F.legend_outside(ax[0, 0])
        paths.append(F.finish(fig, out_dir / name))
    return paths


def _force_figures(out_dir: Path, tp: TrajectoryPairs) -> list[Path]:
    run = tp.primary
    t = run.t
    fig, ax = F.new_figure(1, 1, "Figure 9 - required active forces (Eq. 47)", size=(8.0, 3.8))
    for i in range(3):  # the closed form wide and pale, the engines thin on top: all stay visible where they agree
        ax[0, 0].plot(t, run.tau[:, i], color=F.LEG_COLOURS[i], lw=4.0, alpha=0.35, zorder=1,
                      label=rf"$\tau_{i + 1}$ closed form")
    for (name, r), (ls, colour) in zip(tp.runs.items(), (((0, (1, 1.5)), "k"), ((1.5, (4, 3)), "0.35"))):
        for i in range(3):
            ax[0, 0].plot(t, r.tau_ref[:, i], ls=ls, color=colour, lw=1.1, zorder=3, label=name if i == 0 else None)
    F.label(ax[0, 0], "time t (s)", r"active force $\tau_i$ (N, along +z)", legend=False)
    F.legend_outside(ax[0, 0])
    paths = [F.finish(fig, out_dir / "fig09_active_forces.png")]

    refs = list(tp.runs)
    fig, ax = F.new_figure(3, len(refs), f"Figure 10 - force error, {' and '.join(refs)} minus closed form",
                           size=(6.0 * len(refs), 8.6))
    for col, name in enumerate(refs):
        r = tp.runs[name]
        mae = r.comparison.stats[FORCES].mean_abs
        for i in range(3):
            a = ax[i, col]
            a.plot(t, r.error[:, i], color=F.LEG_COLOURS[i], lw=0.8)
            a.set_title(f"{name} - closed form, joint {i + 1}: MAE {mae[i]:.2e} N", fontsize=9)  # above the data
            a.ticklabel_format(axis="y", style="sci", scilimits=(0, 0))
            F.label(a, "time t (s)" if i == 2 else None, r"$\Delta\tau_%d$ (N)" % (i + 1), legend=False)
    paths.append(F.finish(fig, out_dir / "fig10_force_error.png"))
    return paths


def _pair_rows(pairs) -> list[tuple[str, ...]]:
    """One row per pair: its force MAE per joint, largest and RMS force error (N)."""
    rows = []
    for c in pairs:
        st = c.stats[FORCES]
        rows.append((_pair_name(c), *(fmt(x, 3) for x in st.mean_abs), fmt(st.worst, 3),
                     fmt(float(np.sqrt(np.mean(st.rms**2))), 3)))
    return rows


def _other_rows(pairs) -> list[tuple[str, ...]]:
    """One row per quantity other than the forces, its largest absolute difference in each pair."""
    names = [n for n in pairs[0].stats if n != FORCES]
    return [(n, pairs[0].stats[n].unit, *(fmt(c.stats[n].worst, 3) if n in c.stats else "-" for c in pairs))
            for n in names]


def _error_rows(run: ValidationRun) -> list[tuple[str, ...]]:
    """Per joint: the force errors of ``run`` (N), the paper's MAE (a different experiment) and the forces."""
    st = run.comparison.stats[FORCES]
    return [(f"tau{i + 1}", fmt(st.mean_abs[i], 3), fmt(st.max_abs[i], 3), fmt(st.rms[i], 3),
             fmt(PAPER["mae_N"][i], 5), fmt(np.abs(run.tau[:, i]).max()), fmt(run.tau[:, i].mean()))
            for i in range(3)]


def _validation_text(tp: TrajectoryPairs, files: list[Path]) -> str:
    run, refs = tp.primary, list(tp.runs)
    qa, qp = run.trajectory.qa * MM, run.qp * MM
    captions = (
        "Figure 6: platform tilt vector, heave and parasitic translation.",
        "Figure 7: active joint displacements with the stroke limits.",
        "Figure 8: passive (flexure) joint displacements.",
        f"Figure 9: active forces, closed form (wide, pale), {refs[0]} (dotted) and {', '.join(refs[1:])} "
        "(dashed) on top.",
        f"Figure 10: force error {' and '.join(refs)} - closed form (one column each, N), with the MAE per joint. "
        "The paper's Figure 10 shows its model against SOLIDWORKS (MAE "
        + ", ".join(f"{x:.4e}" for x in PAPER["mae_N"]) + " N), a different experiment.",
    )
    return "\n".join([
        "## Validation trajectory: Figures 6-10 (paper Sec. 3.2)",
        "",
        f"The trajectory of Eqs. (52)-(54) ({len(run.t)} samples, 1 ms) through the closed-form model and two "
        f"constrained rigid-body trees built from the same URDF: Pinocchio (`{refs[0]}`, Figures 9-10 and the "
        "first table) and MuJoCo (`mujoco`, hard closures). Active joints span "
        f"{qa.min():.3f}..{qa.max():.3f} mm (stroke 0..25 mm), passive joints {qp.min():.4f}..{qp.max():.4f} mm "
        "(the paper: within 25 mm and smaller than 1 mm).",
        "",
        *(F.markdown_image(p, c) for p, c in zip(files, captions)),
        f"**Implementation check: {run.reference} - closed form.** Both compute the same rigid-body model from "
        "the same parameters, so the errors are round-off: they show the closed form implemented correctly, not "
        "that its modelling assumptions hold. The paper's MAE (fifth column) is a modelling check, its "
        "model against SOLIDWORKS' CAD model and solver; it is quoted for reference, not comparable with ours.",
        "",
        md_table(["force", "MAE (N)", "max abs error (N)", "RMS error (N)", "paper MAE vs SOLIDWORKS (N)",
                  "max abs force (N)", "mean force (N)"], _error_rows(run)),
        f"**Every pair of the {len(ENGINES)} engines** on the trajectory (error = second named minus first; "
        "forward dynamics fed the closed-form forces):",
        "",
        md_table(["pair", "MAE tau1 (N)", "MAE tau2 (N)", "MAE tau3 (N)", "max abs error (N)", "RMS error (N)"],
                 _pair_rows(tp.pairs), "lrrrrr"),
        "Other outputs on the trajectory, largest absolute difference in each pair:",
        "",
        md_table(["quantity", "unit", *(_pair_name(c) for c in tp.pairs)], _other_rows(tp.pairs)),
        f"Run time of the inverse dynamics on the {len(run.t)} samples: "
        + ", ".join(f"{name} {t * 1e3:.1f} ms" for name, t in tp.seconds.items()) + ".",
        "",
    ])


def _validation_summary(tp: TrajectoryPairs) -> dict:
    run = tp.primary
    st = run.comparison.stats[FORCES]
    others = {name: s for name, s in run.comparison.stats.items() if name != FORCES}
    return {
        "models": list(ENGINES),
        "error": f"{run.reference} - closed-form",
        "check": "implementation: engines built from one URDF and one parameter set",
        "n_samples": len(run.t),
        "mae_N": st.mean_abs.tolist(),
        "max_abs_error_N": st.max_abs.tolist(),
        "rms_error_N": st.rms.tolist(),
        "paper_mae_N": list(PAPER["mae_N"]),
        "paper_mae_compares": "the paper's closed-form model against SOLIDWORKS (a modelling check)",
        "max_abs_force_N": np.abs(run.tau).max(0).tolist(),
        "mean_force_N": run.tau.mean(0).tolist(),
        "active_joint_range_m": [run.trajectory.qa.min(0).tolist(), run.trajectory.qa.max(0).tolist()],
        "passive_joint_range_m": [run.qp.min(0).tolist(), run.qp.max(0).tolist()],
        "other_max_abs_difference": {n: {"unit": s.unit, "value": s.worst} for n, s in others.items()},
        "runtime_s": tp.seconds,
        "pairs": [{"name": _pair_name(c), "models": [c.model_a, c.model_b],
                   "mae_N": c.stats[FORCES].mean_abs.tolist(), "max_abs_error_N": c.stats[FORCES].max_abs.tolist(),
                   "rms_error_N": c.stats[FORCES].rms.tolist(),
                   "other_max_abs_difference": {n: {"unit": s.unit, "value": s.worst}
                                                for n, s in c.stats.items() if n != FORCES}}
                  for c in tp.pairs],
    }


def render_validation(tp: TrajectoryPairs, out_dir: Path) -> Section:
    """Figures 6-10, the tables and the ``validation`` summary entry of :func:`trajectory_pairs`'s record."""
    files = _motion_figures(out_dir, tp.primary) + _force_figures(out_dir, tp)
    return Section(_validation_text(tp, files), {"validation": _validation_summary(tp)}, tuple(files))


def validation_section(out_dir: Path, params: Params) -> Section:
    """Figures 6-10: the validation trajectory, its joint motions, forces and the errors between every pair of
    engines (:func:`trajectory_pairs`, then :func:`render_validation`)."""
    return render_validation(trajectory_pairs(params), out_dir)


def _assembly_tolerances(params: Params, samples) -> dict[float, float]:
    """Worst force disagreement (N) at looser Pinocchio closure tolerances (m) than the model's setting."""
    from pps3_pin.engines.registry import get_model
    from pps3_pin.engines.pinocchio import CLOSURE_TOLERANCE, PinocchioModel

    from comparisons.crosscheck.harness import QUANTITIES

    out = {}
    # looser than the model's setting only: much below 1e-15 m the residual reaches its rounding floor
    for tol in (CLOSURE_TOLERANCE * 100.0, CLOSURE_TOLERANCE * 10.0):
        r = compare(get_model("closed-form", params), PinocchioModel(params, tolerance=tol), samples,
                    quantities=QUANTITIES[:1])
        out[tol] = r.worst()
    return out


@dataclass(frozen=True)
class WorkspaceCheck:
    """The cross-check of ``pps3 compare --samples 2000 --seed 0``, and the closure-tolerance experiment."""

    samples: object  #: :class:`comparisons.crosscheck.samplers.SampleSet`
    result: object  #: :class:`comparisons.crosscheck.harness.Comparison`, pinocchio - closed form
    tolerance: float  #: the model's closure tolerance, m
    looser: dict[float, float]  #: looser closure tolerance (m) -> worst force disagreement (N)
    every: object = None  #: :class:`comparisons.crosscheck.harness.MultiComparison` of all :data:`ENGINES`


def workspace_check(params: Params) -> WorkspaceCheck:
    """All engines on the standard sample set, every pair; the Pinocchio forces again at looser closure
    tolerances."""
    from pps3_pin.engines.registry import get_model
    from pps3_pin.engines.pinocchio import CLOSURE_TOLERANCE

    samples = standard_set(params, 2000, seed=0)
    P.say(f"{', '.join(ENGINES)} on {len(samples)} workspace samples, every pair")
    every = compare_all([(name, get_model(name, params)) for name in ENGINES], samples)
    result = every.pair(*ENGINES[:2])
    P.say("Pinocchio at looser closure tolerances")
    return WorkspaceCheck(samples, result, CLOSURE_TOLERANCE, _assembly_tolerances(params, samples), every)


def _pair_summary(c: Comparison) -> dict:
    st = c.stats[FORCES]
    return {"name": _pair_name(c), "models": [c.model_a, c.model_b], "max_abs_error_N": st.max_abs.tolist(),
            "mean_abs_error_N": st.mean_abs.tolist(), "worst_N": st.worst, "passes": c.passes(TOLERANCE_N),
            "worst_sample": c.worst_sample(),
            "other_max_abs_difference": {n: {"unit": s.unit, "value": s.worst} for n, s in c.stats.items()
                                         if n != FORCES}}


def workspace_section(out_dir: Path, params: Params) -> Section:
    """The engines across the workspace, every pair, as ``pps3 compare`` runs it (:func:`workspace_check`,
    then :func:`render_workspace`)."""
    return render_workspace(workspace_check(params))


def render_workspace(d: WorkspaceCheck) -> Section:
    """The tables, verdicts and ``workspace_check`` summary entry of :func:`workspace_check`'s record."""
    samples, result, every = d.samples, d.result, d.every
    worst = result.stats[FORCES]
    w = result.worst_sample()
    fam = ", ".join(f"{n} {name}" for name, n in samples.families.items())
    pair_rows = [(_pair_name(c), fmt(c.stats[FORCES].worst, 3), *(fmt(c.stats[n].worst, 3) for n in list(c.stats)[1:]),
                  "PASS" if c.passes(TOLERANCE_N) else "FAIL") for c in every.pairs]
    quantity_heads = [f"{n} ({result.stats[n].unit})" for n in list(result.stats)[1:]]
    md = [
        f"## The {len(ENGINES)} engines across the workspace",
        "",
        f"{len(samples)} samples ({fam}; seed 0; |dq_a| <= 0.2 m/s, |ddq_a| <= 5 m/s^2), the same set and "
        "engines as `pps3 compare --samples 2000 --seed 0`. An implementation check, as on the trajectory "
        "(the trees are built from the same URDF and parameters). Largest absolute difference of every pair "
        f"(error = second named minus first; forward dynamics fed the closed-form forces), bound {TOLERANCE_N:g} N "
        "on the forces:",
        "",
        md_table(["pair", "forces (N)", *quantity_heads, "verdict"], pair_rows),
        "Per component, pinocchio - closed form:",
        "",
        md_table(["quantity", "unit", "component", "max abs error", "mean abs error", "RMS error"],
                 table_rows(result), "lllrrr"),
        f"Worst force disagreement {worst.worst:.3e} N ({worst.worst_component}, {w['family']} sample at "
        f"q_a = ({', '.join(f'{x * MM:.4g}' for x in w['qa'])}) mm); bound {TOLERANCE_N:g} N: "
        f"**{'PASS' if result.passes(TOLERANCE_N) else 'FAIL'}**. Over every pair: "
        f"{every.worst():.3e} N ({_pair_name(every.worst_pair())}), "
        f"**{'PASS' if every.passes(TOLERANCE_N) else 'FAIL'}**.",
        "",
    ]
    tol_rows = [(f"{tol:g}", f"{e:.2e}") for tol, e in d.looser.items()]
    tol_rows.append((f"{d.tolerance:g} (the model's setting)", f"{worst.worst:.2e}"))
    md += [
        "What sets these residual differences: the Pinocchio model closes the loops by Gauss-Newton "
        "iterations that stop at a closure residual tolerance (m). A residual of 1e-13 m in a passive joint "
        "costs k_s x 1e-13 m = 1e-9 N through the flexure spring alone, which is why the model closes them "
        "to 1e-15 m. The same samples with looser tolerances (an experiment here, not the model's setting):",
        "",
        md_table(["closure tolerance (m)", "worst force disagreement (N)"], tol_rows),
    ]
    summary = {"workspace_check": {**{k: v for k, v in result.to_dict(TOLERANCE_N).items() if k != "quantities"},
                                   "max_abs_error_N": worst.max_abs.tolist(),
                                   "mean_abs_error_N": worst.mean_abs.tolist(),
                                   "worst_sample": w,
                                   "models": list(every.models),
                                   "pairs": [_pair_summary(c) for c in every.pairs],
                                   "passes_all_pairs": every.passes(TOLERANCE_N)}}
    return Section("\n".join(md), summary)
