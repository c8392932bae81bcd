r"""Cross-check of engines on any closed-loop mechanism over its workspace (``closed-loop compare``).

:func:`build_engines` makes the built-in engines by name (:data:`ENGINES`: ``pinocchio``,
``pinocchio-constraint``, ``mujoco``, ``mujoco-file``, ``lagrange``) and the user models (``FILE.py:NAME``,
``package.module:NAME``, :func:`closed_loop.engines.protocol.load_user_model`); :mod:`.sampler` draws the
workspace samples; :func:`cross_check` evaluates every engine on them and compares every pair
(:mod:`.harness`), returning plain data (the JSON of ``closed-loop compare``).

A script compares engines so::

    import closed_loop
    from closed_loop.compare import build_engines, cross_check, load_for_comparison

    mech = load_for_comparison("fivebar.urdf")   # closed_loop.load_path, assembled to the rounding level
    engines, skipped = build_engines(mech, "fivebar.urdf", ["pinocchio", "mujoco"], ["my_model.py:model"])
    result = cross_check(mech, engines, samples=100, seed=0, tolerance=1e-10)
    print(result["passes"], result["pairs"][0]["quantities"]["inverse_dynamics"]["relative"])
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from closed_loop.engines.protocol import Engine, EngineError, load_user_model
from closed_loop.compare import harness
from closed_loop.compare.sampler import RCOND_MIN, Samples, sample
from closed_loop.compare.judged import judged
from closed_loop.compare.verdict import odd_one_out

sample_workspace = sample

#: the built-in engines, in their default order
ENGINES = ("pinocchio", "pinocchio-constraint", "mujoco", "mujoco-file", "lagrange")


def load_for_comparison(model_path, loops=None, loaded=None, **options):
    r"""The mechanism of ``model_path`` (as :func:`closed_loop.load_path`) assembled to the rounding level of its
    size: tolerance :math:`\max(10^{-15}, 16 \epsilon L)` m or rad, :math:`L` the largest distance of a frame from
    the world origin at the reference (a residual of 1e-13 m, the default, is already 1e-9 N
    through a 1e4 N/m spring). The default tolerance when the tighter one cannot be met there.
    ``loaded``: the mechanism already loaded from the file with the default tolerance, if the caller has it."""
    import numpy as np
    import pinocchio as pin

    from closed_loop.errors import ClosedLoopError
    from closed_loop.loaders.urdf import load_path

    mech = load_path(model_path, loops, **options) if loaded is None else loaded
    if "tolerance" in options:
        return mech
    pin.framesForwardKinematics(mech.physics.model, mech.physics.data, mech.q_reference)
    size = max((float(np.linalg.norm(f.translation)) for f in mech.physics.data.oMf), default=0.0)
    tight = max(1e-15, 16 * np.finfo(float).eps * size)
    if tight >= mech.numerics.tolerance:
        return mech
    try:
        return load_path(model_path, loops, tolerance=tight, **options)
    except ClosedLoopError:
        return mech


def applicable(mech, model_path: str | None) -> dict[str, str | None]:
    """Per built-in engine: None when it applies to ``mech`` (loaded from ``model_path``), else why not."""
    from closed_loop.engines.pinocchio import constraint_applies

    is_mjcf = model_path is not None and os.path.splitext(str(model_path))[1].lower() == ".xml"
    return {
        "pinocchio": None,
        "pinocchio-constraint": constraint_applies(mech),
        "mujoco": None,
        "mujoco-file": None if is_mjcf else "only for MJCF models (MuJoCo loads the file itself)",
        "lagrange": None,
    }


def _builtin(name: str, mech, model_path: str | None) -> Engine:
    if name == "lagrange":
        from closed_loop.engines.lagrange import LagrangeEngine

        return LagrangeEngine(mech)
    if name == "pinocchio":
        from closed_loop.engines.pinocchio import PinocchioEngine

        return PinocchioEngine(mech)
    if name == "pinocchio-constraint":
        from closed_loop.engines.pinocchio import PinocchioConstraintEngine

        return PinocchioConstraintEngine(mech)
    from closed_loop.mujoco import MujocoError
    from closed_loop.engines.mujoco import MujocoEngine, MujocoFileEngine

    try:
        return MujocoEngine(mech) if name == "mujoco" else MujocoFileEngine(model_path, mech)
    except MujocoError as exc:
        raise EngineError(f"{name}: {exc}") from None


def build_engines(mech, model_path: str | None, names: Sequence[str] | None = None,
                  user_models: Sequence[str] = ()) -> tuple[list[Engine], dict[str, str]]:
    """(engines, {engine: why it was left out}) for ``mech``: the built-in ``names`` (default: every one
    that applies; a named one that does not apply is an :class:`EngineError`), then the user models."""
    reasons = applicable(mech, model_path)
    engines: list[Engine] = []
    skipped: dict[str, str] = {}
    explicit = names is not None
    for name in ENGINES if names is None else names:
        if name not in reasons:
            raise EngineError(f"unknown engine {name!r} (choose from {', '.join(ENGINES)})")
        if reasons[name] is not None:
            if explicit:
                raise EngineError(f"engine {name} does not apply to this model: {reasons[name]}")
            skipped[name] = reasons[name]
            continue
        try:
            engines.append(_builtin(name, mech, model_path))
        except EngineError as exc:
            if explicit:
                raise
            skipped[name] = str(exc)
    sizes = (int(mech.split.ind_q.size), int(mech.split.ni), int(mech.split.na))
    engines += [load_user_model(spec, sizes) for spec in user_models]
    names_seen = [e.name for e in engines]
    if len(set(names_seen)) != len(names_seen):
        raise EngineError(f"an engine is named twice: {', '.join(names_seen)}")
    return engines, skipped


def cross_check(mech, engines: list[Engine], samples: int | Samples = 100, seed: int = 0, span: float = 0.3,
                velocity: float = 1.0, acceleration: float = 5.0, tolerance: float = 1e-9, jobs: int = 1,
                progress: Callable[[int], None] | None = None, skipped: dict[str, str] | None = None,
                keep_values: bool = False) -> dict[str, Any]:
    """Every pair of ``engines`` (at least two) on workspace samples of ``mech``: the JSON-ready result.

    ``samples``: a count for :func:`.sampler.sample` (with ``seed``, ``span`` m or rad, ``velocity``,
    ``acceleration`` per s and per s^2) or a :class:`Samples`. ``progress(k)`` is called after each block of k
    samples. A sample on which an engine raises (it cannot assemble there) is rejected for every engine and
    counted under ``"rejected_by_reason"`` as ``"ENGINE: cannot assemble"``. An engine that declares its own
    accuracy (``Capabilities.accuracy`` of an engine written against :class:`~closed_loop.engines.protocol.Engine`) has its pairs judged against it when it
    is above ``tolerance`` (said in the pair's quantities as ``"tolerance"`` and ``"tolerance_from"``).
    With ``keep_values`` the result also holds ``"_values"`` (per engine {quantity: (n, k) array})."""
    if len(engines) < 2:
        names = ", ".join(e.name for e in engines) or "none"
        raise EngineError(f"a comparison needs at least two engines, got {names}")
    if not isinstance(samples, Samples):
        samples = sample(mech, samples, seed, span, velocity, acceleration)
    from closed_loop.engines.pinocchio import positions_layout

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
    accuracies = [float(getattr(e.capabilities, "accuracy", 0.0)) for e in engines]
    pairs = harness.compare(names, values, qs, samples, tolerance, accuracies)
    judged(pairs, {e.name: e.capabilities.names() for e in engines}, [(q.key, q.name) for q in qs])
    out: dict[str, Any] = {
        "engines": names,
        "engine_details": {e.name: {"capabilities": list(e.capabilities.names()), "accuracy": acc,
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
    if keep_values:
        out["_values"] = dict(zip(names, values))
        out["_quantities"] = qs
        out["_samples"] = samples
    return out


#: the default tolerance of a comparison (relative; the closure residual: absolute, m or rad), for every model:
#: numerically over-constrained closures included, whose exact treatment every engine shares
#: (:mod:`closed_loop.projection`: the engines agree to ~1e-12 on the CAD SPMs)
DEFAULT_TOLERANCE = 1e-9


def over_constrained(mech) -> float:
    """The largest dropped singular value of the closure Jacobian at the reference relative to the largest one when
    the closures are numerically over-constrained (dependent rows not exactly consistent), else 0."""
    from closed_loop.structure import over_constraint

    return over_constraint(mech.singular_values, mech.split.rank)


def default_tolerance(mech) -> float:
    """:data:`DEFAULT_TOLERANCE`, whatever the model (over-constrained closures are no excuse)."""
    return DEFAULT_TOLERANCE


def notes(mech) -> list[str]:
    """What the reader of a verdict should know about the model itself (one sentence each): closures that are
    numerically over-constrained (dependent rows that are not exactly consistent, as a CAD export makes them),
    which every engine assembles on the same least-squares set, with its exact derivatives."""
    worst = over_constrained(mech)
    if not worst:
        return []
    return [f"the closures are numerically over-constrained (rows dependent only to {worst:.2g} of the largest "
            "singular value, as a CAD export makes them): no configuration closes every row; every engine "
            "assembles on the least-squares set U_r^T e = 0 and moves on it with its exact derivatives, the "
            "basis's motion included (on the CAD SPMs measured, the engines agree to ~1e-12)"]


__all__ = ["DEFAULT_TOLERANCE", "ENGINES", "Samples", "applicable", "build_engines",
           "cross_check", "default_tolerance", "load_for_comparison", "notes", "over_constrained", "sample",
           "sample_workspace"]
