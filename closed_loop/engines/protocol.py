r"""One protocol for every engine of a closed-loop mechanism, in its independent coordinates.

An *engine* computes the dynamics of one mechanism in the coordinates that
``closed-loop info MODEL`` lists: the independent positions :math:`q_i` (n, ni_q) (m or
rad; a floating base as x y z and quaternion x y z w relative to its placement), their
velocities :math:`\dot q_i` and accelerations :math:`\ddot q_i` (n, ni), the actuator
forces :math:`\tau_a` (n, na) in the order of the actuated joints, which come first
among the independent coordinates. Every engine answers in the same coordinates:

* ``inverse_dynamics(q, dq, ddq)`` -> :math:`\tau_i` (n, ni), N or N m: the generalized
  force on each independent coordinate (virtual work, :math:`\tau_i = G^T \tau_{tree}`);
* ``forward_dynamics(q, dq, tau)`` -> :math:`\ddot q_i` (n, ni) under :math:`\tau_a` (n, na);
* ``mass_matrix(q)`` -> :math:`G^T M G` (n, ni, ni), kg, kg m or kg m^2;
* ``dependent_positions(q)`` -> where the engine assembles the loops, as where the mass of
  each body that hangs on a dependent joint is (n, 9 nb): its centre of mass (m) and its
  inertia in world axes per unit mass (m^2) (:func:`body_placements`; the joint angles
  themselves are not unique: whole turns, the two solutions of a three-hinge ball, a
  massless link's flip all give the same mass distribution);
* ``closure_residual(q)`` -> (n,) the largest closure residual there, m or rad: the largest length of a
  closure's linear or angular residual vector (:func:`largest_residual`; a length depends on no axes, where a
  component of an over-constrained closure's residual depends on the axes the rows are written in).

Which of them an engine has is *declared* in its :class:`Capabilities` record (a user
model's are read once, when :class:`UserEngine` wraps it: the only place an object's
methods are probed). A user model is ``FILE.py:NAME`` or ``package.module:NAME``
(:func:`load_user_model`): ``NAME()`` returns an object with ``inverse_dynamics`` and
optionally ``forward_dynamics`` and ``mass_matrix``; an exception, a wrong shape or a
non-finite value in its answer is a :class:`UserModelError` naming the spec.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import os
import sys
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from closed_loop.errors import ClosedLoopError

#: the quantities an engine may provide, in the order they are compared
QUANTITY_METHODS = ("inverse_dynamics", "forward_dynamics", "mass_matrix", "dependent_positions", "closure_residual")


@dataclass(frozen=True)
class Capabilities:
    """Which operations of :class:`Engine` an engine provides (``inverse_dynamics`` is required), and
    ``extra``: the names of mechanism-specific quantities it also computes (e.g. a platform pose);
    ``accuracy``: the relative accuracy the engine itself guarantees (0: exact up to rounding), against which
    its pairs are judged when it is above the tolerance asked for."""

    inverse_dynamics: bool = True
    forward_dynamics: bool = False
    mass_matrix: bool = False
    dependent_positions: bool = False
    closure_residual: bool = False
    extra: frozenset[str] = frozenset()
    accuracy: float = 0.0

    def names(self) -> tuple[str, ...]:
        """The operations provided, in :data:`QUANTITY_METHODS` order, then the extra ones (sorted)."""
        return tuple(m for m in QUANTITY_METHODS if getattr(self, m)) + tuple(sorted(self.extra))


#: every operation
ALL = Capabilities(True, True, True, True, True)


@runtime_checkable
class Engine(Protocol):
    """The dynamics of one mechanism in its independent coordinates (see the module docstring)."""

    name: str
    capabilities: Capabilities

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray: ...

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray: ...

    def mass_matrix(self, q: np.ndarray) -> np.ndarray: ...

    def dependent_positions(self, q: np.ndarray) -> np.ndarray: ...

    def closure_residual(self, q: np.ndarray) -> np.ndarray: ...


class EngineError(ClosedLoopError):
    """An engine that cannot be built or used for a mechanism (bad name, does not apply)."""


class UserModelError(EngineError):
    """A user model that cannot be loaded, raises, or answers with a wrong shape or a non-finite value."""


def dependent_labels(model) -> tuple[tuple[str, ...], np.ndarray]:
    """(labels, indices into ``q``) of the positions compared as ``dependent_positions`` of a Pinocchio
    ``model`` whose independent positions are ``ind_q``: every 1-dof joint position ``q_J``; a ball or free
    joint as ``q_J_k`` (its quaternion with a non-negative scalar part, see :func:`canonical_positions`)."""
    labels, index = [], []
    for jid in range(1, model.njoints):
        j, name = model.joints[jid], model.names[jid]
        if j.nq == 1:
            labels.append(f"q_{name}")
            index.append(j.idx_q)
        else:
            labels += [f"q_{name}_{k}" for k in range(j.nq)]
            index += range(j.idx_q, j.idx_q + j.nq)
    return tuple(labels), np.array(index, dtype=int)


def canonical_positions(model, q: np.ndarray) -> np.ndarray:
    """Configurations ``q`` (n, nq) with every quaternion's scalar part made non-negative (the same
    rotation), so that two engines' positions compare component by component."""
    out = np.array(q, dtype=float)
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nq in (4, 7):
            w = j.idx_q + j.nq - 1
            quat = out[:, w - 3 : w + 1]
            quat *= np.where(quat[:, 3:] < 0.0, -1.0, 1.0)
    return out


