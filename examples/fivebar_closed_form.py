r"""The closed-form dynamics of the planar five-bar of ``tests/fixtures/closed_loop/fivebar.urdf``, as a user model.

Cross-check it against every engine::

    closed-loop compare tests/fixtures/closed_loop/fivebar.urdf --model examples/fivebar_closed_form.py:model

(``model_inertia_off`` is the same with the distal links' inertia 1 % too large: the comparison fails.)

**The mechanism** (SI units; the x-y plane, gravity :math:`g = 9.81` m/s² along :math:`-y`).
Two cranks of length :math:`a` turn about :math:`A_{1,2} = (\mp d, 0)` by the motor angles
:math:`\theta_{1,2}` (the independent coordinates ``motor_1``, ``motor_2``; zero along :math:`+y`);
their tips are :math:`B_i = A_i + a\,R(\theta_i)\,e_y`. Distal link :math:`i` has the absolute
angle :math:`\varphi_i` and reaches the common tip :math:`P = B_i + R(\varphi_i)\,u_i` with
:math:`u_{1,2} = (\pm d, s)`, :math:`s = \sqrt{b^2 - d^2}`, :math:`|u_i| = b`. A small pin body at
:math:`P` is jointed to distal 2 and welded to distal 1, so it turns with :math:`\varphi_1`; a
torsion spring :math:`k` (rest :math:`\psi_0`) acts on its joint angle :math:`\psi = \varphi_1 - \varphi_2`,
a viscous damper :math:`c` on elbow 1, :math:`\varphi_1 - \theta_1`.

**Positions.** :math:`P` is at distance :math:`b` from :math:`B_1` and :math:`B_2`: with
:math:`m = (B_1 + B_2)/2`, :math:`\ell = |B_2 - B_1|`, :math:`e = (B_2 - B_1)/\ell`,
:math:`P = m + \sqrt{b^2 - \ell^2/4}\; S e` (:math:`S` the rotation by +90°: the branch with the tip
above the cranks), and :math:`\varphi_i = \operatorname{atan2}(P - B_i) - \operatorname{atan2}(u_i)`.

**Lagrange's equations with a multiplier.** In the tree coordinates
:math:`x = (\theta_1, \theta_2, \varphi_1, \varphi_2)` each body :math:`j` (crank 1, crank 2,
distal 1, distal 2, pin) has its centre of mass :math:`r_j(x)` and angle :math:`\alpha_j(x)`, linear in
the angles: cranks :math:`A_i + R(\theta_i) c_c`, :math:`\alpha = \theta_i`; distals
:math:`B_i + R(\varphi_i) c_{d,i}`, :math:`\alpha = \varphi_i`; pin :math:`P` computed along chain 2,
:math:`\alpha = \varphi_1`. With :math:`J_j = \partial r_j/\partial x` and
:math:`n_j = \partial \alpha_j / \partial x` (constant), the kinetic energy
:math:`T = \sum_j \tfrac12 m_j |\dot r_j|^2 + \tfrac12 I_j \dot\alpha_j^2` gives

.. math::  \frac{d}{dt}\frac{\partial T}{\partial \dot x} - \frac{\partial T}{\partial x}
           = M(x)\,\ddot x + \textstyle\sum_j m_j J_j^T \dot J_j \dot x,
           \qquad M = \textstyle\sum_j m_j J_j^T J_j + I_j n_j n_j^T ,

(for a rotation, :math:`\tfrac{d}{dt}(R(\alpha)w) = R(\alpha) S w\,\dot\alpha`, so
:math:`\dot J_j \dot x = -\sum R(\alpha) w\,\dot\alpha^2` over the terms of :math:`r_j`). The applied
generalized forces are gravity :math:`Q_g = \sum_j m_j J_j^T (0, -g)`, the spring
:math:`Q_s = -k(\psi - \psi_0)(0, 0, 1, -1)`, the damper :math:`Q_c = -c(\dot\varphi_1 - \dot\theta_1)(-1, 0, 1, 0)`
and the motors :math:`(\tau_1, \tau_2, 0, 0)`. The loop :math:`\Phi(x) = B_1 + R(\varphi_1)u_1 - B_2 - R(\varphi_2)u_2 = 0`
adds :math:`\Phi_x^T \lambda`.

**Reduction (virtual work).** :math:`\Phi_\theta \dot\theta + \Phi_\varphi \dot\varphi = 0` gives
:math:`\dot x = G \dot\theta`, :math:`G = [I;\ -\Phi_\varphi^{-1}\Phi_\theta]`, and
:math:`\ddot x = G\ddot\theta + a_0`, :math:`a_0 = [0;\ -\Phi_\varphi^{-1}\gamma]` with
:math:`\gamma = \dot\Phi_x \dot x = -(R(\theta_1) a e_y \dot\theta_1^2 + R(\varphi_1) u_1 \dot\varphi_1^2
- R(\theta_2) a e_y \dot\theta_2^2 - R(\varphi_2) u_2 \dot\varphi_2^2)`. Since :math:`G^T \Phi_x^T = 0`
and :math:`G^T (\tau, 0) = \tau`:

.. math::  \tau = G^T\big(M \ddot x + \textstyle\sum_j m_j J_j^T \dot J_j \dot x - Q_g - Q_s - Q_c\big),
           \qquad (G^T M G)\,\ddot\theta = \tau - G^T\big(M a_0 + \textstyle\sum_j m_j J_j^T \dot J_j \dot x
           - Q_g - Q_s - Q_c\big).

Everything is batched: ``q``, ``dq``, ``ddq``, ``tau`` are (n, 2) arrays, columns
(``motor_1``, ``motor_2``) as ``closed-loop info`` lists the independent coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class FiveBar:
    """The five-bar's data (m, kg, kg m^2, N m/rad, N m s/rad, m/s^2), as in the fixture."""

    a: float = 0.12  #: crank length
    b: float = 0.25  #: distal length (base pivot to tip)
    d: float = 0.1  #: half the distance of the base pivots
    crank_mass: float = 0.4
    crank_inertia: float = 0.4 * 0.12**2 / 12  #: about its centre of mass (at a/2)
    distal_mass: float = 0.3
    distal_inertia: float = 3e-3  #: about its centre of mass (at u_i / 2)
    pin_mass: float = 0.05
    pin_inertia: float = 1e-5
    spring: float = 0.8  #: on the pin's joint
    spring_rest: float = 0.3
    damper: float = 0.02  #: on elbow 1
    g: float = 9.81


