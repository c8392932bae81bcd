r"""Which engine is the odd one out, when pairs of three engines or more disagree.

With engines :math:`E_1 .. E_n` (:math:`n \ge 3`) compared pair by pair, an engine :math:`E` is *the odd one
out* when every pair it belongs to fails and every pair it does not belong to passes: it disagrees with each of
the others, and they agree among themselves. At most one engine can be that (two would have to agree with a
third and disagree with it at once). When pairs fail and no engine is, there is no majority: the failures do
not single one out (two engines wrong, or one pair apart while both agree with a third within the tolerance).
"""

from __future__ import annotations

from typing import Any


def odd_one_out(pairs: list[dict[str, Any]], coarse: frozenset[str] | set[str] = frozenset()) -> dict[str, Any] | None:
    """The verdict on ``pairs`` (each ``{"engines": [a, b], "passes": bool, ...}``, as :func:`~closed_loop.compare.
    cross_check` gives them): None when every pair passes or fewer than three engines were compared; else
    ``{"engine": E or None, "agreeing": [the others] or [], "failing_pairs": ["b - a", ...], "text": one line}``.

    ``coarse``: engines whose pairs are judged against a looser accuracy they declare; when the pairs single out
    no engine, they are set aside and the others judged alone (an engine off by less than that accuracy fails
    against the exact ones only)."""
    names = list(dict.fromkeys(name for p in pairs for name in p["engines"]))
    failing = [p for p in pairs if not p["passes"]]
    if len(names) < 3 or not failing:
        return None
    listed = [f"{p['engines'][1]} - {p['engines'][0]}" for p in failing]
    found = _single(pairs, names)
    aside = [n for n in names if n in coarse]
    if found is None and aside and len(names) - len(aside) >= 3:
        kept = [p for p in pairs if not set(p["engines"]) & set(aside)]
        found = _single(kept, [n for n in names if n not in aside])
        if found is not None:
            others = [n for n in names if n != found and n not in aside]
            return {"engine": found, "agreeing": others, "failing_pairs": listed,
                    "text": f"{found} disagrees with {_join(others)}, which agree among themselves "
                            f"({_join(aside)}, judged at {'its' if len(aside) == 1 else 'their'} own accuracy, set aside)"}
    if found is not None:
        others = [n for n in names if n != found]
        return {"engine": found, "agreeing": others, "failing_pairs": listed,
                "text": f"{found} disagrees with {_join(others)}, which agree among themselves"}
    return {"engine": None, "agreeing": [], "failing_pairs": listed,
            "text": f"no majority: the failing pairs ({', '.join(listed)}) single out no one engine against others "
                    "that agree among themselves"}


def _single(pairs: list[dict[str, Any]], names: list[str]) -> str | None:
    """The engine every failing pair of ``pairs`` holds and no passing one does, if any (at most one of three)."""
    for name in names:
        if all((name in p["engines"]) != p["passes"] for p in pairs):
            return name
    return None


def _join(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