def placement_layout(model, ind_q: np.ndarray) -> tuple[tuple[str, ...], np.ndarray]:
    """(labels, joint ids) of the bodies compared as ``dependent_positions`` of a Pinocchio ``model`` whose
    independent positions are ``ind_q``: every body with a non-zero mass whose support holds a joint with a
    dependent position; per body ``BODY_cx``, ``_cy``, ``_cz`` (m) and ``BODY_kxx``, ``_kyy``, ``_kzz``,
    ``_kxy``, ``_kxz``, ``_kyz`` (m^2), see :func:`body_placements`."""
    ind = {int(k) for k in ind_q}

    def dependent(j):
        jm = model.joints[j]
        return any(k not in ind for k in range(jm.idx_q, jm.idx_q + jm.nq))

    joints = [j for j in range(1, model.njoints)
              if model.inertias[j].mass > 0 and any(dependent(s) for s in model.supports[j] if s > 0)]
    parts = ("cx", "cy", "cz", "kxx", "kyy", "kzz", "kxy", "kxz", "kyz")
    return tuple(f"{model.names[j]}_{p}" for j in joints for p in parts), np.array(joints, dtype=int)


def largest_residual(e: np.ndarray, blocks) -> float:
    """The largest Euclidean length (m or rad) of the residual ``e`` (nc,) over its ``blocks`` (index arrays: the
    linear rows of a closure, its angular rows), 0 without rows."""
    return max((float(np.linalg.norm(e[b])) for b in blocks if len(b)), default=0.0)


def body_placements(model, q: np.ndarray, joints: np.ndarray) -> np.ndarray:
    r"""(n, 9 len(joints)) where the mass of each body of ``joints`` is at configurations ``q`` (n, nq) of a
    Pinocchio ``model`` (``pin.forwardKinematics``): its centre of mass :math:`c` in the world (m) and its
    rotational inertia about :math:`c` in world axes per unit mass, :math:`K = R I_c R^T / m` (m^2; xx yy zz
    xy xz yz). Two configurations with the same :math:`c, K` for every body are the same for the dynamics:
    joint angles whole turns apart, the two solutions of a three-hinge ball, or the half turn of a rod about
    its axis of symmetry compare equal, while any motion of a body's mass does not."""
    import pinocchio as pin

    data = model.createData()
    ids = [int(j) for j in joints]
    out = np.empty((len(q), 9 * len(ids)))
    upper = ([0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2])
    for k, x in enumerate(np.asarray(q, dtype=float)):
        pin.forwardKinematics(model, data, x)
        for b, j in enumerate(ids):
            inertia, placement = model.inertias[j], data.oMi[j]
            R = placement.rotation
            out[k, 9 * b : 9 * b + 3] = placement.act(inertia.lever)
            out[k, 9 * b + 3 : 9 * b + 9] = (R @ inertia.inertia @ R.T / inertia.mass)[upper]
    return out


