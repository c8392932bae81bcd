r"""Engines of your own: ``--model FILE.py:NAME`` or ``--model package.module:NAME``.

``NAME`` is a factory: a function or class called with what it asks for, told by its signature
(:func:`make`): ``NAME()`` when it has no required parameter, ``NAME(mech)`` with one (the
:class:`~closed_loop.ClosedLoopMechanism` being compared, so that an engine that needs the mechanism's
tree, sizes or reference can be a plug-in), ``NAME(mech, path)`` with two (also the model file's path).
It returns an object with ``inverse_dynamics(q, dq, ddq)`` and optionally ``forward_dynamics(q, dq, tau)``
and ``mass_matrix(q)`` (the coordinates of :mod:`closed_loop.engines.protocol`); an object that has a
``capabilities`` attribute (a :class:`~closed_loop.engines.protocol.Capabilities`) declares its operations
itself (any of the protocol's, ``dependent_positions`` and ``closure_residual`` included, and the simulator's
``native_simulation`` / ``native_pieces`` of ``closed-loop simulate``), else they are
read from those three methods it has, once, here: the only place an object's methods are probed. An exception, a wrong shape or a non-finite value in its answer is a
:class:`~closed_loop.engines.protocol.UserModelError` naming the spec.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import inspect
import os
import sys
from typing import Any

import numpy as np

from closed_loop.engines.fence import call, real_array
from closed_loop.engines.protocol import QUANTITY_METHODS, Capabilities, UserModelError, operation

#: the operations read from a user's object that declares none
USER_OPERATIONS = ("inverse_dynamics", "forward_dynamics", "mass_matrix")
#: the simulator's operations an object may declare too (``closed-loop simulate``), passed through behind the fence
SIMULATION_OPERATIONS = ("native_simulation", "native_pieces")


def required_parameters(factory) -> int:
    """How many positional parameters without a default ``factory`` has (its signature; 0 if it has none to
    read)."""
    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return 0
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return sum(1 for p in params if p.kind in kinds and p.default is inspect.Parameter.empty)


def make(factory, mech, path=None):
    """``factory()``, ``factory(mech)`` or ``factory(mech, path)``: as many of the mechanism and the model
    file's path as it has required positional parameters (the rule for built-in and user factories alike)."""
    n = required_parameters(factory)
    if n > 2:
        raise TypeError(f"an engine factory takes at most (mech, path), {factory!r} requires {n} parameters")
    return factory(*(mech, path)[:n])


class UserEngine:
    """A user's object behind the protocol: its answers checked for shape and finiteness.

    ``mech``: the mechanism (the shapes of the answers); the capabilities are those the object declares (the
    protocol's operations), else the methods of :data:`USER_OPERATIONS` it has (``inverse_dynamics``
    required)."""

    def __init__(self, obj: Any, spec: str, mech):
        from closed_loop.engines.placements import positions_layout

        self.name, self._obj = spec, obj
        self._ni, self._placements = int(mech.split.ni), len(positions_layout(mech)[0])
        if not callable(getattr(obj, "inverse_dynamics", None)):
            raise UserModelError(f"user model {spec}: the object {spec.rpartition(':')[2]}() returned has no "
                                 "inverse_dynamics(q, dq, ddq) method")
        declared = getattr(obj, "capabilities", None)
        if isinstance(declared, Capabilities):
            unknown = [n for n in declared.names() if n not in QUANTITY_METHODS + SIMULATION_OPERATIONS]
            if unknown:
                raise UserModelError(f"user model {spec}: declares {', '.join(unknown)}, which is not an operation "
                                     f"of the protocol ({', '.join(QUANTITY_METHODS)})")
            self.capabilities = declared
        else:
            self.capabilities = Capabilities(*(m for m in USER_OPERATIONS[1:] if callable(getattr(obj, m, None))))

    def _call(self, method: str, shape: tuple[int, ...], *args: np.ndarray) -> np.ndarray:
        operation(self, method)  # an operation the object does not offer: the protocol's one rule
        inputs = [np.array(a, dtype=float) for a in args]  # behind the fence: exits, prints, answers not real
        out = call(self.name, method, lambda: getattr(self._obj, method)(*inputs), error=UserModelError)
        arr = real_array(self.name, method, out, error=UserModelError)
        if arr.shape != shape:
            raise UserModelError(f"user model {self.name}: {method} returned shape {arr.shape}, expected {shape}")
        if not np.isfinite(arr).all():
            raise UserModelError(f"user model {self.name}: {method} returned a value that is not finite (NaN or inf)")
        return arr

    def inverse_dynamics(self, q, dq, ddq):
        return self._call("inverse_dynamics", (len(q), self._ni), q, dq, ddq)

    def forward_dynamics(self, q, dq, tau):
        return self._call("forward_dynamics", (len(q), self._ni), q, dq, tau)

    def mass_matrix(self, q):
        return self._call("mass_matrix", (len(q), self._ni, self._ni), q)

    def dependent_positions(self, q):
        return self._call("dependent_positions", (len(q), self._placements), q)

    def closure_residual(self, q):
        return self._call("closure_residual", (len(q),), q)

    def native_simulation(self, *args):
        operation(self, "native_simulation")
        return call(self.name, "native_simulation", lambda: self._obj.native_simulation(*args), error=UserModelError)

    def native_pieces(self, *args):
        operation(self, "native_pieces")
        return call(self.name, "native_pieces", lambda: self._obj.native_pieces(*args), error=UserModelError)


