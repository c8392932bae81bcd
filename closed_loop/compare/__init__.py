r"""Cross-check of engines on any closed-loop mechanism over its workspace (``closed-loop compare``).

:mod:`.setup` reads the mechanism to the rounding level of its size and makes its engines by name
(:data:`closed_loop.engines.registry.ENGINES`) and the user models (:mod:`closed_loop.engines.user`);
:mod:`.sampler` draws the workspace samples; :mod:`.crosscheck` evaluates every engine on them and
compares every pair (:mod:`.harness`, the statistics of :mod:`.statistics`), returning plain data
(the JSON of ``closed-loop compare``; :mod:`.judged` and :mod:`.verdict` say what each pair was judged
by and which engine is the odd one out); :mod:`.tolerance` holds the default tolerance and the notes
on the model.

A script compares engines so::

    import closed_loop
    from closed_loop.compare import build_engines, cross_check, load_for_comparison

    mech = load_for_comparison("fivebar.urdf")   # closed_loop.load_path, assembled to the rounding level
    engines, skipped = build_engines(mech, "fivebar.urdf", ["pinocchio", "mujoco"], ["my_model.py:model"])
    result = cross_check(mech, engines, samples=100, seed=0, tolerance=1e-10)
    print(result["passes"], result["pairs"][0]["quantities"]["inverse_dynamics"]["relative"])
"""

from __future__ import annotations

from closed_loop.compare.crosscheck import CrossCheck, cross_check, evaluate_pairs
from closed_loop.compare.sampler import Samples, sample
from closed_loop.compare.setup import build_engine, build_engines, load_for_comparison
from closed_loop.compare.tolerance import DEFAULT_TOLERANCE, default_tolerance, notes, over_constrained
from closed_loop.engines.registry import ENGINES, applicable

sample_workspace = sample

__all__ = ["DEFAULT_TOLERANCE", "ENGINES", "CrossCheck", "Samples", "applicable",
           "build_engine", "build_engines", "cross_check", "default_tolerance", "evaluate_pairs",
           "load_for_comparison", "notes", "over_constrained", "sample", "sample_workspace"]
