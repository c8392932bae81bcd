r"""What a pair's figures mean: its ``"relative"`` is the figure it was judged by, and what was not compared is said.

After the statistics of a pair (:mod:`.harness`), per quantity:

* forward dynamics judged in force: ``"relative"`` is the relative error in force (the judged figure) and
  ``"acceleration_relative"`` the relative error of the accelerations beside it, or None when the
  accelerations are zero to rounding (largest :math:`|\ddot q|` at most :data:`ZERO` times the largest force
  over the largest entry of :math:`\tilde M`, as under ``--acceleration 0`` with every coordinate actuated:
  a ratio of two roundings is no figure);
* a quantity judged by its absolute error (the closure residual, zero for exact engines, m or rad):
  ``"relative"`` is None; ``"max_abs"`` is the judged figure (a ratio of two residuals of rounding size
  would read "0.8 relative");

and per pair ``"not_compared"``: each quantity of the comparison that the pair lacks, ``{"name", "not_provided_by":
[engines]}`` (e.g. a user model with only ``inverse_dynamics``: forward dynamics and the mass matrix).
"""

from __future__ import annotations

from typing import Any

#: accelerations at most this times (largest force / largest mass-matrix entry) are zero to rounding
ZERO = 1e-10


def judged(pairs: list[dict[str, Any]], offers: dict[str, tuple[str, ...]], keys: list[tuple[str, str]]) -> None:
    """Rewrite ``pairs`` (plain data, in place) as the module docstring says. ``offers``: per engine the quantities
    it provides; ``keys``: (key, name) of every quantity of the comparison, in order."""
    for pair in pairs:
        quantities = pair["quantities"]
        for key, st in quantities.items():
            force = st.get("force_equivalent")
            if force is not None:
                st["acceleration_relative"] = st["relative"]
                st["relative"] = force["relative"]
                mass = quantities.get("mass_matrix", {}).get("scale")
                if mass and force["scale"] and st["scale"] is not None and st["scale"] <= ZERO * force["scale"] / mass:
                    st["acceleration_relative"] = None
                    st["accelerations_zero_to_rounding"] = True
            elif st.get("judged") == "absolute":
                st["relative"] = None
        missing = {}
        for key, name in keys:
            if key in quantities:
                continue
            lacking = [e for e in pair["engines"] if key not in offers.get(e, ())]
            if lacking:
                missing[key] = {"name": name, "not_provided_by": lacking}
        pair["not_compared"] = missing


#: the quantities whose absence a pair's output line says (the dependent positions and the closure residual are
#: the assembly's, which several engines share: their absence is in the JSON only)
SAID = ("inverse_dynamics", "forward_dynamics", "mass_matrix")


def not_compared_lines(pair: dict[str, Any]) -> list[str]:
    """The output lines of a pair's ``"not_compared"`` dynamics (:data:`SAID`), grouped by the engines lacking them."""
    groups: dict[tuple[str, ...], list[str]] = {}
    for key, entry in pair.get("not_compared", {}).items():
        if key in SAID:
            groups.setdefault(tuple(entry["not_provided_by"]), []).append(entry["name"])
    return [f"  not compared: {', '.join(names)} ({' and '.join(by)} {'does' if len(by) == 1 else 'do'} not provide "
            f"{'it' if len(names) == 1 else 'them'})" for by, names in groups.items()]