def load_user_model(spec: str, mech, path=None) -> UserEngine:
    """The user model ``FILE.py:NAME`` or ``package.module:NAME`` for the mechanism ``mech`` (loaded from
    ``path``): ``NAME`` called as :func:`make` says, its object wrapped as a :class:`UserEngine`.

    Every failure (no colon, missing file, an import that raises, no such name, a call that raises, no
    ``inverse_dynamics``) is a :class:`UserModelError` naming ``spec``."""
    where, colon, name = spec.rpartition(":")
    if not colon or not where or not name.isidentifier():
        raise UserModelError(f"user model {spec}: write it as FILE.py:NAME or package.module:NAME")
    is_file = where.endswith(".py") or os.sep in where or "/" in where
    if is_file and not os.path.isfile(where):  # checked before it is opened: a FIFO would block the import
        what = "is not a regular file (a FIFO, a folder?)" if os.path.exists(where) else "does not exist"
        raise UserModelError(f"user model {spec}: file '{where}' {what}")
    # as `python FILE.py` does, the file's folder is first on the import path while it loads (its import and the
    # call of NAME), so that it can import a helper module beside it; every call behind the fence
    with _import_path(os.path.dirname(os.path.abspath(where)) if is_file else None):
        if is_file:
            module = call(spec, f"importing '{where}'", _import_file, where, error=UserModelError)
        else:
            module = call(spec, f"importing '{where}'", importlib.import_module, where, error=UserModelError)
        factory = call(spec, f"reading {name}", getattr, module, name, None, error=UserModelError)
        if not callable(factory):
            raise UserModelError(f"user model {spec}: '{where}' has no callable {name}")
        obj = call(spec, f"{name}()", make, factory, mech, path, error=UserModelError)
    return call(spec, f"probing {name}()'s methods", UserEngine, obj, spec, mech, error=UserModelError)


def _import_file(where: str):
    """The module of the Python file ``where``."""
    module_name = "closed_loop_user_model_" + str(abs(hash(os.path.abspath(where))))
    loader_spec = importlib.util.spec_from_file_location(module_name, where)
    module = importlib.util.module_from_spec(loader_spec)
    sys.modules[module_name] = module
    loader_spec.loader.exec_module(module)
    return module


@contextlib.contextmanager
def _import_path(folder: str | None):
    """``folder`` first on ``sys.path`` inside the block (nothing when None), as it was after."""
    if folder is None:
        yield
        return
    sys.path.insert(0, folder)
    try:
        yield
    finally:
        try:
            sys.path.remove(folder)
        except ValueError:  # the user's code took it out itself
            pass