def _rot(alpha: np.ndarray, w: np.ndarray) -> np.ndarray:
    """R(alpha) w for angles (n,) and one vector (2,) or vectors (n, 2)."""
    c, s = np.cos(alpha), np.sin(alpha)
    w = np.broadcast_to(w, alpha.shape + (2,))
    return np.stack([c * w[..., 0] - s * w[..., 1], s * w[..., 0] + c * w[..., 1]], axis=-1)


def _perp(v: np.ndarray) -> np.ndarray:
    """S v, the rotation by +90 degrees."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


class FiveBarModel:
    """Inverse and forward dynamics and the mass matrix of :class:`FiveBar` (see the module docstring)."""

    def __init__(self, p: FiveBar = FiveBar()):
        self.p = p
        s = np.sqrt(p.b**2 - p.d**2)
        self.A = (np.array([-p.d, 0.0]), np.array([p.d, 0.0]))
        self.u = (np.array([p.d, s]), np.array([-p.d, s]))
        self.crank_com = np.array([0.0, p.a / 2])
        self.tip = np.array([0.0, p.a])

    def _positions(self, theta: np.ndarray) -> np.ndarray:
        """x = (theta_1, theta_2, phi_1, phi_2) (n, 4) on the branch with the tip above the cranks."""
        B1 = self.A[0] + _rot(theta[:, 0], self.tip)
        B2 = self.A[1] + _rot(theta[:, 1], self.tip)
        half = np.linalg.norm(B2 - B1, axis=1) / 2
        e = (B2 - B1) / (2 * half[:, None])
        P = (B1 + B2) / 2 + np.sqrt(self.p.b**2 - half**2)[:, None] * _perp(e)
        phi = [np.arctan2(*(P - B)[:, ::-1].T) - np.arctan2(u[1], u[0]) for B, u in zip((B1, B2), self.u)]
        return np.column_stack([theta, phi[0], phi[1]])

    def _bodies(self, x: np.ndarray, xd: np.ndarray):
        """Per body (mass, inertia, J (n, 2, 4), Jdot xdot (n, 2), angle row n (4,))."""
        p, n = self.p, len(x)
        out = []
        terms = {  # each body's centre of mass as a sum of R(x_k) w: (column k, w)
            "crank_1": [(0, self.crank_com)], "crank_2": [(1, self.crank_com)],
            "distal_1": [(0, self.tip), (2, self.u[0] / 2)], "distal_2": [(1, self.tip), (3, self.u[1] / 2)],
            "pin": [(1, self.tip), (3, self.u[1])],
        }
        data = {"crank_1": (p.crank_mass, p.crank_inertia, 0), "crank_2": (p.crank_mass, p.crank_inertia, 1),
                "distal_1": (p.distal_mass, p.distal_inertia, 2), "distal_2": (p.distal_mass, p.distal_inertia, 3),
                "pin": (p.pin_mass, p.pin_inertia, 2)}
        for body, parts in terms.items():
            J, Jdv = np.zeros((n, 2, 4)), np.zeros((n, 2))
            for k, w in parts:
                J[:, :, k] += _perp(_rot(x[:, k], w))
                Jdv -= _rot(x[:, k], w) * xd[:, k : k + 1] ** 2
            mass, inertia, angle = data[body]
            out.append((mass, inertia, J, Jdv, np.eye(4)[angle]))
        return out

    def _reduction(self, theta: np.ndarray, dtheta: np.ndarray):
        """(x, xdot, G (n, 4, 2), a0 (n, 4), M (n, 4, 4), h (n, 4)) with h = sum m J^T Jdot xdot - Q."""
        p = self.p
        x = self._positions(theta)
        # the loop Phi = B1 + R(phi1) u1 - B2 - R(phi2) u2: its Jacobian columns, R(x_k) S w per term
        cols = [_perp(_rot(x[:, 0], self.tip)), -_perp(_rot(x[:, 1], self.tip)),
                _perp(_rot(x[:, 2], self.u[0])), -_perp(_rot(x[:, 3], self.u[1]))]
        Phi_theta, Phi_phi = np.stack(cols[:2], axis=2), np.stack(cols[2:], axis=2)
        Gd = -np.linalg.solve(Phi_phi, Phi_theta)
        G = np.concatenate([np.broadcast_to(np.eye(2), Gd.shape), Gd], axis=1)
        xd = np.einsum("nij,nj->ni", G, dtheta)
        gamma = -(_rot(x[:, 0], self.tip) * xd[:, :1] ** 2 + _rot(x[:, 2], self.u[0]) * xd[:, 2:3] ** 2
                  - _rot(x[:, 1], self.tip) * xd[:, 1:2] ** 2 - _rot(x[:, 3], self.u[1]) * xd[:, 3:4] ** 2)
        a0 = np.concatenate([np.zeros_like(theta), -np.linalg.solve(Phi_phi, gamma[..., None])[..., 0]], axis=1)
        M, h = np.zeros((len(x), 4, 4)), np.zeros((len(x), 4))
        for mass, inertia, J, Jdv, n_row in self._bodies(x, xd):
            M += mass * np.einsum("nki,nkj->nij", J, J) + inertia * np.outer(n_row, n_row)
            h += mass * np.einsum("nki,nk->ni", J, Jdv)
            h -= mass * np.einsum("nki,k->ni", J, np.array([0.0, -p.g]))  # gravity
        h[:, 2] += p.spring * (x[:, 2] - x[:, 3] - p.spring_rest)
        h[:, 3] -= p.spring * (x[:, 2] - x[:, 3] - p.spring_rest)
        damping = p.damper * (xd[:, 2] - xd[:, 0])
        h[:, 0] -= damping
        h[:, 2] += damping
        return G, a0, M, h

    def inverse_dynamics(self, q, dq, ddq):
        """Motor torques (n, 2), N m, for angles (n, 2) rad, rates rad/s, accelerations rad/s^2."""
        G, a0, M, h = self._reduction(q, dq)
        xdd = np.einsum("nij,nj->ni", G, ddq) + a0
        return np.einsum("nji,nj->ni", G, np.einsum("nij,nj->ni", M, xdd) + h)

    def forward_dynamics(self, q, dq, tau):
        """Motor accelerations (n, 2), rad/s^2, under motor torques ``tau`` (n, 2), N m."""
        G, a0, M, h = self._reduction(q, dq)
        Mr = np.einsum("nji,njk,nkl->nil", G, M, G)
        rhs = tau - np.einsum("nji,nj->ni", G, np.einsum("nij,nj->ni", M, a0) + h)
        return np.linalg.solve(Mr, rhs[..., None])[..., 0]

    def mass_matrix(self, q):
        """G^T M G (n, 2, 2), kg m^2."""
        G, _, M, _ = self._reduction(q, np.zeros_like(q))
        return np.einsum("nji,njk,nkl->nil", G, M, G)


def model() -> FiveBarModel:
    """The five-bar of the fixture."""
    return FiveBarModel()


def model_inertia_off() -> FiveBarModel:
    """The same with the distal links' inertia 1 % too large: a wrong closed form."""
    return FiveBarModel(replace(FiveBar(), distal_inertia=FiveBar().distal_inertia * 1.01))
