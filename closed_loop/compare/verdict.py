r"""Which engine is the odd one out, when pairs of three engines or more disagree.

With engines :math:`E_1 .. E_n` (:math:`n \ge 3`) compared pair by pair, an engine :math:`E` is *the odd one
out* when every pair it belongs to fails and every pair it does not belong to passes: it disagrees with each of
the others, and they agree among themselves. At most one engine can be that (two would have to agree with a
third and disagree with it at once). When pairs fail and no engine is, there is no majority: the failures do
not single one out (two engines wrong, or one pair apart while both agree with a third within the tolerance).
"""

from __future__ import annotations

from typing import Any


def odd_one_out(pairs: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The verdict on ``pairs`` (each ``{"engines": [a, b], "passes": bool, ...}``, as :func:`~closed_loop.compare.
    cross_check` gives them): None when every pair passes or fewer than three engines were compared; else
    ``{"engine": E or None, "agreeing": [the others] or [], "failing_pairs": ["b - a", ...], "text": one line}``."""
    names = list(dict.fromkeys(name for p in pairs for name in p["engines"]))
    failing = [p for p in pairs if not p["passes"]]
    if len(names) < 3 or not failing:
        return None
    listed = [f"{p['engines'][1]} - {p['engines'][0]}" for p in failing]
    for name in names:
        if all((name in p["engines"]) != p["passes"] for p in pairs):
            others = [n for n in names if n != name]
            return {"engine": name, "agreeing": others, "failing_pairs": listed,
                    "text": f"{name} disagrees with {_join(others)}, which agree among themselves"}
    return {"engine": None, "agreeing": [], "failing_pairs": listed,
            "text": f"no majority: the failing pairs ({', '.join(listed)}) single out no one engine against others "
                    "that agree among themselves"}


def _join(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
