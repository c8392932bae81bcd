r"""Report section of the paper's Sec. 4.2 (Eq. 47): the active forces on the paper trajectory split
into inertial :math:`\tilde M\ddot q_a`, Coriolis/centrifugal :math:`\tilde C\dot q_a`, gravity
:math:`\tilde N_G` and stiffness :math:`\tilde N_K` parts (closed form, the kernel's
:func:`~pps3_pin.closed_form.backends.force_terms`), their sum held to the Pinocchio forces.

:func:`decomposition` computes a :class:`Decomposition`; :func:`decomposition_section`
renders its figure and text from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pps3_pin.closed_form.kernel import ForceTerms
from pps3_pin.mechanism.params import Params

from comparisons.report import figures as F
from comparisons.report.paper_data import validation_run
from comparisons.report.section import Section, fmt, md_table

PARTS = ForceTerms._fields  # inertial, coriolis, gravity, stiffness
PART_LABELS = {"inertial": r"inertial $\tilde M\ddot q_a$", "coriolis": r"Coriolis/centrifugal $\tilde C\dot q_a$",
               "gravity": r"gravity $\tilde N_G$", "stiffness": r"stiffness $\tilde N_K$"}
COLOURS = {"inertial": "tab:purple", "coriolis": "tab:brown", "gravity": "tab:gray", "stiffness": "tab:olive"}


@dataclass(frozen=True)
class Decomposition:
    """The parts of the forces on the paper trajectory and what they add up to."""

    t: np.ndarray  #: s
    tau: np.ndarray  #: closed-form total, (n, 3), N
    terms: ForceTerms  #: the four parts, each (n, 3), N
    reference: str  #: the other model's name
    closure: float  #: largest |sum of the parts - reference forces|, N
    weight: float  #: total weight of the moving bodies, N

    def std(self, part: str) -> np.ndarray:
        """Standard deviation over time per joint, (3,), N."""
        x = getattr(self.terms, part)
        return np.sqrt(((x - x.mean(0)) ** 2).mean(0))


def decomposition(params: Params) -> Decomposition:
    """The decomposition on the paper trajectory for ``params``."""
    run = validation_run(params)
    closure = float(np.abs(sum(getattr(run.terms, p) for p in PARTS) - run.tau_ref).max())
    weight = run.params.total_mass * float(np.linalg.norm(run.params.gravity))
    return Decomposition(run.t, run.tau, run.terms, run.reference, closure, weight)


def _figure(out_dir: Path, d: Decomposition) -> Path:
    fig, ax = F.new_figure(3, 2, "Decomposition of the active forces (Eq. 47), closed form", size=(12.0, 8.0))
    for i in range(3):
        ax[i, 0].plot(d.t, d.tau[:, i], color=F.LEG_COLOURS[i], label=r"total $\tau_i$")
        ax[i, 0].plot(d.t, d.terms.gravity[:, i], color=COLOURS["gravity"], ls="--", label=PART_LABELS["gravity"])
        F.label(ax[i, 0], "time t (s)" if i == 2 else None, f"joint {i + 1} force (N)", legend=False)
        for part in ("inertial", "coriolis", "stiffness"):
            ax[i, 1].plot(d.t, getattr(d.terms, part)[:, i], color=COLOURS[part], ls="-", label=PART_LABELS[part])
        F.label(ax[i, 1], "time t (s)" if i == 2 else None, f"joint {i + 1} force (N)", legend=False)
    F.legend_above(ax[0, 0], ncol=2)
    F.legend_above(ax[0, 1], ncol=3)
    return F.finish(fig, out_dir / "fig15_force_decomposition.png")


def _text(d: Decomposition) -> str:
    """Which parts carry the mean and the variation, worded from the numbers."""
    std = {p: float(d.std(p).max()) for p in PARTS}
    order = sorted(PARTS, key=std.get, reverse=True)
    ratio = std[order[0]] / std[order[-1]]
    return (
        f"The gravity part carries the mean, {d.terms.gravity.mean(0).sum():.3f} N summed over the joints (the "
        f"total weight is {d.weight:.3f} N). Ordered by their variation (largest standard deviation over the "
        f"joints): {', '.join(f'{p} {std[p]:.3g} N' for p in order)}; the {order[0]} part varies "
        f"{ratio:.0f} times more than the {order[-1]} part. The four parts add up to the "
        f"{d.reference} forces within {d.closure:.1e} N."
    )


def decomposition_section(out_dir: Path, params: Params) -> Section:
    """The parts of Eq. (47): inertial, Coriolis/centrifugal, gravity and stiffness forces."""
    d = decomposition(params)
    files = [_figure(out_dir, d)]
    rows, summary = [], {"max_abs_N": {}, "rms_N": {}, "mean_N": {}}
    for part in PARTS:
        x = getattr(d.terms, part)
        summary["max_abs_N"][part] = np.abs(x).max(0).tolist()
        summary["rms_N"][part] = np.sqrt((x * x).mean(0)).tolist()
        summary["mean_N"][part] = x.mean(0).tolist()
        rows.append((part, *(fmt(v) for v in np.abs(x).max(0)), *(fmt(v) for v in x.mean(0)),
                     *(fmt(v) for v in d.std(part))))
    md = [
        "## Decomposition of the forces (paper Sec. 4.2, Eq. 47)",
        "",
        F.markdown_image(files[0], "Total force and gravity part (left); inertial, Coriolis/centrifugal and "
                         "stiffness parts (right), per joint."),
        md_table(["part", "max abs 1 (N)", "max abs 2 (N)", "max abs 3 (N)", "mean 1 (N)", "mean 2 (N)", "mean 3 (N)",
                  "std 1 (N)", "std 2 (N)", "std 3 (N)"], rows),
        _text(d),
        "",
    ]
    return Section("\n".join(md), {"decomposition": summary}, tuple(files))
