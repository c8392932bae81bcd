"""The engines of a closed-loop mechanism: one protocol (:mod:`.protocol`), the built-in engines
(:mod:`.pinocchio`, :mod:`.mujoco`) and the fence around user models (:mod:`.fence`)."""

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
