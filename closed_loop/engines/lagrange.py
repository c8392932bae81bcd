r"""``lagrange``: the reduced equations of motion from the mechanism's energies alone.

A second opinion that shares with the other engines only the forward kinematics (body placements,
``pin.forwardKinematics``) and ``closed_loop``'s position-level assembly: no closure Jacobian, no
:math:`\dot J v`, no RNEA, CRBA or KKT system is in its path.

**Chart.** Around an assembled sample :math:`q^*` the independent coordinates move by :math:`s`
(ni,): :math:`q(s)` = the assembly at the independent positions of
:math:`q^* \oplus S_i^T s` (``pin.integrate``; a floating base or a ball turns by a rotation vector),
so that :math:`q(0) = q^*` and the independent velocities are :math:`\dot q_i = \dot s` at
:math:`s = 0`. The tree's own coordinates along the chart, :math:`d(s) = q(s) \ominus q^*`
(``pin.difference``), give the accelerations: along any motion
:math:`d(t) = t\,v + \tfrac{t^2}{2}\,\dot v + O(t^3)` (the Baker-Campbell-Hausdorff term vanishes),
so :math:`\ddot q_i = \ddot s + S_i\,\partial^2_{\dot s} d` (zero but for a floating base whose
translation alone is independent).

**Energies.** With :math:`c_b, R_b` each body's centre of mass and rotation (mass :math:`m_b`,
inertia :math:`I_b` about :math:`c_b` in body axes) and :math:`\Omega_b = (R_b^T \dot R_b)^\vee`,

.. math::  T(s, \dot s) = \tfrac12 \sum_b \big(m_b |\dot c_b|^2 + \Omega_b^T I_b \Omega_b\big), \qquad
           V(s) = -\sum_b m_b\, g \cdot c_b + \tfrac12 \sum_k k_k (q_k - q_{0,k})^2
                  + \tfrac12 \sum_t k_t (L_t - L_{s,t})^2,

(the joints' springs and the fixed tendons', :math:`L_t = c_t^T q`, :mod:`closed_loop.tendons`) and the
Rayleigh function :math:`R = \tfrac12 \dot d^T D\,\dot d` of the dampers (the joints' and the tendons'
:math:`d_t c_t c_t^T`). Writing
:math:`T = \tfrac12 \sum \nu^T W \nu` with the velocities :math:`\nu = A(s)\,\dot s` above (:math:`W`
constant), Euler-Lagrange at :math:`s = 0`,
:math:`\frac{d}{dt}\partial_{\dot s} T - \partial_s T + \partial_s V + \partial_{\dot s} R = \tau_i`:

.. math::  \tilde M \ddot s + \Gamma(\dot s) + \nabla V + B^T D B\,\dot s + B^T \Lambda\,\dot v = \tau_i, \qquad
           \tilde M_{jk} = \nu_j^T W \nu_k + (B^T \Lambda B)_{jk}, \qquad
           \Gamma_j = (\partial_u \nu_j)^T W \nu_u + \nu_j^T W\, \partial_u \nu_u - \nu_u^T W\, \partial_j \nu_u

(:math:`u = \dot s`, :math:`\nu_j = A e_j`, :math:`\nu_u = A u`, :math:`B = \partial_s d`): the mass
matrix is the quadratic form of :math:`T`, :math:`\Gamma` its Christoffel terms, the first two of
:math:`\Gamma` the time derivative of the momentum :math:`\partial_{\dot s} T`, the third
:math:`\partial_s T`. The armature :math:`\Lambda` (diagonal, per joint velocity) is, as Pinocchio and
MuJoCo define it, an inertia on each joint velocity's own rate, counted by its virtual work with the
tree's acceleration along the chart :math:`\dot v = B \ddot s + \partial^2_u d` (for a 1-dof joint it is the energy :math:`\tfrac12 \Lambda_j \dot q_j^2`
exactly; on a ball or free joint it has no gyroscopic term, which is that definition). Inverse dynamics
evaluates the left side; forward dynamics solves it for :math:`\ddot s` under :math:`\tau_i = [\tau_a; 0]`.

**Differences.** Every derivative of the placements comes from central differences of order
:data:`ORDER` along straight lines of :math:`s` (:func:`stencil`): along each :math:`e_j` (first and
second derivatives), along :math:`\hat u = u/|u|` and along :math:`\hat u + e_j`, whose second
derivatives give the mixed ones, :math:`\partial_{\hat u}\partial_j = \tfrac12(\partial^2_{\hat u + e_j}
- \partial^2_{\hat u} - \partial^2_j)`; :math:`\nabla V` is the difference of :math:`V` itself.
The step along a line is :data:`STEP` divided by the largest rate of the tree's joints along it (a first
look with the step :data:`PROBE`), so that no joint moves more than about :data:`STEP` per step; where the
differences of order :data:`ORDER` and ``ORDER - 2`` on the same points differ by more than
:data:`TRUNCATION`, or where a point of the line cannot be assembled (it leaves the workspace), the line
is done again with half the step (at most :data:`HALVINGS` times). That is
:math:`(2 n_i + 1)\,` :data:`ORDER` :math:`+ 2 n_i` assemblies per sample (:math:`n_i (` :data:`ORDER`
:math:`+ 2)` for the mass matrix alone), kept between the calls on the same samples. The accuracy reached
(:data:`ACCURACY`) is declared in the engine's capabilities and asserted on every fixture by
``tests/closed_loop/test_lagrange.py``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from closed_loop.engines.protocol import Capabilities
from closed_loop.errors import AssemblyError
from closed_loop.tendons import tendon_energy

#: order of the central differences (points per line: ORDER, the centre aside)
ORDER = 8
#: step along a line of independent coordinates (m or rad)
STEP = 8e-3
#: the relative accuracy the differences reach on every fixture and published model (measured, with margin)
ACCURACY = 1e-8
#: the step of the first look at the tree's rates along each independent coordinate (m or rad), which sets the steps
PROBE = 1e-5
#: the relative difference of the two orders of differences above which a line is done again with half the step
TRUNCATION = 1e-8
#: how many times at most
HALVINGS = 3


def stencil(order: int = ORDER) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""(offsets :math:`k`, first-derivative weights :math:`a_k`, second-derivative weights :math:`b_k`) of the
    central differences of ``order`` (even) on the points :math:`k h`, :math:`k = \pm 1 .. \pm order/2`:

    .. math::  f'(0) = \frac1h \sum_k a_k f(kh) + O(h^{order}), \qquad
               f''(0) = \frac1{h^2} \sum_k b_k \big(f(kh) - f(0)\big) + O(h^{order}),

    from the Taylor conditions :math:`\sum_k a_k k^m / m! = \delta_{m1}` (m = 0 .. order - 1) and
    :math:`\sum_k b_k k^m / m! = \delta_{m2}` (m = 1 .. order)."""
    p = order // 2
    k = np.array([i for i in range(-p, p + 1) if i], dtype=float)
    fact = np.cumprod(np.r_[1.0, np.arange(1.0, order + 1)])  # m! for m = 0 .. order
    m0, m1 = np.arange(order), np.arange(1, order + 1)
    first = np.linalg.solve(k[None, :] ** m0[:, None] / fact[m0, None], (m0 == 1).astype(float))
    second = np.linalg.solve(k[None, :] ** m1[:, None] / fact[m1, None], (m1 == 2).astype(float))
    return k, first, second


