r"""The cross-check of ``closed-loop compare`` as an assertion for your own test suite (pytest or any other).

::

    from closed_loop.testing import assert_cross_check

    def test_my_closed_form():
        assert_cross_check("fivebar.urdf", user_model="fivebar_closed_form.py:model", samples=50,
                           tolerance=1e-10)

:func:`assert_cross_check` loads the model file (:func:`closed_loop.compare.load_for_comparison`), builds the
engines (:func:`closed_loop.compare.build_engines`: the built-in ones that apply, or those named, and your
models), evaluates every pair on the same workspace samples (:func:`closed_loop.compare.cross_check`) and
returns that result, the JSON of ``closed-loop compare``, when every pair passes. Otherwise it raises
:class:`CrossCheckFailure` (an ``AssertionError``), whose message has one paragraph per failing pair and
quantity: the pair, the quantity, the figure the verdict judges (the relative error; forward dynamics in
force, :math:`\tilde M (\ddot q_b - \ddot q_a)` relative to the largest inverse-dynamics force, where a mass
matrix is known; the closure residual absolute) beside its tolerance, and the worst sample with its
coordinates, named by the independent coordinates of the model::

    examples/fivebar_closed_form.py:model_inertia_off - pinocchio: inverse dynamics 1.74e-04 relative > 1e-10
      worst: sample 8, tau_motor_1 = -0.0903641383 (pinocchio) vs -0.0904023661 (examples/...:model_inertia_off),
      error -3.82e-05 N or N m
      at q_motor_1=0.218, q_motor_2=0.0249; dq_motor_1=-0.0993, dq_motor_2=0.593; ddq_motor_1=-3.51, ddq_motor_2=4.73

The verdict is the command's own (each quantity's ``"passes"``, judged as its ``"judged"`` field says), so a test
and ``closed-loop compare`` with the same arguments cannot disagree.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["CrossCheckFailure", "assert_cross_check", "judged_figure"]

#: how each quantity reads in a message
QUANTITY_NAMES = {"inverse_dynamics": "inverse dynamics", "forward_dynamics": "forward dynamics",
                  "mass_matrix": "mass matrix", "dependent_positions": "dependent positions",
                  "closure_residual": "closure residual"}


class CrossCheckFailure(AssertionError):
    """A pair of engines disagrees beyond the tolerance. ``result``: the whole comparison (the JSON of
    ``closed-loop compare``); ``failures``: (pair name, quantity key, the quantity's record) of each failure."""

    def __init__(self, message: str, result: dict[str, Any], failures: list[tuple[str, str, dict[str, Any]]]):
        super().__init__(message)
        self.result, self.failures = result, failures


def judged_figure(quantity: dict[str, Any]) -> tuple[float, str]:
    """(the figure a quantity's verdict judges, how it reads): the relative error, the relative error in force of
    forward dynamics (``"judged": "force_equivalent"``) or the absolute error (``"absolute"``)."""
    how = quantity.get("judged", "relative")
    if how == "force_equivalent":
        return float(quantity["force_equivalent"]["relative"]), "relative in force"
    if how == "absolute":
        return float(quantity["max_abs"]), quantity.get("unit", "")
    return float(quantity["relative"]), "relative"


def assert_cross_check(model: str | Path, user_model: Any = None, *, engines: Sequence[str] | None = None,
                       samples: int = 50, seed: int = 0, tolerance: float | None = None,
                       loops: str | Path | None = None, span: float = 0.3, velocity: float = 1.0,
                       acceleration: float = 5.0) -> dict[str, Any]:
    """Cross-check the engines of ``model`` (a ``.urdf`` with its sidecar, or ``loops``; an MJCF ``.xml``) and your
    models on ``samples`` workspace samples (``seed``, ``span`` m or rad, ``velocity`` and ``acceleration`` per s
    and per s^2, as ``closed-loop compare``); the result when every pair passes, else :class:`CrossCheckFailure`.

    ``user_model``: a spec ``"FILE.py:NAME"`` / ``"package.module:NAME"`` (loaded as ``--model`` loads it), an
    object with ``inverse_dynamics(q, dq, ddq)`` (and optionally ``forward_dynamics``, ``mass_matrix``), or a list
    of them. ``engines``: the built-in engines to compare (default: every one that applies). ``tolerance``:
    relative (the closure residual: absolute, m or rad); default that of ``closed-loop compare``
    (1e-9, for every model). Bad input (a model that cannot be loaded, a user
    model that raises or returns the wrong shape) raises the :class:`closed_loop.ClosedLoopError` the command
    would print."""
    from closed_loop.compare import build_engines, cross_check, default_tolerance, load_for_comparison
    from closed_loop import UserEngine

    path = str(model)
    mech = load_for_comparison(path, loops)
    users = [] if user_model is None else list(user_model) if isinstance(user_model, (list, tuple)) else [user_model]
    specs = [u for u in users if isinstance(u, (str, Path))]
    built, _ = build_engines(mech, path, None if engines is None else list(engines), [str(s) for s in specs])
    for obj in (u for u in users if not isinstance(u, (str, Path))):
        name, taken = type(obj).__name__, {e.name for e in built}
        name = next(f"{name} #{k}" for k in range(2, len(built) + 3) if f"{name} #{k}" not in taken) \
            if name in taken else name
        built.append(_user_engine(UserEngine, obj, name, mech))
    if tolerance is None:
        tolerance = default_tolerance(mech)
    result = cross_check(mech, built, samples=samples, seed=seed, span=span, velocity=velocity,
                         acceleration=acceleration, tolerance=tolerance)
    if result["passes"]:
        return result
    failures = [(pair["error"], key, q) for pair in result["pairs"] if not pair["passes"]
                for key, q in pair["quantities"].items() if not q.get("passes", True)]
    engines_of = {pair["error"]: pair["engines"] for pair in result["pairs"]}
    names = (list(mech.independent_q_names), list(mech.independent_coordinates))
    lines = [f"cross-check of {path}: {len(failures)} quantit{'y' if len(failures) == 1 else 'ies'} of "
             f"{sum(not p['passes'] for p in result['pairs'])} pair(s) beyond the tolerance "
             f"({result['samples']['accepted']} samples, seed {seed})"]
    for pair, key, q in failures:
        lines += _paragraph(pair, engines_of[pair], key, q, tolerance, names)
    raise CrossCheckFailure("\n".join(lines), result, failures)


def _user_engine(cls, obj: Any, name: str, mech):
    """``obj`` behind the engine protocol, as ``--model`` wraps a user's object (the wrapper takes the mechanism,
    or its sizes (ni_q, ni, na) in the form of the protocol that came first)."""
    import inspect

    third = list(inspect.signature(cls).parameters)[2]
    if third == "mech":
        return cls(obj, name, mech)
    return cls(obj, name, (int(mech.split.ind_q.size), int(mech.split.ni), int(mech.split.na)))


def _paragraph(pair: str, engines: Sequence[str], key: str, q: dict[str, Any], tolerance: float,
               names: tuple[Sequence[str], Sequence[str]]) -> list[str]:
    figure, how = judged_figure(q)
    limit = float(q.get("tolerance", tolerance))
    out = [f"{pair}: {QUANTITY_NAMES.get(key, key.replace('_', ' '))} {figure:.2e} {how} > {limit:g}"]
    if q.get("judged") == "force_equivalent":
        acc = q.get("acceleration_relative")
        out[0] += (" (accelerations zero to rounding)" if acc is None else f" (accelerations {float(acc):.2e} relative)")
    worst = q.get("worst")
    if worst:
        a_name, b_name = engines
        out.append(f"  worst: sample {worst['sample']}, {worst['component']} = {float(worst['a']):.9g} ({a_name}) vs "
                   f"{float(worst['b']):.9g} ({b_name}), error {float(worst['b']) - float(worst['a']):.3g} "
                   f"{q.get('unit', '')}".rstrip())
        out.append("  at " + "; ".join(_named(prefix, worst[prefix], names[prefix != "q"])
                                         for prefix in ("q", "dq", "ddq")))
    return out


def _named(prefix: str, values: Sequence[float], names: Sequence[str]) -> str:
    """``q_motor_1=0.218, q_motor_2=0.0249`` when there is a name per value, else ``q=[0.218, 0.0249]``."""
    if len(values) == len(names):
        return ", ".join(f"{prefix}_{n}={_g(v)}" for n, v in zip(names, values))
    return f"{prefix}=[{', '.join(_g(v) for v in values)}]"


def _g(x: Any) -> str:
    return f"{float(x):.3g}"
