r"""The engines by name: one table ``name -> (factory, applies, summary)``, imported only when asked.

:data:`ENGINES` is the table of ``closed-loop compare`` and ``closed-loop simulate --model`` (and of any
script): each line names an engine, the factory that makes it (``"module:callable"``, called as
:func:`closed_loop.engines.user.make` says: ``factory(mech)`` or ``factory(mech, path)``, by its
signature), the test of whether it applies to a mechanism (``"module:callable"``,
``applies(mech, path) -> None or why not``; none: it always applies), a phrase for the help text and, for an
engine with an integrator of its own, a phrase on it (``simulation``).
The command line's ``--engines`` help, :func:`applicable` and the error for an unknown name are read
from the table, so that an engine is added with one module and one line here::

    "lagrange": EngineEntry("closed_loop.engines.lagrange:LagrangeEngine", summary="..."),

An :class:`EngineRegistry` is a dict of :class:`EngineEntry` records; a mechanism-specific package keeps its own table of the
same class (its factories taking what its domain gives them, e.g. a parameter set).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import import_module


@dataclass(frozen=True)
class EngineEntry:
    """One engine of a :class:`EngineRegistry`: ``factory`` and ``applies`` as ``"module:callable"`` (imported when
    used), ``summary`` one phrase for help texts; ``simulation``: one phrase on the engine's own integrator (its
    ``native_simulation``) for ``closed-loop simulate``'s help, empty when it has none (then it is simulated by the
    generic RK4 on its ``forward_dynamics``, :class:`closed_loop.simulate.Simulation`)."""

    factory: str
    applies: str | None = None
    summary: str = ""
    simulation: str = ""

    def __post_init__(self) -> None:
        for spec in (self.factory, self.applies):
            if spec is not None and spec.count(":") != 1:
                raise ValueError(f"an engine is named as 'module:callable', got {spec!r}")


def load(spec: str):
    """The object ``"module:name"`` names (the module imported now)."""
    module, name = spec.split(":")
    return getattr(import_module(module), name)


class EngineRegistry(dict):
    """Engine name -> :class:`EngineEntry`, in the order written (the default order of a comparison). A dict:
    an engine of your own is registered with one line, ``ENGINES["mine"] = EngineEntry("my.module:Mine")``."""

    def __init__(self, entries: dict[str, EngineEntry] | None = None):
        super().__init__()
        for name, entry in (entries or {}).items():
            self[name] = entry

    def __setitem__(self, name: str, entry: EngineEntry) -> None:
        if not isinstance(entry, EngineEntry):
            raise TypeError(f"engine {name!r}: a registry holds EngineEntry records, got {entry!r}")
        super().__setitem__(name, entry)

    def names(self) -> tuple[str, ...]:
        return tuple(self)

    def factory(self, name: str):
        """The factory of engine ``name`` (imported now); ``KeyError`` for an unknown name."""
        return load(self[name].factory)

    def reason(self, name: str, *args) -> str | None:
        """None when engine ``name`` applies to ``args`` (its ``applies(*args)``), else why not."""
        applies = self[name].applies
        return None if applies is None else load(applies)(*args)


def mjcf_only(mech, path) -> str | None:
    """None when the model was read from an MJCF file (MuJoCo can load it itself), else why not."""
    if path is not None and os.path.splitext(str(path))[1].lower() == ".xml":
        return None
    return "only for MJCF models (MuJoCo loads the file itself)"


#: the built-in engines of ``closed-loop compare``, in their default order
ENGINES = EngineRegistry({
    "pinocchio": EngineEntry("closed_loop.engines.pinocchio:PinocchioEngine", summary="closed_loop's RNEA + KKT",
                             simulation="RK4 with the loops assembled at every stage, on the assembled tree's dynamics"),
    "pinocchio-constraint": EngineEntry("closed_loop.engines.pinocchio:PinocchioConstraintEngine",
                                  "closed_loop.engines.pinocchio:constraint_applies",
                                  "Pinocchio's constraintDynamics"),
    "mujoco": EngineEntry("closed_loop.engines.mujoco:MujocoEngine", summary="the mechanism rebuilt in MuJoCo",
                          simulation="MuJoCo's soft-constraint RK4 at hardened settings (solref 2e-4 s, 1; solimp "
                                     "0.9999, 0.9999), the run held in memory"),
    "mujoco-file": EngineEntry("closed_loop.engines.mujoco:MujocoFileEngine", "closed_loop.engines.registry:mjcf_only",
                         "an MJCF file loaded by MuJoCo itself"),
    "lagrange": EngineEntry("closed_loop.engines.lagrange:LagrangeEngine",
                            summary="Euler-Lagrange on the energies alone, by central differences"),
})


def applicable(mech, path=None) -> dict[str, str | None]:
    """Per engine of :data:`ENGINES`: None when it applies to ``mech`` (loaded from ``path``), else why not."""
    return {name: ENGINES.reason(name, mech, path) for name in ENGINES}
