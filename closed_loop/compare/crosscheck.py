r"""Every pair of engines on the workspace samples of a mechanism: :func:`cross_check`, the JSON-ready verdict.

:func:`evaluate_pairs` evaluates every engine on the samples (a sample an engine cannot evaluate is
rejected for every engine) and compares every pair (:mod:`.harness`); it returns a
:class:`CrossCheck`: the verdict as plain data (the JSON of ``closed-loop compare``) and, typed beside
it, the values it was computed from (for ``--errors``, :meth:`CrossCheck.errors_table`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from closed_loop.compare import harness
from closed_loop.compare.judged import judged
from closed_loop.compare.sampler import RCOND_MIN, Samples, sample
from closed_loop.compare.tolerance import notes
from closed_loop.compare.verdict import odd_one_out
from closed_loop.engines.placements import positions_layout
from closed_loop.engines.protocol import QUANTITY_METHODS, Engine, EngineError


@dataclass(frozen=True)
class CrossCheck:
    """The outcome of :func:`evaluate_pairs`: ``result`` (the JSON-ready verdict, :func:`cross_check`), and the
    accepted ``samples``, the ``quantities`` and per engine (by name) its ``values`` {quantity key: (n, k)}."""

    result: dict[str, Any]
    samples: Samples
    quantities: tuple[harness.Quantity, ...]
    values: dict[str, dict[str, np.ndarray]]

    def errors_table(self, *coordinate_names) -> tuple[list[str], np.ndarray]:
        """:func:`.harness.per_sample_errors` of the engines in the result's order (``--errors FILE.csv``), with
        the mechanism's ``coordinate_names`` (its independent positions' names, ...)."""
        names = self.result["engines"]
        return harness.per_sample_errors(names, [self.values[n] for n in names], self.quantities, self.samples,
                                         *coordinate_names)


def evaluate_pairs(mech, engines: list[Engine], samples: int | Samples = 100, seed: int = 0, span: float = 0.3,
                   velocity: float = 1.0, acceleration: float = 5.0, tolerance: float = 1e-9, jobs: int = 1,
                   progress: Callable[[int], None] | None = None,
                   skipped: dict[str, str] | None = None) -> CrossCheck:
    """Every pair of ``engines`` (at least two) on workspace samples of ``mech`` (see :func:`cross_check`)."""
    if len(engines) < 2:
        names = ", ".join(e.name for e in engines) or "none"
        raise EngineError(f"a comparison needs at least two engines, got {names}")
    if not isinstance(samples, Samples):
        samples = sample(mech, samples, seed, span, velocity, acceleration)
    qs = harness.quantities(mech, positions_layout(mech)[0])
    values, seconds, reasons = harness.run(engines, qs, mech.split.na, samples, jobs, progress, reject=True)
    rejected = dict(samples.rejected)
    for why in reasons:
        if why is not None:
            rejected[why] = rejected.get(why, 0) + 1
    keep = np.array([why is None for why in reasons], dtype=bool)
    if not keep.any():
        tried = ", ".join(f"{v} {k}" for k, v in sorted(rejected.items()))
        raise EngineError(f"no sample can be evaluated by every engine ({tried})")
    if not keep.all():
        values = [{key: v[keep] for key, v in per.items()} for per in values]
        samples = Samples(samples.q[keep], samples.dq[keep], samples.ddq[keep], rejected,
                          None if samples.tau is None else samples.tau[keep])
    names = [e.name for e in engines]
    accuracies = [e.capabilities.accuracy for e in engines]
    pairs = harness.compare(names, values, qs, samples, tolerance, accuracies)
    judged(pairs, {e.name: e.capabilities.names() for e in engines}, [(q.key, q.name) for q in qs])
    out: dict[str, Any] = {
        "engines": names,
        "engine_details": {e.name: {"capabilities": [n for n in e.capabilities.names() if n in QUANTITY_METHODS],
                                    "accuracy": acc,
                                    "cost_s_per_sample": float(s / len(keep))}
                           for e, s, acc in zip(engines, seconds, accuracies)},
        "skipped_engines": dict(skipped or {}),
        "independent": list(mech.independent_q_names),
        "samples": {"accepted": len(samples), "seed": seed, "span": span, "velocity": velocity,
                    "acceleration": acceleration, "rcond_min": RCOND_MIN},
        "rejected": int(sum(rejected.values())),
        "rejected_by_reason": rejected,
        "tolerance": tolerance,
        "error": "engine b - engine a; relative = max |error| / max |value| over the samples",
        "pairs": pairs,
        "passes": all(p["passes"] for p in pairs),
        "odd_one_out": odd_one_out(pairs, {n for n, a in zip(names, accuracies) if a > tolerance}),
        "notes": notes(mech) + [e.note for e in engines if getattr(e, "note", None)],
    }
    return CrossCheck(out, samples, qs, dict(zip(names, values)))


def cross_check(mech, engines: list[Engine], samples: int | Samples = 100, seed: int = 0, span: float = 0.3,
                velocity: float = 1.0, acceleration: float = 5.0, tolerance: float = 1e-9, jobs: int = 1,
                progress: Callable[[int], None] | None = None,
                skipped: dict[str, str] | None = None) -> dict[str, Any]:
    """Every pair of ``engines`` (at least two) on workspace samples of ``mech``: the JSON-ready result.

    ``samples``: a count for :func:`.sampler.sample` (with ``seed``, ``span`` m or rad, ``velocity``,
    ``acceleration`` per s and per s^2) or a :class:`Samples`. ``progress(k)`` is called after each block of k
    samples. A sample on which an engine raises (it cannot assemble there) is rejected for every engine and
    counted under ``"rejected_by_reason"`` as ``"ENGINE: cannot assemble"``. An engine that declares its own
    accuracy (:attr:`Capabilities.accuracy <closed_loop.engines.protocol.Capabilities>`) has its pairs judged
    against it when it is above ``tolerance`` (said in the pair's quantities as ``"tolerance"`` and
    ``"tolerance_from"``). :func:`evaluate_pairs` gives the values beside it."""
    return evaluate_pairs(mech, engines, samples, seed, span, velocity, acceleration, tolerance, jobs, progress,
                          skipped).result
