r"""Couplings and fixed tendons in the MuJoCo rebuild: writing them into the spec, and their closure rows.

**Writing** (:func:`add_tendons`, :func:`add_coupling`). A :class:`~closed_loop.tendons.FixedTendon` becomes a
``<fixed>`` tendon (``stiffness``, ``damping``, ``springlength`` both ends equal). A
:class:`~closed_loop.couplings.Coupling` :math:`(L_b - r_b) - p(L_a - r_a)` becomes an ``<equality><joint>``
when both lengths are single joints of coefficient 1, else an ``<equality><tendon>`` on two fixed tendons
made for it. MuJoCo measures the lengths from ``qpos0`` (the rebuild's ``qpos0`` is the mechanism's
reference :math:`q^*`, :mod:`.builder`), so the polynomial is re-expanded about it exactly:
with :math:`d = L_a(q^*) - r_a`,

.. math::  p_{mj}(x) = p(x + d) - (L_b(q^*) - r_b)

(binomial re-expansion, :func:`closed_loop.couplings.shifted`; without a leader only the constant moves).

**Rows** (:class:`CouplingRows`), from MuJoCo's own model arrays as ``mj_instantiateEquality`` reads them
(``eq_data`` the polynomial, ``qpos0`` and ``tendon_length0`` the references, a fixed tendon's length
:math:`\sum c_i\,qpos_i` from ``wrap_objid`` / ``wrap_prm``): :math:`e = y - p(x)`,
:math:`J = J_y - p'(x) J_x`, :math:`\dot J v = -p''(x) (J_x \dot q)^2`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from closed_loop.couplings import Coupling, polynomial, shifted


def add_tendons(spec: mujoco.MjSpec, tendons) -> None:
    """The mechanism's fixed tendons as MuJoCo ``<fixed>`` tendons of the same names."""
    for t in tendons:
        tendon = spec.add_tendon(name=t.name)
        for joint, coef in t.length:
            tendon.wrap_joint(joint, float(coef))
        tendon.stiffness = _as_spec(tendon.stiffness, t.stiffness)
        tendon.damping = _as_spec(tendon.damping, t.damping)
        tendon.springlength = [float(t.springlength)] * 2
        tendon.limited = mujoco.mjtLimited.mjLIMITED_FALSE


def _as_spec(current, value: float):
    """``value`` in the form MjSpec holds the attribute (a number, or MuJoCo 4's coefficient array)."""
    if np.ndim(current):
        out = np.zeros(len(current))
        out[0] = value
        return out
    return float(value)


def add_coupling(spec: mujoco.MjSpec, c: Coupling, k: int, q_reference: np.ndarray, index_q) -> mujoco.MjsEquality:
    """Write coupling ``c`` (the ``k``-th) with MuJoCo's references at ``q_reference``; ``index_q(joint)`` is the
    joint's index in ``q``. Returns the equality."""
    def value(length):
        return sum(coef * float(q_reference[index_q(j)]) for j, coef in length)

    joint_only = all(len(x) == 1 and x[0][1] == 1.0 for x in (c.follower, c.leader or c.follower))
    poly = shifted(c.polycoef, value(c.leader) - c.leader_ref) if c.leader else np.r_[c.polycoef[0], np.zeros(4)]
    poly[0] -= value(c.follower) - c.follower_ref
    if joint_only:
        eq = spec.add_equality(name=f"coupling_{k}", type=mujoco.mjtEq.mjEQ_JOINT)
        eq.name1 = c.follower[0][0]
        eq.name2 = c.leader[0][0] if c.leader else ""
    else:
        eq = spec.add_equality(name=f"coupling_{k}", type=mujoco.mjtEq.mjEQ_TENDON)
        names = []
        for side, length in (("b", c.follower), ("a", c.leader)):
            if length is None:
                names.append("")
                continue
            tendon = spec.add_tendon(name=f"coupling_{k}_{side}")
            for joint, coef in length:
                tendon.wrap_joint(joint, float(coef))
            names.append(tendon.name)
        eq.name1, eq.name2 = names
    data = np.zeros(len(eq.data))
    data[:5] = poly
    eq.data = data
    return eq


class CouplingRows:
    """The joint and tendon equality rows of a compiled MuJoCo model (module docstring), in equality order."""

    def __init__(self, m: mujoco.MjModel):
        kinds = (int(mujoco.mjtEq.mjEQ_JOINT), int(mujoco.mjtEq.mjEQ_TENDON))
        self.eqs = [e for e in range(m.neq) if int(m.eq_type[e]) in kinds]
        self.n = len(self.eqs)
        self.Y, self.X = np.zeros((self.n, m.nv)), np.zeros((self.n, m.nv))  # length rows over qvel
        self.Yq, self.Xq = np.zeros((self.n, m.nq)), np.zeros((self.n, m.nq))  # and over qpos (1-dof joints)
        self.y0, self.x0 = np.zeros(self.n), np.zeros(self.n)
        self.coef = np.zeros((self.n, 5))
        for k, e in enumerate(self.eqs):
            self.coef[k] = m.eq_data[e, :5]
            for obj, rows, rows_q, refs in ((m.eq_obj1id[e], self.Y, self.Yq, self.y0),
                                            (m.eq_obj2id[e], self.X, self.Xq, self.x0)):
                if obj < 0:
                    continue
                if int(m.eq_type[e]) == kinds[0]:
                    rows[k, m.jnt_dofadr[obj]] = 1.0
                    rows_q[k, m.jnt_qposadr[obj]] = 1.0
                    refs[k] = m.qpos0[m.jnt_qposadr[obj]]
                else:
                    for w in range(m.tendon_adr[obj], m.tendon_adr[obj] + m.tendon_num[obj]):
                        j = m.wrap_objid[w]
                        rows[k, m.jnt_dofadr[j]] += m.wrap_prm[w]
                        rows_q[k, m.jnt_qposadr[j]] += m.wrap_prm[w]
                    refs[k] = m.tendon_length0[obj]
        self.d1 = self.coef[:, 1:] * np.arange(1.0, 5.0)
        self.d2 = self.d1[:, 1:] * np.arange(1.0, 4.0)

    def position(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = self.Xq @ qpos - self.x0
        e = self.Yq @ qpos - self.y0 - polynomial(self.coef, x)
        return e, self.Y - polynomial(self.d1, x)[:, None] * self.X

    def bias(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        return -polynomial(self.d2, self.Xq @ qpos - self.x0) * (self.X @ qvel) ** 2
