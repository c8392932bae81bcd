"""The engines of a closed-loop mechanism: one protocol (:mod:`.protocol`) and the built-in engines
(:mod:`.pinocchio`, :mod:`.mujoco`)."""

from closed_loop.engines.protocol import (
    ALL,
    QUANTITY_METHODS,
    Capabilities,
    Engine,
    EngineError,
    UserEngine,
    UserModelError,
    load_user_model,
)

__all__ = ["ALL", "QUANTITY_METHODS", "Capabilities", "Engine", "EngineError", "UserEngine", "UserModelError",
           "load_user_model"]
