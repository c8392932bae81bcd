r"""Fixed tendons: a length :math:`L = \sum_i c_i q_i` over 1-dof joints, with a spring and a damper on it.

A :class:`FixedTendon` (MuJoCo's ``<tendon><fixed>``) of coefficient row :math:`c` (:math:`L = c^T q`,
:math:`\dot L = c^T v`) with ``stiffness`` :math:`k` (N/m or N m/rad of its length), ``damping`` :math:`d`
and rest length :math:`L_s` (``springlength``; MuJoCo's default: the length at ``qpos0``) exerts the
tendon force :math:`f = -k (L - L_s) - d \dot L` and so the generalized force

.. math::  \tau_t = c\,f = -k\,c\,(c^T q - L_s) - d\,c\,c^T v,

the same law as a joint spring and damper (:mod:`.springs`) on the length instead of one coordinate: a
spring matrix :math:`-k c c^T` and offset :math:`k L_s c` added to the joints' springs, and a damping
matrix :math:`d c c^T` (:attr:`.springs.SpringSet.damping_matrix`). Its potential energy is
:math:`\tfrac12 k (L - L_s)^2`. An actuator on the tendon applies :math:`c\,u` (gear included in
:math:`u`); a ``<equality><tendon>`` is a :class:`~.couplings.Coupling` of two tendon lengths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from closed_loop.couplings import Length, length_rows
from closed_loop.errors import MechanismError


@dataclass(frozen=True)
class FixedTendon:
    """Length :math:`\\sum_i c_i q_i` of ``length`` ((joint, coefficient) pairs, 1-dof joints); spring
    ``stiffness`` (N/m or N m/rad) towards ``springlength`` (m or rad) and viscous ``damping`` (N s/m or N m s/rad)."""

    name: str
    length: Length
    stiffness: float = 0.0
    damping: float = 0.0
    springlength: float = 0.0

    def __post_init__(self) -> None:
        for what in ("stiffness", "damping", "springlength"):
            value = getattr(self, what)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                raise MechanismError(f"tendon {self.name!r}: {what} must be a finite number, got {value!r}")
        if self.stiffness < 0 or self.damping < 0:
            raise MechanismError(f"tendon {self.name!r}: stiffness and damping must be >= 0")


def tendon_terms(model: pin.Model, tendons) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(spring matrix (nv, nq), spring offset (nv,), damping matrix (nv, nv) or None) of ``tendons``:
    :math:`\\tau_t = K q + o - D v` (module docstring)."""
    K, o, D = np.zeros((model.nv, model.nq)), np.zeros(model.nv), np.zeros((model.nv, model.nv))
    for t in tendons:
        if not isinstance(t, FixedTendon):
            raise MechanismError(f"tendon {t!r} is not a FixedTendon")
        Cq, Cv = length_rows(model, [t.length], f"tendon {t.name!r}")
        K -= t.stiffness * np.outer(Cv[0], Cq[0])
        o += t.stiffness * t.springlength * Cv[0]
        D += t.damping * np.outer(Cv[0], Cv[0])
    return K, o, (D if np.any(D) else None)


def tendon_energy(model: pin.Model, tendons, q: np.ndarray) -> np.ndarray:
    """Potential energy (...,) J of the tendons' springs at configurations ``q`` (..., nq)."""
    q = np.asarray(q, dtype=float)
    out = np.zeros(q.shape[:-1])
    for t in tendons:
        if t.stiffness:
            Cq, _ = length_rows(model, [t.length], f"tendon {t.name!r}")
            out += 0.5 * t.stiffness * (q @ Cq[0] - t.springlength) ** 2
    return out


#: keys of a ``[[tendons]]`` table of the URDF sidecar (:mod:`closed_loop.loaders.urdf`)
SIDECAR_KEYS = {"name", "joints", "stiffness", "damping", "springlength"}


def sidecar_tendon(table: dict, where: str) -> FixedTendon:
    """A sidecar ``[[tendons]]`` table: ``name``, ``joints`` (a table ``{joint = coefficient}``), optional
    ``stiffness``, ``damping``, ``springlength`` (default 0)."""
    unknown = sorted(set(table) - SIDECAR_KEYS)
    if unknown:
        raise MechanismError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(sorted(SIDECAR_KEYS))})")
    for key in ("name", "joints"):
        if key not in table:
            raise MechanismError(f"{where}: missing key '{key}'")
    joints = table["joints"]
    if not (isinstance(joints, dict) and joints and all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                                        for c in joints.values())):
        raise MechanismError(f"{where}: 'joints' must be a table {{joint = coefficient}}, got {joints!r}")
    if not isinstance(table["name"], str):
        raise MechanismError(f"{where}: 'name' must be a string, got {table['name']!r}")
    return FixedTendon(table["name"], tuple((j, float(c)) for j, c in joints.items()),
                       *(table.get(k, 0.0) for k in ("stiffness", "damping", "springlength")))
