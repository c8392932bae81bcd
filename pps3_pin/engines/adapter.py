"""What the two closed-loop engines of the 3PPS share (:mod:`.pinocchio`, :mod:`.mujoco`): :mod:`closed_loop`'s
errors told in the 3PPS's terms.

An assembly that fails (the loops cannot close at the active joints asked: out of reach, singular,
on another branch) becomes a :class:`~pps3_pin.errors.WorkspaceError` with ``limit="assembly"``, the
sample's flat index and the residual left (m, ``excess``); any other :class:`closed_loop.ClosedLoopError`
(a wrong shape, a value that is not finite) an :class:`~pps3_pin.errors.InputError`. Both keep
:mod:`closed_loop`'s one-line message.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import closed_loop

from pps3_pin.errors import InputError, WorkspaceError


def call(engine: str, assembly_error: type[closed_loop.ClosedLoopError], fn: Callable, *args: Any) -> Any:
    """``fn(*args)``, its errors translated: ``assembly_error`` (the engine's assembly failure, carrying
    ``index`` and ``residual``) as a :class:`WorkspaceError` naming ``engine``, any other
    :class:`closed_loop.ClosedLoopError` as an :class:`InputError`."""
    try:
        return fn(*args)
    except assembly_error as exc:
        raise WorkspaceError(f"{engine} assembly failed: {exc}", limit="assembly", index=exc.index,
                             excess=exc.residual) from None
    except closed_loop.ClosedLoopError as exc:
        raise InputError(str(exc)) from None
