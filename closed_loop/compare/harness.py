r"""Every pair of engines on the same samples: per quantity the error statistics and a verdict.

Each engine (:class:`~closed_loop.engines.protocol.Engine`) is evaluated once per sample on what its
:class:`~closed_loop.engines.protocol.Capabilities` declare: inverse dynamics :math:`\tau_i`, forward
dynamics :math:`\ddot q_i` under the actuator forces of the *first* engine's inverse dynamics
(:math:`\tau_a` = the actuated columns of its :math:`\tau_i`), the reduced mass matrix, the
dependent positions and the closure residual. For a pair (A, B) and a quantity, the error
B - A is summarised by :class:`~closed_loop.compare.statistics.ErrorStatistics` (per component
the maximum, mean and RMS, the worst sample with its coordinates, the *relative* error: the
largest one over the quantity's scale on the samples). A pair passes a quantity when its relative error is at
most the tolerance (the closure residual, which is zero for exact engines, is judged by its
absolute error in m or rad); it passes when every quantity does. A non-finite value fails.

Forward dynamics is judged in force where a mass matrix is known (either engine's, the first's
if both): :math:`\ddot q = \tilde M^{-1}(\tau - h)` amplifies errors of the order of rounding in
:math:`\tilde M` and :math:`h` by up to the condition number of :math:`\tilde M` (1e6 and more on a
mechanism with light links beside heavy ones, such as a rod's spin beside a motor arm), so two
engines right to rounding differ in acceleration by that much. The generalized force that the
difference amounts to, :math:`\tilde M(\ddot q^B - \ddot q^A)` relative to the largest force of the
pair's inverse dynamics, is at the level of the inverse dynamics' error instead, and it is what the
verdict uses (``"judged": "force_equivalent"``; the acceleration errors and
``mass_matrix_condition_max`` stay in the statistics). A wrong model is caught either way: an
inertia 1 % off moves that force by about 1 %.

Work is split over ``jobs`` processes by contiguous blocks of samples (:mod:`.workers`, forked:
each process has the parent's engines); each sample is evaluated
on its own, so the numbers do not depend on ``jobs``. Cost: per engine, the seconds of its calls
divided by the number of samples.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from closed_loop.compare.sampler import Samples
from closed_loop.compare.statistics import ErrorStatistics, finite_or_none
from closed_loop.engines.protocol import Engine, UserModelError, operation
from closed_loop.errors import AssemblyError, ClosedLoopError

#: how each operation of the protocol is called on a block of samples (``tau``: the actuator forces)
_PROTOCOL: dict[str, Callable[[Any, Samples, np.ndarray], Any]] = {
    "inverse_dynamics": lambda e, s, tau: operation(e, "inverse_dynamics")(s.q, s.dq, s.ddq),
    "forward_dynamics": lambda e, s, tau: operation(e, "forward_dynamics")(s.q, s.dq, tau),
    "mass_matrix": lambda e, s, tau: operation(e, "mass_matrix")(s.q),
    "dependent_positions": lambda e, s, tau: operation(e, "dependent_positions")(s.q),
    "closure_residual": lambda e, s, tau: operation(e, "closure_residual")(s.q),
}


@dataclass(frozen=True)
class Quantity:
    """A compared output: key, name, unit, component labels and how its verdict is judged.

    ``needs``: the capability an engine must declare (default ``key``, one of
    :data:`~closed_loop.engines.protocol.QUANTITY_METHODS`, or a mechanism-specific operation it declares);
    ``call(engine, samples, tau_a) -> values``: how it is computed (default: the protocol's method ``key``)."""

    key: str
    name: str
    unit: str
    labels: tuple[str, ...]
    relative: bool = True
    needs: str | None = None
    call: Callable[[Any, Samples, np.ndarray], Any] | None = None

    @property
    def capability(self) -> str:
        return self.key if self.needs is None else self.needs

    def evaluate(self, engine, samples: Samples, tau_a: np.ndarray) -> Any:
        return (_PROTOCOL[self.key] if self.call is None else self.call)(engine, samples, tau_a)


def quantities(mech, dependent_labels: tuple[str, ...]) -> tuple[Quantity, ...]:
    """The quantities of mechanism ``mech`` in :data:`~closed_loop.engines.protocol.QUANTITY_METHODS` order (the
    dependent positions as body placements, :func:`closed_loop.engines.placements.placement_layout`)."""
    ind = tuple(mech.independent_coordinates)
    return (
        Quantity("inverse_dynamics", "inverse dynamics", "N or N m", tuple(f"tau_{c}" for c in ind)),
        Quantity("forward_dynamics", "forward dynamics", "m/s^2 or rad/s^2", tuple(f"ddq_{c}" for c in ind)),
        Quantity("mass_matrix", "reduced mass matrix", "kg, kg m or kg m^2",
                 tuple(f"M_{a}_{b}" for a in ind for b in ind)),
        Quantity("dependent_positions", "dependent positions (bodies' centres of mass and inertia)", "m or m^2",
                 dependent_labels),
        Quantity("closure_residual", "closure residual", "m or rad", ("residual",), relative=False),
    )


def evaluated(engines: list[Engine], qs: tuple[Quantity, ...]) -> list[list[bool]]:
    """Per engine and quantity: whether it is evaluated (the engine declares it, and another engine too)."""
    has = [[q.capability in e.capabilities for q in qs] for e in engines]
    return [[h[k] and sum(o[k] for o in has) >= 2 for k in range(len(qs))] for h in has]


def evaluate(engines: list[Engine], samples: Samples, na: int,
             qs: tuple[Quantity, ...]) -> tuple[list[dict[str, np.ndarray]], np.ndarray]:
    """(per engine {quantity key: values (n, k)}, seconds per engine) of every engine on ``samples``; an
    engine that fails on a sample raises (:func:`evaluate_rejecting` gives per-sample verdicts instead).

    Forward dynamics is fed ``samples.tau`` when given, else the actuated columns (the first ``na``) of the
    first engine's inverse dynamics."""
    values, seconds, _ = _evaluate(engines, samples, na, qs, False)
    return values, seconds


def evaluate_rejecting(engines: list[Engine], samples: Samples, na: int, qs: tuple[Quantity, ...]):
    """As :func:`evaluate`, plus per sample None or why it is rejected: ``"ENGINE: cannot assemble"`` (or
    ``"ENGINE: cannot evaluate"``) when that engine raises a :class:`~closed_loop.errors.ClosedLoopError`
    on it (a user model's error still ends the run). A rejected sample's values are NaN."""
    return _evaluate(engines, samples, na, qs, True)


def _reason(engine: Engine, exc: ClosedLoopError) -> str:
    """Why a sample is rejected, by the type of the error: an :class:`~closed_loop.errors.AssemblyError` (every
    engine's failure to close the loops there is one) or any other error of the engine."""
    return f"{engine.name}: {'cannot assemble' if isinstance(exc, AssemblyError) else 'cannot evaluate'}"


def _call(q: Quantity, eng: Engine, samples: Samples, tau_a: np.ndarray, reasons: list | None) -> np.ndarray:
    """The values (n, k) of ``q`` on ``eng``; with ``reasons``, after a failure of the block, sample by sample:
    a failing sample gets NaN and its reason."""
    n = len(samples)
    try:
        return np.asarray(q.evaluate(eng, samples, tau_a), dtype=float).reshape(n, -1)
    except UserModelError:
        raise
    except ClosedLoopError:
        if reasons is None:
            raise
    rows = []
    for k in range(n):
        try:
            rows.append(np.asarray(q.evaluate(eng, samples[k : k + 1], tau_a[k : k + 1]), dtype=float).ravel())
        except UserModelError:
            raise
        except ClosedLoopError as exc:
            reasons[k] = reasons[k] or _reason(eng, exc)
            rows.append(None)
    width = max((r.size for r in rows if r is not None), default=len(q.labels))
    return np.array([np.full(width, np.nan) if r is None else r for r in rows]).reshape(n, width)


def _evaluate(engines: list[Engine], samples: Samples, na: int, qs: tuple[Quantity, ...], catch: bool):
    n = len(samples)
    values: list[dict[str, np.ndarray]] = [{} for _ in engines]
    seconds = np.zeros(len(engines))
    reasons: list[str | None] = [None] * n
    catching = reasons if catch else None
    first_tau = None
    if samples.tau is not None:
        tau_a = np.asarray(samples.tau, dtype=float).reshape(n, -1)
    else:
        start = time.perf_counter()
        first_tau = _call(Quantity("inverse_dynamics", "", "", ()), engines[0], samples, np.zeros((n, na)), catching)
        seconds[0] += time.perf_counter() - start
        tau_a = np.nan_to_num(first_tau.reshape(n, -1)[:, :na])  # a rejected sample's forces: any finite ones
    for i, (eng, wanted) in enumerate(zip(engines, evaluated(engines, qs))):
        for q, want in zip(qs, wanted):
            if not want:
                continue
            if i == 0 and first_tau is not None and q.key == "inverse_dynamics" and q.call is None:
                out = first_tau
            else:
                start = time.perf_counter()
                out = _call(q, eng, samples, tau_a, catching)
                seconds[i] += time.perf_counter() - start
            values[i][q.key] = out
    return values, seconds, reasons


def run(engines: list[Engine], qs: tuple[Quantity, ...], na: int, samples: Samples, jobs: int = 1,
        progress: Callable[[int], None] | None = None, block: int | None = None, reject: bool = False,
        ) -> tuple:
    """:func:`evaluate` over blocks of ``block`` samples (default: at most 64, four blocks per process), in
    this process (``jobs`` = 1) or ``jobs`` worker processes; ``progress(k)`` after each block of k samples.
    Results in sample order: (values, seconds); with ``reject`` (values, seconds, per sample None or the
    reason it is rejected), as :func:`evaluate_rejecting`."""
    n = len(samples)
    size = block or max(1, min(64, math.ceil(n / (4 * max(1, jobs)))))
    blocks = [samples[s : s + size] for s in range(0, n, size)] or [samples]
    parts = []
    if jobs <= 1 or len(blocks) == 1:
        for b in blocks:
            parts.append(_evaluate(engines, b, na, qs, reject))
            if progress is not None:
                progress(len(b))
    else:
        from closed_loop.compare.workers import map_blocks

        parts = map_blocks(lambda job: _evaluate(engines, job, na, qs, reject), blocks, jobs,
                           None if progress is None else (lambda k: progress(len(blocks[k]))))
    values = [{key: np.concatenate([p[0][i][key] for p in parts]) for key in parts[0][0][i]}
              for i in range(len(engines))]
    seconds = sum(p[1] for p in parts)
    return (values, seconds, [r for p in parts for r in p[2]]) if reject else (values, seconds)


_f = finite_or_none


def force_equivalent(a: np.ndarray, b: np.ndarray, mass: np.ndarray, forces: np.ndarray) -> dict[str, Any]:
    r"""How far apart two forward dynamics are in force: :math:`\tilde M_k (\ddot q^B_k - \ddot q^A_k)` (n, ni),
    ``mass`` (n, ni*ni) the reduced mass matrices :math:`\tilde M_k`, relative to the largest generalized
    force of the pair's inverse dynamics ``forces`` (n, ni): the generalized force that would explain the
    difference of accelerations (module docstring)."""
    n, ni = a.shape
    M = mass.reshape(n, ni, ni)
    f = np.einsum("kij,kj->ki", M, b - a)
    scale = float(np.abs(forces).max(initial=0.0))
    worst = float(np.abs(f).max(initial=0.0))
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(M) if n and ni else np.ones(n)
    relative = worst / scale if scale > 0 else (0.0 if worst == 0 else math.inf)
    return {"max_abs": _f(worst), "unit": "N or N m", "scale": _f(scale), "relative": _f(relative),
            "mass_matrix_condition_max": _f(float(np.max(cond, initial=1.0)))}


def pair_stats(q: Quantity, a: np.ndarray, b: np.ndarray, samples: Samples, tolerance: float,
               bound: tuple[float, str] | None = None, force: dict[str, Any] | None = None) -> dict[str, Any]:
    """The statistics of one quantity of one pair (:class:`~closed_loop.compare.statistics.ErrorStatistics`) and
    its verdict, as plain data. ``bound`` = (accuracy, engine): a relative quantity is judged against
    max(tolerance, accuracy), the accuracy an engine declares. ``force`` (:func:`force_equivalent`, forward
    dynamics only): the quantity is judged by its relative error in force instead of in acceleration."""
    st = ErrorStatistics.of(a, b, q.labels, q.name, q.unit)
    out: dict[str, Any] = {"unit": q.unit, "components": list(q.labels)}
    if not st.size:
        return {**out, "max_abs": 0.0, "relative": 0.0, "passes": True, "judged": "relative" if q.relative else "absolute"}
    relative = st.relative
    measure = _f(relative if q.relative else st.worst)
    if force is not None:  # (None when not finite: then it fails)
        measure = force["relative"]
        out["force_equivalent"] = force
    limit = tolerance
    if q.relative and bound is not None and bound[0] > tolerance:
        limit = bound[0]
        out["tolerance"] = limit
        out["tolerance_from"] = f"the accuracy {bound[1]} declares ({bound[0]:g} relative)"
    k = st.worst_sample
    out.update({
        "max_abs_per_component": [_f(x) for x in st.max_abs],
        "mean_abs_per_component": [_f(x) for x in st.mean_abs],
        "rms_per_component": [_f(x) for x in st.rms],
        "max_abs": _f(st.worst), "mean_abs": _f(st.mean_abs_all), "rms": _f(st.rms_all),
        "scale": _f(st.scale), "relative": _f(relative),
        "judged": ("force_equivalent" if force is not None else "relative") if q.relative else "absolute",
        "passes": bool(st.finite and measure is not None and measure <= limit),
        "worst": {"sample": k, "component": st.worst_component, "a": _f(st.worst_values[0]),
                  "b": _f(st.worst_values[1]), "q": samples.q[k].tolist(), "dq": samples.dq[k].tolist(),
                  "ddq": samples.ddq[k].tolist()},
    })
    return out


def compare(names: list[str], values: list[dict[str, np.ndarray]], qs: tuple[Quantity, ...], samples: Samples,
            tolerance: float, accuracies: list[float] | None = None) -> list[dict[str, Any]]:
    """Every pair (i < j, error = engine j - engine i): ``{"engines", "error", "quantities", "passes"}``.
    ``accuracies``: per engine the relative accuracy it declares (:class:`~closed_loop.engines.protocol.Capabilities`);
    a pair's relative quantities are judged against the larger of the tolerance and the pair's accuracies."""
    acc = list(accuracies) if accuracies is not None else [0.0] * len(names)
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            k = i if acc[i] >= acc[j] else j
            bound = (acc[k], names[k]) if acc[k] > 0 else None
            stats = {q.key: pair_stats(q, values[i][q.key], values[j][q.key], samples, tolerance, bound,
                                       _force(q, values[i], values[j]))
                     for q in qs if q.key in values[i] and q.key in values[j]}
            pairs.append({"engines": [names[i], names[j]], "error": f"{names[j]} - {names[i]}", "quantities": stats,
                          "passes": all(s["passes"] for s in stats.values())})
    return pairs


def _force(q: Quantity, a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, Any] | None:
    """:func:`force_equivalent` of forward dynamics for a pair whose engines give a mass matrix and inverse
    dynamics (the first engine's, else the second's), else None (judged in acceleration)."""
    if q.key != "forward_dynamics" or q.call is not None:
        return None
    mass = a.get("mass_matrix", b.get("mass_matrix"))
    forces = [x["inverse_dynamics"] for x in (a, b) if "inverse_dynamics" in x]
    if mass is None or not forces or not np.isfinite(mass).all():
        return None
    return force_equivalent(a[q.key], b[q.key], mass, np.concatenate(forces))


def per_sample_errors(names, values, qs, samples: Samples, q_names, v_names=None) -> tuple[list[str], np.ndarray]:
    """(header, rows (n, k)): per sample its independent positions, velocities and accelerations (``v_names``: the
    velocity coordinates, default those of ``q_names``) and, per pair and quantity, the largest absolute error over
    the components (for ``--errors FILE.csv``)."""
    header, cols = ["sample"], [np.arange(len(samples), dtype=float)[:, None]]
    v_names = q_names if v_names is None else v_names
    header += [f"q_{c}" for c in q_names] + [f"dq_{c}" for c in v_names] + [f"ddq_{c}" for c in v_names]
    cols += [samples.q, samples.dq, samples.ddq]
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            for q in qs:
                if q.key in values[i] and q.key in values[j]:
                    e = np.abs(values[j][q.key] - values[i][q.key])
                    header.append(f"{q.key}: {names[j]} - {names[i]}")
                    cols.append(e.max(1, initial=0.0)[:, None])
    return header, np.hstack(cols)
