r"""What a comparison starts from: the mechanism, read to the rounding level of its size, and its engines.

:func:`build_engines` makes the built-in engines by name from the registry
(:data:`closed_loop.engines.registry.ENGINES`) and the user models (``FILE.py:NAME``,
``package.module:NAME``, :func:`closed_loop.engines.user.load_user_model`), each factory called with
what its signature asks for (:func:`closed_loop.engines.user.make`).
"""

from __future__ import annotations

from collections.abc import Sequence

from closed_loop.engines.protocol import Engine, EngineError
from closed_loop.engines.registry import ENGINES, applicable
from closed_loop.engines.user import load_user_model, make
from closed_loop.errors import ClosedLoopError


def load_for_comparison(model_path, loops=None, loaded=None, **options):
    r"""The mechanism of ``model_path`` (as :func:`closed_loop.load_path`) assembled to the rounding level of its
    size: tolerance :math:`\max(10^{-15}, 16 \epsilon L)` m or rad, :math:`L` the largest distance of a frame from
    the world origin at the reference (a residual of 1e-13 m, the default, is already 1e-9 N
    through a 1e4 N/m spring). The default tolerance when the tighter one cannot be met there.
    ``loaded``: the mechanism already loaded from the file with the default tolerance, if the caller has it."""
    import numpy as np
    import pinocchio as pin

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


def build_engine(name: str, mech, model_path: str | None) -> Engine:
    """The built-in engine ``name`` of :data:`~closed_loop.engines.registry.ENGINES` for ``mech`` (loaded from
    ``model_path``), named as in the table; an error of its back end while it is built is an
    :class:`EngineError` naming it."""
    try:
        engine = make(ENGINES.factory(name), mech, model_path)
    except EngineError:
        raise
    except ClosedLoopError as exc:
        raise EngineError(f"{name}: {exc}") from None
    engine.name = name
    return engine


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
            engines.append(build_engine(name, mech, model_path))
        except EngineError as exc:
            if explicit:
                raise
            skipped[name] = str(exc)
    engines += [load_user_model(spec, mech, model_path) for spec in user_models]
    names_seen = [e.name for e in engines]
    if len(set(names_seen)) != len(names_seen):
        raise EngineError(f"an engine is named twice: {', '.join(names_seen)}")
    return engines, skipped
