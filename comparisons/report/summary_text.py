"""The *At a glance* table at the top of the report, worded from ``summary.json`` entries.

Every line is optional: a key missing from the summary (a section that did not run)
leaves its line out.
"""

from __future__ import annotations

from typing import Any

from comparisons.report.section import md_table


def _get(d: dict[str, Any], *keys: str) -> Any:
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def at_a_glance(summary: dict[str, Any]) -> str:
    """Markdown: a short table of this reproduction against the paper."""
    rows = []
    v = summary.get("validation")
    if v:
        rows.append(("MAE of the active forces, paper trajectory (N)",
                     ", ".join(f"{x:.2e}" for x in v["mae_N"]) + f" ({v['error']}: implementation check)",
                     ", ".join(f"{x:.4e}" for x in v["paper_mae_N"])
                     + " (its model - SOLIDWORKS: a modelling check, a different experiment)"))
        rows.append(("max abs force error, paper trajectory (N)", f"{max(v['max_abs_error_N']):.2e}", "-"))
        for pair in v.get("pairs", [])[1:]:  # the first pair is the one above
            rows.append((f"MAE / max abs force error, paper trajectory, {pair['name']} (N)",
                         ", ".join(f"{x:.2e}" for x in pair["mae_N"]) + f" / {max(pair['max_abs_error_N']):.2e}",
                         "-"))
        if "active_joint_range_m" in v:
            (alo, ahi), (plo, phi) = v["active_joint_range_m"], v["passive_joint_range_m"]
            rows.append(("active / passive joint range, paper trajectory (mm)",
                         f"{min(alo) * 1e3:.3f}..{max(ahi) * 1e3:.3f} / {min(plo) * 1e3:.4f}..{max(phi) * 1e3:.4f}",
                         "within 25 / smaller than 1"))
            rows.append(("max abs / mean active force per joint, paper trajectory (N)",
                         ", ".join(f"{x:.3f}" for x in v["max_abs_force_N"]) + " / "
                         + ", ".join(f"{x:.3f}" for x in v["mean_force_N"]), "-"))
    w = summary.get("workspace_check")
    if w:
        tol = w.get("tolerance_N", float("nan"))
        pairs = w.get("pairs") or [{"name": f"{w.get('model_b')} - {w.get('model_a')}", "max_abs_error_N": w["max_abs_error_N"],
                                    "passes": w.get("passes")}]
        for pair in pairs:
            rows.append((f"max abs force error, {w['n_samples']} workspace samples, {pair['name']} (N)",
                         f"{max(pair['max_abs_error_N']):.2e} ({'PASS' if pair['passes'] else 'FAIL'} at {tol:g} N)",
                         "-"))
    sweep = summary.get("stiffness_sweep")
    if sweep:
        for s in sweep:
            if s.get("paper_max_abs_force_N") is not None:
                rows.append((f"max abs active force at {s['stiffness_N_per_m'] / 1e3:g} N/mm (N)",
                             f"{s['max_abs_force_N']:.2f} (joint 1: {s['max_abs_force_per_joint_N'][0]:.2f})",
                             f"{s['paper_max_abs_force_N']:.2f}"))
    sc = summary.get("stiffness_component")
    if sc:
        legs = sc["legs"]
        rows.append(("dominant frequency F_K,i / q_p,i (Hz)",
                     "; ".join(f"{g['F_K_dominant_Hz']:g} / {g['q_p_dominant_Hz']:g}" for g in legs)
                     + (" - half, as claimed" if sc["paper_claim_half_frequency_holds"] else " - NOT half"),
                     "F_K at half the frequency of q_p"))
    gap = _get(summary, "paper_gap", "experiments")
    lines = ["## At a glance", ""]
    engines = _get(summary, "validation", "models") or _get(summary, "workspace_check", "models")
    if engines:
        lines += [f"Engines compared, every pair: {', '.join(f'`{e}`' for e in engines)}.", ""]
    if rows:
        lines.append(md_table(["quantity", "this reproduction", "paper"], rows, "lll"))
    paper = _get(summary, "paper_gap", "paper_max_abs_force_N")
    if gap and paper:
        base = next((e for e in gap if e["name"] == "baseline"), None)
        others = [f"*{e['name']}* ({e['why']})" for e in gap if e["matches_paper"] and e["name"] != "baseline"]
        lo, hi = sorted(paper, key=float)
        if base:
            d = [base["max_abs_force_N"][k] - paper[k] for k in (lo, hi)]
            lines.append(
                f"Peak force, this model - paper: {d[0]:+.2f} N at {float(lo) / 1e3:g} N/mm, {d[1]:+.2f} N at "
                f"{float(hi) / 1e3:g} N/mm. Variants that reproduce both of the paper's values: "
                f"{', '.join(others) or 'none'}. See *Differences from the paper*.")
            lines.append("")
    return "\n".join(lines)
