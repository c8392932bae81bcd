r"""Side-by-side evaluation of two or more models on one sample set, every pair.

A *model* is an engine of :mod:`closed_loop`'s protocol (:class:`closed_loop.Engine`, such as
:func:`pps3_pin.engines.registry.get_model` makes): ``inverse_dynamics(qa, dqa, ddqa) -> tau`` and,
as its :class:`closed_loop.Capabilities` declare them, ``platform_pose(qa) -> (R, P)``,
``passive_joints(qa) -> qp``, ``mass_matrix(qa) -> M`` and ``forward_dynamics(qa, dqa, tau) -> ddqa``.
A quantity is compared when both models declare its operation. The quantities (:data:`QUANTITIES`)
are those of the 3PPS: three forces, the platform pose, three passive joints, a 3x3 mass matrix.

For a quantity the error of a pair is summarised per component, absolute, in the quantity's unit,
by :class:`closed_loop.compare.statistics.ErrorStatistics` (the maximum, mean and RMS of the error
and the worst sample), the record ``closed-loop compare`` reads too. Forward dynamics is
compared on :math:`\ddot q_a = FD(q_a,\dot q_a,\tau^A)`, every model fed the forces
of the first model A. :meth:`Comparison.passes` checks the worst error of a quantity against a
tolerance (default: the forces). :func:`compare` takes two models; :func:`compare_all` takes
several, evaluates each once and compares every pair (:class:`MultiComparison`, which passes
when every pair does).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from closed_loop import operation
from closed_loop.compare import harness
from closed_loop.compare.sampler import Samples
from closed_loop.compare.statistics import ErrorStatistics, finite_or_none
from comparisons.crosscheck.samplers import SampleSet


@dataclass(frozen=True)
class Quantity:
    """A compared output: ``call(model, qa, dqa, ddqa, tau_a)`` is the model's operation ``method`` (evaluated
    once per chunk even if several quantities read it), ``extract(raw) -> (n, k)`` the part compared."""

    name: str
    unit: str
    labels: tuple[str, ...]
    method: str
    call: Callable[[Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray], Any]
    extract: Callable[[Any], np.ndarray] = lambda raw: _flat(raw)


def _flat(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return x.reshape(x.shape[0], -1)


_IJ = tuple(f"{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))


def _pose(m, qa, dqa, ddqa, tau):
    return operation(m, "platform_pose")(qa)


#: The quantities compared, in report order; the first one is the forces.
QUANTITIES: tuple[Quantity, ...] = (
    Quantity("inverse dynamics", "N", ("tau1", "tau2", "tau3"), "inverse_dynamics",
             lambda m, qa, dqa, ddqa, tau: operation(m, "inverse_dynamics")(qa, dqa, ddqa)),
    Quantity("forward dynamics", "m/s^2", ("ddqa1", "ddqa2", "ddqa3"), "forward_dynamics",
             lambda m, qa, dqa, ddqa, tau: operation(m, "forward_dynamics")(qa, dqa, tau)),
    Quantity("mass matrix", "kg", tuple(f"M{ij}" for ij in _IJ), "mass_matrix",
             lambda m, qa, dqa, ddqa, tau: operation(m, "mass_matrix")(qa)),
    Quantity("platform rotation", "-", tuple(f"R{ij}" for ij in _IJ), "platform_pose", _pose,
             lambda raw: _flat(raw[0])),
    Quantity("platform position", "m", ("Px", "Py", "Pz"), "platform_pose", _pose, lambda raw: _flat(raw[1])),
    Quantity("passive joints", "m", ("qp1", "qp2", "qp3"), "passive_joints",
             lambda m, qa, dqa, ddqa, tau: operation(m, "passive_joints")(qa)),
)
FORCES = QUANTITIES[0].name
#: the accuracy bound of the cross-check on the forces, N ( 4; ``pps3 compare``'s default)
FORCE_TOLERANCE_N = 1e-9


def statistics(q: Quantity, a: np.ndarray, b: np.ndarray) -> ErrorStatistics:
    """The error statistics of ``b - a`` for the values ``a``, ``b`` (n, k) of quantity ``q``."""
    return ErrorStatistics.of(a, b, q.labels, q.name, q.unit)


def stats_dict(st: ErrorStatistics) -> dict[str, Any]:
    """The statistics of one quantity as the JSON of ``pps3 compare`` (per component, absolute, in its unit)."""
    return {
        "unit": st.unit,
        "components": list(st.labels),
        "max_abs": _floats(st.max_abs),
        "mean_abs": _floats(st.mean_abs),
        "rms": _floats(st.rms),
        "worst": _float(st.worst),
        "worst_sample": st.worst_sample,
        "worst_component": st.worst_component,
        "worst_values": {"a": _float(st.worst_values[0]), "b": _float(st.worst_values[1])},
    }


_float = finite_or_none  # JSON has no NaN


def _floats(x: np.ndarray) -> list[float | None]:
    return [_float(v) for v in np.asarray(x, dtype=float).ravel()]


class _Judged:
    """What both result types share: the verdict at a tolerance and the JSON text."""

    def _judged(self, out: dict[str, Any], tolerance: float | None) -> dict[str, Any]:
        if tolerance is not None:
            out["tolerance_N"] = tolerance
            out["passes"] = self.passes(tolerance)
        return out

    def to_json(self, tolerance: float | None = None) -> str:
        """The :meth:`to_dict` as indented JSON text (NaN and infinities written as null)."""
        return json.dumps(self.to_dict(tolerance), indent=2) + "\n"


@dataclass(frozen=True)
class Comparison(_Judged):
    """The outcome of :func:`compare`: error statistics per quantity and the sample set."""

    model_a: str
    model_b: str
    samples: SampleSet
    stats: dict[str, ErrorStatistics] = field(default_factory=dict)
    skipped: tuple[str, ...] = ()  #: quantities that one of the models does not provide
    values: dict[str, tuple[np.ndarray, np.ndarray]] | None = None  #: (A, B) values (n, k), if kept

    def worst(self, quantity: str = FORCES) -> float:
        """The largest absolute disagreement of ``quantity`` over samples and components."""
        return self.stats[quantity].worst

    def passes(self, tolerance: float, quantity: str = FORCES) -> bool:
        """True when ``worst(quantity) <= tolerance`` (False if any value was not finite)."""
        w = self.worst(quantity)
        return bool(math.isfinite(w) and w <= tolerance)

    def worst_sample(self, quantity: str = FORCES) -> dict[str, Any]:
        """The worst sample of ``quantity``: index, family and its ``qa, dqa, ddqa``."""
        k = self.stats[quantity].worst_sample
        s = self.samples
        return {"index": k, "family": str(s.family[k]), "qa": s.qa[k].tolist(), "dqa": s.dqa[k].tolist(),
                "ddqa": s.ddqa[k].tolist()}

    def to_dict(self, tolerance: float | None = None) -> dict[str, Any]:
        out: dict[str, Any] = {
            "model_a": self.model_a,
            "model_b": self.model_b,
            "error": "model_b - model_a",
            "n_samples": len(self.samples),
            "families": self.samples.families,
            "quantities": {name: {**stats_dict(st), "worst_sample_values": self.worst_sample(name)}
                           for name, st in self.stats.items()},
            "skipped": list(self.skipped),
        }
        return self._judged(out, tolerance)


def model_name(model: Any) -> str:
    return str(getattr(model, "name", type(model).__name__))


@dataclass(frozen=True)
class MultiComparison(_Judged):
    """The outcome of :func:`compare_all`: every pair of several models on one sample set.

    :attr:`pairs` holds one :class:`Comparison` per pair ``(i, j)``, ``i < j`` in the order of
    :attr:`models` (error = model j - model i).
    """

    models: tuple[str, ...]
    samples: SampleSet
    pairs: tuple[Comparison, ...]

    def pair(self, a: str, b: str) -> Comparison:
        """The comparison of models ``a`` and ``b`` (error b - a), in either order of the arguments."""
        for c in self.pairs:
            if (c.model_a, c.model_b) in ((a, b), (b, a)):
                return c
        raise KeyError(f"no pair {a} / {b} among {', '.join(self.models)}")

    def worst_pair(self, quantity: str = FORCES) -> Comparison:
        """The pair with the largest disagreement of ``quantity`` (a non-finite one counts as the largest)."""
        def score(c: Comparison) -> float:
            w = c.worst(quantity) if quantity in c.stats else 0.0
            return w if math.isfinite(w) else math.inf

        return max(self.pairs, key=score)

    def worst(self, quantity: str = FORCES) -> float:
        """The largest disagreement of ``quantity`` over every pair, samples and components."""
        return self.worst_pair(quantity).worst(quantity)

    def passes(self, tolerance: float, quantity: str = FORCES) -> bool:
        """True when every pair passes (:meth:`Comparison.passes`)."""
        return all(c.passes(tolerance, quantity) for c in self.pairs)

    def to_dict(self, tolerance: float | None = None) -> dict[str, Any]:
        worst = self.worst_pair()
        out: dict[str, Any] = {
            "models": list(self.models),
            "pairs": [{"name": f"{c.model_b} - {c.model_a}", **c.to_dict(tolerance)} for c in self.pairs],
            "error": "model_b - model_a",
            "n_samples": len(self.samples),
            "families": self.samples.families,
            "worst_pair": f"{worst.model_b} - {worst.model_a}",
            "worst_force_N": _float(worst.worst()),
        }
        return self._judged(out, tolerance)


def _general(q: Quantity, raw: Callable) -> harness.Quantity:
    """The 3PPS quantity ``q`` as a quantity of the general harness (absolute errors, the model's operation
    ``q.method``, read through ``raw``: once per block of samples and operation)."""
    return harness.Quantity(q.name, q.name, q.unit, q.labels, relative=False, needs=q.method,
                            call=lambda engine, samples, tau: q.extract(raw(engine, q, samples, tau)))


def _once_per_block() -> Callable:
    """``raw(model, q, block, tau)``: ``q.call`` of the model on the block, computed once per block and operation
    (the platform's rotation and position are one call)."""
    kept: dict[tuple[int, str], tuple[Any, Any]] = {}

    def raw(model: Any, q: Quantity, samples: Any, tau: np.ndarray) -> Any:
        got = kept.get((id(model), q.method))
        if got is None or got[0] is not samples:
            got = (samples, q.call(model, samples.q, samples.dq, samples.ddq, tau))
            kept[(id(model), q.method)] = got
        return got[1]

    return raw


def compare_all(
    models: list[tuple[str, Any]],
    samples: SampleSet,
    quantities: tuple[Quantity, ...] = QUANTITIES,
    chunk: int = 500,
    progress: Callable[[int], None] | None = None,
    keep_values: bool = False,
    forces: np.ndarray | None = None,
) -> MultiComparison:
    """Evaluate every model of ``models`` (``(name, model)`` pairs, at least two) once on ``samples``,
    in chunks of ``chunk`` samples, and compare every pair.

    The evaluation is that of the general cross-check (:func:`closed_loop.compare.harness.run`, every model an
    engine of its protocol); the statistics are :class:`~closed_loop.compare.statistics.ErrorStatistics`,
    absolute, in the quantities' units.
    Forward dynamics is evaluated by every model on the same forces: ``forces`` (n, 3) N if given,
    else the first model's inverse dynamics (so the pair of models 0 and j is exactly
    :func:`compare` of them). ``progress(k)`` is called after each chunk with the number of samples
    it held; ``keep_values`` keeps each pair's values (``Comparison.values``).
    """
    if len(models) < 2:
        raise ValueError(f"compare_all needs at least two models, got {len(models)}")
    engines = [m for _, m in models]
    raw = _once_per_block()
    general = tuple(_general(q, raw) for q in quantities)
    tau = None if forces is None else _flat(forces)
    block = Samples(samples.qa, samples.dqa, samples.ddqa, tau=tau)
    values, _ = harness.run(engines, general, 3, block, 1, progress, block=chunk)
    has = [[q.method in e.capabilities for q in quantities] for e in engines]

    def joined(i: int, q: Quantity) -> np.ndarray:
        return values[i].get(q.name, np.zeros((0, len(q.labels))))

    pairs = []
    for i in range(len(engines)):
        for j in range(i + 1, len(engines)):
            present = [q for k, q in enumerate(quantities) if has[i][k] and has[j][k]]
            stats, kept = {}, {}
            for q in present:
                a, b = joined(i, q), joined(j, q)
                stats[q.name] = statistics(q, a, b)
                kept[q.name] = (a, b)
            pairs.append(Comparison(models[i][0], models[j][0], samples, stats,
                                    tuple(q.name for q in quantities if q not in present),
                                    kept if keep_values else None))
    return MultiComparison(tuple(name for name, _ in models), samples, tuple(pairs))


def compare(
    model_a: Any,
    model_b: Any,
    samples: SampleSet,
    quantities: tuple[Quantity, ...] = QUANTITIES,
    chunk: int = 500,
    progress: Callable[[int], None] | None = None,
    names: tuple[str, str] | None = None,
    keep_values: bool = False,
) -> Comparison:
    """Evaluate both models on ``samples`` in chunks of ``chunk`` samples and compare them
    (:func:`compare_all` of the two; forward dynamics fed model A's forces).

    ``progress(k)`` is called after each chunk with the number of samples it held;
    ``names`` labels the models (default: their ``name`` attribute or class name);
    ``keep_values`` keeps both models' values (``Comparison.values``).
    """
    name_a, name_b = names if names is not None else (model_name(model_a), model_name(model_b))
    return compare_all([(name_a, model_a), (name_b, model_b)], samples, quantities, chunk, progress,
                       keep_values).pairs[0]


def table_rows(result: Comparison) -> list[tuple[str, ...]]:
    """Rows (quantity, unit, component, max, mean, RMS error): one per component for
    quantities of up to 3 components, one summary row (max of the maxima, mean of the
    means, RMS over all components) for the matrices."""
    rows = []
    for st in result.stats.values():
        if len(st.labels) <= 3:
            for j, label in enumerate(st.labels):
                rows.append((st.name, st.unit, label, *(f"{x[j]:.3e}" for x in (st.max_abs, st.mean_abs, st.rms))))
        else:
            agg = (np.max(st.max_abs), np.mean(st.mean_abs), np.sqrt(np.mean(st.rms**2)))
            rows.append((st.name, st.unit, f"all {len(st.labels)}", *(f"{x:.3e}" for x in agg)))
    return rows


def format_table(result: Comparison) -> str:
    """:func:`table_rows` as an aligned plain-text table with a header."""
    rows = [("quantity", "unit", "component", "max |err|", "mean |err|", "rms err"), *table_rows(result)]
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) if c < 3 else cell.rjust(w) for c, (cell, w) in enumerate(zip(r, widths)))
             for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