def _vee(A: np.ndarray) -> np.ndarray:
    """The axial vector (..., 3) of the antisymmetric part of ``A`` (..., 3, 3)."""
    return 0.5 * np.stack([A[..., 2, 1] - A[..., 1, 2], A[..., 0, 2] - A[..., 2, 0], A[..., 1, 0] - A[..., 0, 1]], -1)


def _tr(A: np.ndarray) -> np.ndarray:
    return np.swapaxes(A, -1, -2)


def _positions(x_j, x_ju=None, x_uu=None, u=None):
    r"""The velocities :math:`\nu = \dot x` of positions ``x`` (world centres of mass, joint coordinates) from their
    derivatives along e_j (n, ni, T, k), along e_j and u, and twice along u: (:math:`\nu_j`, :math:`\nu_u`,
    :math:`\partial_u \nu_j`, :math:`\partial_j \nu_u`, :math:`\partial_u \nu_u`); ``u`` None: :math:`\nu_j` only."""
    if u is None:
        return x_j, None, None, None, None
    return x_j, np.einsum("nj,nj...->n...", u, x_j), x_ju, x_ju, x_uu


def _rotations(R0, Rj, Rju=None, Ruu=None, u=None):
    r"""As :func:`_positions` for the angular velocities in their own axes :math:`\Omega = (R^T \dot R)^\vee` of
    rotations ``R0`` (n, T, 3, 3) with derivatives ``Rj``, ``Rju`` (n, ni, T, 3, 3), ``Ruu`` (n, T, 3, 3):
    :math:`\partial_u \Omega_j = (\partial_u R^T \partial_j R + R^T \partial_u \partial_j R)^\vee` and
    :math:`\partial_j \Omega_u = (\partial_j R^T \partial_u R + R^T \partial_u \partial_j R)^\vee` differ: the
    gyroscopic terms."""
    om_j = _vee(_tr(R0)[:, None] @ Rj)
    if u is None:
        return om_j, None, None, None, None
    Ru = np.einsum("nj,nj...->n...", u, Rj)
    return (om_j, _vee(_tr(R0) @ Ru), _vee(_tr(Ru)[:, None] @ Rj + _tr(R0)[:, None] @ Rju),
            _vee(_tr(Rj) @ Ru[:, None] + _tr(R0)[:, None] @ Rju), _vee(_tr(Ru) @ Ru + _tr(R0) @ Ruu))