class UserEngine:
    """A user's object behind the :class:`Engine` protocol: its answers checked for shape and finiteness.

    ``sizes`` = (ni_q, ni, na) of the mechanism; the capabilities are the methods the object has
    (``inverse_dynamics`` required; ``forward_dynamics``, ``mass_matrix`` optional)."""

    def __init__(self, obj: Any, spec: str, sizes: tuple[int, int, int]):
        self.name, self._obj, self._sizes = spec, obj, sizes
        has = {m: callable(getattr(obj, m, None)) for m in ("inverse_dynamics", "forward_dynamics", "mass_matrix")}
        if not has["inverse_dynamics"]:
            raise UserModelError(f"user model {spec}: the object {spec.rpartition(':')[2]}() returned has no "
                                 "inverse_dynamics(q, dq, ddq) method")
        self.capabilities = Capabilities(True, has["forward_dynamics"], has["mass_matrix"])

    def _call(self, method: str, shape: tuple[int, ...], *args: np.ndarray) -> np.ndarray:
        try:
            out = getattr(self._obj, method)(*(np.array(a, dtype=float) for a in args))
            arr = np.asarray(out, dtype=float)
        except Exception as exc:  # the user's code: any failure is reported in one line naming it
            text = str(exc).splitlines()[0] if str(exc) else ""
            raise UserModelError(f"user model {self.name}: {method} raised {type(exc).__name__}"
                                 + (f": {text}" if text else "")) from None
        if arr.shape != shape:
            raise UserModelError(f"user model {self.name}: {method} returned shape {arr.shape}, expected {shape}")
        if not np.isfinite(arr).all():
            raise UserModelError(f"user model {self.name}: {method} returned a value that is not finite (NaN or inf)")
        return arr

    def inverse_dynamics(self, q, dq, ddq):
        return self._call("inverse_dynamics", (len(q), self._sizes[1]), q, dq, ddq)

    def forward_dynamics(self, q, dq, tau):
        return self._call("forward_dynamics", (len(q), self._sizes[1]), q, dq, tau)

    def mass_matrix(self, q):
        return self._call("mass_matrix", (len(q), self._sizes[1], self._sizes[1]), q)

    def dependent_positions(self, q):
        raise UserModelError(f"user model {self.name}: no dependent_positions")

    def closure_residual(self, q):
        raise UserModelError(f"user model {self.name}: no closure_residual")


def load_user_model(spec: str, sizes: tuple[int, int, int]) -> UserEngine:
    """The user model ``FILE.py:NAME`` or ``package.module:NAME``: ``NAME()`` wrapped as a :class:`UserEngine`.

    ``sizes`` = (ni_q, ni, na). Every failure (no colon, missing file, an import that raises, no such
    name, a call that raises, no ``inverse_dynamics``) is a :class:`UserModelError` naming ``spec``."""
    where, colon, name = spec.rpartition(":")
    if not colon or not where or not name.isidentifier():
        raise UserModelError(f"user model {spec}: write it as FILE.py:NAME or package.module:NAME")
    is_file = where.endswith(".py") or os.sep in where or "/" in where
    if is_file and not os.path.isfile(where):
        raise UserModelError(f"user model {spec}: file '{where}' does not exist")
    # as `python FILE.py` does, the file's folder is first on the import path while it loads (its import and the
    # call of NAME), so that it can import a helper module beside it
    with _import_path(os.path.dirname(os.path.abspath(where)) if is_file else None):
        try:
            if is_file:
                module_name = "closed_loop_user_model_" + str(abs(hash(os.path.abspath(where))))
                loader_spec = importlib.util.spec_from_file_location(module_name, where)
                module = importlib.util.module_from_spec(loader_spec)
                sys.modules[module_name] = module
                loader_spec.loader.exec_module(module)
            else:
                module = importlib.import_module(where)
        except Exception as exc:  # the user's module: any failure is reported in one line naming it
            raise UserModelError(f"user model {spec}: importing '{where}' raised {type(exc).__name__}: "
                                 f"{str(exc).splitlines()[0] if str(exc) else ''}".rstrip(": ")) from None
        factory = getattr(module, name, None)
        if not callable(factory):
            raise UserModelError(f"user model {spec}: '{where}' has no callable {name}")
        try:
            obj = factory()
        except Exception as exc:
            raise UserModelError(f"user model {spec}: {name}() raised {type(exc).__name__}: "
                                 f"{str(exc).splitlines()[0] if str(exc) else ''}".rstrip(": ")) from None
    return UserEngine(obj, spec, sizes)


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
