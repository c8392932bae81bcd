"""Errors raised by :mod:`closed_loop`.

Every error is a :class:`ValueError` (bad input, not a bug) with a one-line
message naming the offending item, so that callers can re-raise it as their own
error type without losing information.
"""

from __future__ import annotations

import difflib
import unicodedata
from collections.abc import Iterable


class ClosedLoopError(ValueError):
    """Base class of every error :mod:`closed_loop` raises."""


class MechanismError(ClosedLoopError):
    """A mechanism declaration is invalid: unknown frame or joint, bad sidecar entry, ..."""


class AssemblyError(ClosedLoopError):
    """No configuration satisfies the loop closures for the given independent coordinates.

    Attributes
    ----------
    reason:
        ``"out of reach"`` (the Gauss-Newton iteration stalled at a non-zero
        closure residual), ``"singular"`` (the closure Jacobian of the dependent
        joints is rank deficient at the assembled configuration: the closure system
        is ill-conditioned), ``"branch"`` (the loops close only on another assembly
        branch than the reference configuration's) or ``"not finite"`` (non-finite
        input or iterate).
    index:
        Flat index of the offending sample in the batch.
    residual:
        Largest closure residual component at the last iterate (m for point
        closures; m or rad for frame closures).
    """

    def __init__(self, message: str, *, reason: str, index: int = 0, residual: float = float("nan")):
        super().__init__(message)
        self.reason = reason
        self.index = index
        self.residual = residual


class FreeJointError(MechanismError):
    """Joints move without changing any closure, and the operation asked needs them determined.

    ``joints`` names them.
    """

    def __init__(self, message: str, joints: tuple[str, ...] = ()):
        super().__init__(message)
        self.joints = joints


class OverconstrainedError(MechanismError):
    """The closures cannot all hold at once: dependent rows keep a residual (``residual``, m or rad)."""

    def __init__(self, message: str, residual: float = float("nan")):
        super().__init__(message)
        self.residual = residual


class OveractuatedError(MechanismError):
    """The closures constrain the actuated joints themselves: fewer joints must be declared actuated."""


def folded(name: str) -> str:
    """``name`` compared as a person reads it: Unicode NFKD (compatibility decomposition), combining marks dropped,
    case folded (``'left_sĥerical'`` -> ``'left_sherical'``, ``'Ｊoint'`` -> ``'joint'``)."""
    return "".join(c for c in unicodedata.normalize("NFKD", name) if not unicodedata.combining(c)).casefold()


def nearest_names(name: object, names: Iterable[str], kind: str, shown: int = 8) -> str:
    """The clause an "unknown NAME" message ends with: the existing names nearest ``name`` (:mod:`difflib` on the
    :func:`folded` names), or, when none is near, the first ``shown`` of them, e.g.
    ``"; nearest frames: 'slider', 'slider_tip'"``. A near name with characters outside ASCII says which (a
    ``ĥ`` reads as an ``h``): a near name is never taken for the one asked."""
    existing = list(dict.fromkeys(n for n in names if n))
    if not existing:
        return f"; the model has no {kind}"
    near = []
    if isinstance(name, str):
        by_fold: dict[str, list[str]] = {}
        for n in existing:
            by_fold.setdefault(folded(n), []).append(n)
        for f in difflib.get_close_matches(folded(name), list(by_fold), n=3, cutoff=0.6):
            near += by_fold[f]
    if near:
        return f"; nearest {kind}: " + ", ".join(_spelt(n, name) for n in near[:3])
    listed = ", ".join(repr(n) for n in existing[:shown])
    more = f" and {len(existing) - shown} more" if len(existing) > shown else ""
    return f"; {kind} of the model: {listed}{more}"


def _spelt(near: str, asked: str) -> str:
    """``repr(near)``, followed by its characters outside ASCII that ``asked`` lacks (code points)."""
    odd = [c for c in dict.fromkeys(near) if ord(c) > 127 and c not in asked]
    return repr(near) + (f" (with {', '.join(f'{c!r} U+{ord(c):04X}' for c in odd)})" if odd else "")


def shown(value: object) -> str:
    """``value`` as a message shows it: Python's ``repr`` with numpy's arrays and scalars turned into plain numbers and
    lists first, so that no message reads ``array([ 0.  , -9.81])`` or ``np.float64(nan)`` (``[0.0, -9.81]``,
    ``nan``)."""
    return repr(_plain(value))


def _plain(value: object) -> object:
    if type(value).__module__ == "numpy":
        tolist = getattr(value, "tolist", None)
        if tolist is not None:
            return _plain(tolist())
    if isinstance(value, (list, tuple)):
        items = [_plain(v) for v in value]
        return items if isinstance(value, list) else tuple(items)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value