def _term(nu_j, nu_u, du_nu_j, dj_nu_u, du_nu_u, W):
    r"""(mass matrix (n, ni, ni), Christoffel terms (n, ni) or None) of one kind of velocity :math:`\nu = A(s) \dot s`
    with kinetic energy :math:`\tfrac12 \sum_t \nu_t^T W_t \nu_t`: ``nu_j`` (n, ni, T, k) the velocities of the unit
    rates, ``W`` (T, k, k); with a velocity ``u``: ``nu_u`` (n, T, k), :math:`\partial_u \nu_j`,
    :math:`\partial_j \nu_u` (n, ni, T, k), :math:`\partial_u \nu_u` (n, T, k) (module docstring)."""
    M = np.einsum("nitx,txy,njty->nij", nu_j, W, nu_j)
    if nu_u is None:
        return M, None
    Wu = np.einsum("txy,nty->ntx", W, nu_u)
    gamma = np.einsum("nitx,ntx->ni", du_nu_j - dj_nu_u, Wu) + np.einsum("nitx,txy,nty->ni", nu_j, W, du_nu_u)
    return M, gamma


class LagrangeEngine:
    """Euler-Lagrange on the energies of ``mech`` in its independent coordinates (module docstring).

    ``order``, ``step``: the central differences (:func:`stencil`) and their step (m or rad)."""

    name = "lagrange"
    capabilities = Capabilities("forward_dynamics", "mass_matrix", accuracy=ACCURACY)

    def __init__(self, mech, order: int = ORDER, step: float = STEP):
        self.mech, model = mech, mech.physics.model
        self.model, self.data = model, model.createData()
        self.offsets, self.first, self.second = stencil(order)
        self.step = float(step)
        self.bodies = [j for j in range(1, model.njoints)
                       if model.inertias[j].mass > 0 or np.any(model.inertias[j].inertia)]
        self.mass = np.array([model.inertias[j].mass for j in self.bodies])
        self.lever = np.array([model.inertias[j].lever for j in self.bodies]).reshape(-1, 3)
        self.inertia = np.array([model.inertias[j].inertia for j in self.bodies]).reshape(-1, 3, 3)
        self.gravity = np.array(model.gravity.linear)
        springs = mech.physics.springs
        self.spring_q, self.spring_k, self.spring_rest = springs.idx_q, springs.stiffness, springs.rest
        self.tendons = tuple(getattr(springs, "tendons", ()))
        # the dampers' Rayleigh matrix: the joints' (diagonal) and the fixed tendons' (d c c^T)
        self.damping = np.diag(np.array(mech.physics.damping, dtype=float))
        if getattr(springs, "damping_matrix", None) is not None:
            self.damping = self.damping + springs.damping_matrix
        arm = np.asarray(model.armature, dtype=float).reshape(-1)
        self.armature = arm if arm.size == model.nv else np.zeros(model.nv)
        self.layout = {"c": (len(self.bodies), 3), "R": (len(self.bodies), 3, 3), "V": (), "d": (model.nv,)}
        self._geometry_cache: tuple | None = None
        self._motion_cache: tuple | None = None

    # ------------------------------------------------------------------ the chart and its features
    def _centres(self, q: np.ndarray) -> np.ndarray:
        """The samples assembled one by one from the reference, on its branch (as every engine assembles them)."""
        return np.array([self.mech.assemble_independent(q[k : k + 1])[0] for k in range(len(q))])

    def _chart(self, centres: np.ndarray, directions: np.ndarray, t: np.ndarray, B: np.ndarray | None,
               failed: dict | None = None) -> np.ndarray:
        r"""Configurations (n, nq) at chart coordinates :math:`s = t_k` ``directions`` (n, ni) around ``centres``.

        The independent positions are those of :math:`q^* \oplus S_i^T s`; the assembly starts from the first-order
        prediction :math:`q^* \oplus B s` when ``B`` (n, ni, nv), the tree's velocity per unit rate, is known. With
        ``failed``, a sample the assembly cannot close there is recorded in it (sample: error) and kept at its centre."""
        mech, model = self.mech, self.model
        out = np.empty_like(centres)
        v = np.zeros(model.nv)
        for k in range(len(centres)):
            s = t[k] * directions[k]
            v[mech.split.ind_v] = s
            independent = mech.independent_positions(pin.integrate(model, centres[k], v))
            start = pin.integrate(model, centres[k], v if B is None else s.dot(B[k]))
            try:
                out[k] = mech.assemble_from(independent, start, k).q
            except AssemblyError as exc:
                if failed is None:
                    raise
                failed.setdefault(k, exc)
                out[k] = centres[k]
        return out

    def _features(self, Q: np.ndarray, centres: np.ndarray) -> np.ndarray:
        """The placements, joint features, potential energy and tree coordinates of configurations ``Q`` (n, nq),
        flattened (n, :attr:`layout`)."""
        model, data = self.model, self.data
        n, nb = len(Q), len(self.bodies)
        R, t = np.empty((n, nb, 3, 3)), np.empty((n, nb, 3))
        d = np.empty((n, model.nv))
        for k in range(n):
            pin.forwardKinematics(model, data, Q[k])
            for b, j in enumerate(self.bodies):
                placement = data.oMi[j]
                R[k, b], t[k, b] = placement.rotation, placement.translation
            d[k] = pin.difference(model, centres[k], Q[k])
        c = t + np.einsum("nbxy,by->nbx", R, self.lever)
        V = -np.einsum("b,nbx,x->n", self.mass, c, self.gravity)
        if self.spring_q.size:
            stretch = Q[:, self.spring_q] - self.spring_rest
            V = V + 0.5 * np.einsum("k,nk->n", self.spring_k, stretch * stretch)
        if self.tendons:
            V = V + tendon_energy(model, self.tendons, Q)
        parts = {"c": c, "R": R, "V": V, "d": d}
        return np.concatenate([parts[key].reshape(n, -1) for key in self.layout], axis=1)

    def _split(self, flat: np.ndarray) -> dict[str, np.ndarray]:
        """The parts of features ``flat`` (..., width), shaped (..., *layout[part])."""
        out, start = {}, 0
        for key, shape in self.layout.items():
            size = int(np.prod(shape, dtype=int))
            out[key] = flat[..., start : start + size].reshape(flat.shape[:-1] + shape)
            start += size
        return out

    def _line(self, centres, base, directions, steps, B, second_only: bool = False, halvings: int = HALVINGS):
        """(first, second) derivatives (n, width) of the features along the chart lines ``s = t directions`` (n, ni),
        step ``steps`` (n,) per sample. Where the differences of order :data:`ORDER` and ``ORDER - 2`` on the same
        points differ by more than :data:`TRUNCATION` of the derivative (the step is too long for the curvature
        there, as near a singular closure), or where a point cannot be assembled (the line leaves the workspace), the
        sample is done again with half the step, up to ``halvings`` times."""
        k, a, b = self.offsets, self.first, self.second
        inner = np.abs(k) < k.max()
        _, a_low, b_low = stencil(len(k) - 2)
        h = steps[:, None]
        failed: dict = {}
        f = np.array([self._features(self._chart(centres, directions, x * steps, B, failed), centres) for x in k])
        second = np.einsum("k,knw->nw", b, f - base) / h**2
        worst = np.abs(second - np.einsum("k,knw->nw", b_low, f[inner] - base) / h**2).max(1)
        worst = worst / np.maximum(np.abs(second).max(1), 1e-300)
        first = None
        if not second_only:
            first = np.einsum("k,knw->nw", a, f) / h
            low = np.abs(first - np.einsum("k,knw->nw", a_low, f[inner]) / h).max(1)
            worst = np.maximum(worst, low / np.maximum(np.abs(first).max(1), 1e-300))
        worst[list(failed)] = np.inf
        if failed and not halvings:
            raise failed[min(failed)]
        redo = np.flatnonzero(worst > TRUNCATION)
        if halvings and redo.size:
            f1, f2 = self._line(centres[redo], base[redo], directions[redo], steps[redo] / 2, None if B is None
                                else B[redo], second_only, halvings - 1)
            second[redo] = f2
            if first is not None:
                first[redo] = f1
        return (0.0 if first is None else first), second

    def _steps(self, B: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Per sample the step (n,) along ``directions`` (n, ni): :data:`STEP` divided by the largest rate of the tree
        along them (at least 1), so that no joint moves more than about :data:`STEP` per step."""
        rates = np.abs(np.einsum("nj,njv->nv", directions, B)).max(1)
        return self.step / np.maximum(1.0, rates)

    # ------------------------------------------------------------------ the energies' derivatives
    def _geometry(self, q: np.ndarray):
        """(centres, features, first and second derivatives along every e_j (n, ni, width)) of samples ``q``."""
        key = q.tobytes()
        if self._geometry_cache is not None and self._geometry_cache[0] == key:
            return self._geometry_cache[1]
        centres = self._centres(q)
        base = self._features(centres, centres)
        n, ni = len(q), self.mech.split.ni
        probe = np.full(n, PROBE)
        B0 = np.empty((n, ni, self.model.nv))
        for j, e in enumerate(np.eye(ni)):
            e = np.broadcast_to(e, (n, ni))
            ends = [self._split(self._features(self._chart(centres, e, sign * probe, None), centres))["d"]
                    for sign in (1.0, -1.0)]
            B0[:, j] = (ends[0] - ends[1]) / (2 * PROBE)
        D1, D2 = np.empty((n, ni) + base.shape[1:]), np.empty((n, ni) + base.shape[1:])
        for j, e in enumerate(np.eye(ni)):
            e = np.broadcast_to(e, (n, ni))
            D1[:, j], D2[:, j] = self._line(centres, base, e, self._steps(B0, e), B0)
        out = (centres, base, D1, D2)
        self._geometry_cache = (key, out)
        return out

    def mass_matrix(self, q):
        _, base, D1, _ = self._geometry(np.asarray(q, dtype=float))
        return self._reduced(self._split(base), self._split(D1))[0]

    def _reduced(self, f0, fj, u=None, fju=None, fuu=None):
        r""":math:`\tilde M` (n, ni, ni) and :math:`\Gamma(u)` (n, ni) (None without ``u``) from the features at the
        samples ``f0``, along e_j ``fj`` and, with a velocity ``u``, along e_j and u ``fju`` and twice along u ``fuu``
        (split, :meth:`_split`): the sum of :func:`_term` over every kind of velocity of the kinetic energy."""
        at = lambda f, key: None if f is None else f[key]  # noqa: E731
        kinds = [(_positions(fj["c"], at(fju, "c"), at(fuu, "c"), u), np.einsum("b,xy->bxy", self.mass, np.eye(3))),
                 (_rotations(f0["R"], fj["R"], at(fju, "R"), at(fuu, "R"), u), self.inertia)]
        n, ni = fj["c"].shape[:2]
        # the armature: an inertia on each joint velocity, by its virtual work (B: the tree's velocity per unit rate,
        # the tree's acceleration B s'' + d_uu along the chart)
        B = fj["d"]
        M = np.einsum("njv,v,nkv->njk", B, self.armature, B)
        gamma = None if u is None else np.einsum("njv,v,nv->nj", B, self.armature, fuu["d"])
        for velocities, W in kinds:
            if velocities[0].shape[2] and velocities[0].shape[3]:
                m, g = _term(*velocities, W)
                M += m
                if gamma is not None:
                    gamma += g
        return M, gamma

    def _motion(self, q: np.ndarray, dq: np.ndarray):
        r"""(:math:`\tilde M`, :math:`\Gamma(\dot q_i) + \nabla V + B^T D B \dot q_i`, the acceleration offset
        :math:`S_i \partial^2_u d`) at samples ``q``, ``dq``."""
        key = (q.tobytes(), dq.tobytes())
        if self._motion_cache is not None and self._motion_cache[0] == key:
            return self._motion_cache[1]
        centres, base, D1, D2 = self._geometry(q)
        n, ni = dq.shape
        speed = np.linalg.norm(dq, axis=1)
        Duu, Dju = np.zeros_like(base), np.zeros_like(D1)
        if np.any(speed > 0):
            u_hat = dq / np.where(speed > 0, speed, 1.0)[:, None]
            B = self._split(D1)["d"]
            Duu = self._line(centres, base, u_hat, self._steps(B, u_hat), B, True)[1]
            for j, e in enumerate(np.eye(ni)):
                line = u_hat + e
                Dju[:, j] = 0.5 * (self._line(centres, base, line, self._steps(B, line), B, True)[1] - Duu - D2[:, j])
        f0, fj = self._split(base), self._split(D1)
        fju, fuu = self._split(Dju * speed[:, None, None]), self._split(Duu * (speed * speed)[:, None])
        M, gamma = self._reduced(f0, fj, dq, fju, fuu)
        B = fj["d"]  # (n, ni, nv): the tree's velocity per unit independent rate
        damping = np.einsum("njv,vw,nkw,nk->nj", B, self.damping, B, dq)
        out = (M, gamma + fj["V"] + damping, fuu["d"][:, self.mech.split.ind_v])
        self._motion_cache = (key, out)
        return out

    def inverse_dynamics(self, q, dq, ddq):
        M, h, offset = self._motion(np.asarray(q, dtype=float), np.asarray(dq, dtype=float))
        return np.einsum("nij,nj->ni", M, np.asarray(ddq, dtype=float) - offset) + h

    def forward_dynamics(self, q, dq, tau):
        M, h, offset = self._motion(np.asarray(q, dtype=float), np.asarray(dq, dtype=float))
        force = -h
        force[:, : self.mech.split.na] += np.asarray(tau, dtype=float)
        return np.linalg.solve(M, force[..., None])[..., 0] + offset
