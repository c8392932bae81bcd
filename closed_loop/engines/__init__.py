"""The engines of a closed-loop mechanism: one protocol and one registry.

- :mod:`.protocol`: the :class:`Engine` protocol, the :class:`Capabilities` it declares by name, the one
  rule for an operation it does not declare (:func:`operation`, :class:`UndeclaredOperation`);
- :mod:`.registry`: the table ``name -> (factory, applies, summary)`` of the built-in engines
  (:data:`ENGINES`), and the :class:`EngineRegistry` class a mechanism-specific package keeps its own in;
- :mod:`.user`: your own engine, ``--model FILE.py:NAME`` (its factory may take the mechanism);
- :mod:`.simulation`: how an engine is simulated (``closed-loop simulate --model``): its own integrator where it
  declares one, else RK4 on its forward dynamics;
- :mod:`.fence`: user code behind a fence (its exits, prints and answers that are not real numbers);
- :mod:`.placements`: where each body's mass is, the dependent positions every engine compares;
- the built-in engines: :mod:`.pinocchio` (``pinocchio``, ``pinocchio-constraint``), :mod:`.mujoco`
  (``mujoco``, ``mujoco-file``), :mod:`.lagrange` (``lagrange``).

Importing this package imports no back end: the engines' modules are imported when one is made.
"""

from closed_loop.engines.protocol import (
    ALL,
    QUANTITY_METHODS,
    Capabilities,
    Engine,
    EngineError,
    UndeclaredOperation,
    UserModelError,
    operation,
)
from closed_loop.engines.registry import ENGINES, EngineEntry, EngineRegistry, applicable
from closed_loop.engines.user import UserEngine, load_user_model, make

__all__ = ["ALL", "ENGINES", "QUANTITY_METHODS", "Capabilities", "Engine", "EngineEntry", "EngineError",
           "EngineRegistry", "UndeclaredOperation", "UserEngine", "UserModelError", "applicable", "load_user_model",
           "make", "operation"]
