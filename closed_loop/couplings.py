r"""Couplings: closure rows in joint space, a length held to a polynomial of another length.

A :class:`Coupling` ties the *follower* length :math:`L_b` to the *leader* length :math:`L_a`, each a
fixed linear combination of 1-dof joint coordinates (a single joint, coefficient 1, or a MuJoCo fixed
tendon, :math:`L = \sum_i c_i q_i`), by the polynomial :math:`p(x) = c_0 + c_1 x + c_2 x^2 + c_3 x^3 + c_4 x^4`
of MuJoCo's ``<equality><joint polycoef>`` / ``<equality><tendon polycoef>``:

.. math::  e(q) = (L_b - L_{b,0}) - p(L_a - L_{a,0}),

with the reference lengths :math:`L_{b,0}, L_{a,0}` (MuJoCo: ``qpos0``, i.e. the joints' ``ref``, and the
tendons' lengths at ``qpos0``). Without a leader the follower is held: :math:`e = L_b - L_{b,0} - c_0`.
A URDF ``<mimic joint="a" multiplier="m" offset="o"/>`` on joint ``b`` is the coupling
:math:`q_b = m\,q_a + o` (references 0, ``polycoef = (o, m)``). With :math:`x = L_a - L_{a,0}` and the
constant rows :math:`C_b, C_a` (:math:`L = C q`, velocity :math:`\dot L = C v`):

.. math::  J = C_b - p'(x)\,C_a, \qquad \dot J v = -p''(x)\,(C_a v)^2,

the row is 1-dimensional, in the follower's unit (rad for hinges, m for slides, or the tendon's), and
its multiplier :math:`\lambda` is the generalized force :math:`J^T \lambda` it applies.
:class:`CouplingSet` evaluates every coupling of a mechanism at once (vectorized over the couplings).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from math import comb
from typing import ClassVar

import numpy as np
import pinocchio as pin

from closed_loop.errors import MechanismError, nearest_names

#: (joint name, coefficient) pairs: the length :math:`\sum_i c_i q_i`
Length = tuple[tuple[str, float], ...]


def _length(value, where: str) -> Length:
    """``value`` (a joint name, or (joint, coefficient) pairs) as a :data:`Length`."""
    if isinstance(value, str):
        return ((value, 1.0),)
    try:
        out = tuple((str(j), float(c)) for j, c in value)
    except (TypeError, ValueError):
        raise MechanismError(f"{where}: a length is a joint name or (joint, coefficient) pairs, got {value!r}") from None
    if not all(np.isfinite(c) for _, c in out):
        raise MechanismError(f"{where}: coefficients must be finite, got {value!r}")
    return out


@dataclass(frozen=True, init=False)
class Coupling:
    """The closure row :math:`(L_b - L_{b,0}) - p(L_a - L_{a,0}) = 0` (module docstring).

    ``follower``, ``leader``: a joint name or (joint, coefficient) pairs (1-dof joints); ``leader`` None
    holds the follower at :math:`L_{b,0} + c_0`. ``polycoef``: up to 5 coefficients :math:`c_0 \\dots c_4`
    (MuJoCo's default ``0 1 0 0 0``). ``follower_ref``, ``leader_ref``: :math:`L_{b,0}, L_{a,0}` (m or rad).
    ``name``: how the row is named in messages. ``tolerance``: its assembly tolerance, in the follower's unit.
    """

    follower: Length
    leader: Length | None
    polycoef: tuple[float, float, float, float, float]
    follower_ref: float
    leader_ref: float
    name: str
    tolerance: float | None

    kind: ClassVar[str] = "coupling"
    angular_tolerance: ClassVar[None] = None
    frame_a: ClassVar[None] = None
    frame_b: ClassVar[None] = None
    size: ClassVar[int] = 1
    mask: ClassVar[tuple[bool, ...]] = ()
    angular_rows: ClassVar[np.ndarray] = np.zeros(1, dtype=bool)  # the row scales with `tolerance`

    def __init__(self, follower, leader=None, polycoef=(0.0, 1.0), follower_ref: float = 0.0, leader_ref: float = 0.0,
                 name: str = "", tolerance: float | None = None):
        where = f"coupling {name or follower!r}"
        try:
            coefs = [float(c) for c in polycoef]
            refs = (float(follower_ref), float(leader_ref))
        except (TypeError, ValueError, OverflowError):
            raise MechanismError(f"{where}: polycoef and the references must be numbers, got {polycoef!r}, "
                                 f"{follower_ref!r}, {leader_ref!r}") from None
        if not 1 <= len(coefs) <= 5 or not all(np.isfinite(coefs)):
            raise MechanismError(f"{where}: polycoef must be 1 to 5 finite numbers, got {polycoef!r}")
        if not all(np.isfinite(refs)):
            raise MechanismError(f"{where}: reference lengths must be finite, got {refs}")
        if tolerance is not None and (isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not tolerance > 0):
            raise MechanismError(f"{where}: tolerance must be > 0, got {tolerance!r}")
        set_ = object.__setattr__
        set_(self, "follower", _length(follower, where))
        set_(self, "leader", None if leader is None else _length(leader, where))
        set_(self, "polycoef", tuple(coefs + [0.0] * (5 - len(coefs))))
        set_(self, "follower_ref", refs[0])
        set_(self, "leader_ref", refs[1])
        set_(self, "name", str(name) or self.describe_lengths())
        set_(self, "tolerance", tolerance)

    def describe_lengths(self) -> str:
        """``follower = p(leader)`` in words."""
        def text(length):
            return " + ".join(j if c == 1.0 else f"{c:g} {j}" for j, c in length)
        return f"{text(self.follower)} = p({text(self.leader)})" if self.leader else f"{text(self.follower)} held"

    def build(self, model: pin.Model) -> Coupling:
        """Check the joints on ``model`` (1-dof, nq = nv = 1); the coupling itself is its own kernel input."""
        for length in (self.follower, self.leader or ()):
            for joint, _ in length:
                velocity_of(model, joint, f"coupling {self.name!r}")
        return self

    def describe(self) -> dict:
        """Plain-data view (``closed-loop info``)."""
        return {"type": "coupling", "name": self.name, "follower": [list(x) for x in self.follower],
                "leader": None if self.leader is None else [list(x) for x in self.leader],
                "polycoef": list(self.polycoef), "follower_ref": self.follower_ref, "leader_ref": self.leader_ref}


def velocity_of(model: pin.Model, joint: str, what: str) -> tuple[int, int]:
    """(q index, v index) of the 1-dof joint ``joint`` (nq = nv = 1), or a one-line MechanismError."""
    if not isinstance(joint, str) or not model.existJointName(joint) or model.getJointId(joint) == 0:
        raise MechanismError(f"{what}: unknown joint {joint!r}" + nearest_names(joint, list(model.names)[1:], "joints"))
    j = model.joints[model.getJointId(joint)]
    if j.nq != 1 or j.nv != 1:
        raise MechanismError(f"{what}: joint {joint!r} is not a 1-dof joint with nq = nv = 1 (a hinge or a slide)")
    return int(j.idx_q), int(j.idx_v)


def length_rows(model: pin.Model, lengths: Sequence[Length | None], what: str) -> tuple[np.ndarray, np.ndarray]:
    """(C_q (n, nq), C_v (n, nv)): the lengths as rows, :math:`L = C_q q`, :math:`\\dot L = C_v v` (a None length: 0)."""
    Cq, Cv = np.zeros((len(lengths), model.nq)), np.zeros((len(lengths), model.nv))
    for k, length in enumerate(lengths):
        for joint, c in length or ():
            iq, iv = velocity_of(model, joint, what)
            Cq[k, iq] += c
            Cv[k, iv] += c
    return Cq, Cv


def polynomial(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Row-wise polynomials (Horner): ``c`` (n, k) coefficients from the constant up, ``x`` (n,) -> (n,)."""
    out = c[:, -1].copy()
    for k in range(c.shape[1] - 2, -1, -1):
        out = out * x + c[:, k]
    return out


class CouplingSet:
    """Every coupling of a mechanism, evaluated together (rows in the order given)."""

    def __init__(self, model: pin.Model, couplings: Sequence[Coupling]):
        self.couplings = tuple(couplings)
        self.n = len(self.couplings)
        self.Bq, self.Bv = length_rows(model, [c.follower for c in self.couplings], "coupling")
        self.Aq, self.Av = length_rows(model, [c.leader for c in self.couplings], "coupling")
        self.b0 = np.array([c.follower_ref for c in self.couplings])
        self.a0 = np.array([c.leader_ref if c.leader else 0.0 for c in self.couplings])
        self.coef = np.array([c.polycoef for c in self.couplings]).reshape(self.n, 5)
        self.d1 = self.coef[:, 1:] * np.arange(1.0, 5.0)  # p' coefficients (n, 4)
        self.d2 = self.d1[:, 1:] * np.arange(1.0, 4.0)  # p'' coefficients (n, 3)

    def _x(self, q: np.ndarray) -> np.ndarray:
        return self.Aq.dot(q) - self.a0


    def position(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(e (n,), J (n, nv)) at configuration ``q`` (nq,)."""
        x = self._x(q)
        e = self.Bq.dot(q) - self.b0 - polynomial(self.coef, x)
        return e, self.Bv - polynomial(self.d1, x)[:, None] * self.Av

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        r""":math:`\dot J v = -p''(x)\,(C_a v)^2` (n,)."""
        return -polynomial(self.d2, self._x(q)) * self.Av.dot(v) ** 2

    def residuals(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """(3, n): position, velocity (J v) and acceleration (J a + Jdot v) residuals."""
        e, J = self.position(q)
        return np.stack([e, J.dot(v), J.dot(a) + self.bias(q, v)])


def mimic_coupling(joint: str, leader: str, multiplier: float, offset: float) -> Coupling:
    """URDF ``<mimic>`` on ``joint``: :math:`q = m\\,q_{leader} + o`."""
    return Coupling(joint, leader, (offset, multiplier), name=f"mimic {joint}")


def shifted(polycoef: Sequence[float], d: float) -> np.ndarray:
    """Coefficients (5,) of :math:`x \\mapsto p(x + d)` (exact re-expansion, binomial)."""
    c = np.zeros(5)
    c[: len(polycoef)] = polycoef
    out = np.zeros(5)
    for k in range(5):
        for j in range(k, 5):
            out[k] += c[j] * comb(j, k) * d ** (j - k)
    return out


#: keys of a ``type = "coupling"`` closure of the URDF sidecar (:mod:`.loader`)
SIDECAR_KEYS = {"type", "joint", "leader", "polycoef", "joint_ref", "leader_ref", "tolerance"}


def sidecar_coupling(table: dict, where: str) -> Coupling:
    """A sidecar ``[[closures]]`` table of ``type = "coupling"``: ``joint`` (a joint name, or a table
    ``{joint = coefficient, ...}`` for a length), ``leader`` (optional, same forms), ``polycoef`` (1 to 5
    numbers, default ``[0, 1]``), ``joint_ref`` / ``leader_ref`` (m or rad, default 0), ``tolerance``."""
    unknown = sorted(set(table) - SIDECAR_KEYS)
    if unknown:
        raise MechanismError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(sorted(SIDECAR_KEYS))})")
    if "joint" not in table:
        raise MechanismError(f"{where}: missing key 'joint'")

    def length(value, key):
        if isinstance(value, str):
            return value
        if isinstance(value, dict) and value and all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                                      for c in value.values()):
            return tuple(value.items())
        raise MechanismError(f"{where}: '{key}' must be a joint name or a table {{joint = coefficient}}, got {value!r}")

    poly = table.get("polycoef", [0.0, 1.0])
    if not isinstance(poly, list) or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in poly):
        raise MechanismError(f"{where}: 'polycoef' must be a list of 1 to 5 numbers, got {poly!r}")
    refs = []
    for key in ("joint_ref", "leader_ref", "tolerance"):
        value = table.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise MechanismError(f"{where}: '{key}' must be a number, got {value!r}")
        refs.append(value)
    leader = length(table["leader"], "leader") if "leader" in table else None
    return Coupling(length(table["joint"], "joint"), leader, poly, refs[0] or 0.0, refs[1] or 0.0,
                    tolerance=refs[2])
