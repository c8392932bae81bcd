r"""The error statistics of one quantity of one pair of engines: one record, one place for the formulas.

For values :math:`x^A_{kj}, x^B_{kj}` (sample k, component j) and :math:`e_{kj} = x^B_{kj} - x^A_{kj}`:

.. math::  \max_k |e_{kj}|,\quad \tfrac1n \textstyle\sum_k |e_{kj}|,\quad
           \sqrt{\tfrac1n \textstyle\sum_k e_{kj}^2}

per component (and the mean and RMS over every component), the worst sample
:math:`(k^*, j^*) = \arg\max |e_{kj}|` (a non-finite value counts as the worst) with both values there,
the scale :math:`\max_{kj}\max(|x^A_{kj}|, |x^B_{kj}|)` and the relative error
:math:`\max_{kj}|e_{kj}|` / scale. A component with a value that is not finite has NaN statistics, and
so has the worst error then. :class:`ErrorStatistics` is the one record of these formulas: ``closed-loop
compare`` (:mod:`.harness`) and any mechanism-specific comparison built on it read it, each writing it in
its own JSON.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def finite_or_none(x: float) -> float | None:
    """``x`` as a float, None when it is not finite (JSON has no NaN)."""
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class ErrorStatistics:
    """The statistics of ``b - a`` for values ``a``, ``b`` (n, k) of a quantity ``name`` in ``unit`` whose
    components are ``labels`` (module docstring)."""

    name: str
    unit: str
    labels: tuple[str, ...]
    max_abs: np.ndarray  #: per component (k,), NaN where a value is not finite
    mean_abs: np.ndarray  #: per component (k,)
    rms: np.ndarray  #: per component (k,)
    mean_abs_all: float  #: over every sample and component
    rms_all: float  #: over every sample and component
    worst_sample: int
    worst_index: int  #: the component of the worst error
    worst_values: tuple[float, float]  #: (a, b) there
    scale: float  #: the largest magnitude of either side (NaN if a value is not finite)
    finite: bool  #: every error is finite
    size: int  #: number of values compared (n k)

    @classmethod
    def of(cls, a: np.ndarray, b: np.ndarray, labels: tuple[str, ...], name: str = "", unit: str = "") -> ErrorStatistics:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        e = b - a
        abs_e = np.abs(e)
        finite = np.isfinite(abs_e)
        score = np.where(finite, abs_e, np.inf)  # a non-finite value is the worst disagreement
        k, j = np.unravel_index(int(np.argmax(score)), score.shape) if score.size else (0, 0)
        every = bool(finite.all())
        with np.errstate(all="ignore"):
            return cls(
                name, unit, tuple(labels),
                max_abs=np.where(finite.all(0), abs_e.max(0, initial=0.0), np.nan),
                mean_abs=abs_e.mean(0) if len(e) else np.zeros(e.shape[1]),
                rms=np.sqrt((e * e).mean(0)) if len(e) else np.zeros(e.shape[1]),
                mean_abs_all=float(abs_e.mean()) if e.size else 0.0,
                rms_all=float(np.sqrt((e * e).mean())) if e.size else 0.0,
                worst_sample=int(k), worst_index=int(j),
                worst_values=(float(a[k, j]), float(b[k, j])) if score.size else (0.0, 0.0),
                scale=float(np.max(np.maximum(np.abs(a), np.abs(b)))) if every and e.size else (0.0 if every else math.nan),
                finite=every, size=int(e.size),
            )

    @property
    def worst(self) -> float:
        r""":math:`\max_{k,j}|e_{kj}|` (NaN if a value was not finite; 0 when nothing is compared)."""
        return float(np.max(self.max_abs)) if self.max_abs.size else 0.0

    @property
    def worst_component(self) -> str:
        return self.labels[self.worst_index]

    @property
    def relative(self) -> float:
        """:attr:`worst` relative to :attr:`scale` (0 when both are 0, inf for an error on a zero scale)."""
        w = self.worst
        if not math.isfinite(w):
            return math.nan
        return w / self.scale if self.scale > 0 else (0.0 if w == 0 else math.inf)
